"""``bench studies``: the study machinery beside bare episodes and the live loop beside a study, in a subprocess
(no timing asserted: the ratios are printed)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_bench_studies_runs_and_reports_its_ratios():
    r = subprocess.run([sys.executable, "-m", "finegrain", "bench", "studies", "--episodes", "2", "--seconds", "2",
                        "--json"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["episodes"]["episodes"] == 2 and out["episodes"]["rows_equal_bare"] is True
    assert out["episodes"]["study_over_bare"] > 0 and out["live_loop"]["rate_beside_over_alone"] > 0
    assert out["live_loop"]["alone"]["ticks_per_s"] > 0 and out["live_loop"]["beside_a_study"]["ticks_per_s"] > 0
