"""The CLI as a user runs it: ``eval``, ``bench engine``, ``validate``, ``run``, ``sweep``, ``networks build``,
``--version``, bad flags, and the parser itself (every flag has help; start-up imports nothing heavy)."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from finegrain.model import load_network

from .model.test_rules import RULES, SPEC_EXAMPLE, mutate


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "finegrain", *args], capture_output=True, text=True, cwd=cwd)


def sampled(cases, every: int = 4, ids=None):
    """Every ``every``-th case in the fast tier, the others marked slow: each case starts a Python (about a second
    on a loaded machine), and the fast tier needs only a few to see the path from the error to standard error."""
    return [pytest.param(*case, id=None if ids is None else ids[k], marks=() if k % every == 0 else pytest.mark.slow)
            for k, case in enumerate(cases)]


@pytest.fixture()
def example(tmp_path):
    f = tmp_path / "net.json"
    f.write_text(json.dumps(SPEC_EXAMPLE))
    return f


def write_frames(tmp_path, frames, name="frames.json"):
    f = tmp_path / name
    f.write_text(json.dumps(frames) if not isinstance(frames, str) else frames)
    return f


def test_eval_follows_the_spec_example(tmp_path, example):
    frames = write_frames(tmp_path, {"frames": [{"inputs": {"length.0": 0.5, "obstacle.0": 1}, "steps": 3},
                                                {"inputs": {}, "steps": 1}]})
    r = run("eval", str(example), "--frames", str(frames))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert [s["step"] for s in out["steps"]] == [1, 2, 3, 4]
    first = out["steps"][0]
    assert first["outputs"] == {"length.0": 0.5, "obstacle.0": 1.0, "safe_trajectory.0": 0.0, "turn_choices.0": 0.0}
    assert first["activations"]["safe_trajectory.0"] == pytest.approx(-0.2)
    assert first["activations"]["turn_choices.0"] == 0.0
    assert first["tags"] == {"safe_trajectory.0": ["length", "obstacle"]}
    assert out["steps"][1]["tags"] == {"turn_choices.0": ["length", "obstacle"]}
    assert out["steps"][2]["tags"] == {} and out["steps"][3]["tags"] == {}


def test_eval_defaults_and_zero_steps(tmp_path, example):
    frames = write_frames(tmp_path, {"frames": [{"inputs": {"length.0": 1}, "steps": 0}, {}]})
    out = json.loads(run("eval", str(example), "--frames", str(frames)).stdout)
    assert len(out["steps"]) == 1 and out["steps"][0]["step"] == 1
    assert out["steps"][0]["outputs"]["safe_trajectory.0"] == pytest.approx(0.8)


@pytest.mark.slow
def test_eval_is_deterministic(tmp_path, example):
    frames = write_frames(tmp_path, {"frames": [{"inputs": {"length.0": 0.3}, "steps": 2},
                                                {"inputs": {"obstacle.0": -0.7}, "steps": 3}]})
    a = run("eval", str(example), "--frames", str(frames)).stdout
    b = run("eval", str(example), "--frames", str(frames)).stdout
    assert a == b and a


@pytest.mark.parametrize("frames, words", sampled([
    ({"frames": [{"inputs": {"nope": 1}}]}, "frames[0].inputs.nope: no unit has the id 'nope'"),
    ({"frames": [{"steps": 1}, {"inputs": {"safe_trajectory.0": 1}}]},
     "frames[1].inputs.safe_trajectory.0: unit 'safe_trajectory.0' is not an input"),
    ({"frames": [{"inputs": {"length.0": "1"}}]}, "frames[0].inputs.length.0: expected a finite number"),
    ({"frames": [{"inputs": {"length.0": True}}]}, "expected a finite number"),
    ({"frames": [{"steps": -1}]}, "frames[0].steps:"),
    ({"frames": [{"steps": 1.5}]}, "frames[0].steps:"),
    ({"frames": [{"step": 1}]}, "frames[0].step: unknown field"),
    ({}, "frames: required field is missing"),
    ('{"frames": [{"inputs": {"length.0": Infinity}}]}', "Infinity is not a number"),
    ("not json", "not JSON"),
]))
def test_eval_errors_go_to_stderr_only(tmp_path, example, frames, words):
    f = write_frames(tmp_path, frames)
    r = run("eval", str(example), "--frames", str(f))
    assert r.returncode != 0 and r.stdout == "" and "Traceback" not in r.stderr
    assert words in r.stderr, r.stderr


def test_eval_with_invalid_network(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**SPEC_EXAMPLE, "version": 3}))
    frames = write_frames(tmp_path, {"frames": []})
    r = run("eval", str(bad), "--frames", str(frames))
    assert r.returncode != 0 and r.stdout == "" and "version 3 is newer" in r.stderr


def test_bad_flags_exit_2_without_traceback(example):
    for args in (["eval", str(example)], ["bench", "nothing"], ["bench", "engine", "--sizes", "ten"], ["frobnicate"],
                 [], ["run", "--engine", "fast"]):
        r = run(*args)
        assert r.returncode == 2, args
        assert r.stdout == "" and "Traceback" not in r.stderr and "error" in r.stderr


@pytest.mark.slow
def test_bench_engine_json_reports_both_loads():
    r = run("bench", "engine", "--json", "--sizes", "300/1500")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["sizes"]
    assert [(row["backend"], row["tag_load"]) for row in rows] == [
        ("numpy", "realistic"), ("numpy", "worst"), ("compiled", "realistic"), ("compiled", "worst")]
    for row in rows:
        assert set(row) >= {"units", "links", "tag_load", "step_s", "csr_s", "ratio"}
        assert row["links"] == 1500 and row["units"] >= 300
        assert row["step_s"] > 0 and row["csr_s"] > 0
        assert row["ratio"] == pytest.approx(row["step_s"] / row["csr_s"])
    [load] = json.loads(r.stdout)["loads"]
    assert load["links"] == 1500 and load["load_s"] > 0 and load["compile_s"] > 0 and load["load_cpu_s"] > 0


def test_bench_engine_times_a_network_file_for_the_backend_named(example):
    r = run("bench", "engine", "--json", "--network", str(example), "--engine", "numpy")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["units"] == 4 and result["links"] == 3 and result["load_s"] > 0 and result["compile_s"] > 0
    assert result["load_repeats"] == 3 and result["load_cpu_s"] >= 0
    r = run("bench", "engine", "--network", str(example), "--engine", "numpy")
    assert r.returncode == 0 and re.search(r"4 units, 3 links; load \d+\.\d\d s \(cpu \d+\.\d\d\), compile ", r.stdout)
    [row] = result["backends"]
    assert row["backend"] == "numpy" and row["step_s"] > 0 and row["settle_s"] > 0
    assert row["settle_steps"] == 3  # two layers after the inputs, then quiet


def test_bench_engine_refuses_a_bad_network_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    r = run("bench", "engine", "--network", str(bad))
    assert r.returncode != 0 and r.stdout == "" and "Traceback" not in r.stderr and "units" in r.stderr


def test_console_script_is_installed():
    from pathlib import Path

    exe = Path(sys.executable).parent / "finegrain"
    assert exe.exists(), "pip install -e . installs the finegrain console script beside python"
    r = subprocess.run([str(exe), "schema", "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


# --- validate: networks and fragments ---------------------------------------------------------------

NETWORKS = Path(__file__).resolve().parent.parent / "networks"
FRAGMENT = NETWORKS / "behaviors" / "pursue_goal.json"
LEVEL1 = NETWORKS / "paper_level1.json"


def test_validate_checks_a_fragment_as_a_fragment():
    r = run("validate", str(FRAGMENT))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{FRAGMENT}: valid fragment 'pursue_goal': 30 units, 30 links, 2 groups, 1 behaviors")
    assert "--into NETWORK" in r.stdout and "turn_choices.0" in r.stdout


def test_validate_a_fragment_into_the_network_it_would_join():
    r = run("validate", str(FRAGMENT), "--into", str(LEVEL1))
    assert r.returncode == 0, r.stderr
    n_units = len(load_network(NETWORKS / "paper.json").units)  # level 1 and PURSUE GOAL: the paper network
    assert f"into {LEVEL1}: merged network: {n_units} units" in r.stdout and "4 behaviors" in r.stdout


@pytest.mark.slow
def test_validate_into_names_each_problem_in_the_file_it_is_in(tmp_path):
    frag = json.loads(FRAGMENT.read_text())
    frag["links"][20]["target"] = "turn_choices.99"
    frag["units"][0]["id"] = "length.0"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(frag))
    r = run("validate", str(bad), "--into", str(LEVEL1))
    assert r.returncode == 1 and r.stdout == "" and "Traceback" not in r.stderr
    lines = r.stderr.splitlines()
    assert f"error: {bad}: units[0].id: 'length.0' is already the id of units[0] of {LEVEL1}" in lines
    assert f"error: {bad}: links[20].target: no unit has the id 'turn_choices.99'" in lines
    # Into the network that already has it: every object is named twice, the fragment's and the network's.
    r = run("validate", str(FRAGMENT), "--into", str(NETWORKS / "paper.json"))
    assert r.returncode == 1
    assert (f"error: {FRAGMENT}: behaviors[0].id: 'pursue_goal' is already the id of behaviors[3] of "
            f"{NETWORKS / 'paper.json'}") in r.stderr.splitlines()


@pytest.mark.slow
def test_validate_fragment_errors_and_misuse(tmp_path):
    frag = json.loads(FRAGMENT.read_text())
    frag["units"][1]["gain"] = 2
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(frag))
    r = run("validate", str(bad))
    assert r.returncode == 1 and r.stderr == f"error: {bad}: units[1].gain: unknown field\n"
    r = run("validate", str(LEVEL1), "--into", str(LEVEL1))
    assert r.returncode == 2 and r.stderr == (f"error: --into: {LEVEL1} is a network, not a fragment "
                                              f"(format 'finegrain.network')\n")
    r = run("validate", str(FRAGMENT), "--into", str(tmp_path / "missing.json"))
    assert r.returncode == 1 and "missing.json: cannot read" in r.stderr


# --- validate: every rule's message, non-networks, the summary -------------------------------------------


@pytest.mark.parametrize("what, change, expected", sampled(RULES[::3], every=7, ids=[r[0] for r in RULES[::3]]))
def test_cli_validate_reports_rule_on_stderr_only(tmp_path, what, change, expected):
    f = tmp_path / "net.json"
    # NaN/Infinity cannot be written as JSON; the CLI refuses them at parse time instead.
    f.write_text(json.dumps(mutate(change)))
    r = subprocess.run([sys.executable, "-m", "finegrain", "validate", str(f)], capture_output=True, text=True)
    assert r.returncode != 0
    assert r.stdout == ""
    assert "Traceback" not in r.stderr
    if "NaN" in f.read_text() or "Infinity" in f.read_text():
        assert "not a number in JSON" in r.stderr
    else:
        assert expected in r.stderr


@pytest.mark.parametrize("text, words", sampled([
    ("", "is empty"),
    ("   \n", "is empty"),
    ("{", "not JSON"),
    ("[]", "must be a JSON object"),
    ("42", "must be a JSON object"),
    ('{"format": "finegrain.network", "version": 1, "units": [], "links": [], "name": NaN}', "NaN is not a number"),
    ('{"format": "finegrain.network", "format": "x", "version": 1, "units": [], "links": []}', "appears twice"),
]))
def test_cli_validate_refuses_non_networks(tmp_path, text, words):
    f = tmp_path / "net.json"
    f.write_text(text)
    r = subprocess.run([sys.executable, "-m", "finegrain", "validate", str(f)], capture_output=True, text=True)
    assert r.returncode == 1 and r.stdout == "" and words in r.stderr and "Traceback" not in r.stderr


def test_cli_validate_summary(tmp_path):
    f = tmp_path / "net.json"
    f.write_text(json.dumps(SPEC_EXAMPLE))
    r = subprocess.run([sys.executable, "-m", "finegrain", "validate", str(f)], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == ""
    assert r.stdout.count("\n") == 1 and "4 units (2 input, 2 compute), 3 links" in r.stdout


# --- run and sweep ---------------------------------------------------------------------------------------



def test_cli_run_json():
    r = run("run", "--network", str(NETWORKS / "paper.json"), "--seed", "7", "--json", "--max-time", "120")
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert set(m) >= {"reached_goal", "collisions", "time_s", "path_length_m", "min_clearance_m",
                      "mean_speed_mps", "vmt_count"}


@pytest.mark.slow
def test_cli_run_trace(tmp_path):
    for name in ("t.npz", "t.csv"):
        r = run("run", "--seed", "1", "--max-time", "5", "--trace", str(tmp_path / name))
        assert r.returncode == 0, r.stderr
    data = np.load(tmp_path / "t.npz")
    n_units = len(load_network(NETWORKS / "paper.json").units)
    assert data["outputs"].shape == (100, n_units) and len(data["unit_ids"]) == n_units
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert header[:8] == ["tick", "time_s", "x", "y", "heading_rad", "turn_cmd_deg", "speed_cmd_mps", "vmt_new"]
    assert header[8:] == list(data["unit_ids"]) and "speed" in header


@pytest.mark.parametrize("args, words", sampled([
    (["run", "--scenario", "nope"], "unknown scenario 'nope'"),
    (["run", "--difficulty", "extreme"], "unknown difficulty 'extreme'"),
    (["run", "--network", str(NETWORKS / "compromise.json")], "lacks what the vehicle needs"),
    (["run", "--seed", "x"], "invalid int value"),
    (["run", "--max-time", "-1"], "--max-time"),
    (["sweep", "--seeds", "a-b"], "--seeds"),
    (["sweep", "--arbitration", "fusion,vote"], "'vote' is not one of"),
    (["sweep", "--workers", "0"], "--workers"),
]))
def test_cli_bad_flags_one_line_exit_2(args, words):
    r = run(*args)
    assert r.returncode == 2
    assert r.stdout == "" and "Traceback" not in r.stderr
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_cli_sweep_writes_csv_summary_and_plot(tmp_path):
    out = tmp_path / "res.csv"
    r = run("sweep", "--seeds", "0-1", "--arbitration", "fusion,priority", "--workers", "2", "--max-time", "60",
            "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    assert [(row["arbitration"], row["seed"]) for row in rows] == [("fusion", "0"), ("fusion", "1"),
                                                                 ("priority", "0"), ("priority", "1")]
    assert "success" in r.stdout and "paper.json" in r.stdout
    assert out.with_suffix(".png").stat().st_size > 1000


def test_serve_resumes_from_an_autosave_newer_than_its_network_file(tmp_path):
    import os

    from finegrain.cli import _resume
    from finegrain.model import Unit, load_network
    from finegrain.model.store import NetworkStore
    from finegrain.runtime import edits

    source = tmp_path / "mine.json"
    from finegrain.resources import default_network

    source.write_text(default_network().read_text())
    net = load_network(source)
    autosave = tmp_path / "autosave" / "mine.json"
    assert _resume(str(source), autosave, net) is None  # no autosave yet
    edited, _ = edits.apply_edits(net, [edits.AddUnit(unit=Unit(id="kept"))])
    NetworkStore(tmp_path).save("autosave/mine.json", edited)
    os.utime(source, (1_000_000, 1_000_000))  # the network file is older than its autosave
    note, original, resumed = _resume(str(source), autosave, net)
    assert "resumed from the autosave" in note and "--fresh" in note
    assert original == net and "kept" in [u.id for u in resumed.units]
    os.utime(source, None)  # the network file is newer now: it wins
    os.utime(autosave, (1_000_000, 1_000_000))
    assert _resume(str(source), autosave, net) is None


@pytest.mark.slow
def test_the_speed_command_is_exactly_the_networks_speed_output(tmp_path):
    """All control is in the network: the speed command is SPEED x the maximum speed at every tick, and CHOSEN
    TURN names one heading at every tick."""
    from finegrain.sim.world import VehicleSpec

    r = run("run", "--seed", "184", "--max-time", "20", "--trace", str(tmp_path / "t.npz"))
    assert r.returncode == 0, r.stderr
    data = np.load(tmp_path / "t.npz")
    ids = list(data["unit_ids"])
    out = data["outputs"]
    np.testing.assert_array_equal(data["speed_cmd_mps"], out[:, ids.index("speed")] * VehicleSpec().max_speed)
    chosen = out[:, [ids.index(f"chosen_turn.{k}") for k in range(15)]]
    assert (chosen.sum(axis=1) == 1).all()
    assert data["speed_cmd_mps"].min() < 1 and data["speed_cmd_mps"].max() > 3  # it slows for turns and goes


def test_the_map_flag_offers_the_envs_maps():
    """``--map``'s choices are written out in the parser (importing finegrain.sim at start-up would cost every command
    about a second): they must stay the env's ``MAPS``."""
    from finegrain.cli import build_parser
    from finegrain.sim.env import MAPS

    for command in ("run", "sweep"):
        sub = next(a for a in build_parser()._actions if a.dest == "command").choices[command]
        assert tuple(next(a for a in sub._actions if a.dest == "map").choices) == MAPS


