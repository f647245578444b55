"""The REST API over a real runtime (FastAPI's TestClient), and `serve` as a subprocess."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api.app import create_app
from app.model import Unit, load_network
from app.runtime import Runtime, edits

NETWORKS = Path(__file__).resolve().parent.parent / "networks"


@pytest.fixture()
def runtime():
    rt = Runtime(load_network(NETWORKS / "paper.json"), seed=2, playing=False).start()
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


def test_an_edit_while_running_keeps_other_units_state_and_the_world(runtime):
    runtime.play()
    time.sleep(0.6)
    runtime.pause()
    s1 = runtime.snapshot()
    assert s1.tick > 0
    runtime.apply(edits.AddUnit(unit=Unit(id="probe")))
    s2 = runtime.snapshot()
    assert s2.revision == s1.revision + 1 and s2.tick == s1.tick and s2.pose == s1.pose
    i1 = {u: k for k, u in enumerate(s1.unit_ids)}
    i2 = {u: k for k, u in enumerate(s2.unit_ids)}
    for uid in s1.unit_ids:
        assert s2.outputs[i2[uid]] == s1.outputs[i1[uid]]
        assert s2.activations[i2[uid]] == s1.activations[i1[uid]]
    runtime.play()
    time.sleep(0.3)
    assert runtime.snapshot().tick > s2.tick  # the world goes on from where it was


def test_100_concurrent_edits_apply_or_fail_cleanly(client, runtime):
    runtime.play()
    start_tick = runtime.snapshot().tick
    results: list[int] = []
    lock = threading.Lock()

    def worker(w: int) -> None:
        for k in range(25):
            if k % 5 == 4:  # an invalid edit among the valid ones
                r = client.post("/api/units", json={"id": f"w{w}.{k}", "update_on": ["nope"]})
            else:
                r = client.post("/api/units", json={"id": f"w{w}.{k}"})
            with lock:
                results.append(r.status_code)

    threads = [threading.Thread(target=worker, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 100 and set(results) <= {200, 422}
    accepted = results.count(200)
    assert accepted == 80
    data, etag = export(client)
    assert etag == f'"{accepted}"'
    assert sum(1 for u in data["units"] if u["id"].startswith("w")) == accepted
    time.sleep(0.3)
    assert runtime.snapshot().tick > start_tick and runtime.alive


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_answers_on_both_ports_and_exits_on_sigterm():
    api, ui = _free_port(), _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--port", str(api), "--viser-port", str(ui)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parent.parent, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        deadline = time.monotonic() + 30
        state = None
        while time.monotonic() < deadline:
            try:
                state = json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}/api/state", timeout=2))
                page = urllib.request.urlopen(f"http://127.0.0.1:{ui}/", timeout=2).read()
                break
            except OSError:
                time.sleep(0.3)
        assert state is not None and page, "both servers answer"
        assert state["revision"] == 0
        time.sleep(1.0)
        later = json.load(urllib.request.urlopen(f"http://127.0.0.1:{api}/api/state", timeout=2))
        assert later["time_s"] > state["time_s"]  # it runs in real time
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        out, err = proc.communicate(timeout=10)
        assert time.monotonic() - t0 < 5.0
        assert f"http://127.0.0.1:{ui}/" in out and f"http://127.0.0.1:{api}/" in out
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_snapshot_arrays_are_read_only(runtime):
    s = runtime.snapshot()
    with pytest.raises(ValueError):
        s.outputs[0] = 1.0
    assert isinstance(s.outputs, np.ndarray)


def test_bench_serve_runs_and_reports():
    r = subprocess.run([sys.executable, "-m", "app", "bench", "serve", "--seconds", "2", "--json"],
                       capture_output=True, text=True, cwd=Path(__file__).resolve().parent.parent)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["errors"] == 0 and out["ticks_run"] > 0
    assert set(out) >= {"overruns_per_minute", "state_ms_median", "edit_ms_median", "tick_rate_share"}
