"""No freeze while a way is open, checked over sweeps: the vehicle never stands still for more than 5 s
while some heading's SAFE PATH is above 0.2 (``open_standstill_s``, measured by the network controller).
The README's figures run the same check on seeds 0-99."""

from __future__ import annotations

import pytest

from finegrain.resources import networks_dir
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.sweep import sweep

NETWORKS = networks_dir()


@pytest.mark.slow
@pytest.mark.parametrize("network, difficulty, seeds", [
    ("paper.json", "default", [100, 184, 101, 102]),  # 184 froze before (a dither in front of a rock)
    ("paper_level3.json", "hard", [100, 112]),  # 112: a pocket at the field's edge
])
def test_no_standstill_longer_than_5_s_while_a_way_is_open(network, difficulty, seeds):
    rows = sweep(str(NETWORKS / network), EpisodeSettings(difficulty=difficulty), seeds, ["fusion"], workers=2)
    assert all(not r["error"] for r in rows), rows
    assert max(r["open_standstill_s"] for r in rows) <= 5.0, [(r["seed"], r["open_standstill_s"]) for r in rows]
    assert all(r["collisions"] == 0 for r in rows)


@pytest.mark.slow
def test_level_1_alone_wanders_300_s_without_collision_or_a_freeze():
    # 153: turned to and fro in front of a rock for 115 s with PASS LEFT/RIGHT at 0.15 (see networks/README.md)
    rows = sweep(str(NETWORKS / "paper_level1.json"), EpisodeSettings(), [0, 1, 153], ["fusion"], workers=2)
    for r in rows:
        assert r["end"] == "time" and r["time_s"] >= 300 and r["collisions"] == 0, r
        assert r["open_standstill_s"] <= 10.0, r
        assert r["path_length_m"] > 300  # it wanders, it does not circle in place