# --- the parser: every flag's help, --version, the benches, networks build ------------------------------


def _parsers(parser, path=("finegrain",)):
    """(path, parser) for the parser and every subcommand's under it, a bench's arguments loaded."""
    import argparse

    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub.filled(), (*path, name))


def test_every_flag_of_every_command_has_help():
    import argparse

    from finegrain.bench import BENCHES
    from finegrain.cli import build_parser

    walked = {path: p for path, p in _parsers(build_parser())}
    assert {("finegrain", "bench", name) for name in BENCHES} <= set(walked)
    assert ("finegrain", "networks", "build") in walked and ("finegrain", "serve") in walked
    missing = [f"{' '.join(path)} {'/'.join(a.option_strings) or a.dest}"
               for path, p in walked.items() for a in p._actions
               if not isinstance(a, argparse._HelpAction) and (not a.help or a.help == argparse.SUPPRESS)]
    assert not missing, "flags without help text:\n" + "\n".join(missing)
    # Each command declares a flag once (serve shares --network, --scenario, --difficulty with run and sweep).
    for path, p in walked.items():
        flags = [s for a in p._actions for s in a.option_strings]
        assert len(flags) == len(set(flags)), path


def test_the_written_out_choices_are_the_models_constants():
    """The parser writes out the arbitrations and engine backends (importing finegrain.model at start-up would
    cost every command half a second): they must stay the model's."""
    from finegrain import cli
    from finegrain.model import constants

    assert cli.ARBITRATIONS == constants.ARBITRATIONS and cli.DEFAULT_ARBITRATION == constants.DEFAULT_ARBITRATION
    assert cli.ENGINE_BACKENDS == constants.ENGINE_BACKENDS


