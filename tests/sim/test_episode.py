"""Episodes with real pymunk: a seed replays bit for bit, the paper network reaches the goal, level 1 wanders,
and a network the vehicle cannot drive is refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from finegrain.model import load_network
from finegrain.resources import networks_dir
from finegrain.sim.controller import NetworkController, NetworkMismatch, network_episode
from finegrain.sim.episode import EpisodeSettings, run_episode

NETWORKS = networks_dir()
PAPER = NETWORKS / "paper.json"


def run(network: Path, seed: int, **settings) -> dict:
    """One episode of ``network`` driving, its metrics."""
    return run_episode(*network_episode(load_network(network), EpisodeSettings(**settings)), seed)


def test_deterministic_replay_of_a_seed():
    def trace(seed):
        out = []
        env, controller = network_episode(load_network(PAPER), EpisodeSettings(max_time=40, vmt_noise=0.2,
                                                                               vmt_dropout=0.1))
        m = run_episode(env, controller, seed, on_step=lambda: out.append((*env.pose, controller.engine.outputs)))
        return m, np.array([row[:3] for row in out]), np.array([row[3] for row in out])

    m1, p1, o1 = trace(11)
    m2, p2, o2 = trace(11)
    assert m1 == m2
    assert np.array_equal(p1, p2) and np.array_equal(o1, o2)  # bit for bit


@pytest.mark.slow
def test_paper_network_reaches_the_goal_without_collision_on_a_few_seeds():
    env, controller = network_episode(load_network(PAPER))
    results = [run_episode(env, controller, seed) for seed in range(3)]
    assert all(m["reached_goal"] and m["collisions"] == 0 for m in results), results


@pytest.mark.slow
def test_level_1_wanders_300_s_without_collision():
    m = run(NETWORKS / "paper_level1.json", 4, max_time=300)
    assert m["collisions"] == 0
    assert m["path_length_m"] > 100  # it does move
    assert not m["reached_goal"]  # it has no goal


def test_a_network_the_vehicle_cannot_drive_is_refused():
    with pytest.raises(NetworkMismatch, match="length, obstacle, chosen_turn, speed"):
        NetworkController(load_network(NETWORKS / "compromise.json"))
