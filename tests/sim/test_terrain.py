"""Terrain: seeded, with a free path and the documented mix of rocks and walls; every named scenario builds."""

from __future__ import annotations

import math

import pytest

from finegrain.sim.scenarios import SCENARIOS, make_terrain
from finegrain.sim.terrain import DIFFICULTIES, generate


@pytest.mark.parametrize("difficulty", list(DIFFICULTIES))
def test_terrain_is_seeded_and_has_a_free_path(difficulty):
    a, b, c = generate(5, difficulty), generate(5, difficulty), generate(6, difficulty)
    assert a == b and a != c
    assert math.dist(a.start[:2], a.goal) >= 70
    if difficulty == "default":
        assert len(a.rocks) >= 40 and len(a.walls) >= 2
        unknown = sum(not r.known for r in a.rocks) / len(a.rocks)
        assert 0.15 <= unknown <= 0.45
        assert all(0.5 <= r.radius <= 4.0 for r in a.rocks)
    if difficulty == "hard":
        assert any(not w.known for w in a.walls)


def test_every_named_scenario_builds():
    for name in SCENARIOS:
        t = make_terrain(name, 1, "default")
        assert t.size == (100.0, 100.0)
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        make_terrain("nope", 1)