def test_version_has_one_source():
    from importlib.metadata import version

    import finegrain

    assert finegrain.__version__ == version("finegrain")
    exe = Path(sys.executable).parent / "finegrain"
    for r in (run("--version"), subprocess.run([str(exe), "--version"], capture_output=True, text=True)):
        assert r.returncode == 0 and r.stdout == f"finegrain {finegrain.__version__}\n" and r.stderr == ""


HEAVY = ("numba", "numpy", "pymunk", "viser", "pydantic", "scipy", "fastapi")


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["bench", "--help"], ["run", "--help"]])
def test_help_and_version_import_nothing_heavy(args):
    """What the CLI imports to answer: no numba, pymunk, viser... and no bench's module."""
    script = f"""import sys
from finegrain.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
heavy = {HEAVY!r}
print("IMPORTED", sorted(m for m in sys.modules if m.split(".")[0] in heavy or m.startswith("finegrain.bench.")))
"""
    r = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "IMPORTED []"


def test_a_bench_help_loads_its_module_and_shows_only_its_flags():
    r = run("bench", "serve", "--help")
    assert r.returncode == 0, r.stderr
    assert "--seconds" in r.stdout and "--json" in r.stdout and "default 20" in r.stdout
    assert "--sizes" not in r.stdout and "--browser" not in r.stdout and "--repeat" not in r.stdout
    assert "50 requests a second" in r.stdout  # its docstring heads its help


