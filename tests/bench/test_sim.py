"""``bench sim``: both maps on both engines in one run, the same episodes on each (no timing asserted)."""

from __future__ import annotations

import pytest

from finegrain.bench import sim as bench_sim


@pytest.mark.slow
def test_bench_sim_reports_both_maps_beside_the_numpy_engine():
    result = bench_sim.run([3], repeat=1)
    rows = {(r["map"], r["backend"]): r for r in result["rows"]}
    assert set(rows) == {(m, b) for m in bench_sim.MAPS for b in bench_sim.BACKENDS}
    for (map_, _), r in rows.items():
        # The engines drive the same episode: the same end at the same time, the same map recomputes.
        other = rows[(map_, "numpy")]
        assert [e["end"] for e in r["episodes"]] == ["goal"] and r["sim_s"] == other["sim_s"]
        assert r["recomputes"] == other["recomputes"] and (r["recomputes"] > 0) == (map_ == "learn")
        shares = [r[f"share_{k}"] for k in (*bench_sim.SHARES, "rest")]
        assert all(s >= 0 for s in shares) and sum(shares) == pytest.approx(1.0)
        assert r["share_network"] > 0 and r["share_vmt"] > 0 and r["share_planner"] > 0
    text = bench_sim.format(result)
    assert "| static | compiled |" in text and "| learn | numpy |" in text and ">= 500x" in text and ">= 150x" in text
