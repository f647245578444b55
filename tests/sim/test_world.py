"""``World.copy``: copies of one world step alike, bit for bit, away from obstacles (the space rebuilt from the
terrain) and against one (pymunk's own copy, which keeps the cached contacts). The world a copy came from may
part ways with it in contact (pymunk's copy does not keep all of its solver's state), which is why the recorder
runs on in a copy of each keyframe."""

from __future__ import annotations

from app.sim.scenarios import make_terrain
from app.sim.world import World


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
