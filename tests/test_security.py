"""Nothing let in: body size, Host, Origin and the token on the REST app and the gate in front of viser;
saves through the API stay in their folder; autosave."""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import time
from pathlib import Path

import httpx
import pytest
import uvicorn
import viser
import websockets
from fastapi.testclient import TestClient

from app.api.app import create_app
from app.api.gate import viser_gate
from app.api.security import Access
from app.bench.clients import free_port, viser_browser
from app.model import NetworkStore, Unit, backup_of, load_network
from app.runtime import Runtime
from app.runtime.autosave import Autosaver
from app.runtime.edits import AddUnit

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "networks" / "paper.json"
LOCAL = "http://127.0.0.1"


@pytest.fixture()
def runtime(tmp_path):
    rt = Runtime(load_network(PAPER), playing=False, store=NetworkStore(tmp_path)).start()
    yield rt
    rt.stop()


def _client(runtime, **access) -> TestClient:
    a = Access(frozenset({"127.0.0.1", "localhost"}), **access)
    return TestClient(create_app(runtime, access=a), base_url=LOCAL)


def test_a_body_over_the_limit_gets_413_before_it_is_parsed_and_nothing_changes(runtime):
    with _client(runtime, max_body_bytes=10_000) as c:
        before = c.get("/api/network").json()
        big = json.dumps({**before, "description": "x" * 20_000})
        r = c.put("/api/network", content=big, headers={"Content-Type": "application/json"})
        assert r.status_code == 413 and "over the limit of 10000 bytes" in r.text
        # Streamed without a Content-Length: counted as it arrives.
        r = c.put("/api/network", content=iter([big[:6000].encode(), big[6000:].encode()]),
                  headers={"Content-Type": "application/json"})
        assert r.status_code == 413
        assert c.get("/api/network").json() == before


def test_a_foreign_host_or_origin_is_refused(runtime):
    with _client(runtime) as c:
        assert c.get("/api/state", headers={"Host": "evil.example.com"}).status_code == 400
        r = c.post("/api/sim/play", headers={"Origin": "http://evil.example.com"})
        assert r.status_code == 403 and "cross-origin" in r.text
        assert c.post("/api/sim/pause", headers={"Origin": LOCAL}).status_code == 200  # its own origin
        assert "access-control-allow-origin" not in c.options(
            "/api/network", headers={"Origin": "http://evil.example.com", "Access-Control-Request-Method": "PUT"}
        ).headers  # no CORS


def test_malformed_host_origin_and_cookies_are_refused_or_ignored_not_500(runtime):
    with _client(runtime, token="tok") as c:
        assert c.get("/api/state", headers={"Host": "[abc"}).status_code == 400
        assert c.post("/api/sim/pause", headers={"Origin": "http://[::1", "Authorization": "Bearer tok"}).status_code == 403
        # Another site's cookie on this host (which http.cookies cannot parse) does not hide ours.
        r = c.post("/api/sim/pause", headers={"Cookie": 'x={"a":1}; finegrain_token=tok'})
        assert r.status_code == 200


def test_serve_exits_with_a_message_when_the_ui_port_is_taken():
    import subprocess
    import sys

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        r = subprocess.run([sys.executable, "-m", "app", "serve", "--port", str(free_port()), "--viser-port",
                            str(taken.getsockname()[1]), "--autosave-every", "0"], cwd=ROOT, capture_output=True,
                           text=True, timeout=60)
    assert r.returncode == 1 and "could not listen" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_off_loopback_mutating_calls_need_the_token(runtime):
    with _client(runtime, token="s3cret-token") as c:
        assert c.get("/api/state").status_code == 200  # reading needs no token
        for headers, params in (({}, {}), ({"Authorization": "Bearer wrong"}, {}), ({}, {"token": "s3cret"})):
            r = c.post("/api/sim/pause", headers=headers, params=params)
            assert r.status_code == 401, (headers, params)
        assert c.post("/api/sim/pause", headers={"Authorization": "Bearer s3cret-token"}).status_code == 200
        assert c.post("/api/sim/pause", params={"token": "s3cret-token"}).status_code == 200
    assert Access.for_host("127.0.0.1").token is None
    assert Access.for_host("0.0.0.0").token and Access.for_host("10.1.2.3").token != Access.for_host("10.1.2.3").token


