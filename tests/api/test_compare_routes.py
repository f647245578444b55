"""POST /api/compare answers what ``finegrain compare --json`` prints; /api/ab opens, reads and closes the live
A/B of the runtime; bad input is a 4xx naming the field."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_compare_answers_the_json_of_the_cli(client):
    body = {"a": "paper.json", "b": "paper.json", "seed": 4, "level_off": 2, "max_time": 60}
    r = client.post("/api/compare", json=body)
    assert r.status_code == 200, r.text
    cli = subprocess.run([sys.executable, "-m", "finegrain", "compare", "networks/paper.json", "networks/paper.json",
                          "--seed", "4", "--level-off", "2", "--max-time", "60", "--json"], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    want = json.loads(cli.stdout)
    got = r.json()
    assert got == json.loads(json.dumps(want))
    assert got["flipped_by"] and got["first_command_difference"]["tick"] >= 0


def test_compare_the_running_network_under_both_arbitrations(client):
    r = client.post("/api/compare", json={"seed": 1, "b_arbitration": "priority", "max_time": 10})
    assert r.status_code == 200, r.text
    assert (r.json()["arbitration_a"], r.json()["arbitration_b"]) == ("fusion", "priority")
    assert r.json()["diff"]["empty"]


@pytest.mark.parametrize(("body", "path", "status"), [
    ({"seed": 1, "b": "nowhere.json"}, "body.b", 422),
    ({"seed": 1, "a": "../etc/passwd.json"}, "body.a", 422),
    ({"seed": 1, "b": "abc123"}, "body.b", 422),
    ({"seed": 1, "scenario": "moon"}, "body.scenario", 422),
    ({"seed": 1, "level_off": 7}, "body.level_off", 422),
    ({"seed": -1}, "body.seed", 422),
    ({"seed": 1, "arbitration": "vote"}, "body.arbitration", 422),
    ({"seed": 1, "colour": 3}, "body.colour", 422),
])
def test_bad_compare_input_names_the_field(client, body, path, status):
    r = client.post("/api/compare", json=body)
    assert r.status_code == status, r.text
    assert [p["path"] for p in r.json()["detail"]] == [path]


def test_the_live_a_b_opens_parts_and_closes(client):
    assert client.get("/api/ab").status_code == 404
    r = client.post("/api/ab", json={"level_off": 2, "seed": 3})
    assert r.status_code == 200, r.text
    assert r.json()["label"] == "level 2 off" and r.json()["first_command_difference"] is None
    client.post("/api/sim/step", json={"ticks": 30})
    state = client.get("/api/ab").json()
    assert state["first_command_difference"]["tick"] == 0 and state["flipped_by"] == "pursue_goal"
    assert state["decision_a"]["winner"] != state["decision_b"]["winner"]
    assert state["b_last_tick"] == client.get("/api/state").json()["tick"] == 30
    bad = client.post("/api/ab", json={"level_off": 9})
    assert bad.status_code == 422 and bad.json()["detail"][0]["path"] == "body.level_off"
    assert client.delete("/api/ab").json() == {"open": False}
    assert client.get("/api/ab").status_code == 404


def test_a_branch_is_listed_and_opens_as_an_a_b(client):
    client.post("/api/sim/step", json={"ticks": 60})
    assert client.get("/api/branches").json() == []
    assert client.post("/api/sim/rewind", json={"tick": 20}).status_code == 200
    assert client.get("/api/branches").json() == [{"name": "branch 1", "fork_tick": 20, "last_tick": 60}]
    client.post("/api/sim/step", json={"ticks": 10})
    r = client.post("/api/ab/branch", json={"name": "branch 1"})
    assert r.status_code == 200, r.text
    assert r.json()["kind"] == "branch" and r.json()["first_command_difference"] is None  # the same network
    assert client.post("/api/ab/branch", json={"name": "branch 7"}).status_code == 404
