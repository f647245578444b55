"""``finegrain bench ui``: the cost of one frame of UI updates, and the frames a client gets.

For each network (``networks/paper.json``, and a generated network of 5,000
units and 20,000 links) a real runtime runs it in real time, a real viser
server draws it through the UI's own ``LiveView.draw`` at 20 frames a second,
and one websocket client speaking viser's protocol (as a browser does)
receives everything. Two cases a network:

- ``live``: the runtime's own snapshots (the paper network drives the vehicle;
  the generated one has no vehicle inputs, so it is measured only in the next case);
- ``all change``: every unit's activation and output replaced by fresh random
  values each frame (seeded): the most a frame can carry.

Reported: the server-side time of one frame (median, p95), the bytes the
client received per frame, and the frames per second it actually received
(a frame is counted when the activation circles' update arrives).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import io
import statistics
import threading
import time
from typing import Any

import numpy as np
import viser
import zstandard

from finegrain.bench import json_flag, report, seconds_flag
from finegrain.bench.clients import free_port, viser_browser, viser_messages
from finegrain.build.random_network import random_network
from finegrain.model import Network, load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime
from finegrain.ui.scene import LiveView

PAPER = default_network()
FRAME_NODE = "/network/positive"  # one update of its scales per frame drawn


def _frames_in(data: bytes, dctx: zstandard.ZstdDecompressor) -> int:
    """How many frames one websocket message of viser's carries."""
    return sum(1 for m in viser_messages(data, dctx)
               if m.get("name") == FRAME_NODE and m.get("type") == "SceneNodeUpdateMessage"
               and "batched_scales" in (m.get("updates") or {}))  # not its positions (sent when circles show or hide)


async def _receive(port: int, start: threading.Event, stop: threading.Event, out: dict) -> None:
    async with viser_browser(port) as ws:
        out["connected"] = True
        dctx = zstandard.ZstdDecompressor()
        while not stop.is_set():
            try:
                data = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError:
                continue
            if start.is_set():  # the scene's initial state came before: not a frame
                out["bytes"] += len(data)
                out["frames"] += _frames_in(data, dctx)


def measure(network: Network, case: str, seconds: float, fps: float = 20.0, seed: int = 0) -> dict[str, Any]:
    runtime = Runtime(network, seed=seed).start()
    port = free_port()
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: not this benchmark's output
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    view = LiveView(server, runtime, fps=fps)  # drawn below, by this benchmark's clock
    start, stop = threading.Event(), threading.Event()
    got: dict[str, Any] = {"bytes": 0, "frames": 0, "connected": False}
    client = threading.Thread(target=lambda: asyncio.run(_receive(port, start, stop, got)), daemon=True)
    client.start()
    rng = np.random.default_rng(seed)
    times: list[float] = []
    try:
        deadline = time.monotonic() + 10.0
        while not got["connected"] or not server.get_clients():
            if time.monotonic() > deadline:
                raise RuntimeError("the benchmark's websocket client did not connect")
            time.sleep(0.05)
        view.draw(runtime.snapshot())
        time.sleep(1.0)  # let the initial scene reach the client
        start.set()
        t_start = time.monotonic()
        next_frame = t_start
        while time.monotonic() - t_start < seconds:
            snap = runtime.snapshot()
            if case == "all change":
                n = len(snap.unit_ids)
                snap = dataclasses.replace(snap, activations=rng.uniform(-1, 1, n), outputs=rng.uniform(-1, 1, n))
            t0 = time.perf_counter()
            view.draw(snap)
            times.append(time.perf_counter() - t0)
            next_frame += 1.0 / fps
            time.sleep(max(0.0, next_frame - time.monotonic()))
        elapsed = time.monotonic() - t_start
        time.sleep(0.5)  # the last frames in flight
    finally:
        stop.set()
        client.join(5.0)
        with contextlib.redirect_stdout(io.StringIO()):  # viser's "Server stopped"
            server.stop()
        runtime.stop()
    ms = sorted(t * 1000 for t in times)
    return {
        "network": network.name or "", "units": len(network.units), "links": len(network.links), "case": case,
        "frames_drawn": len(times), "frame_ms_median": statistics.median(ms), "frame_ms_p95": ms[int(0.95 * len(ms))],
        "bytes_per_frame": got["bytes"] / max(1, len(times)), "frames_received": got["frames"],
        "fps_received": got["frames"] / elapsed, "fps_target": fps,
    }


def run(seconds: float = 10.0, units: int = 5000) -> list[dict[str, Any]]:
    paper = load_network(PAPER)
    big = random_network(units, 4 * units, seed=0)
    # The generated network has no vehicle inputs, so its live outputs never change: only the worst case.
    return [measure(paper, "live", seconds), measure(paper, "all change", seconds), measure(big, "all change", seconds)]


def format(rows: list[dict[str, Any]]) -> str:
    lines = [f"{'network':>22} {'units':>6} {'case':>10} {'frame ms (p95)':>15} {'KB/frame':>9} {'fps recv':>9}"]
    for r in rows:
        lines.append(f"{r['network'][:22]:>22} {r['units']:>6} {r['case']:>10} "
                     f"{r['frame_ms_median']:>7.2f} ({r['frame_ms_p95']:.2f}) {r['bytes_per_frame'] / 1024:>9.1f} "
                     f"{r['fps_received']:>9.1f}")
    lines.append("targets at 5,000 units: under 2 ms and 64 KB a frame; at least 20 frames a second received")
    return "\n".join(lines)


# --- finegrain bench ui ----------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    seconds_flag(parser, "each case runs (default 10; with --browser: each state, default 8)", None)
    parser.add_argument("--browser", action="store_true",
                        help="instead: the frames a second chromium renders (software WebGL, 1280x720), paused "
                             "and playing (finegrain/bench/ui_browser.py)")
    json_flag(parser)


def main(args: argparse.Namespace) -> int:
    if args.browser:
        from finegrain.bench import ui_browser

        return report(args, ui_browser.measure(seconds=8.0 if args.seconds is None else args.seconds),
                      ui_browser.format)
    return report(args, run(seconds=10.0 if args.seconds is None else args.seconds), format)
