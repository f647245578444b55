"""The REST API over a real runtime (FastAPI's TestClient): every endpoint, bad bodies, If-Match, undo, saves."""

from __future__ import annotations

import json
import re

import pytest
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.model import NetworkStore, backup_of, load_network
from finegrain.resources import networks_dir
from finegrain.runtime import Runtime

NETWORKS = networks_dir()


@pytest.fixture()
def runtime(tmp_path):
    rt = Runtime(load_network(NETWORKS / "paper.json"), seed=2, playing=False, store=NetworkStore(tmp_path)).start()
    yield rt
    rt.stop()


@pytest.fixture()
def client(runtime):
    with TestClient(create_app(runtime), base_url="http://127.0.0.1") as c:
        yield c


def export(c):
    r = c.get("/api/network")
    assert r.status_code == 200
    return r.json(), r.headers["etag"]


def test_get_network_is_the_export_with_its_revision(client):
    data, etag = export(client)
    assert etag == '"0"'
    assert data == json.loads((NETWORKS / "paper.json").read_text())


def test_every_endpoint(client, runtime):
    rev = lambda r: (r.status_code, r.json().get("revision"))  # noqa: E731
    assert rev(client.post("/api/units", json={"id": "extra", "activation": "max"})) == (200, 1)
    assert rev(client.patch("/api/units/extra", json={"output": {"fn": "tanh", "gain": 2}})) == (200, 2)
    assert rev(client.post("/api/links", json={"source": "speed", "target": "extra", "weight": 0.5})) == (200, 3)
    assert rev(client.patch("/api/links/speed/extra", json={"weight": -0.25})) == (200, 4)
    assert rev(client.post("/api/groups", json={"id": "scratch", "label": "SCRATCH"})) == (200, 5)
    assert rev(client.patch("/api/behaviors/pursue_goal", json={"enabled": False})) == (200, 6)
    assert rev(client.delete("/api/links/speed/extra")) == (200, 7)
    assert rev(client.delete("/api/units/extra")) == (200, 8)
    assert rev(client.post("/api/undo")) == (200, 9)
    assert "extra" in [u["id"] for u in export(client)[0]["units"]]
    assert rev(client.post("/api/redo")) == (200, 10)
    assert "extra" not in [u["id"] for u in export(client)[0]["units"]]
    frag = {"behaviors": [{"id": "b9", "level": 3}], "groups": [{"id": "g9", "behavior": "b9"}],
            "units": [{"id": "g9.0", "group": "g9"}], "links": [{"source": "speed", "target": "g9.0", "weight": 1}]}
    assert rev(client.post("/api/behaviors", json={"fragment": frag})) == (200, 11)
    data, etag = export(client)
    assert rev(client.put("/api/network", json=data, headers={"If-Match": etag})) == (200, 12)
    assert client.get("/api/schema").json()["title"].startswith("finegrain")
    for path in ("/api/sim/play", "/api/sim/pause"):
        assert client.post(path).status_code == 200
    tick = client.get("/api/state").json()["tick"]
    r = client.post("/api/sim/step", json={"ticks": 10})
    assert r.status_code == 200 and r.json()["tick"] == tick + 10 and r.json()["playing"] is False
    r = client.put("/api/sim/settings", json={"speed_factor": 2.5, "arbitration": "priority"})
    assert r.status_code == 200 and r.json()["speed_factor"] == 2.5 and r.json()["arbitration"] == "priority"
    r = client.post("/api/sim/reset", json={"seed": 5, "scenario": "open"})
    assert r.status_code == 200 and r.json()["tick"] == 0
    state = client.get("/api/state").json()
    assert state["seed"] == 5 and state["scenario"] == "open" and state["revision"] == 12
    assert set(state["units"]["speed"]) == {"activation", "output", "tags"}
    assert set(state["vehicle"]) == {"x", "y", "heading_rad", "vx", "vy"}
    assert client.get("/").status_code == 200 and "finegrain" in client.get("/").text
    assert client.get("/network.schema.json").status_code == 200


def test_adding_pursue_goal_from_the_template_to_level_1():
    rt = Runtime(load_network(NETWORKS / "paper_level1.json"), seed=1, playing=False).start()
    try:
        with TestClient(create_app(rt), base_url="http://127.0.0.1") as c:
            r = c.post("/api/behaviors", json={"template": "pursue_goal", "params": {}})
            assert r.status_code == 200, r.json()
            data, _ = export(c)
            expected = json.loads((NETWORKS / "paper.json").read_text())
            for key in ("behaviors", "groups", "units", "links"):
                assert data[key] == expected[key]
            assert c.post("/api/behaviors", json={"template": "nope"}).status_code == 422
            assert c.post("/api/behaviors", json={"template": "pursue_goal", "params": {"k": 1}}).status_code == 422
    finally:
        rt.stop()