def test_save_through_the_api_is_atomic_and_stays_in_the_folder(runtime, tmp_path):
    with _client(runtime) as c:
        r = c.post("/api/network/save", json={"path": "mine.json"})
        assert r.status_code == 200 and r.json() == {"path": "mine.json", "revision": 0}
        assert load_network(tmp_path / "mine.json") == load_network(PAPER)
        c.delete("/api/units/speed")
        r = c.post("/api/network/save", json={"path": "mine.json"})  # it exists: replaced only when asked
        assert r.status_code == 409 and r.json()["detail"][0]["path"] == "body.overwrite"
        assert load_network(tmp_path / "mine.json") == load_network(PAPER)
        assert c.post("/api/network/save", json={"path": "mine.json", "overwrite": True}).json()["revision"] == 1
        assert load_network(backup_of(tmp_path / "mine.json")) == load_network(PAPER)
        for bad in ("../out.json", "/tmp/out.json", "sub/../../out.json", "x.py"):
            r = c.post("/api/network/save", json={"path": bad})
            assert r.status_code == 422 and r.json()["detail"][0]["path"] == "body.path", bad
        assert not (tmp_path.parent / "out.json").exists()
        assert c.post("/api/network/save", json={"path": "a.json", "extra": 1}).status_code == 422


def test_autosave_every_few_changes_and_at_stop(runtime, tmp_path):
    saver = Autosaver(runtime, "autosave/paper.json", every=3, poll_s=0.05).start()
    path = tmp_path / "autosave" / "paper.json"
    for k in range(3):
        runtime.apply(AddUnit(unit=Unit(id=f"extra{k}")))
    deadline = time.monotonic() + 5
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert "extra2" in {u.id for u in load_network(path).units}
    runtime.undo()
    saver.stop()  # one change not saved yet: saved at stop
    assert "extra2" not in {u.id for u in load_network(path).units} and saver.saves == 2


# --- the gate in front of viser ------------------------------------------------------------------


@pytest.fixture()
def gate():
    """A real viser server on a private port and the gate on another, as ``serve`` runs them."""
    def start(access: Access):
        ui = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        ui.scene.add_icosphere("/probe", radius=1.0)
        port = free_port()
        server = uvicorn.Server(uvicorn.Config(viser_gate(ui.get_port(), access), host="127.0.0.1", port=port,
                                               log_level="warning", lifespan="off", ws="websockets-sansio"))
        threading.Thread(target=server.run, daemon=True).start()
        while not server.started:
            time.sleep(0.05)
        started.append((ui, server))
        return port, ui

    started: list = []
    yield start
    for ui, server in started:
        server.should_exit = True
        ui.stop()


async def _ws(port: int, origin: str | None, cookie: str | None = None) -> int:
    """Open the UI's websocket as a browser would; return the bytes viser sent in the first second."""
    async with viser_browser(port, origin=origin, cookie=cookie, camera=False) as ws:
        got = 0
        try:
            while True:
                got += len(await asyncio.wait_for(ws.recv(), 1.0))
        except (asyncio.TimeoutError, websockets.ConnectionClosed):
            return got


def test_the_gate_refuses_a_foreign_host_and_a_foreign_origins_websocket(gate):
    port, ui = gate(Access(frozenset({"127.0.0.1", "localhost"})))
    base = f"http://127.0.0.1:{port}"
    page = httpx.get(base + "/")
    assert page.status_code == 200 and "<html" in page.text.lower()
    assert httpx.get(base + "/", headers={"Host": "evil.example.com"}).status_code == 400
    assert asyncio.run(_ws(port, origin=f"http://127.0.0.1:{port}")) > 0  # the page's own origin: the scene
    with pytest.raises(websockets.InvalidStatus) as refused:
        asyncio.run(_ws(port, origin="http://evil.example.com"))
    assert refused.value.response.status_code == 403
    assert not ui.get_clients()


def test_off_loopback_the_page_and_its_websocket_need_the_token(gate):
    port, _ = gate(Access(frozenset({"127.0.0.1"}), token="gate-token"))
    base = f"http://127.0.0.1:{port}"
    assert httpx.get(base + "/").status_code == 401
    r = httpx.get(base + "/?token=gate-token")
    assert r.status_code == 200 and "finegrain_token=gate-token" in r.headers["set-cookie"]
    origin = f"http://127.0.0.1:{port}"
    with pytest.raises(websockets.InvalidStatus):
        asyncio.run(_ws(port, origin=origin))
    assert asyncio.run(_ws(port, origin=origin, cookie="finegrain_token=gate-token")) > 0
