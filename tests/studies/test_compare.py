"""A/B on one seed: identical networks never part; planted differences part where an independent replay of
A's episode says they must, and the behavior named as having flipped the winner is the one changed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from finegrain.model import Network, load_network, network_to_data, validate_network
from finegrain.sim.controller import network_episode
from finegrain.sim.episode import EpisodeSettings
from finegrain.studies.compare import compare, level_off

NETWORKS = Path(__file__).resolve().parents[2] / "networks"
PAPER = load_network(NETWORKS / "paper.json")
SETTINGS = EpisodeSettings(difficulty="hard", max_time=60.0)  # where the veto matters within a minute


def edited(change) -> Network:
    data = network_to_data(PAPER)
    change(data)
    return validate_network(data)


def first_parting(a: Network, b: Network, seed: int) -> int | None:
    """The first tick where B, fed exactly what A's vehicle senses, would command otherwise (A's episode
    alone: no comparison machinery)."""
    env, ctl_a = network_episode(a, SETTINGS, engine_backend="numpy")
    _, ctl_b = network_episode(b, SETTINGS, engine_backend="numpy")
    obs, _ = env.reset(seed=seed)
    ctl_a.reset()
    ctl_b.reset()
    while True:
        act_a, act_b = ctl_a.act(obs), ctl_b.act(obs)
        if not np.array_equal(act_a, act_b):
            return env.tick
        obs, _, term, trunc, _ = env.step(act_a)
        if term or trunc:
            return None


def weaker_safe_path(data):
    for lk in data["links"]:
        if lk["source"].startswith("safe_path.") and lk["target"].startswith("turn_choices."):
            lk["weight"] = 0.05


def no_veto(data):
    data["links"] = [lk for lk in data["links"] if not (lk["source"].startswith("unsafe_path.")
                                                       and lk["target"].startswith("turn_choices."))]


def probe_unit(data):
    data["units"].append({"id": "probe", "kind": "compute"})
    data["links"].append({"source": "safe_path.3", "target": "probe", "weight": 0.5})


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 3])
def test_identical_networks_and_a_unit_nobody_reads_never_part(seed):
    for b in (PAPER, edited(probe_unit)):
        r = compare(PAPER, b, seed, SETTINGS)
        assert r["first_command_difference"] is None and r["first_pose_difference"] is None
        assert r["a"] == r["b"] and r["flipped_by"] is None
    r = compare(PAPER, edited(probe_unit), seed, SETTINGS)
    assert r["diff"]["units"]["added"] == ["probe"] and "safe_path.3 -> probe" in r["carried_signal"]


@pytest.mark.slow
@pytest.mark.parametrize("change, behavior", [(weaker_safe_path, "trajectory_selection"),
                                              (no_veto, "trajectory_selection"), ("level 2", "pursue_goal")])
def test_planted_differences_part_where_they_must_and_name_the_behavior_changed(change, behavior):
    b = level_off(PAPER, 2) if change == "level 2" else edited(change)
    for seed in (3, 0, 1, 2, 4, 5):  # 3 first: the veto's first seed
        expected = first_parting(PAPER, b, seed)
        if expected is None:
            continue
        r = compare(PAPER, b, seed, SETTINGS)
        assert r["first_command_difference"]["tick"] == expected
        assert r["first_pose_difference"] is None or r["first_pose_difference"]["tick"] >= expected
        if r["decision_a"]["winner"]["unit"] != r["decision_b"]["winner"]["unit"]:
            assert r["flipped_by"] == behavior, (seed, r["flipped_by"])
            return
    pytest.fail("no seed of 0-5 where the winner flips")


def test_a_unit_nobody_reads_never_parts_in_the_first_seconds():
    r = compare(PAPER, edited(probe_unit), 0, EpisodeSettings(max_time=5.0))
    assert r["first_command_difference"] is None and r["a"] == r["b"] and r["diff"]["units"]["added"] == ["probe"]
