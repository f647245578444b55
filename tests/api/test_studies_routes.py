"""Versions and studies through REST, on a real runtime and a real study service: store, name, diff and check out
versions; run a study beside the runtime, read its progress, summary and rows; replay rows in the live runtime
(played to their end they give the row's metrics exactly); bad input is one 4xx naming the field or the file."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.model import load_network
from finegrain.runtime import Runtime
from finegrain.studies import Store
from finegrain.studies.report import ROW_FIELDS
from finegrain.studies.service import StudyService
from tests.waiting import until

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
SPEC = {"name": "both arbitrations, hard", "networks": ["paper.json"], "arbitrations": ["fusion", "priority"],
        "difficulties": ["hard"], "seeds": "0-2", "settings": {"max_time": 60.0}}


@pytest.fixture()
def served(tmp_path):
    networks = tmp_path / "networks"
    networks.mkdir()
    shutil.copy(PAPER, networks / "paper.json")
    service = StudyService(Store(tmp_path / "finegrain.db"), workers=1, base=networks)
    rt = Runtime(load_network(PAPER), playing=False, studies=service)
    with TestClient(create_app(rt), base_url="http://127.0.0.1") as c:
        yield c, service
    service.close()


def _done(client, study_id: str) -> dict:
    return until(lambda: (s := client.get(f"/api/studies/{study_id}").json())["status"] in ("done", "failed") and s,
                 timeout=240)


def test_versions_store_name_diff_and_check_out_as_an_undoable_change(served):
    client, _ = served
    r = client.post("/api/versions", json={"message": "the paper's network", "name": "paper"})
    assert r.status_code == 201
    first = r.json()["id"]
    assert len(first) == 64 and client.post("/api/versions", json={"message": "again"}).json()["id"] == first
    assert client.patch("/api/links/obstacle.7/safe_trajectory.7", json={"weight": -0.25}).status_code == 200
    second = client.post("/api/versions", json={"message": "a weaker link"}).json()["id"]
    listed = client.get("/api/versions").json()
    assert [v["id"] for v in listed] == [second, first]
    assert listed[0]["parent"] == first and listed[1]["names"] == ["paper"]
    assert client.get(f"/api/versions/{second[:8]}").json()["message"] == "a weaker link"
    assert client.put(f"/api/versions/{second[:12]}/name", json={"name": "weaker"}).json()["names"] == ["weaker"]
    d = client.get("/api/versions/paper/diff/weaker").json()
    assert (d["a"], d["b"], d["empty"]) == (first, second, False)
    assert [c["id"] for c in d["links"]["changed"]] == ["obstacle.7 -> safe_trajectory.7"]
    assert d["links"]["changed"][0]["fields"]["weight"][1] == -0.25 and len(d["lines"]) == 1
    revision = client.post("/api/versions/paper/checkout").json()["revision"]
    weight = next(lk for lk in client.get("/api/network").json()["links"]
                  if (lk["source"], lk["target"]) == ("obstacle.7", "safe_trajectory.7"))["weight"]
    assert weight != -0.25 and revision == client.get("/api/state").json()["revision"]
    client.post("/api/undo")  # the checkout was one undoable change
    assert client.get("/api/versions/paper/diff/weaker").json()["lines"] == d["lines"]
    assert -0.25 in [lk["weight"] for lk in client.get("/api/network").json()["links"]
                     if (lk["source"], lk["target"]) == ("obstacle.7", "safe_trajectory.7")]


@pytest.mark.slow
def test_a_study_runs_and_its_rows_replay_in_the_live_runtime_to_their_exact_metrics(served):
    client, _ = served
    r = client.post("/api/studies", json=SPEC)
    assert r.status_code == 201
    study_id = r.json()["id"]
    s = _done(client, study_id)
    assert (s["status"], s["done"], s["total"]) == ("done", 6, 6) and s["id"] == study_id
    assert [c["arbitration"] for c in s["cells"]] == ["fusion", "priority"]
    assert [p["differs_in"] for p in s["paired"]] == ["arbitration"]
    rows = client.get(f"/api/studies/{study_id}/rows").json()
    assert [row["row"] for row in rows] == list(range(6)) and set(ROW_FIELDS) <= set(rows[0])
    ends = {row["end"] for row in rows}
    for end in ends:
        assert {row["row"] for row in client.get(f"/api/studies/{study_id}/rows", params={"end": end}).json()} \
            == {row["row"] for row in rows if row["end"] == end}
    by_time = client.get(f"/api/studies/{study_id}/rows", params={"order": "time_s", "descending": True}).json()
    assert [row["time_s"] for row in by_time] == sorted((row["time_s"] for row in rows), reverse=True)
    page = client.get(f"/api/studies/{study_id}/rows", params={"offset": 2, "limit": 2}).json()
    assert [row["row"] for row in page] == [2, 3]
    failed = sorted((row for row in rows if not row["reached_goal"]), key=lambda row: row["failure_tick"])
    reached = [row for row in rows if row["reached_goal"]]
    assert failed and reached
    for row in [reached[0], *failed[:2]]:
        out = client.post(f"/api/studies/{study_id}/rows/{row['row']}/replay").json()
        want = row["failure_tick"] or 0
        state = client.get("/api/state").json()
        assert out["tick"] == want == state["tick"] and not state["playing"]
        assert (state["seed"], state["arbitration"], state["difficulty"]) == (row["seed"], row["arbitration"], "hard")
        assert client.get("/api/recording").json()["last_tick"] == want  # time travel: every tick up to it
        while state["metrics"]["end"] == "running":
            client.post("/api/sim/step", json={"ticks": 1000})
            state = client.get("/api/state").json()
        assert state["metrics"] == {k: v for k, v in row["metrics"].items() if k != "shortest_m"}


def test_bad_specs_name_their_field_and_start_nothing(served):
    client, service = served
    for body, path in (({**SPEC, "bogus": 1}, "body.bogus"), ({**SPEC, "seeds": "5-3"}, "body.seeds"),
                       ({**SPEC, "networks": ["0123abcd"]}, "body.networks[0]"),
                       ({**SPEC, "networks": ["../../paper.json"]}, "body.networks[0]"),
                       ({**SPEC, "settings": {"max_tme": 1.0}}, "body.settings")):
        r = client.post("/api/studies", json=body)
        assert r.status_code == 422, body
        assert [p["path"] for p in r.json()["detail"]] == [path], r.json()
    assert "no version '0123abcd'" in client.post("/api/studies", json={**SPEC, "networks": ["0123abcd"]}).json()[
        "detail"][0]["message"]
    assert service.store.studies() == []
    assert client.get("/api/studies/feedbeef").status_code == 404
    assert client.get("/api/versions/feedbeef").status_code == 404
    assert client.get("/api/studies/feedbeef/rows", params={"order": "colour"}).status_code == 422


@pytest.mark.slow
def test_a_cancelled_study_keeps_its_rows(served):
    client, _ = served
    study_id = client.post("/api/studies", json={**SPEC, "seeds": "0-199"}).json()["id"]
    assert until(lambda: client.get(f"/api/studies/{study_id}").json()["done"] >= 1, timeout=120)
    r = client.delete(f"/api/studies/{study_id}")
    assert r.json() == {"id": study_id, "cancelled": True}
    s = until(lambda: (s := client.get(f"/api/studies/{study_id}").json())["status"] == "cancelled" and s, 120)
    assert 1 <= s["done"] < s["total"] == 400
    assert len(client.get(f"/api/studies/{study_id}/rows").json()) == s["done"]
    assert client.delete(f"/api/studies/{study_id}").json()["cancelled"] is False


def test_a_read_only_database_is_read_and_refuses_writes_naming_the_file(tmp_path):
    path = tmp_path / "ro.db"
    store = Store(path)
    vid = store.add_version(load_network(PAPER), message="kept").id
    store.close()
    # Opened read-only (as a file without write permission is; chmod does not stop root, who may run the tests).
    service = StudyService(Store(path, read_only=True), workers=1, base=tmp_path)
    rt = Runtime(load_network(PAPER), playing=False, studies=service)
    with TestClient(create_app(rt), base_url="http://127.0.0.1") as client:
        assert [v["id"] for v in client.get("/api/versions").json()] == [vid]
        r = client.post("/api/versions", json={"message": "new"})
        assert r.status_code == 409 and str(path) in r.json()["detail"][0]["message"]
        assert "read-only" in r.json()["detail"][0]["message"]
        assert client.post("/api/studies", json={**SPEC, "networks": [vid]}).status_code == 409
    assert [v.id for v in Store(path).versions()] == [vid]  # nothing lost, nothing added


def test_serve_refuses_a_corrupt_database_in_one_line_and_leaves_it(tmp_path, capsys):
    from finegrain import cli

    bad = tmp_path / "bad.db"
    with sqlite3.connect(bad) as conn:
        conn.execute("CREATE TABLE theirs (x)")
    before = bad.read_bytes()
    assert cli.main(["serve", "--db", str(bad), "--networks-dir", str(tmp_path / "networks")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --db: ") and str(bad) in err[0]
    assert bad.read_bytes() == before


def test_a_server_without_a_database_says_so():
    rt = Runtime(load_network(PAPER), playing=False)
    with TestClient(create_app(rt), base_url="http://127.0.0.1") as client:
        r = client.get("/api/versions")
        assert r.status_code == 404 and "no database" in r.json()["detail"][0]["message"]
