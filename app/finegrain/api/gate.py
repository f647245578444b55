"""The gate in front of viser: ``security.Guard``'s checks, then a proxy to viser on a private port.

viser 1.1 answers any ``Host`` header and accepts a websocket from any
``Origin``, and has no hook to refuse either. So viser listens on a free
loopback port only, and the port users open is this ASGI app: it checks the
Host header, the Origin and (off loopback) the token for the page and for the
websocket, then passes bytes through unchanged (HTTP GETs of viser's page
and assets, and the websocket both ways; the page itself is titled Finegrain). Opening
the page with ``?token=``
sets a same-site cookie, so the page's own assets and websocket carry it.
"""

from __future__ import annotations

import asyncio
import gzip

import httpx
import websockets

from .security import COOKIE, Access, Guard, presented_token, refuse, reply

VISER_TITLE, TITLE = b"<title>Viser</title>", b"<title>Finegrain</title>"  # the browser tab's name
_HOP = {"connection", "keep-alive", "transfer-encoding", "content-length", "upgrade", "host"}


class _Proxy:
    def __init__(self, upstream_port: int, access: Access):
        self.base = f"127.0.0.1:{upstream_port}"
        self.access = access
        self._page: tuple[bytes, bytes] | None = None  # viser's page as sent, and as we send it
        # No kept-alive connections to viser: an idle one would hold up viser's stop for its close timeout.
        self.client = httpx.AsyncClient(base_url=f"http://{self.base}", timeout=30.0,
                                        limits=httpx.Limits(max_keepalive_connections=0))

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            await self._http(scope, receive, send)
        elif scope["type"] == "websocket":
            await self._websocket(scope, receive, send)

    async def _http(self, scope, receive, send):
        if scope["method"] not in ("GET", "HEAD"):
            return await refuse(scope, receive, send, 405, f"{scope['method']} is not served here", "method")
        # The path exactly as the browser sent it (percent-escapes kept), and its query.
        raw = scope.get("raw_path") or scope["path"].encode("latin-1")
        url = httpx.URL(self.client.base_url, raw_path=raw + (b"?" + scope["query_string"] if scope["query_string"]
                                                              else b""))
        page = scope["path"] in ("/", "/index.html")
        headers = [(k, v) for k, v in scope["headers"] if k.decode("latin-1").lower() not in _HOP]
        try:  # the body as viser sent it (gzip stays gzip): raw bytes, not decoded
            r = await self.client.send(self.client.build_request(scope["method"], url, headers=headers), stream=True)
            body = b"".join([chunk async for chunk in r.aiter_raw()])
            await r.aclose()
        except httpx.HTTPError as exc:
            return await reply(send, 502, f"the UI server did not answer: {exc}")
        if page and r.status_code == 200:
            body = self._titled(body, r.headers.get("content-encoding", "identity"))
        out = [(k.encode("latin-1"), v.encode("latin-1")) for k, v in r.headers.multi_items()
               if k.lower() not in _HOP]
        if scope["method"] == "HEAD" or r.status_code in (204, 304) or r.status_code < 200:
            if "content-length" in r.headers:  # no body here: the length is the upstream's
                out.append((b"content-length", r.headers["content-length"].encode("latin-1")))
        else:
            out.append((b"content-length", str(len(body)).encode()))
        token = presented_token(scope)
        if self.access.token is not None and token is not None:
            out.append((b"set-cookie", f"{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict".encode()))
        await send({"type": "http.response.start", "status": r.status_code, "headers": out})
        await send({"type": "http.response.body", "body": body})

    def _titled(self, body: bytes, encoding: str) -> bytes:
        """viser's page with our title in the browser's tab (gzip stays gzip; computed once per page)."""
        if self._page is None or self._page[0] != body:
            plain = gzip.decompress(body) if encoding == "gzip" else body
            titled = plain.replace(VISER_TITLE, TITLE, 1)
            self._page = (body, gzip.compress(titled) if encoding == "gzip" else titled)
        return self._page[1]

    async def _websocket(self, scope, receive, send):
        await receive()  # websocket.connect
        wanted = [p for p in scope.get("subprotocols", []) if p.startswith("viser-v")]
        try:
            upstream = await websockets.connect(f"ws://{self.base}", subprotocols=wanted or None, max_size=None,
                                                compression=None, open_timeout=10)
        except (OSError, websockets.WebSocketException):
            await send({"type": "websocket.close", "code": 1011, "reason": "the UI server did not answer"})
            return
        await send({"type": "websocket.accept", "subprotocol": upstream.subprotocol})

        async def down():  # viser -> browser
            async for message in upstream:
                if isinstance(message, bytes):
                    await send({"type": "websocket.send", "bytes": message})
                else:
                    await send({"type": "websocket.send", "text": message})

        async def up():  # browser -> viser
            while True:
                message = await receive()
                if message["type"] == "websocket.disconnect":
                    return
                data = message.get("bytes")
                await upstream.send(data if data is not None else message.get("text", ""))

        tasks = [asyncio.ensure_future(down()), asyncio.ensure_future(up())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in tasks:
                t.cancel()
            await upstream.close()
            try:
                await send({"type": "websocket.close", "code": 1000})
            except Exception:  # the browser is already gone  # noqa: BLE001
                pass


def viser_gate(upstream_port: int, access: Access):
    """The ASGI app to serve on the UI's public port."""
    return Guard(_Proxy(upstream_port, access), access, all_methods=True)
