"""The gate in front of viser lets nothing in: a foreign Host, a foreign Origin's websocket, no token off
loopback."""

from __future__ import annotations

import asyncio
import threading

import httpx
import pytest
import uvicorn
import viser
import websockets

from finegrain.api.gate import viser_gate
from finegrain.api.security import Access
from finegrain.bench.clients import free_port, viser_browser
from tests.waiting import until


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
        assert until(lambda: server.started)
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
