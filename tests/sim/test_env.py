"""VehicleEnv, the simulation as a gymnasium environment, on real pymunk worlds."""

from __future__ import annotations

import math
import warnings
from dataclasses import fields

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import finegrain.sim  # noqa: F401  registers finegrain/Vehicle-v0
from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.sim.env import ENV_ID, PAPER_HEADINGS_DEG, VehicleEnv
from finegrain.sim.episode import EpisodeSettings, Metrics


def _checked(settings: EpisodeSettings | None = None) -> list[str]:
    """check_env on a made env; the warnings it gave."""
    env = gymnasium.make(ENV_ID, **({"settings": settings} if settings else {}))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    return [f"{w.category.__name__}: {w.message}" for w in caught]


def test_check_env_passes_without_warnings_on_a_hand_made_scenario():
    assert _checked(EpisodeSettings(scenario="open")) == []


@pytest.mark.slow
def test_check_env_passes_without_warnings_on_random_terrain():
    assert _checked() == []


def test_make_after_import_gives_the_documented_spaces():
    env = gymnasium.make(ENV_ID, settings=EpisodeSettings(scenario="wall_ahead"))
    k = len(PAPER_HEADINGS_DEG)
    space = env.observation_space
    assert set(space.spaces) == {"length", "blocked", "vmt_new", "movement", "progress", "gradient", "pose", "goal"}
    assert space["length"].shape == space["gradient"].shape == space["blocked"].shape == (k,)
    assert space["length"].high.max() == 20.0
    assert np.array_equal(env.action_space.low, [-1.0, 0.0]) and np.array_equal(env.action_space.high, [1.0, 1.0])
    obs, info = env.reset(seed=0)
    assert obs in space and info["seed"] == 0 and info["tick"] == 0
    assert obs["vmt_new"] == 1  # the first tick takes a VMT
    # wall_ahead: the wall is 30 m ahead, beyond the 20 m range; the route leads about straight on.
    assert np.all(obs["length"] == 20.0) and not obs["blocked"].any()
    assert abs(int(obs["gradient"].argmax()) - k // 2) <= 1 and obs["gradient"].max() > 0.95
    assert np.array_equal(obs["goal"], [90.0, 50.0]) and np.allclose(obs["pose"], [10.0, 50.0, 0.0])
    env.close()


def test_the_default_fan_is_the_paper_networks():
    assert tuple(float(h) for h in load_network(default_network()).meta["headings_deg"]) == PAPER_HEADINGS_DEG


def test_a_vmt_every_tenth_tick_and_movement_in_between():
    env = VehicleEnv(EpisodeSettings(scenario="open"))
    obs, _ = env.reset(seed=0)
    news, moves = [obs["vmt_new"]], []
    for _ in range(20):
        obs, *_ = env.step([0.0, 1.0])
        news.append(obs["vmt_new"])
        moves.append(float(obs["movement"][0]))
    assert [i for i, n in enumerate(news) if n] == [0, 10, 20]
    assert moves[9] == 0.0 and moves[19] == 0.0  # reset at each VMT
    assert 0 < moves[0] < moves[8] < 1  # grows with the distance since the VMT
    assert env.metrics.vmt_count == 3


def test_terminated_at_the_goal_with_its_reward():
    """A policy that heads for the goal (from pose and goal alone) on open ground."""
    env = VehicleEnv(EpisodeSettings(scenario="open"))
    obs, _ = env.reset(seed=0)
    total, start = 0.0, math.dist(obs["pose"][:2], obs["goal"])
    while True:
        x, y, a = obs["pose"]
        want = math.atan2(obs["goal"][1] - y, obs["goal"][0] - x)
        obs, reward, terminated, truncated, info = env.step([math.remainder(want - a, math.tau) / math.pi, 1.0])
        total += reward
        if terminated or truncated:
            break
    assert terminated and not truncated and info["metrics"]["end"] == "goal" and info["metrics"]["reached_goal"]
    end = math.dist(obs["pose"][:2], obs["goal"])
    assert total == pytest.approx(start - end + 10.0)  # progress plus the goal reward, no collision
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.step([0.0, 0.0])


def test_truncated_at_the_time_limit_and_when_stuck():
    env = VehicleEnv(EpisodeSettings(scenario="open", max_time=2.0))
    env.reset(seed=0)
    for tick in range(1, 41):
        _, _, terminated, truncated, info = env.step([0.0, 0.0])
        assert (terminated, truncated) == (False, tick == 40)
    assert info["metrics"]["end"] == "time"
    env = VehicleEnv(EpisodeSettings(scenario="open", stuck_time=3.0))
    env.reset(seed=0)
    ticks = 0
    while not env.step([0.0, 0.0])[3]:  # standing still makes no progress
        ticks += 1
    assert env.metrics.end == "stuck" and env.metrics.time_s == pytest.approx(3.0)


def test_collisions_cost_reward():
    env = VehicleEnv(EpisodeSettings(scenario="wall_ahead", max_time=30))
    env.reset(seed=0)
    rewards = []
    for _ in range(400):
        _, reward, terminated, truncated, info = env.step([0.0, 1.0])
        rewards.append(reward)
        if info["metrics"]["collisions"]:
            break
    assert info["metrics"]["collisions"] == 1 and rewards[-1] < -9.0


def test_seeded_resets_are_reproducible_and_unseeded_ones_continue_the_sequence():
    env = VehicleEnv(EpisodeSettings(vmt_noise=0.3, vmt_dropout=0.2))

    def seeds_and_terrains(first):
        out = [env.reset(seed=first)[1]["seed"]]
        out += [env.reset()[1]["seed"] for _ in range(2)]
        return out, env.terrain

    a, ta = seeds_and_terrains(5)
    b, tb = seeds_and_terrains(5)
    assert a == b and a[0] == 5 and len(set(a)) == 3 and ta == tb
    # Each episode replays alone from its seed, noise and dropout included.
    env.reset(seed=a[1])
    one = [env.step([0.1, 0.5])[0]["length"] for _ in range(30)]
    env.reset(seed=5)
    env.reset()
    two = [env.step([0.1, 0.5])[0]["length"] for _ in range(30)]
    assert all(np.array_equal(p, q) for p, q in zip(one, two, strict=True))


def test_reset_options_change_the_world_for_later_episodes():
    env = VehicleEnv()
    env.reset(seed=1, options={"scenario": "gap"})
    assert env.terrain.name == "gap"
    env.reset(seed=2)
    assert env.terrain.name == "gap"
    with pytest.raises(ValueError, match="unknown 'dt'"):
        env.reset(seed=1, options={"dt": 0.1})


@pytest.mark.parametrize("action, words", [([0.0], "two finite numbers"), ([math.nan, 0.5], "two finite numbers")])
def test_a_bad_action_is_refused_and_changes_nothing(action, words):
    env = VehicleEnv(EpisodeSettings(scenario="open"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=words):
        env.step(action)
    assert env.tick == 0
    env.step([2.0, 5.0])  # out of the box: clipped to it
    assert env.tick == 1


def test_without_the_goal_it_wanders_to_the_time_limit_rewarded_for_distance():
    env = VehicleEnv(EpisodeSettings(scenario="open", pursue_goal=False, max_time=5.0))
    obs, _ = env.reset(seed=0)
    assert env.field is None and not obs["gradient"].any()
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step([0.0, 1.0])
        total += reward
        if terminated or truncated:
            break
    assert truncated and info["metrics"]["end"] == "time"
    assert total == pytest.approx(info["metrics"]["path_length_m"], abs=1e-3)


def test_metrics_as_dict_has_every_field_in_order():
    assert list(Metrics().as_dict()) == [f.name for f in fields(Metrics)]
    assert Metrics().as_dict()["min_clearance_m"] is None


def test_a_fan_and_a_goal_changed_while_it_runs_are_sensed_at_once():
    """What the runtime does when an edit changes the headings, or adds or deletes PURSUE GOAL."""
    env = VehicleEnv(EpisodeSettings(scenario="wall_ahead", pursue_goal=False), headings_deg=())
    obs, _ = env.reset(seed=0)
    assert obs["length"].shape == (0,) and obs["vmt_new"] == 0 and env.metrics.vmt_count == 0  # no fan, no VMT
    env.set_headings((-10.0, 0.0, 10.0))  # due this tick: taken now, with the new fan
    obs = env.observation()
    assert obs in env.observation_space and obs["vmt_new"] == 1 and env.metrics.vmt_count == 1
    assert env.field is None and not obs["gradient"].any()
    env.set_pursue_goal(True)  # the field is planned now; the pending observation shows it
    assert env.field is not None and env.observation()["gradient"].max() > 0.9
    env.set_headings((-20.0, 0.0, 20.0, 40.0))  # the same tick: sensed again, not counted again
    obs = env.observation()
    assert obs["length"].shape == (4,) and obs["vmt_new"] == 1 and env.metrics.vmt_count == 1
    assert env.last_vmt.headings_deg == (-20.0, 0.0, 20.0, 40.0)
    env.set_pursue_goal(False)
    assert not env.observation()["gradient"].any() and env.field is not None  # kept for when it returns
