"""The pymunk adapter (finegrain/sim/pymunk_adapter.py): the private members of pymunk it uses are there, the
installed pymunk is one it was checked on, and each fast call gives its public call's numbers, bit for bit."""

from __future__ import annotations

import math

import pymunk

from finegrain.sim import pymunk_adapter as fast
from finegrain.sim.scenarios import make_terrain
from finegrain.sim.world import World

ADAPTER = "finegrain/sim/pymunk_adapter.py"


def test_the_private_members_it_uses_are_there():
    missing = fast.missing()
    assert not missing, (f"pymunk {pymunk.version} no longer has {', '.join(missing)}: {ADAPTER} (checked on pymunk "
                         f"{', '.join(fast.CHECKED_ON)}) now takes the public calls; read the new pymunk's "
                         f"space.py, body.py and shapes.py and update the adapter")
    assert fast.FAST


def test_the_installed_pymunk_is_one_it_was_checked_on():
    assert pymunk.version in fast.CHECKED_ON, (
        f"pymunk {pymunk.version} is not among the versions {ADAPTER} was checked on ({', '.join(fast.CHECKED_ON)}): "
        f"check that Space.step still only steps and locks around cpSpaceStep when its queues "
        f"({', '.join(fast._STEP_QUEUES)}) are empty, run these tests, and add the version to CHECKED_ON")


def _worlds() -> tuple[World, World]:
    terrain = make_terrain("wall_ahead", 0, "default")
    return World(terrain), World(terrain)


def test_the_fast_calls_give_the_public_calls_numbers_in_and_out_of_contact():
    a, b = _worlds()  # a: the adapter; b: pymunk's public calls
    heading = a.pose[2]
    for tick in range(300):  # straight into the wall and against it
        assert fast.pose(a.body) == (b.body.position.x, b.body.position.y, b.body.angle)
        assert fast.angle(a.body) == b.body.angle
        turn = heading + 0.3 * math.sin(tick / 20)
        v = (4.0 * math.cos(turn), 4.0 * math.sin(turn))
        fast.set_motion(a.control, turn, 0.5, v)
        b.control.angle, b.control.angular_velocity, b.control.velocity = turn, 0.5, v
        fast.step(a.space, a.dt / a.substeps, a.substeps)
        for _ in range(b.substeps):
            b.space.step(b.dt / b.substeps)
        assert (a.body.position, a.body.angle, a.body.velocity, a.collisions) == \
            (b.body.position, b.body.angle, b.body.velocity, b.collisions)
    assert a.collisions > 0


def test_swept_hits_are_segment_queries():
    world, _ = _worlds()
    x, y, a = world.pose
    start = (x, y)
    ends = [(x + 30 * math.cos(a + d), y + 30 * math.sin(a + d)) for d in (-0.4, -0.1, 0.0, 0.2, 0.5)]
    shapes = [s for s in world.space.shapes if s.body is world.space.static_body]
    pairs = [(k, i) for k in range(len(ends)) for i in range(len(shapes))]
    best = [1.0] * len(ends)
    fast.swept_hits(shapes, start, ends, 0.75, pairs, best)
    want = [1.0] * len(ends)
    for k, i in pairs:
        hit = shapes[i].segment_query(start, ends[k], 0.75)
        if hit is not None and hit.shape is not None:
            want[k] = min(want[k], hit.alpha)
    assert best == want and any(b < 1.0 for b in best)


def test_a_step_with_something_queued_goes_through_space_step():
    world, _ = _worlds()
    ran: list = []
    world.space.add_post_step_callback(lambda space, key: ran.append((space, key)), "probe")
    fast.step(world.space, 0.0125, 4)
    assert ran == [(world.space, "probe")]  # Space.step ran its post-step callback (once: then the queue is empty)
