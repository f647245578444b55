"""The CLI as a user runs it: ``python -m app eval``, ``bench engine``, bad flags."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .test_model import SPEC_EXAMPLE


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "app", *args], capture_output=True, text=True, cwd=cwd)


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


def test_eval_is_deterministic(tmp_path, example):
    frames = write_frames(tmp_path, {"frames": [{"inputs": {"length.0": 0.3}, "steps": 2},
                                                {"inputs": {"obstacle.0": -0.7}, "steps": 3}]})
    a = run("eval", str(example), "--frames", str(frames)).stdout
    b = run("eval", str(example), "--frames", str(frames)).stdout
    assert a == b and a


@pytest.mark.parametrize("frames, words", [
    ({"frames": [{"inputs": {"nope": 1}}]}, "frames[0].inputs.nope: no unit has the id 'nope'"),
    ({"frames": [{"steps": 1}, {"inputs": {"safe_trajectory.0": 1}}]}, "frames[1].inputs.safe_trajectory.0: unit 'safe_trajectory.0' is not an input"),
    ({"frames": [{"inputs": {"length.0": "1"}}]}, "frames[0].inputs.length.0: expected a finite number"),
    ({"frames": [{"inputs": {"length.0": True}}]}, "expected a finite number"),
    ({"frames": [{"steps": -1}]}, "frames[0].steps:"),
    ({"frames": [{"steps": 1.5}]}, "frames[0].steps:"),
    ({"frames": [{"step": 1}]}, "frames[0].step: unknown field"),
    ({}, "frames: required field is missing"),
    ('{"frames": [{"inputs": {"length.0": Infinity}}]}', "Infinity is not a number"),
    ("not json", "not JSON"),
])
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
    for args in (["eval", str(example)], ["bench", "nothing"], ["bench", "engine", "--sizes", "ten"], ["frobnicate"], []):
        r = run(*args)
        assert r.returncode == 2, args
        assert r.stdout == "" and "Traceback" not in r.stderr and "error" in r.stderr


def test_bench_engine_json_reports_both_loads():
    r = run("bench", "engine", "--json", "--sizes", "300/1500")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["sizes"]
    assert [row["tag_load"] for row in rows] == ["realistic", "worst"]
    for row in rows:
        assert set(row) >= {"units", "links", "tag_load", "step_s", "csr_s", "ratio"}
        assert row["links"] == 1500 and row["units"] >= 300
        assert row["step_s"] > 0 and row["csr_s"] > 0
        assert row["ratio"] == pytest.approx(row["step_s"] / row["csr_s"])


def test_console_script_is_installed():
    from pathlib import Path

    exe = Path(sys.executable).parent / "finegrain"
    assert exe.exists(), "pip install -e . installs the finegrain console script beside python"
    r = subprocess.run([str(exe), "schema", "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_serve_resumes_from_an_autosave_newer_than_its_network_file(tmp_path):
    import os

    from app.cli import _resume
    from app.model import Unit, load_network
    from app.model.store import NetworkStore
    from app.runtime import edits
    from app.runtime.edits import apply_edits

    source = tmp_path / "mine.json"
    from app.resources import default_network

    source.write_text(default_network().read_text())
    net = load_network(source)
    autosave = tmp_path / "autosave" / "mine.json"
    assert _resume(str(source), autosave, net) is None  # no autosave yet
    edited, _ = apply_edits(net, [edits.AddUnit(unit=Unit(id="kept"))])
    NetworkStore(tmp_path).save("autosave/mine.json", edited)
    os.utime(source, (1_000_000, 1_000_000))  # the network file is older than its autosave
    note, original, resumed = _resume(str(source), autosave, net)
    assert "resumed from the autosave" in note and "--fresh" in note
    assert original == net and "kept" in [u.id for u in resumed.units]
    os.utime(source, None)  # the network file is newer now: it wins
    os.utime(autosave, (1_000_000, 1_000_000))
    assert _resume(str(source), autosave, net) is None
