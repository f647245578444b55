"""The world with real pymunk: the VMT's lengths against hand-placed obstacles, collisions counted when the
network is bypassed, none when it drives; ``World.copy``: copies of one world step alike, bit for bit, away
from obstacles (the space rebuilt from the terrain) and against one (pymunk's own copy, which keeps the cached
contacts). The world a copy came from may part ways with it in contact (pymunk's copy does not keep all of its
solver's state), which is why the recorder runs on in a copy of each keyframe."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from finegrain.resources import networks_dir
from finegrain.sim.env import VehicleEnv
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.scenarios import make_terrain
from finegrain.sim.terrain import Rock, Terrain, Wall
from finegrain.sim.world import OBSTACLE, World

from .test_episode import run

PAPER = networks_dir() / "paper.json"


# --- sensing ------------------------------------------------------------------------------------


def test_vmt_lengths_against_hand_placed_obstacles():
    """A wall 20 m ahead and a rock to the left; the vehicle's front is 1.25 m ahead of its
    centre and the swept circle has the half-width, 0.75 m."""
    t = Terrain(size=(100.0, 100.0), rocks=(Rock((20.0, 60.0), 2.0),), walls=(Wall((40.0, 30.0), (40.0, 70.0), 1.0),),
                start=(25.0, 50.0, 0.0), goal=(90.0, 50.0))
    w = World(t)
    r = w.vmt([0.0, 90.0, -90.0, 180.0], range_m=20.0)
    # 0 deg: wall face at x = 39.5; contact when the centre is 0.75 short: 39.5 - 0.75 - 25 - 1.25.
    assert r.distance[0] == pytest.approx(12.5, abs=1e-6) and r.blocked[0]
    # 90 deg: the rock (centre (20, 60), r 2) is 5 m to the side of the ray: missed by 5 - 2 - 0.75 > 0.
    assert r.distance[1] == pytest.approx(20.0) and not r.blocked[1]
    # -90 deg: nothing within range (the field's edge is 50 m away).
    assert r.distance[2] == pytest.approx(20.0) and not r.blocked[2]
    # 180 deg: the rock's edge passes 0 m sideways... the ray x from 25 down to 5 at y = 50: the rock
    # at (20, 60) r 2 is 10 m off; clear.
    assert not r.blocked[3]
    # A rock whose edge is 0.7 m from the centre line, which the space-level query misses.
    t2 = Terrain(size=(100.0, 100.0), rocks=(Rock((35.0, 52.7), 2.0),), walls=(), start=(25.0, 50.0, 0.0),
                 goal=(90.0, 50.0))
    r2 = World(t2).vmt([0.0], range_m=20.0)
    assert r2.blocked[0]
    dy = 2.7
    expected = 35.0 - math.sqrt((2.0 + 0.75) ** 2 - dy**2) - 25.0 - 1.25
    assert r2.distance[0] == pytest.approx(expected, abs=1e-6)


# --- driving ------------------------------------------------------------------------------------


def test_wall_ahead_stops_the_vehicle_with_a_counted_collision_when_the_network_is_bypassed():
    env = VehicleEnv(EpisodeSettings(scenario="wall_ahead", max_time=30))
    env.reset(seed=0)
    for _ in range(400):
        _, _, terminated, truncated, info = env.step([0.0, 1.0])  # straight ahead at full speed
        if terminated or truncated:
            break
    x, _, _ = env.pose
    assert info["metrics"]["collisions"] >= 1
    assert x < 39.5 - 1.25 + 0.1  # stopped at the wall's face, not through it
    assert env.speed < 0.2


def test_wall_ahead_no_collision_when_the_network_drives():
    m = run(PAPER, 0, scenario="wall_ahead")
    assert m["collisions"] == 0 and m["reached_goal"]


def test_hidden_wall_level_1_steers_round_what_the_planner_missed():
    m = run(PAPER, 0, scenario="hidden_wall")
    assert m["collisions"] == 0


# --- CLI ----------------------------------------------------------------------------------------


# --- copies (the recorder's keyframes) -------------------------------------------------------------


def _state(world: World) -> tuple:
    return world.pose, tuple(world.body.velocity), world.body.angular_velocity, world.collisions


def test_copies_of_a_world_step_alike_away_from_and_against_a_wall():
    world = World(make_terrain("wall_ahead", 0, "default"))
    heading = world.pose[2]  # straight ahead at full speed: into the wall, then pushing against it
    taken = {"away": 0, "near": 0}
    for tick in range(600):
        if tick % 15 == 0:
            taken["away" if world.clearance() >= 1.0 else "near"] += 1
            kept = world.copy()
            a, b = kept.copy(), kept.copy()
            assert a.space is not b.space and _state(a) == _state(b) == _state(world)
            for _ in range(15):
                a.drive(heading, 4.0)
                b.drive(heading, 4.0)
                assert _state(a) == _state(b)
            world = kept.copy()  # as the recorder does: the run goes on in a copy
        world.drive(heading, 4.0)
    assert world.collisions > 0 and taken["away"] and taken["near"]


# --- the fast paths of sensing give what the plain queries give -------------------------------------------------


def _vmt_reference(world: World, headings_deg, range_m: float = 20.0):
    """The first VMT: one ``space.bb_query`` over each trajectory's swept box, then each candidate's own query."""
    x, y, a = world.pose
    half_w, half_l = world.spec.width / 2, world.spec.length / 2
    dist, blocked = [], []
    for hd in headings_deg:
        h = a + math.radians(hd)
        c, s = math.cos(h), math.sin(h)
        end = (x + (range_m + half_l) * c, y + (range_m + half_l) * s)
        bb = pymunk.BB(min(x, end[0]) - half_w, min(y, end[1]) - half_w, max(x, end[0]) + half_w,
                       max(y, end[1]) + half_w)
        best = 1.0
        for shape in world.space.bb_query(bb, pymunk.ShapeFilter(categories=OBSTACLE, mask=OBSTACLE)):
            hit = shape.segment_query((x, y), end, half_w)
            if hit is not None and hit.shape is not None and hit.alpha < best:
                best = hit.alpha
        dist.append(max(0.0, min(range_m, best * (range_m + half_l) - half_l)))
        blocked.append(best < 1.0)
    return np.array(dist), np.array(blocked)


def _poses(terrain, rng, n):
    """Random poses over the field, a third of them close to an obstacle."""
    for k in range(n):
        if k % 3 == 0 and terrain.rocks:
            rock = terrain.rocks[int(rng.integers(len(terrain.rocks)))]
            ang = rng.uniform(0, 2 * math.pi)
            r = rock.radius + rng.uniform(0.0, 3.0)
            yield rock.center[0] + r * math.cos(ang), rock.center[1] + r * math.sin(ang), rng.uniform(-7, 7)
        else:
            yield rng.uniform(0, 100), rng.uniform(0, 100), rng.uniform(-7, 7)


def test_the_vmt_fan_equals_one_space_query_per_heading():
    """The whole fan's candidates from one comparison of boxes give, bit for bit, the distances of a
    ``space.bb_query`` per heading, on seeded terrains at random poses (near obstacles and far)."""
    rng = np.random.default_rng(3)
    fans = ([float(h) for h in range(-70, 71, 10)], [0.0], [-180.0, -45.5, 12.25, 90.0, 179.0])
    for seed in range(4):
        world = World(make_terrain("random", seed, "hard" if seed % 2 else "default"))
        for x, y, a in _poses(world.terrain, rng, 60):
            world.body.position, world.body.angle = (x, y), a
            for fan in fans:
                r = world.vmt(fan)
                ref_dist, ref_blocked = _vmt_reference(world, fan)
                assert np.array_equal(r.distance, ref_dist) and np.array_equal(r.blocked, ref_blocked)
    assert World(make_terrain("open", 0)).vmt([]).distance.size == 0


def test_clearance_min_skips_only_queries_that_cannot_lower_the_minimum():
    """Along random walks that touch obstacles, ``clearance_min`` equals the minimum of a fresh query at
    every pose (asked of another world on the same terrain), whatever the minimum so far."""
    rng = np.random.default_rng(8)
    for seed in range(3):
        terrain = make_terrain("random", seed)
        world, fresh = World(terrain), World(terrain)
        skipped = 0
        for start in _poses(terrain, rng, 12):
            x, y, a = start
            low = math.inf if rng.random() < 0.5 else float(rng.uniform(0.0, 5.0))
            for _ in range(40):  # steps of up to 0.3 m, as a tick's at most
                x, y = x + rng.uniform(-0.3, 0.3), y + rng.uniform(-0.3, 0.3)
                want = min(low, fresh.clearance((x, y, a)))
                before = world._centre_clear
                low = world.clearance_min(low, (x, y, a))
                skipped += world._centre_clear is before
                assert low == want
        assert skipped > 100  # the bound does spare queries
