"""Named scenarios: a test or a user asks for one by name, with a seed and a difficulty.

``random`` is the seeded generator at the chosen difficulty; the others are
hand-made layouts (the seed varies them where noted: ``cul_de_sac``'s dead end and start).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .terrain import FIELD, Rock, Terrain, Wall, difficulty_problem, generate


def _random(seed: int, difficulty: str) -> Terrain:
    return generate(seed, difficulty)


def _open(seed: int, difficulty: str) -> Terrain:
    return Terrain(size=FIELD, rocks=(), walls=(), start=(10.0, 50.0, 0.0), goal=(90.0, 50.0), name="open")


def _wall_ahead(seed: int, difficulty: str) -> Terrain:
    """A wall across the straight line from start to goal, known to the planner."""
    return Terrain(size=FIELD, rocks=(), walls=(Wall((40.0, 30.0), (40.0, 70.0), 1.0),), start=(10.0, 50.0, 0.0),
                   goal=(90.0, 50.0), name="wall_ahead")


def _hidden_wall(seed: int, difficulty: str) -> Terrain:
    """The same wall, unknown to the planner: only the VMT sees it, level 1 must steer round."""
    t = _wall_ahead(seed, difficulty)
    hidden = Wall((40.0, 30.0), (40.0, 70.0), 1.0, known=False)
    return Terrain(t.size, (), (hidden,), t.start, t.goal, name="hidden_wall")


def _gap(seed: int, difficulty: str) -> Terrain:
    """Two walls leave a 6 m gap off the straight line."""
    walls = (Wall((50.0, 2.0), (50.0, 57.0), 1.0), Wall((50.0, 63.0), (50.0, 98.0), 1.0))
    return Terrain(size=FIELD, rocks=(), walls=walls, start=(10.0, 40.0, 0.0), goal=(90.0, 40.0), name="gap")


def _cul_de_sac(seed: int, difficulty: str) -> Terrain:
    """A U-shaped dead end opening toward the start, its sides unknown to the planner. Seed 0 is the first
    layout (15 m deep, 20 m wide, square to the way to the goal); any other seed draws the depth (10-20 m), the
    width (12-24 m), the dead end's angle to that way (-25 to 25 degrees) and the start (its height, 40-60 m,
    and heading, within 0.3 rad of the goal's direction), always with the dead end across the way."""
    if seed == 0:
        depth, width, angle, start_y, heading = 15.0, 20.0, 0.0, 50.0, 0.0
    else:
        rng = np.random.default_rng([seed, 0xDEAD])
        depth, width = float(rng.uniform(10.0, 20.0)), float(rng.uniform(12.0, 24.0))
        angle = math.radians(float(rng.uniform(-25.0, 25.0)))
        start_y, heading = float(rng.uniform(40.0, 60.0)), float(rng.uniform(-0.3, 0.3))
    start, goal = (10.0, start_y), (90.0, 50.0)
    # The closed end 55 % of the way to the goal, on the line; the U's axis turned by ``angle`` from it.
    way = math.atan2(goal[1] - start[1], goal[0] - start[0])
    end = (start[0] + 0.5625 * (goal[0] - start[0]), start[1] + 0.5625 * (goal[1] - start[1]))
    axis = way + angle
    ax, ay = math.cos(axis), math.sin(axis)  # into the dead end
    nx, ny = -ay, ax  # across it
    half = width / 2
    corner_a = (end[0] + half * nx, end[1] + half * ny)
    corner_b = (end[0] - half * nx, end[1] - half * ny)
    mouth_a = (corner_a[0] - depth * ax, corner_a[1] - depth * ay)
    mouth_b = (corner_b[0] - depth * ax, corner_b[1] - depth * ay)
    walls = (Wall(corner_b, corner_a, 1.0), Wall(mouth_b, corner_b, 1.0, known=False),
             Wall(mouth_a, corner_a, 1.0, known=False))
    return Terrain(size=FIELD, rocks=(), walls=walls, start=(start[0], start[1], way + heading), goal=goal,
                   name="cul_de_sac")


def _rock_field(seed: int, difficulty: str) -> Terrain:
    """A regular grid of rocks, every third one unknown."""
    rocks = []
    for i in range(6):
        for j in range(7):
            c = (28.0 + 9.0 * i + (4.5 if j % 2 else 0.0), 18.0 + 10.0 * j)
            rocks.append(Rock(c, 2.0, (), known=(i + j) % 3 != 0))
    return Terrain(size=FIELD, rocks=tuple(rocks), walls=(), start=(8.0, 50.0, 0.0), goal=(92.0, 50.0),
                   name="rock_field")


SCENARIOS: dict[str, Callable[[int, str], Terrain]] = {
    "random": _random,
    "open": _open,
    "wall_ahead": _wall_ahead,
    "hidden_wall": _hidden_wall,
    "gap": _gap,
    "cul_de_sac": _cul_de_sac,
    "rock_field": _rock_field,
}


def scenario_problem(scenario: str) -> str | None:
    """What is wrong with ``scenario`` (None when it is known)."""
    if scenario in SCENARIOS:
        return None
    return f"unknown scenario {scenario!r} (choose from {', '.join(SCENARIOS)})"


def world_problems(scenario: str | None, difficulty: str | None) -> list[tuple[str, str]]:
    """(field, message) for each unknown scenario or difficulty; None skips a field."""
    checks = (("scenario", scenario, scenario_problem), ("difficulty", difficulty, difficulty_problem))
    return [(name, msg) for name, value, check in checks if value is not None and (msg := check(value))]


def make_terrain(scenario: str, seed: int, difficulty: str = "default") -> Terrain:
    """The terrain of a named scenario; a ValueError names what is unknown."""
    if problems := world_problems(scenario, difficulty):
        raise ValueError(problems[0][1])
    return SCENARIOS[scenario](seed, difficulty)

