"""Faults injected into the real env: dead, stuck and noisy rays, lost and delayed VMTs, a faulty motor."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from finegrain.model import load_network
from finegrain.sim.controller import network_episode
from finegrain.sim.env import VehicleEnv
from finegrain.sim.episode import EpisodeSettings, run_episode
from finegrain.sim.faults import Faults

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
STRAIGHT = np.array([0.0, 1.0])  # keep the heading, full speed


def _env(scenario: str = "open", **faults) -> VehicleEnv:
    env = VehicleEnv(EpisodeSettings(scenario=scenario, faults=Faults(**faults)))
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_with_every_ray_dead_as_blocked_the_vehicle_stops_and_does_not_collide(seed):
    settings = EpisodeSettings(max_time=30.0, faults=Faults(dead_blocked=list(range(15))))
    metrics = run_episode(*network_episode(load_network(PAPER), settings), seed)
    assert metrics["collisions"] == 0 and metrics["path_length_m"] < 0.05, metrics


def test_dead_rays_read_blocked_at_0_or_clear_at_the_range_and_the_others_are_untouched():
    clean = _env("wall_ahead").observation()
    obs = _env("wall_ahead", dead_blocked=[3], dead_clear=[7]).observation()
    assert obs["length"][3] == 0.0 and obs["blocked"][3] == 1
    assert obs["length"][7] == 20.0 and obs["blocked"][7] == 0
    others = [k for k in range(15) if k not in (3, 7)]
    assert np.array_equal(obs["length"][others], clean["length"][others])


def test_a_stuck_ray_repeats_its_first_reading_and_noise_is_seeded():
    env = _env("open", stuck=[7])
    first = env.observation()["length"][7]
    for _ in range(10):
        obs, *_ = env.step(STRAIGHT)
    assert obs["vmt_new"] == 1 and obs["length"][7] == first
    env.world.body.position = (60.0, 50.0)  # whatever the ray would read now
    for _ in range(10):
        obs, *_ = env.step(STRAIGHT)
    assert obs["length"][7] == first
    a = [_env("wall_ahead", range_noise_m=0.5).observation()["length"] for _ in range(2)]
    assert np.array_equal(a[0], a[1]) and not np.array_equal(a[0], _env("wall_ahead").observation()["length"])


def test_dropout_loses_vmts_and_a_delayed_vmt_arrives_late():
    env = _env("open", dropout=0.5)
    for _ in range(400):
        env.step(STRAIGHT)
    assert 5 < env.metrics.vmt_count < 35  # of 41 due
    env = _env("open", vmt_delay_ticks=3)
    news = []
    for _ in range(25):
        obs, *_ = env.step(STRAIGHT)
        news.append(bool(obs["vmt_new"]))
    assert [t + 1 for t, n in enumerate(news) if n] == [3, 13, 23]


def test_a_weak_or_biased_motor():
    env = _env("open", speed_scale=0.5)
    for _ in range(100):
        env.step(STRAIGHT)
    assert env.speed == pytest.approx(2.0, abs=0.05)
    env = _env("open", turn_bias_deg_s=20.0)
    a0 = env.pose[2]
    for _ in range(20):  # told to keep its heading for 1 s
        env.step(np.array([0.0, 0.5]))
    assert math.degrees(env.pose[2] - a0) == pytest.approx(20.0, abs=3.0)
    env = _env("open", turn_scale=0.0)
    for _ in range(20):
        env.step(np.array([0.5, 0.5]))
    assert env.pose[2] == pytest.approx(a0, abs=1e-3)


def test_faults_are_refused_with_the_field_named_and_set_live():
    with pytest.raises(ValidationError, match="dropout"):
        Faults(dropout=1.5)
    with pytest.raises(ValidationError, match="both dead_blocked and dead_clear"):
        Faults(dead_blocked=[1], dead_clear=[1])
    env = _env("open")
    with pytest.raises(ValueError, match="faults.stuck: ray 15 is not in the fan of 15"):
        env.set_faults(Faults(stuck=[15]))
    assert env.faults == Faults()
    env.set_faults(Faults(dead_blocked=[0]))
    for _ in range(10):
        obs, *_ = env.step(STRAIGHT)
    assert obs["vmt_new"] == 1 and obs["blocked"][0] == 1
    assert replace(EpisodeSettings(), faults=None).faults is None
