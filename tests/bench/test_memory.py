"""``bench memory``: link edits through REST paused and playing, RSS side by side, and rewinds across the edits bit
for bit (a few edits; no memory figure asserted)."""

from __future__ import annotations

import argparse

import pytest

from finegrain.bench import BENCHES, memory


@pytest.mark.slow
def test_bench_memory_reports_both_phases_and_rewinds_across_the_edits_bit_for_bit(capsys):
    assert "memory" in BENCHES
    parser = argparse.ArgumentParser()
    memory.add_arguments(parser)
    assert parser.parse_args(["--edits", "3", "--json"]).edits == 3
    r = memory.run(edits=12, min_ticks=10)
    for phase in ("paused", "playing"):
        p = r[phase]
        assert p["revisions"] == 12 and p["rss_after_mb"] > 0 and p["rss_before_mb"] > 0, phase
        assert p["growth_mb"] == pytest.approx(p["rss_after_mb"] - p["rss_before_mb"])
    assert r["paused"]["last_tick"] == r["paused"]["first_tick"]  # paused: the edits ran no tick
    assert r["playing"]["last_tick"] - r["playing"]["first_tick"] >= 10
    rewinds = r["rewinds"]
    assert len(rewinds) == memory.REWINDS and all(w["status"] == 200 for w in rewinds)
    assert [w["tick"] for w in rewinds] == sorted((w["tick"] for w in rewinds), reverse=True)
    assert r["rewinds_exact"] and all(w["exact"] for w in rewinds)
    text = memory.format(r)
    assert "paused" in text and "playing" in text and f"{len(rewinds)} of {len(rewinds)} rewinds bit for bit" in text
    with pytest.raises(ValueError, match="edits must be at least 1"):
        memory.run(edits=0)
