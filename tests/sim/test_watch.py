"""How an episode ends, told truly: the geodesic stuck rule (a dead end left by turning back is progress), a
standstill in place counted whatever the turn commands do, and a cul-de-sac that varies with its seed."""

from __future__ import annotations

import math

import numpy as np

from finegrain.sim.env import VehicleEnv
from finegrain.sim.episode import EpisodeSettings, run_episode
from finegrain.sim.scenarios import make_terrain
from finegrain.sim.watch import STANDSTILL_S


class Waypoints:
    """Drives through ``points`` in turn at a fixed speed (a fraction of the top speed)."""

    def __init__(self, points: list[tuple[float, float]], speed: float):
        self.points, self.speed, self.k = points, speed, 0

    def reset(self) -> None:
        self.k = 0

    def act(self, obs: dict) -> np.ndarray:
        x, y, a = obs["pose"]
        while self.k < len(self.points) - 1 and math.dist((x, y), self.points[self.k]) < 1.5:
            self.k += 1
        tx, ty = self.points[self.k]
        err = math.atan2(ty - y, tx - x) - a
        err = math.atan2(math.sin(err), math.cos(err))
        return np.array([max(-1.0, min(1.0, err / math.pi)), self.speed])


# Into seed 0's dead end (closed at x = 55, open toward the start between y = 40 and 60), back out, round it.
INTO_AND_OUT = [(50.0, 50.0), (36.0, 50.0), (34.0, 32.0), (62.0, 32.0), (90.0, 50.0)]


def test_leaving_a_dead_end_is_progress_under_the_geodesic_rule_and_not_under_the_straight_one():
    ends = {}
    for rule in ("straight", "geodesic"):
        env = VehicleEnv(EpisodeSettings(scenario="cul_de_sac", stuck_rule=rule))
        ends[rule] = run_episode(env, Waypoints(INTO_AND_OUT, 0.25), seed=0)
    straight, geodesic = ends["straight"], ends["geodesic"]
    # Slowly out of the dead end and round it: 40 s and more without getting 1 m nearer in a straight line.
    assert (straight["end"], straight["stuck_reason"]) == ("stuck", "no_progress")
    assert straight["failure_tick"] is not None and straight["failure_tick"] * 0.05 < straight["time_s"] - 39.9
    assert geodesic["end"] == "goal" and geodesic["failure_tick"] is None and geodesic["collisions"] == 0


class Dither:
    """Turn hard left, then hard right, every tick, at speed 0: an oscillation in place."""

    def __init__(self) -> None:
        self.t = 0

    def reset(self) -> None:
        self.t = 0

    def act(self, obs: dict) -> np.ndarray:
        self.t += 1
        return np.array([1.0 if self.t % 2 else -1.0, 0.0])


def test_an_oscillation_in_place_is_a_standstill_with_its_length():
    m = run_episode(VehicleEnv(EpisodeSettings(scenario="open")), Dither(), seed=0)
    assert (m["end"], m["stuck_reason"], m["failure_tick"]) == ("stuck", "standstill", 0)
    assert m["longest_standstill_s"] == m["time_s"] == 40.0 >= STANDSTILL_S
    assert m["longest_alternation_s"] >= 39.9 and m["path_length_m"] < 0.3


def test_the_cul_de_sac_varies_with_its_seed_and_seed_0_is_the_first_layout():
    first = make_terrain("cul_de_sac", 0)
    assert [(w.a, w.b, w.known) for w in first.walls] == [((55.0, 40.0), (55.0, 60.0), True),
                                                         ((40.0, 40.0), (55.0, 40.0), False),
                                                         ((40.0, 60.0), (55.0, 60.0), False)]
    layouts = {(tuple((w.a, w.b) for w in t.walls), t.start) for t in (make_terrain("cul_de_sac", s)
                                                                       for s in range(20))}
    assert len(layouts) == 20
    assert make_terrain("cul_de_sac", 7) == make_terrain("cul_de_sac", 7)
