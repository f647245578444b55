"""The planner's gradient field: toward the goal, round the walls it knows, straight through the ones it does not."""

from __future__ import annotations

import numpy as np
import pytest

from finegrain.sim.planner import GradientField, Grid, LearningMap, field_slope_numpy
from finegrain.sim.planner import _gridpath as gridpath
from finegrain.sim.scenarios import make_terrain
from finegrain.sim.terrain import VEHICLE_RADIUS, generate


def test_gradient_field_points_round_a_known_wall():
    t = make_terrain("wall_ahead", 0)
    field = GradientField(t)
    # Far from the wall, on the start-goal line, the field points at the goal.
    d = field.direction((10.0, 50.0))
    assert d is not None and d[0] > 0.7
    # In front of the wall, off its middle, it points along the wall toward the nearer end.
    assert field.direction((36.0, 44.0))[1] < -0.9
    assert field.direction((34.0, 55.0))[1] > 0.9
    # Past the wall, straight to the goal again.
    d = field.direction((60.0, 50.0))
    assert d[0] > 0.95
    # Cost-to-go decreases toward the goal.
    assert field.cost((80.0, 50.0)) < field.cost((60.0, 50.0)) < field.cost((10.0, 50.0))
    # The planner does not know hidden walls: there the field points straight through.
    hidden = GradientField(make_terrain("hidden_wall", 0))
    assert hidden.direction((37.0, 50.0))[0] > 0.95


# --- the fast planner computes what the first one did, to the last bit -------------------------------------


def _blocked_reference(terrain, known_only: bool, resolution: float = 0.5,
                       inflate: float = VEHICLE_RADIUS + 0.25) -> np.ndarray:
    """The first rasterization: every obstacle tested on every cell of the grid."""
    w, h = terrain.size
    nx, ny = int(round(w / resolution)), int(round(h / resolution))
    X, Y = np.meshgrid((np.arange(nx) + 0.5) * resolution, (np.arange(ny) + 0.5) * resolution)
    blocked = (X < inflate) | (Y < inflate) | (X > w - inflate) | (Y > h - inflate)
    for rock in terrain.rocks:
        if not known_only or rock.known:
            blocked |= np.hypot(X - rock.center[0], Y - rock.center[1]) <= rock.radius + inflate
    for wall in terrain.walls:
        if not known_only or wall.known:
            a, b = np.array(wall.a), np.array(wall.b)
            ab = b - a
            t = np.clip(((X - a[0]) * ab[0] + (Y - a[1]) * ab[1]) / float(ab @ ab), 0.0, 1.0)
            blocked |= np.hypot(X - (a[0] + t * ab[0]), Y - (a[1] + t * ab[1])) <= wall.thickness / 2 + inflate
    return blocked


def _terrains():
    for difficulty, seeds in (("easy", range(2)), ("default", range(6)), ("hard", range(4))):
        for seed in seeds:
            yield generate(seed, difficulty)
    for scenario in ("wall_ahead", "gap", "cul_de_sac", "rock_field"):
        yield make_terrain(scenario, 0)


@pytest.mark.skipif(gridpath is None, reason="numba does not import: the planner runs scipy's Dijkstra")
def test_compiled_cost_to_go_equals_scipys_on_terrains_and_learned_obstacles():
    """The compiled Dijkstra (buckets, gridpath.py) gives exactly the numbers of scipy's over the grid's graph,
    on the known and on all obstacles of seeded terrains, and after obstacles are learned; so episodes do
    not change with it. The grids equal the first rasterization's too."""
    rng = np.random.default_rng(13)
    fields = 0
    for terrain in _terrains():
        for known_only in (True, False):
            grid = Grid.of(terrain, known_only=known_only)
            assert np.array_equal(grid.blocked, _blocked_reference(terrain, known_only))
            cost = grid.cost_to_go(terrain.goal)
            assert np.array_equal(cost, grid.cost_to_go_scipy(terrain.goal))
            assert grid.connected(terrain.start[:2], terrain.goal) == bool(np.isfinite(cost[grid.cell(terrain.start)]))
            fields += 1
        learning = LearningMap(terrain)
        for _ in range(3):  # obstacles seen by the VMT, anywhere, some on the goal
            points = rng.uniform(0.0, 100.0, (int(rng.integers(1, 25)), 2))
            if rng.random() < 0.3:
                points[0] = terrain.goal
            learning.observe(points, terrain.start[:2])
            grid = learning.grid
            assert np.array_equal(grid.cost_to_go(terrain.goal), grid.cost_to_go_scipy(terrain.goal))
            fields += 1
    assert fields == 80


