"""Seeded terrain: a bounded field of rocks and walls, a start pose and a goal.

``generate(seed, difficulty)`` is a pure function of its arguments: the same
seed gives the same terrain, bit for bit. Some obstacles are *unknown*: the
planner's map lacks them and only the VMT sees them, as on a real traverse.
There is always a free path from start to goal for the vehicle (checked on a
grid of all obstacles, known or not, inflated by the vehicle's radius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Rock:
    """A circle (``vertices`` empty) or a convex polygon around ``center``."""

    center: tuple[float, float]
    radius: float
    vertices: tuple[tuple[float, float], ...] = ()  # absolute coordinates, counterclockwise
    known: bool = True


@dataclass(frozen=True)
class Wall:
    """A long straight ridge: a segment with a thickness."""

    a: tuple[float, float]
    b: tuple[float, float]
    thickness: float = 1.0
    known: bool = True


@dataclass(frozen=True)
class Terrain:
    size: tuple[float, float]
    rocks: tuple[Rock, ...]
    walls: tuple[Wall, ...]
    start: tuple[float, float, float]  # x, y, heading (radians)
    goal: tuple[float, float]
    name: str = "terrain"
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Difficulty:
    rocks: int
    rock_radius: tuple[float, float]
    walls: int
    wall_length: tuple[float, float]
    unknown_share: float
    unknown_walls: int = 0
    dead_ends: int = 0


DIFFICULTIES = {
    "easy": Difficulty(rocks=20, rock_radius=(0.5, 3.0), walls=1, wall_length=(10, 20), unknown_share=0.2),
    "default": Difficulty(rocks=42, rock_radius=(0.5, 4.0), walls=2, wall_length=(15, 30), unknown_share=0.3),
    "hard": Difficulty(rocks=60, rock_radius=(0.5, 4.0), walls=3, wall_length=(15, 35), unknown_share=0.3,
                       unknown_walls=2, dead_ends=2),
}

FIELD = (100.0, 100.0)
VEHICLE_RADIUS = math.hypot(1.25, 0.75)  # half-diagonal of the 2.5 m x 1.5 m body
CLEAR_AROUND_ENDS = 6.0  # no obstacle this close to the start or the goal


def _polygon(rng: np.random.Generator, center: np.ndarray, radius: float) -> tuple[tuple[float, float], ...]:
    n = int(rng.integers(5, 9))
    angles = np.sort(rng.uniform(0, 2 * math.pi, n))
    radii = radius * rng.uniform(0.7, 1.0, n)
    return tuple((float(center[0] + r * math.cos(a)), float(center[1] + r * math.sin(a)))
                 for a, r in zip(angles, radii, strict=True))


def _point(p: np.ndarray) -> tuple[float, float]:
    return float(p[0]), float(p[1])


def _ends(rng: np.random.Generator,
          size: tuple[float, float]) -> tuple[tuple[float, float, float], tuple[float, float]]:
    w, h = size
    start = (8.0, float(rng.uniform(15, h - 15)))
    goal = (w - 8.0, float(rng.uniform(15, h - 15)))
    heading = math.atan2(goal[1] - start[1], goal[0] - start[0]) + float(rng.uniform(-0.5, 0.5))
    return (start[0], start[1], heading), goal


def _far_from_ends(p: np.ndarray, r: float, start, goal) -> bool:
    return all(math.dist(p, q[:2]) > r + CLEAR_AROUND_ENDS for q in (start, goal))


def _segment_clear_of_ends(a: np.ndarray, b: np.ndarray, start, goal) -> bool:
    for q in (start, goal):
        p = np.array(q[:2])
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
        if np.linalg.norm(a + t * (b - a) - p) < CLEAR_AROUND_ENDS + 1.0:
            return False
    return True


def _draw(rng: np.random.Generator, d: Difficulty, size: tuple[float, float]) -> Terrain:
    w, h = size
    start, goal = _ends(rng, size)
    walls: list[Wall] = []
    for k in range(d.walls + d.unknown_walls):
        for _ in range(50):
            length = float(rng.uniform(*d.wall_length))
            c = rng.uniform([20, 15], [w - 20, h - 15])
            ang = float(rng.uniform(0, math.pi))
            off = 0.5 * length * np.array([math.cos(ang), math.sin(ang)])
            a, b = c - off, c + off
            if _segment_clear_of_ends(a, b, start, goal):
                walls.append(Wall(_point(a), _point(b), 1.0, known=k < d.walls))
                break
    for _ in range(d.dead_ends):
        # A cul-de-sac: a U of three walls opening toward the start (known only in part).
        for _ in range(50):
            c = rng.uniform([35, 20], [w - 25, h - 20])
            if not _far_from_ends(c, 12, start, goal):
                continue
            facing = math.atan2(start[1] - c[1], start[0] - c[0])
            u = np.array([math.cos(facing), math.sin(facing)])
            v = np.array([-u[1], u[0]])
            depth, half = 10.0, 6.0
            back_a, back_b = c - half * v, c + half * v
            walls.append(Wall(_point(back_a), _point(back_b), 1.0, known=True))
            walls.append(Wall(_point(back_a), _point(back_a + depth * u), 1.0, known=False))
            walls.append(Wall(_point(back_b), _point(back_b + depth * u), 1.0, known=False))
            break
    rocks: list[Rock] = []
    while len(rocks) < d.rocks:
        # Half the rocks are drawn at half size: a field has more stones than boulders.
        small = rng.random() < 0.5
        r = float(rng.uniform(*d.rock_radius))
        r = max(d.rock_radius[0], r / 2 if small else r)
        c = rng.uniform([r + 1, r + 1], [w - r - 1, h - r - 1])
        if not _far_from_ends(c, r, start, goal):
            continue
        known = bool(rng.random() >= d.unknown_share)
        verts = _polygon(rng, c, r) if rng.random() < 0.5 else ()
        rocks.append(Rock((float(c[0]), float(c[1])), r, verts, known))
    return Terrain(size=size, rocks=tuple(rocks), walls=tuple(walls), start=start, goal=goal)


def difficulty_problem(difficulty: str) -> str | None:
    """What is wrong with ``difficulty`` (None when it is known)."""
    if difficulty in DIFFICULTIES:
        return None
    return f"unknown difficulty {difficulty!r} (choose from {', '.join(DIFFICULTIES)})"


def generate(seed: int, difficulty: str = "default", size: tuple[float, float] = FIELD) -> Terrain:
    """A terrain for ``seed``; redrawn (deterministically) until start and goal are connected."""
    from .planner import Grid

    if problem := difficulty_problem(difficulty):
        raise ValueError(problem)
    rng = np.random.default_rng([seed, 1989])
    for attempt in range(100):
        terrain = _draw(rng, DIFFICULTIES[difficulty], size)
        grid = Grid.of(terrain, known_only=False)
        if grid.connected(terrain.start[:2], terrain.goal):
            return Terrain(terrain.size, terrain.rocks, terrain.walls, terrain.start, terrain.goal,
                           name=f"{difficulty}-{seed}", meta={"seed": seed, "difficulty": difficulty,
                                                               "attempt": attempt})
    raise RuntimeError(f"no connected terrain for seed {seed} after 100 draws")  # pragma: no cover
