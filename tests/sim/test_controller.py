"""The network as a controller of VehicleEnv, a random policy through the same API, and sweep --policy."""

from __future__ import annotations

import copy
import csv
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from finegrain.engine import Engine, compile_network
from finegrain.model import load_network
from finegrain.resources import default_network, networks_dir
from finegrain.runtime import edits
from finegrain.sim.controller import NetworkController, RandomPolicy, network_episode
from finegrain.sim.env import ENV_ID
from finegrain.sim.episode import EpisodeSettings, run_episode
from finegrain.sim.sweep import run_one

PAPER = default_network()

# `finegrain run --seed 3 --json`: the pin of the shipped network's drive (re-pinned when the network
# changes; the env and controller give what the pre-env Episode gave until issue 17 changed the network). The
# standstills are sim/watch.py's since issue 25 (within 0.3 m: the first 0.75 s, starting from rest).
SEED_3 = {"reached_goal": True, "collisions": 0, "time_s": 35.85, "path_length_m": 87.5398,
          "min_clearance_m": 1.4218, "mean_speed_mps": 2.4418, "vmt_count": 72, "clipped_inputs": 0,
          "end": "goal", "stuck_reason": None, "longest_standstill_s": 0.75, "longest_alternation_s": 0.05,
          "revisit_share": 0.0, "failure_tick": None, "open_standstill_s": 0.75}


def test_the_network_drives_as_it_did_before_the_env():
    assert run_episode(*network_episode(load_network(PAPER)), 3) == SEED_3


@pytest.mark.slow
def test_a_random_policy_and_the_network_run_through_the_same_api_on_the_same_seeds():
    env, network = network_episode(load_network(PAPER), EpisodeSettings(max_time=45))
    rand = RandomPolicy(env)
    for seed in (0, 4):
        by_network = run_episode(env, network, seed)
        terrain = env.terrain
        by_chance = run_episode(env, rand, seed)
        assert env.terrain == terrain  # the same world
        assert by_network["reached_goal"] and by_network["collisions"] == 0
        assert not by_chance["reached_goal"] and by_chance["end"] == "time"
        assert set(by_chance) | {"open_standstill_s"} == set(by_network)  # the network's freeze watch
    assert run_episode(env, rand, 4) == by_chance  # the random policy is seeded by the episode


def test_the_controller_drives_a_made_env_through_its_wrappers():
    net = load_network(PAPER)
    controller = NetworkController(net)
    env = gymnasium.make(ENV_ID, headings_deg=controller.headings_deg)
    assert run_episode(env, controller, 3) == SEED_3
    env.close()


def test_a_network_the_vehicle_cannot_drive_steps_while_the_vehicle_waits():
    controller = NetworkController(load_network(networks_dir() / "compromise.json"), strict=False)
    assert not controller.drivable and controller.headings_deg == () and controller.problems
    env, _ = network_episode(load_network(PAPER), EpisodeSettings(scenario="open"))
    obs, _ = env.reset(seed=0)
    assert np.array_equal(controller.act(obs), [0.0, 0.0])


def test_use_carries_the_engine_over_and_keeps_the_held_turn():
    """What the runtime does on an edit: a new compiled network, an engine with the surviving state."""
    net = load_network(PAPER)
    env, controller = network_episode(net)
    obs, _ = env.reset(seed=2)
    controller.reset()
    for _ in range(15):
        obs, *_ = env.step(controller.act(obs))
    unedited = copy.deepcopy(controller)
    edited, _ = edits.apply_edits(net, [edits.PatchLink(source="length.10", target="safe_trajectory.10", weight=0.5)])
    compiled = compile_network(edited)
    before = controller.engine.export_state()
    controller.use(edited, compiled, Engine(compiled, state=before))
    assert controller.network is edited and controller.engine.export_state() == before
    assert not obs["vmt_new"]  # no new VMT this tick: the held heading steers both alike
    assert controller.act(obs)[0] == unedited.act(obs)[0]


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "finegrain", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_sweep_runs_a_user_policy_on_the_same_seeds(tmp_path: Path):
    out = tmp_path / "r.csv"
    r = cli("sweep", "--policy", "finegrain.sim.controller:random_policy", "--seeds", "0-1", "--max-time", "10",
            "--workers", "1", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    assert [(row["network"], row["seed"], row["error"]) for row in rows] == [
        ("finegrain.sim.controller:random_policy", "0", ""), ("finegrain.sim.controller:random_policy", "1", "")]
    row = run_one(str(PAPER), EpisodeSettings(max_time=10).__dict__, 1, policy="finegrain.sim.controller:random_policy")
    assert row["time_s"] == float(rows[1]["time_s"]) and row["end"] == rows[1]["end"]


@pytest.mark.slow
@pytest.mark.parametrize("spec, words", [("nowhere", "expected module:callable"),
                                         ("finegrain.sim.nope:f", "No module named 'finegrain.sim.nope'"),
                                         ("finegrain.sim.controller:nope", "has no attribute 'nope'")])
def test_sweep_refuses_a_policy_it_cannot_load_in_one_line(spec, words):
    r = cli("sweep", "--policy", spec, "--seeds", "0", "--quiet")
    assert r.returncode == 2 and r.stdout == ""
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1
