"""Nothing let into the REST app: body size, Host, Origin and the token (FastAPI's TestClient); and a refused
request still gets its answer on a real server: clients that send the whole body before reading (urllib, a raw
socket) see the 413 (or 400, 405), not a reset connection."""

from __future__ import annotations

import json
import socket
import threading
import urllib.error
import urllib.request

import httpx
import pytest
import uvicorn
import viser
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.api.gate import viser_gate
from finegrain.api.security import DRAIN_BOUND, Access
from finegrain.bench.clients import free_port
from finegrain.model import NetworkStore, load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime
from tests.waiting import until

PAPER = default_network()
LOCAL = "http://127.0.0.1"
LIMIT = 1024 * 1024
BIG = 7 * 1024 * 1024
HTTP = ["h11"]  # uvicorn's pure-Python HTTP, the one installed here (no httptools)


def _serve(app, http: str) -> tuple[int, uvicorn.Server]:
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="off",
                                           http=http))
    threading.Thread(target=server.run, daemon=True).start()
    assert until(lambda: server.started)
    return port, server


@pytest.fixture(params=HTTP)
def api(request, tmp_path):
    """The REST app with a 1 MB body limit on a real uvicorn (each HTTP implementation uvicorn has here)."""
    rt = Runtime(load_network(PAPER), playing=False, store=NetworkStore(tmp_path)).start()
    access = Access.for_host("127.0.0.1", max_body_bytes=LIMIT)
    port, server = _serve(create_app(rt, access=access), request.param)
    yield port, rt
    server.should_exit = True
    rt.stop()


def _big_body(rt) -> bytes:
    from finegrain.model import network_to_data

    return json.dumps({**network_to_data(rt.network()[0]), "description": "x" * BIG}).encode()


def _raw(port: int, head: str, body: bytes, chunked: bool = False, close: bool = False) -> bytes:
    """Send the request and its whole body, then read the answer: as urllib does (``close``: with
    ``Connection: close``, as urllib sends, after which the server closes once it has answered)."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(head.replace("\r\n\r\n", "\r\nConnection: close\r\n\r\n" if close else "\r\n\r\n")
                  .encode("latin-1"))
        if chunked:
            for k in range(0, len(body), 65536):
                part = body[k:k + 65536]
                s.sendall(f"{len(part):x}\r\n".encode() + part + b"\r\n")
            s.sendall(b"0\r\n\r\n")
        else:
            s.sendall(body)
        s.shutdown(socket.SHUT_WR)
        answer = b""
        while chunk := s.recv(65536):
            answer += chunk
    return answer


def test_a_7mb_put_gets_the_413_with_urllib_httpx_and_a_raw_socket(api):
    port, rt = api
    before = rt.network()
    body = _big_body(rt)
    url = f"http://127.0.0.1:{port}/api/network"
    req = urllib.request.Request(url, data=body, method="PUT", headers={"Content-Type": "application/json"})
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(req, timeout=30)
    assert err.value.code == 413 and b"over the limit of 1048576 bytes" in err.value.read()

    r = httpx.put(url, content=body, headers={"Content-Type": "application/json"}, timeout=30)
    assert r.status_code == 413
    r = httpx.put(url, content=iter([body[k:k + 65536] for k in range(0, len(body), 65536)]), timeout=30)
    assert r.status_code == 413  # streamed, no Content-Length

    head = (f"PUT /api/network HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n\r\n")
    for close in (False, True):
        assert _raw(port, head, body, close=close).startswith(b"HTTP/1.1 413 ")
    head = (f"PUT /api/network HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
            f"Transfer-Encoding: chunked\r\n\r\n")
    for close in (False, True):
        assert _raw(port, head, body, chunked=True, close=close).startswith(b"HTTP/1.1 413 ")
    assert rt.network() == before


def test_the_connection_stays_usable_after_a_413(api):
    port, _ = api
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as c:
        assert c.put("/api/network", content=b"x" * (2 * LIMIT)).status_code == 413
        assert c.get("/api/state").status_code == 200


def test_a_refused_host_with_a_big_body_gets_its_400(api):
    port, rt = api
    body = _big_body(rt)
    head = (f"PUT /api/network HTTP/1.1\r\nHost: evil.example.com\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n\r\n")
    for close in (False, True):
        assert _raw(port, head, body, close=close).startswith(b"HTTP/1.1 400 ")


def test_a_body_announced_over_the_drain_bound_is_answered_at_once(api):
    port, _ = api
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(f"PUT /api/network HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                  f"Content-Length: {DRAIN_BOUND + 1}\r\n\r\n".encode() + b"x" * 1000)
        assert s.recv(65536).startswith(b"HTTP/1.1 413 ")


@pytest.mark.parametrize("http", HTTP)
def test_the_gate_answers_a_big_post_with_405(http):
    ui = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    port, server = _serve(viser_gate(ui.get_port(), Access.for_host("127.0.0.1")), http)
    try:
        head = (f"POST / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Length: {BIG}\r\n\r\n")
        for close in (False, True):
            assert _raw(port, head, b"x" * BIG, close=close).startswith(b"HTTP/1.1 405 ")
    finally:
        server.should_exit = True
        ui.stop()


# --- the REST app through FastAPI's TestClient -----------------------------------------------------------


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
        r = c.post("/api/sim/pause", headers={"Origin": "http://[::1", "Authorization": "Bearer tok"})
        assert r.status_code == 403
        # Another site's cookie on this host (which http.cookies cannot parse) does not hide ours.
        r = c.post("/api/sim/pause", headers={"Cookie": 'x={"a":1}; finegrain_token=tok'})
        assert r.status_code == 200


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