@pytest.mark.skipif(gridpath is None, reason="numba does not import: the planner computes the slope with numpy")
def test_compiled_field_slope_equals_numpys():
    """The gradient field's compiled slope (gridpath.field_slope) gives exactly numpy's numbers (np.gradient,
    np.hypot) on the cost-to-go of seeded terrains, known and all obstacles, and on a grid nothing reaches."""
    fields = 0
    for terrain in _terrains():
        for known_only in (True, False):
            cost = Grid.of(terrain, known_only=known_only).cost_to_go(terrain.goal)
            for a, b in zip(gridpath.field_slope(cost, 0.5), field_slope_numpy(cost, 0.5), strict=True):
                assert np.array_equal(a, b)
            fields += 1
    nowhere = np.full((7, 9), np.inf)
    for a, b in zip(gridpath.field_slope(nowhere, 0.5), field_slope_numpy(nowhere, 0.5), strict=True):
        assert np.array_equal(a, b)
    assert fields == 32


def test_connected_finds_a_wall_that_closes_the_way():
    grid = Grid.of(make_terrain("open", 0))
    assert grid.connected((10.0, 50.0), (90.0, 50.0))
    grid.blocked[:, 100] = True  # a wall across the field
    assert not grid.connected((10.0, 50.0), (90.0, 50.0))
    assert np.isinf(grid.cost_to_go((90.0, 50.0))[grid.cell((10.0, 50.0))])


def _observe_reference(learning: LearningMap, points, vehicle_xy) -> tuple[int, bool]:
    """The first ``observe``, point by point: (cells it blocks, whether one is on the way)."""
    grid, (di, dj) = learning.grid, learning._disc
    ny, nx = grid.shape
    new, on_the_way = 0, False
    here = learning.field.cost(vehicle_xy)
    for p in points:
        ci, cj = grid.cell(p)
        i, j = ci + di, cj + dj
        ok = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        i, j = i[ok], j[ok]
        fresh = ~grid.blocked[i, j]
        i, j = i[fresh], j[fresh]
        grid.blocked[i, j] = True
        new += i.size
        cost = learning.field.cost_field[i, j]
        dist = np.hypot((j + 0.5) * grid.resolution - vehicle_xy[0], (i + 0.5) * grid.resolution - vehicle_xy[1])
        on_the_way |= bool(np.any(np.isfinite(cost) & (dist + cost <= here + learning.ON_THE_WAY_M)))
    return new, on_the_way


def test_learning_map_observes_as_point_by_point():
    """The whole VMT's points entered at once block the cells, count them and judge them on the way exactly as
    entering them one by one did (overlapping discs, points off the field, none at all)."""
    rng = np.random.default_rng(21)
    for seed in range(4):
        terrain = generate(seed)
        fast, slow = LearningMap(terrain), LearningMap(terrain)
        for _ in range(30):
            n = int(rng.integers(0, 8))
            centre = rng.uniform(-5.0, 105.0, 2)
            points = centre + rng.normal(0.0, 1.5, (n, 2))  # clustered, as a rock's edge seen on several headings
            xy = tuple(rng.uniform(0.0, 100.0, 2))
            before, pending = fast.learned_cells, fast._pending
            fast._since = -10  # no recompute: both keep judging against the same field
            fast.observe(points, xy)
            new, on_the_way = _observe_reference(slow, points, xy)
            assert np.array_equal(fast.grid.blocked, slow.grid.blocked)
            assert fast.learned_cells - before == new and fast._pending == (pending or on_the_way)


def test_full_map_knows_every_obstacle_from_the_start():
    """``map="full"`` (the diagnostic oracle) plans on every obstacle, known or not, and still learns;
    ``map="learn"`` on the known ones and what it has seen; an unknown map is refused by name."""
    from finegrain.sim.env import VehicleEnv
    from finegrain.sim.episode import EpisodeSettings

    terrain = generate(3, "hard")
    every, known = Grid.of(terrain, known_only=False).blocked, Grid.of(terrain).blocked
    assert (every & ~known).any()  # the terrain has obstacles the known map lacks
    for map_ in ("full", "learn"):
        env = VehicleEnv(EpisodeSettings(difficulty="hard", map=map_))
        env.reset(seed=3)  # the first VMT is learned at once
        assert env.planner_map is not None
        planned = env.planner_map.grid.blocked
        assert not (known & ~planned).any()
        assert (every & ~planned).any() == (map_ == "learn")  # only the learning map lacks what it has not seen
    with pytest.raises(ValueError, match="'learn', 'static' or 'full'.*'oracle'"):
        VehicleEnv(EpisodeSettings(map="oracle")).reset(seed=0)