@pytest.mark.parametrize("args, words", sampled([
    (["bench", "sim", "--seconds", "5"], "unrecognized arguments: --seconds 5"),
    (["bench", "sim", "--sizes", "400/2000"], "unrecognized arguments: --sizes"),
    (["bench", "serve", "--seconds", "0"], "--seconds: expected a positive number of seconds, got '0'"),
    (["bench", "ui", "--seconds", "nan"], "--seconds: expected a positive number of seconds, got 'nan'"),
    (["bench", "engine", "--sizes", "10/5", "--network", "x.json"], "not allowed with argument"),
    (["bench", "engine", "--sizes", "1/5"], "--sizes: '1/5' needs at least 2 units"),
    (["bench", "sim", "--repeat", "0", "--engine", "numpy"], "--repeat must be at least 1"),
    (["bench"], "the following arguments are required: BENCH"),
    (["networks", "build", "paper", "nope"], "'nope' is not a shipped network; they are paper_level1, paper,"),
], every=3))
def test_bench_and_networks_misuse_one_line_exit_2(args, words):
    r = run(*args)
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_networks_build_builds_and_checks_only_the_networks_named(tmp_path, monkeypatch, capsys):
    import shutil

    from finegrain.build import shipped
    from finegrain.cli import main

    shutil.copytree(NETWORKS, tmp_path / "networks")
    monkeypatch.setattr(shipped, "NETWORKS_DIR", tmp_path / "networks")
    for rel in ("paper.json", "behaviors/escape.json", "compromise.json"):
        (tmp_path / "networks" / rel).write_text("{}")
    assert main(["networks", "build", "paper", "escape"]) == 0
    assert capsys.readouterr().out == "wrote paper.json, behaviors/escape.json\n"
    assert (tmp_path / "networks" / "paper.json").read_text() == (NETWORKS / "paper.json").read_text()
    assert (tmp_path / "networks" / "compromise.json").read_text() == "{}"  # not named: left as it was
    assert main(["networks", "build", "--check", "paper", "escape"]) == 0
    assert "networks/paper.json, networks/behaviors/escape.json matches the code" in capsys.readouterr().out
    assert main(["networks", "build", "--check"]) == 1
    assert capsys.readouterr().err == ("error: networks/compromise.json differs from what the code generates: "
                                       "run `finegrain networks build`\n")
    assert main(["networks", "build"]) == 0 and capsys.readouterr().out == "wrote compromise.json\n"
    assert main(["networks", "build", "compromise"]) == 0
    assert capsys.readouterr().out == "networks/compromise.json: up to date\n"
