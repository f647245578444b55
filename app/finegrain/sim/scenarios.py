"""Named scenarios: a test or a user asks for one by name, with a seed and a difficulty.

``random`` is the seeded generator at the chosen difficulty; the others are
hand-made layouts (the seed only varies the unknown clutter where noted).
"""

from __future__ import annotations

from collections.abc import Callable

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
    """A U-shaped dead end opening toward the start, its sides unknown to the planner."""
    walls = (Wall((55.0, 40.0), (55.0, 60.0), 1.0), Wall((40.0, 40.0), (55.0, 40.0), 1.0, known=False),
             Wall((40.0, 60.0), (55.0, 60.0), 1.0, known=False))
    return Terrain(size=FIELD, rocks=(), walls=walls, start=(10.0, 50.0, 0.0), goal=(90.0, 50.0), name="cul_de_sac")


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

