"""What the benchmarks (and tests) use to reach a server as its users do: a free local port, and a
websocket that speaks viser's protocol as a browser does."""

from __future__ import annotations

import contextlib
import socket

import msgspec
import viser
import websockets
import zstandard
from websockets.typing import Origin, Subprotocol

from finegrain.ui.camera import top_view

# viser counts a client as connected (and runs the UI's per-browser setup) after its first camera message:
# a camera from above the usual field (its exact place does not matter to what the server sends).
_VIEW = top_view((0.0, 0.0, 250.0, 100.0))
CAMERA = msgspec.msgpack.encode({
    "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": _VIEW.position, "fov": _VIEW.fov,
    "near": 0.01, "far": 1000.0, "image_height": 800, "image_width": 1400, "look_at": _VIEW.look_at,
    "up_direction": _VIEW.up_direction})


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.asynccontextmanager
async def viser_browser(port: int, origin: str | None = None, cookie: str | None = None, camera: bool = True):
    """A websocket to the viser page at ``port`` with viser's subprotocol (and, with ``camera``, its first
    camera message sent), as the page's own script opens it."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", origin=None if origin is None else Origin(origin),
                                  max_size=None,
                                  additional_headers={"Cookie": cookie} if cookie else {},
                                  subprotocols=[Subprotocol(f"viser-v{viser.__version__}")]) as ws:
        if camera:
            await ws.send(CAMERA)
        yield ws


def viser_messages(data: bytes, dctx: zstandard.ZstdDecompressor) -> list[dict]:
    """The messages one websocket message of viser's carries (its header: sizes, then zstd msgpack)."""
    inner, comp = int.from_bytes(data[:8], "little"), int.from_bytes(data[8:16], "little")
    return msgspec.msgpack.decode(dctx.decompress(data[16:16 + comp], max_output_size=inner))["messages"]
