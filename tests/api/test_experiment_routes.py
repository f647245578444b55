"""The REST routes of explaining and experimenting: /api/explain, clamps, /api/sim/faults, breakpoints."""

from __future__ import annotations

from pathlib import Path

from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.model import load_network
from finegrain.runtime import Runtime

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


def test_explain_now_and_404_outside_the_recording(client):
    client.post("/api/sim/step", json={"ticks": 12})
    out = client.get("/api/explain").json()
    assert out["tick"] == 12 and out["group"] == "turn_choices" and len(out["headings"]) == 15
    h = out["headings"][0]
    assert set(h) >= {"unit", "heading_deg", "votes", "total", "winner"}
    assert set(out) >= {"margin", "without", "winner", "runner_up", "speed"}
    assert sum(x["winner"] for x in out["headings"]) == 1
    assert client.get("/api/explain?tick=12").json() == out
    r = client.get("/api/explain?tick=13")
    assert r.status_code == 404
    assert r.json()["detail"][0]["message"] == "tick 13 is not recorded (the recording holds ticks 0 to 12)"


def test_a_past_tick_is_explained_exactly_as_it_was_live():
    """Through REST on a started runtime of the paper network: ``GET /api/explain`` saved at 11 ticks while
    paused there (a clamp of a TURN CHOICES unit held over four of them, then released; an edit at another),
    then ``?tick=N`` for each after the run went on equals it exactly, from the recording."""
    rt = Runtime(load_network(PAPER), playing=False).start()
    try:
        with TestClient(create_app(rt), base_url="http://127.0.0.1") as client:
            saved = {0: client.get("/api/explain").json()}
            for k, ticks in enumerate((3, 9, 11, 7, 10, 13, 2, 9, 10, 8)):
                assert client.post("/api/sim/step", json={"ticks": ticks}).status_code == 200
                if k == 3:  # held from this tick on: its own explanation is the clamped state
                    assert client.put("/api/units/turn_choices.3/clamp", json={"value": 0.9}).status_code == 200
                if k == 7:
                    assert client.delete("/api/units/turn_choices.3/clamp").status_code == 200
                if k == 5:  # a new engine: steps counted on, units' last updates unknown until they update
                    edit = {"op": "patch_link", "source": "length.0", "target": "safe_trajectory.0", "weight": -0.5}
                    assert client.post("/api/edits", json={"edits": [edit]}).status_code == 200
                out = client.get("/api/explain").json()
                saved[out["tick"]] = out
            held = {t for t, out in saved.items() if out["headings"][3]["clamped"]}
            assert len(held) == 4 and all(saved[t]["headings"][3]["activation"] == 0.9 for t in held)
            seen = {h["updated_tick"] for out in saved.values() for h in out["headings"]}
            assert -1 in seen and len(seen - {-1}) >= 5  # updates at several ticks; none yet after the edit
            assert client.post("/api/sim/step", json={"ticks": 25}).status_code == 200
            for tick, out in saved.items():
                past = client.get("/api/explain", params={"tick": tick})
                assert past.status_code == 200, past.text
                assert past.json() == out, tick
            marks = {m["kind"] for m in client.get("/api/recording").json()["marks"]}
            assert {"clamp", "release", "edit"} <= marks
            state = client.get("/api/state").json()
            assert state["clamps"] == {}
    finally:
        rt.stop()


def test_clamp_put_delete_and_the_state_lists_them(client):
    r = client.put("/api/units/obstacle.7/clamp", json={"value": 1})
    assert r.status_code == 200 and r.json() == {"clamps": {"obstacle.7": 1.0}}
    state = client.get("/api/state").json()
    assert state["clamps"] == {"obstacle.7": 1.0} and state["units"]["obstacle.7"]["output"] == 1.0
    assert client.put("/api/units/nope/clamp", json={"value": 0}).status_code == 404
    bad = client.put("/api/units/speed/clamp", json={"value": 1.5})
    assert bad.status_code == 422 and bad.json()["detail"][0]["path"] == "body.value"
    assert client.delete("/api/units/obstacle.7/clamp").json() == {"clamps": {}}
    assert client.delete("/api/units/obstacle.7/clamp").status_code == 404
    assert client.get("/api/state").json()["clamps"] == {}


def test_faults_get_put_and_every_field_in_the_schema(client):
    assert client.get("/api/sim/faults").json()["dead_blocked"] == []
    r = client.put("/api/sim/faults", json={"dead_clear": [7], "turn_scale": 0.5, "vmt_delay_ticks": 2})
    assert r.status_code == 200 and r.json()["dead_clear"] == [7]
    assert client.get("/api/sim/faults").json()["turn_scale"] == 0.5
    assert client.get("/api/state").json()["sim_faults"]["vmt_delay_ticks"] == 2
    bad = client.put("/api/sim/faults", json={"dropout": 2})
    assert bad.status_code == 422 and bad.json()["detail"][0]["path"] == "body.dropout"
    far = client.put("/api/sim/faults", json={"stuck": [40]})
    assert far.status_code == 422 and "ray 40" in far.json()["detail"][0]["message"]
    schema = client.get("/openapi.json").json()["components"]["schemas"]["Faults"]
    assert set(schema["properties"]) == {"dead_blocked", "dead_clear", "stuck", "range_noise_m", "dropout",
                                         "vmt_delay_ticks", "turn_scale", "turn_bias_deg_s", "speed_scale"}
    assert all(p.get("description") for p in schema["properties"].values())


def test_breakpoints_post_get_delete_and_paused_by_in_the_state(client):
    r = client.post("/api/breakpoints", json={"kind": "tag_arrives", "unit": "turn_choices.7", "tag": "length"})
    assert r.status_code == 200
    bp = r.json()["id"]
    assert client.get("/api/breakpoints").json() == [{"id": bp, "kind": "tag_arrives", "unit": "turn_choices.7",
                                                      "tag": "length"}]
    client.post("/api/sim/step", json={"ticks": 50})
    state = client.get("/api/state").json()
    assert state["tick"] == 1 and state["paused_by"]["id"] == bp and state["paused_by"]["tick"] == 1
    assert "arrived at turn_choices.7" in state["paused_by"]["text"]
    client.post("/api/sim/play")
    assert client.get("/api/state").json()["paused_by"] is None
    client.post("/api/sim/pause")
    assert client.delete(f"/api/breakpoints/{bp}").json() == {"id": bp}
    assert client.delete(f"/api/breakpoints/{bp}").status_code == 404


def test_a_breakpoint_needs_the_fields_of_its_kind(client):
    r = client.post("/api/breakpoints", json={"kind": "unit_above", "unit": "speed"})
    assert r.status_code == 422 and r.json()["detail"] == [{"path": "body.value",
                                                            "message": "required field is missing"}]
    assert client.post("/api/breakpoints", json={"kind": "bogus"}).status_code == 422
    assert client.post("/api/breakpoints", json={"kind": "stopped", "seconds": 0}).status_code == 422
    assert client.post("/api/breakpoints", json={"kind": "unit_above", "unit": "x", "value": 0}).status_code == 404
    r = client.post("/api/breakpoints", json={"kind": "behavior_flips", "behavior": "pursue_goal"})
    assert r.status_code == 200
    body = client.get("/openapi.json").json()["paths"]["/api/breakpoints"]["post"]["requestBody"]
    assert body["content"]["application/json"]["schema"]["discriminator"]["propertyName"] == "kind"
