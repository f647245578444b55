"""The vehicle simulation with real pymunk: geometry, planner, control loop, sweeps, the CLI."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.model import load_network
from app.sim.controller import NetworkController, NetworkMismatch, network_episode
from app.sim.env import VehicleEnv
from app.sim.episode import EpisodeSettings, run_episode
from app.sim.planner import GradientField
from app.sim.scenarios import SCENARIOS, make_terrain
from app.sim.sweep import run_one, sweep
from app.sim.terrain import DIFFICULTIES, Rock, Terrain, Wall, generate
from app.sim.world import World

NETWORKS = Path(__file__).resolve().parent.parent / "networks"
PAPER = NETWORKS / "paper.json"


def run(network: Path, seed: int, **settings) -> dict:
    """One episode of ``network`` driving, its metrics."""
    return run_episode(*network_episode(load_network(network), EpisodeSettings(**settings)), seed)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "app", *args], capture_output=True, text=True)


# --- terrain ------------------------------------------------------------------------------------


@pytest.mark.parametrize("difficulty", list(DIFFICULTIES))
def test_terrain_is_seeded_and_has_a_free_path(difficulty):
    a, b, c = generate(5, difficulty), generate(5, difficulty), generate(6, difficulty)
    assert a == b and a != c
    assert math.dist(a.start[:2], a.goal) >= 70
    if difficulty == "default":
        assert len(a.rocks) >= 40 and len(a.walls) >= 2
        unknown = sum(not r.known for r in a.rocks) / len(a.rocks)
        assert 0.15 <= unknown <= 0.45
        assert all(0.5 <= r.radius <= 4.0 for r in a.rocks)
    if difficulty == "hard":
        assert any(not w.known for w in a.walls)


def test_every_named_scenario_builds():
    for name in SCENARIOS:
        t = make_terrain(name, 1, "default")
        assert t.size == (100.0, 100.0)
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        make_terrain("nope", 1)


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


def test_paper_network_reaches_the_goal_without_collision_on_a_few_seeds():
    env, controller = network_episode(load_network(PAPER))
    results = [run_episode(env, controller, seed) for seed in range(3)]
    assert all(m["reached_goal"] and m["collisions"] == 0 for m in results), results


def test_level_1_wanders_300_s_without_collision():
    m = run(NETWORKS / "paper_level1.json", 4, max_time=300)
    assert m["collisions"] == 0
    assert m["path_length_m"] > 100  # it does move
    assert not m["reached_goal"]  # it has no goal


def test_a_network_the_vehicle_cannot_drive_is_refused():
    with pytest.raises(NetworkMismatch, match="length, obstacle, chosen_turn, speed"):
        NetworkController(load_network(NETWORKS / "compromise.json"))


# --- sweeps -------------------------------------------------------------------------------------


def test_parallel_sweep_gives_the_same_rows_as_one_by_one():
    settings = EpisodeSettings(max_time=60)
    parallel = sweep(str(PAPER), settings, [0, 1, 2], ["fusion", "priority"], workers=2)
    serial = [run_one(str(PAPER), {**settings.__dict__, "arbitration": arb}, seed)
              for arb in ("fusion", "priority") for seed in (0, 1, 2)]
    assert parallel == serial


def test_ray_backend_gives_the_same_rows_on_a_small_local_ray():
    ray = pytest.importorskip("ray")
    settings = EpisodeSettings(max_time=30)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        on_ray = sweep(str(PAPER), settings, [0, 1], ["fusion"], backend="ray")
    finally:
        ray.shutdown()
    assert on_ray == sweep(str(PAPER), settings, [0, 1], ["fusion"], workers=1)


def test_a_failing_episode_is_reported_with_its_seed_and_the_rest_kept():
    settings = EpisodeSettings(max_time=20)
    rows = sweep(str(PAPER), settings, [0, 1], ["fusion"], workers=1)
    bad = run_one(str(NETWORKS / "compromise.json"), settings.__dict__, 3)
    assert bad["seed"] == 3 and "NetworkMismatch" in bad["error"]
    assert all(r["error"] == "" for r in rows)


# --- CLI ----------------------------------------------------------------------------------------


def test_cli_run_json():
    r = cli("run", "--network", str(PAPER), "--seed", "7", "--json", "--max-time", "120")
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert set(m) >= {"reached_goal", "collisions", "time_s", "path_length_m", "min_clearance_m",
                      "mean_speed_mps", "vmt_count"}


def test_cli_run_trace(tmp_path):
    for name in ("t.npz", "t.csv"):
        r = cli("run", "--seed", "1", "--max-time", "5", "--trace", str(tmp_path / name))
        assert r.returncode == 0, r.stderr
    data = np.load(tmp_path / "t.npz")
    n_units = len(load_network(NETWORKS / "paper.json").units)
    assert data["outputs"].shape == (100, n_units) and len(data["unit_ids"]) == n_units
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["time_s", "x", "y", "heading_rad", "turn_cmd_deg", "speed_cmd_mps"] and "speed" in header


def test_the_commands_are_exactly_the_networks_outputs(tmp_path):
    """All control is in the network: the speed command is SPEED x the maximum speed at every tick, the turn
    command the CHOSEN TURN's heading."""
    r = cli("run", "--seed", "184", "--max-time", "20", "--trace", str(tmp_path / "t.npz"))
    assert r.returncode == 0, r.stderr
    data = np.load(tmp_path / "t.npz")
    ids = list(data["unit_ids"])
    out = data["outputs"]
    np.testing.assert_array_equal(data["speed_cmd_mps"], out[:, ids.index("speed")] * float(data["max_speed_mps"]))
    chosen = out[:, [ids.index(f"chosen_turn.{k}") for k in range(15)]]
    np.testing.assert_array_equal(data["turn_cmd_deg"], np.arange(-70, 71, 10)[chosen.argmax(axis=1)])
    assert (chosen.sum(axis=1) == 1).all()
    assert data["speed_cmd_mps"].min() < 1 and data["speed_cmd_mps"].max() > 3  # it slows for turns and goes


@pytest.mark.parametrize("args, words", [
    (["run", "--scenario", "nope"], "unknown scenario 'nope'"),
    (["run", "--difficulty", "extreme"], "unknown difficulty 'extreme'"),
    (["run", "--network", str(NETWORKS / "compromise.json")], "lacks what the vehicle needs"),
    (["run", "--seed", "x"], "invalid int value"),
    (["run", "--max-time", "-1"], "--max-time"),
    (["sweep", "--seeds", "a-b"], "--seeds"),
    (["sweep", "--arbitration", "fusion,vote"], "'vote' is not one of"),
    (["sweep", "--workers", "0"], "--workers"),
])
def test_cli_bad_flags_one_line_exit_2(args, words):
    r = cli(*args)
    assert r.returncode == 2
    assert r.stdout == "" and "Traceback" not in r.stderr
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_cli_sweep_writes_csv_summary_and_plot(tmp_path):
    out = tmp_path / "res.csv"
    r = cli("sweep", "--seeds", "0-1", "--arbitration", "fusion,priority", "--workers", "2", "--max-time", "60",
            "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    assert [(row["arbitration"], row["seed"]) for row in rows] == [("fusion", "0"), ("fusion", "1"),
                                                                 ("priority", "0"), ("priority", "1")]
    assert "success" in r.stdout and "paper.json" in r.stdout
    assert out.with_suffix(".png").stat().st_size > 1000