@pytest.mark.parametrize("method, path, body, where", [
    ("post", "/api/units", {"id": "bad id"}, "body.id"),
    ("post", "/api/units", {"id": "x", "colour": 1}, "body.colour"),
    ("post", "/api/units", {"id": "x", "update_on": ["nope"]}, "units[*].update_on[0]"),
    ("post", "/api/links", {"source": "speed", "target": "length.0", "weight": 1}, "links[*].target"),
    ("post", "/api/links", {"source": "speed", "target": "movement", "weight": "1"}, "body.weight"),
    ("patch", "/api/units/speed", {"output": {"fn": "linear", "gian": 1}}, "body.output.gian"),
    ("patch", "/api/links/speed/nope", {"weight": 1}, None),
    ("put", "/api/network", {"format": "finegrain.network", "version": 2, "units": [], "links": []}, "version"),
    ("put", "/api/sim/settings", {"speed_factor": 50}, "body.speed_factor"),
    ("put", "/api/sim/settings", {"scenario": "moon"}, ""),
    ("post", "/api/sim/reset", {"seed": "x"}, "body.seed"),
])
def test_bad_bodies_get_4xx_with_a_path_and_change_nothing(client, method, path, body, where):
    before, etag = export(client)
    r = getattr(client, method)(path, json=body)
    assert 400 <= r.status_code < 500, r.text
    if where is None:
        assert r.status_code == 404
    else:
        assert r.status_code == 422
        pattern = re.escape(where).replace(r"\[\*\]", r"\[\d+\]")
        assert any(re.fullmatch(pattern, d["path"]) for d in r.json()["detail"]), r.json()
    after, etag2 = export(client)
    assert after == before and etag2 == etag


def test_stale_if_match_gets_412(client):
    data, etag = export(client)
    assert client.post("/api/units", json={"id": "u1"}).status_code == 200
    r = client.put("/api/network", json=data, headers={"If-Match": etag})
    assert r.status_code == 412
    assert client.post("/api/units", json={"id": "u2"}, headers={"If-Match": '"0"'}).status_code == 412
    assert client.post("/api/units", json={"id": "u2"}, headers={"If-Match": '"1"'}).status_code == 200


def test_undo_after_three_edits_restores_the_earlier_export_exactly(client):
    before, _ = export(client)
    client.post("/api/units", json={"id": "a"})
    client.post("/api/links", json={"source": "speed", "target": "a", "weight": 0.3})
    client.patch("/api/behaviors/pursue_goal", json={"enabled": False})
    for _ in range(3):
        assert client.post("/api/undo").status_code == 200
    after, etag = export(client)
    assert after == before and etag == '"6"'
    assert client.post("/api/undo").status_code == 404  # nothing left to undo


def test_save_through_the_api_is_atomic_and_stays_in_the_folder(client, tmp_path):
    r = client.post("/api/network/save", json={"path": "mine.json"})
    assert r.status_code == 200 and r.json() == {"path": "mine.json", "revision": 0}
    assert load_network(tmp_path / "mine.json") == load_network(NETWORKS / "paper.json")
    client.delete("/api/units/speed")
    r = client.post("/api/network/save", json={"path": "mine.json"})  # it exists: replaced only when asked
    assert r.status_code == 409 and r.json()["detail"][0]["path"] == "body.overwrite"
    assert load_network(tmp_path / "mine.json") == load_network(NETWORKS / "paper.json")
    assert client.post("/api/network/save", json={"path": "mine.json", "overwrite": True}).json()["revision"] == 1
    assert load_network(backup_of(tmp_path / "mine.json")) == load_network(NETWORKS / "paper.json")
    for bad in ("../out.json", "/tmp/out.json", "sub/../../out.json", "x.py"):
        r = client.post("/api/network/save", json={"path": bad})
        assert r.status_code == 422 and r.json()["detail"][0]["path"] == "body.path", bad
    assert not (tmp_path.parent / "out.json").exists()
    assert client.post("/api/network/save", json={"path": "a.json", "extra": 1}).status_code == 422


def test_put_network_says_what_it_loaded_and_how_long_it_took(client):
    level1 = (networks_dir() / "paper_level1.json").read_bytes()
    data = json.loads(level1)
    r = client.put("/api/network", content=level1, headers={"Content-Type": "application/json"})
    assert r.status_code == 200
    body = r.json()
    assert (body["units"], body["links"]) == (len(data["units"]), len(data["links"]))
    assert body["seconds"] == pytest.approx(body["read_seconds"] + body["install_seconds"])
    assert body["message"].startswith(f"loaded {len(data['units'])} units, {len(data['links'])} links in ")
    assert export(client)[0] == data


def test_every_route_declares_what_it_answers_and_the_state_model_is_what_is_served(client, runtime):
    spec = client.get("/openapi.json").json()
    for path, operations in spec["paths"].items():
        for method, op in operations.items():
            ok = next(v for k, v in op["responses"].items() if k.startswith("2"))
            content = ok.get("content") or {}
            if "application/json" not in content:  # a download (CSV, .npz)
                assert content, f"{method} {path}: answers nothing described"
                continue
            schema = content["application/json"].get("schema") or {}
            named = "$ref" in schema or "$ref" in schema.get("items", {})
            assert named or path == "/api/schema", f"{method} {path}: no response model ({schema})"
    state = spec["paths"]["/api/state"]["get"]["responses"]["200"]["content"]["application/json"]["schema"]
    model = spec["components"]["schemas"][state["$ref"].rsplit("/", 1)[1]]
    runtime.single_step(21)  # a VMT taken: every field has a value
    served = client.get("/api/state").json()
    assert set(served) == set(model["properties"]) == set(runtime.snapshot().as_dict())
    assert served["vmt"] is not None and set(served["vmt"]) == set(
        spec["components"]["schemas"]["Vmt"]["properties"])
