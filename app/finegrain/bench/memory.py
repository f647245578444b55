"""``finegrain bench memory``: what link edits through REST cost the server's memory, paused and playing.

A real runtime (``networks/paper.json``, seed 0, the default horizon of 10 simulated minutes) behind the REST app
on uvicorn on a free local port, as ``bench serve`` runs it. ``edits`` link-weight edits (``PATCH
/api/links/{source}/{target}``: one link's weight nudged and put back by turns, so every edit is a revision and
the vehicle drives as usual), once while paused and once while the episode plays in real time. Reported side by
side: the process's resident memory (RSS from ``/proc/self/statm``, after a garbage collection) before and after
each, with the revisions made and the ticks recorded; then time travel across the edits: rewinds (``POST
/api/sim/rewind``) to ticks among them, newest first, each rewound state (``GET /api/state``: the pose, every
unit's activation and output) checked against its recorded tick (``GET /api/recording/ticks/{tick}``, fetched
before the first rewind), bit for bit. Issue 23's target: 1,000 edits while playing grow RSS by under 20 MB.
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import uvicorn

from finegrain.api.app import create_app
from finegrain.bench import json_flag, report
from finegrain.bench.clients import free_port
from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime

EDITS = 1000
TARGET_MB = 20.0  # issue 23: the playing growth of 1,000 edits
REWINDS = 5  # ticks among the playing edits gone back to


def rss_bytes() -> int:
    """This process's resident memory now, after a garbage collection (Linux: /proc/self/statm)."""
    gc.collect()
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _link(network) -> tuple[str, str, float]:
    """A link to nudge: the first whose weight has room to move."""
    for link in network.links:
        if 0.05 < abs(link.weight) < 0.9:
            return link.source, link.target, float(link.weight)
    raise ValueError(f"network {network.name!r}: no link with a weight between 0.05 and 0.9 to edit")


def _edit(client: httpx.Client, link: tuple[str, str, float], edits: int) -> None:
    source, target, weight = link
    for k in range(edits):
        r = client.patch(f"/api/links/{source}/{target}", json={"weight": weight + (0.001 if k % 2 == 0 else 0.0)})
        if r.status_code != 200:
            raise RuntimeError(f"bench memory: edit {k} answered {r.status_code}: {r.text}")


def _phase(client: httpx.Client, runtime: Runtime, link: tuple[str, str, float], edits: int) -> dict[str, Any]:
    before, revision, tick = rss_bytes(), runtime.snapshot().revision, runtime.recording()["last_tick"]
    t0 = time.perf_counter()
    _edit(client, link, edits)
    seconds = time.perf_counter() - t0
    after = rss_bytes()
    return {"rss_before_mb": before / 2**20, "rss_after_mb": after / 2**20, "growth_mb": (after - before) / 2**20,
            "seconds": seconds, "revisions": runtime.snapshot().revision - revision,
            "first_tick": tick, "last_tick": runtime.recording()["last_tick"]}


def _same_state(state: dict[str, Any], recorded: dict[str, Any]) -> bool:
    v = state["vehicle"]
    if [v["x"], v["y"], v["heading_rad"]] != recorded["pose"] or state["units"].keys() != recorded["units"].keys():
        return False
    # The recording keeps float32 unit states: the live float64 ones, as float32, are they bit for bit.
    return all(float(np.float32(u[k])) == recorded["units"][uid][k]
               for uid, u in state["units"].items() for k in ("activation", "output"))


def _rewinds(client: httpx.Client, first: int, last: int, count: int) -> list[dict[str, Any]]:
    ticks = sorted({int(t) for t in np.linspace(first + 1, last, count)}, reverse=True)
    recorded = {t: client.get(f"/api/recording/ticks/{t}").json() for t in ticks}  # before any rewind drops them
    out = []
    for t in ticks:
        t0 = time.perf_counter()
        r = client.post("/api/sim/rewind", json={"tick": t})
        ms = (time.perf_counter() - t0) * 1000
        state = client.get("/api/state").json()
        out.append({"tick": t, "status": r.status_code, "ms": ms,
                    "exact": r.status_code == 200 and state["tick"] == t and _same_state(state, recorded[t])})
    return out


def run(edits: int = EDITS, network: Path | None = None, min_ticks: int = 20, timeout: float = 60.0) -> dict[str, Any]:
    """Measure (see the module's docstring); at least ``min_ticks`` ticks are recorded while playing."""
    if edits < 1:
        raise ValueError(f"bench memory: edits must be at least 1, got {edits}")
    net = load_network(network or default_network())
    link = _link(net)
    runtime = Runtime(net, seed=0, scenario="random", playing=False).start()
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(create_app(runtime), host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, name="bench-memory-rest", daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout
    try:
        while not server.started:
            if time.monotonic() > deadline:
                raise TimeoutError("bench memory: the REST app did not start")
            time.sleep(0.02)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as client:
            _edit(client, link, 10)  # warm: the first compiles and responses allocate what every later one reuses
            paused = _phase(client, runtime, link, edits)
            client.post("/api/sim/play")
            playing = _phase(client, runtime, link, edits)
            while runtime.recording()["last_tick"] - playing["first_tick"] < min_ticks:  # ticks to go back among
                if time.monotonic() > deadline + playing["seconds"] + paused["seconds"]:
                    raise TimeoutError(f"bench memory: fewer than {min_ticks} ticks recorded while playing")
                time.sleep(0.02)
            client.post("/api/sim/pause")
            info = runtime.recording()
            playing["last_tick"] = info["last_tick"]
            rewinds = _rewinds(client, playing["first_tick"], playing["last_tick"], REWINDS)
    finally:
        server.should_exit = True
        thread.join(5)
        runtime.stop()
    return {"edits": edits, "network": net.name, "paused": paused, "playing": playing,
            "recording_mb": info["bytes"] / 2**20, "target_mb": TARGET_MB, "rewinds": rewinds,
            "rewinds_exact": all(r["exact"] for r in rewinds)}


def format(r: dict[str, Any]) -> str:
    p, q = r["paused"], r["playing"]

    def line(name: str, x: dict[str, Any]) -> str:
        return (f"  {name:8} RSS {x['growth_mb']:+6.1f} MB ({x['rss_before_mb']:.0f} -> {x['rss_after_mb']:.0f} MB), "
                f"{x['revisions']} revisions in {x['seconds']:.1f} s")

    ms = statistics.median(w["ms"] for w in r["rewinds"])
    exact = sum(w["exact"] for w in r["rewinds"])
    return "\n".join([
        f"{r['edits']} link edits through REST (PATCH /api/links/...), network {r['network']!r}:",
        line("paused", p),
        line("playing", q) + f", ticks {q['first_tick']} to {q['last_tick']} recorded "
                             f"(the recording: {r['recording_mb']:.1f} MB)",
        f"  target: playing under {r['target_mb']:.0f} MB of growth: "
        + ("met" if q["growth_mb"] < r["target_mb"] else "NOT met"),
        f"  time travel across them: {exact} of {len(r['rewinds'])} rewinds bit for bit their recorded tick "
        f"(ticks {', '.join(str(w['tick']) for w in r['rewinds'])}; median {ms:.1f} ms)"])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--edits", type=int, default=EDITS, help=f"link edits per phase (default {EDITS})")
    json_flag(parser)


def main(args: argparse.Namespace) -> int:
    r = run(edits=args.edits)
    report(args, r, format)
    return 0 if r["rewinds_exact"] else 1
