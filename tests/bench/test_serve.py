"""``bench serve``: the control loop while the REST API is under load, in a subprocess (no timing asserted)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_bench_serve_runs_and_reports():
    r = subprocess.run([sys.executable, "-m", "finegrain", "bench", "serve", "--seconds", "2", "--json"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["errors"] == 0 and out["ticks_run"] > 0
    assert set(out) >= {"overruns_per_minute", "state_ms_median", "edit_ms_median", "tick_rate_share"}
