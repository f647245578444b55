"""What the servers let in: body size, Host header, Origin, and a token off loopback.

Pure ASGI middleware, so the checks run before FastAPI reads or parses a body
and apply the same way to the REST app and to the gate in front of viser.

- ``BodyLimit``: a body over ``max_bytes`` gets 413 before it is parsed (by
  ``Content-Length``, and by counting when the body is streamed).
- Every early answer (``refuse``) first reads and drops the rest of the body,
  up to ``DRAIN_BOUND``: closing on unread bytes makes the kernel reset the
  connection, and a client still sending would never see the answer.
- ``Guard``: the ``Host`` header must be one the server answers to (a DNS
  rebinding page gets 400); a request carrying an ``Origin`` that is not the
  server's own gets 403 (no CORS: a page on another origin cannot drive the
  API or open the UI's websocket); when a token is set (``--host`` is not
  loopback), mutating calls and the UI need it (``Authorization: Bearer``,
  ``?token=`` or the cookie set when the page was opened with it), compared in
  constant time; without it, 401.
"""

from __future__ import annotations

import hmac
import json
import secrets
import socket
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

LOOPBACK = ("127.0.0.1", "localhost", "::1")
MUTATING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
COOKIE = "finegrain_token"
DEFAULT_MAX_BODY = 5 * 1024 * 1024
# How much of a refused request's body is read and dropped before the answer: a client that sends
# the whole body before it reads (urllib) then gets the answer instead of a reset connection.
DRAIN_BOUND = 64 * 1024 * 1024


@dataclass(frozen=True)
class Access:
    """Who may reach the servers: the host names they answer to, and the token (None on loopback)."""

    hosts: frozenset[str]
    token: str | None = None
    max_body_bytes: int = DEFAULT_MAX_BODY

    @classmethod
    def for_host(cls, host: str, allowed_hosts: tuple[str, ...] = (), max_body_bytes: int = DEFAULT_MAX_BODY,
                 token: str | None = None) -> "Access":
        """Loopback needs no token; any other ``host`` gets a fresh one unless ``token`` is given."""
        names = set(LOOPBACK) | set(allowed_hosts)
        if host in ("0.0.0.0", "::"):
            names |= _own_names()
        else:
            names.add(host)
        needs_token = host not in LOOPBACK
        return cls(frozenset(names), (token or secrets.token_urlsafe(24)) if needs_token else None, max_body_bytes)

    def host_ok(self, host_header: str | None) -> bool:
        if not host_header:
            return False
        try:
            name = urlsplit(f"//{host_header}").hostname or ""
        except ValueError:  # e.g. "[abc": not a host at all
            return False
        return name in self.hosts

    def token_ok(self, presented: str | None) -> bool:
        if self.token is None:
            return True
        return presented is not None and hmac.compare_digest(presented.encode(), self.token.encode())


def _own_names() -> set[str]:
    names = {socket.gethostname()}
    try:
        names |= {str(info[4][0]) for info in socket.getaddrinfo(socket.gethostname(), None)}
    except OSError:
        pass
    return names


def _headers(scope) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}


def presented_token(scope, h: dict[str, str] | None = None) -> str | None:
    """The token a request carries: bearer header, ``?token=``, or the cookie (``h``: its headers, if read)."""
    h = _headers(scope) if h is None else h
    auth = h.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    if "token" in query:
        return query["token"][0]
    # By hand: http.cookies drops every cookie once it meets one it cannot parse (another site's, same host).
    for part in h.get("cookie", "").split(";"):
        name, _, value = part.strip().partition("=")
        if name == COOKIE:
            return value.strip().strip('"')
    return None


def same_origin(h: dict[str, str]) -> bool:
    """No ``Origin`` header (not a browser's cross-site request), or one naming this very host."""
    origin = h.get("origin")
    if origin is None:
        return True
    try:
        parts = urlsplit(origin)
    except ValueError:
        return False
    return parts.scheme in ("http", "https", "ws", "wss") and parts.netloc == h.get("host")


async def reply(send, status: int, message: str, path: str = "") -> None:
    body = json.dumps({"detail": [{"path": path, "message": message}]}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


async def discard_body(scope, receive, bound: int = DRAIN_BOUND, seen: int = 0) -> None:
    """Read and drop what is left of an HTTP request's body (``seen`` bytes of it already read), up to
    ``bound`` bytes in all. Not read: a body announced over ``bound``, or one the client holds back
    until it hears ``100 Continue`` (reading would ask it to send)."""
    h = _headers(scope)
    if "100-continue" in h.get("expect", "").lower():
        return
    length = h.get("content-length")
    if length is not None and (not length.isdigit() or int(length) > bound):
        return
    while seen <= bound:
        message = await receive()
        if message["type"] != "http.request":
            return  # the client left
        seen += len(message.get("body", b""))
        if not message.get("more_body", False):
            return


async def refuse(scope, receive, send, status: int, message: str, path: str = "", seen: int = 0) -> None:
    """Answer an HTTP request without handing it on: drop the rest of its body, then ``reply``."""
    await discard_body(scope, receive, seen=seen)
    await reply(send, status, message, path)


class BodyLimit:
    """413 for a request body over ``max_bytes``, before anything parses it.

    With a ``Content-Length`` the header decides (the server holds the body to it); a streamed body
    is read here up to the limit, then handed on whole."""

    def __init__(self, app, max_bytes: int):
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = _headers(scope).get("content-length")
        too_big = f"the request body is over the limit of {self.max_bytes} bytes"
        if length is not None:
            if not length.isdigit() or int(length) > self.max_bytes:
                return await refuse(scope, receive, send, 413, too_big, "body")
            return await self.app(scope, receive, send)
        chunks, seen = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client left
            chunk = message.get("body", b"")
            seen += len(chunk)
            if seen > self.max_bytes:
                if message.get("more_body", False):
                    await discard_body(scope, receive, seen=seen)
                return await reply(send, 413, too_big, "body")
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        whole = {"type": "http.request", "body": b"".join(chunks), "more_body": False}

        async def replay():
            nonlocal whole
            if whole is not None:
                message, whole = whole, None
                return message
            return await receive()

        await self.app(scope, replay, send)


class Guard:
    """Host header, Origin, and the token (for mutating calls, or for everything with ``all_methods``)."""

    def __init__(self, app, access: Access, all_methods: bool = False):
        self.app, self.access, self.all_methods = app, access, all_methods

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        problem = self.problem(scope)
        if problem is None:
            return await self.app(scope, receive, send)
        status, message = problem
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008, "reason": message})
            return
        await refuse(scope, receive, send, status, message, "headers")

    def problem(self, scope) -> tuple[int, str] | None:
        h = _headers(scope)
        if not self.access.host_ok(h.get("host")):
            return 400, f"Host {h.get('host')!r} is not one this server answers to"
        if not same_origin(h):
            return 403, f"cross-origin request from {h.get('origin')!r} refused"
        guarded = self.all_methods or scope["type"] == "websocket" or scope.get("method") in MUTATING
        if guarded and not self.access.token_ok(presented_token(scope, h)):
            return 401, "this server needs its token (printed at start-up): ?token=... or Authorization: Bearer"
        return None
