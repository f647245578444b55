"""``finegrain bench soak``: the live server under random valid and invalid use, for a while.

One process runs what ``serve`` runs (``LiveServer``: the runtime on
``networks/paper.json`` in real time, viser and the UI, the gate, the REST
API on free local ports, saves to a temporary folder). Meanwhile, from a
seeded generator:

- HTTP clients make random calls: valid edits (add, change, link, delete a
  unit), invalid ones (a weight out of range, NaN, a number as a string, an
  unknown unit, a newer version, a body over the limit, a foreign Host or
  Origin), undo, redo, import, export, save, reset, play, behavior switches;
- UI clients open the UI's websocket through the gate (as a browser does),
  read the stream for a moment, and leave, half of them by dropping the
  connection mid-stream.

At the end it checks and reports: no 5xx, the control loop alive and never
stalled (the age of the newest snapshot while playing), the revision equal to
the changes the server accepted, the final export valid, no UI client or
per-client state left, the scene's node count as at the start, threads and
RSS at start and end.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import shutil
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
import websockets

from finegrain.bench import json_flag, report, seconds_flag
from finegrain.bench.clients import free_port, viser_browser
from finegrain.model import load_network, validate_network
from finegrain.resources import default_network
from finegrain.ui.viser_adapter import scene_nodes

PAPER = default_network()
CHANGES = {"add_unit", "patch_unit", "add_link", "delete_unit", "undo", "redo", "import", "toggle"}


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class _Tally:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.by_kind: Counter = Counter()
        self.statuses: Counter = Counter()
        self.accepted_changes = 0
        self.server_errors: list[str] = []
        self.requests = 0

    def record(self, op: str, r: httpx.Response) -> None:
        with self.lock:
            self.requests += 1
            self.statuses[r.status_code] += 1
            self.by_kind[f"{op} {r.status_code}"] += 1
            if r.status_code >= 500:
                self.server_errors.append(f"{op}: {r.status_code} {r.text[:200]}")
            if op in CHANGES and r.status_code == 200:
                self.accepted_changes += 1


def _http_client(base: str, seed: int, stop: threading.Event, tally: _Tally, behaviors: list[str],
                 max_body: int) -> None:
    rng = random.Random(seed)
    mine: list[str] = []
    n = 0
    with httpx.Client(base_url=base, timeout=30) as c:
        while not stop.is_set():
            n += 1
            op = rng.choices(
                ["add_unit", "patch_unit", "add_link", "delete_unit", "undo", "redo", "import", "export", "toggle",
                 "state", "reset", "save", "invalid"],
                weights=[10, 6, 6, 5, 4, 3, 2, 4, 3, 12, 1, 1, 12])[0]
            if op in ("add_unit", "delete_unit"):
                # Every soak unit in the network now (undo and redo bring back others' units too); at most 12,
                # so that the network's size, and with it memory, stays bounded.
                listed = c.get("/api/network")
                tally.record("export", listed)
                mine = [u["id"] for u in listed.json()["units"] if u["id"].startswith("soak.")]
                if len(mine) >= 12:
                    op = "delete_unit"
            if op == "add_unit":
                uid = f"soak.{seed}.{n}"
                r = c.post("/api/units", json={"id": uid, "position": [rng.uniform(-8, 8), rng.uniform(20, 24)]})
                if r.status_code == 200:
                    mine.append(uid)
            elif op == "patch_unit" and mine:
                r = c.patch(f"/api/units/{rng.choice(mine)}",
                            json={"output": {"fn": "tanh", "gain": rng.uniform(0.5, 3)}})
            elif op == "add_link" and mine:
                r = c.post("/api/links", json={"source": "speed", "target": rng.choice(mine),
                                               "weight": round(rng.uniform(-1, 1), 3)})
            elif op == "delete_unit" and mine:
                r = c.delete(f"/api/units/{mine.pop(rng.randrange(len(mine)))}")
            elif op in ("undo", "redo"):
                r = c.post(f"/api/{op}")  # 404 when there is nothing to undo or redo
            elif op == "import":
                exported = c.get("/api/network")
                tally.record("export", exported)
                r = c.put("/api/network", content=exported.content, headers={"Content-Type": "application/json"})
            elif op == "export":
                r = c.get("/api/network")
                validate_network(r.json())
            elif op == "toggle":
                r = c.patch(f"/api/behaviors/{rng.choice(behaviors)}", json={"enabled": rng.random() < 0.7})
            elif op == "reset":
                r = c.post("/api/sim/reset", json={"seed": rng.randrange(1000)})
                tally.record(op, r)
                r, op = c.post("/api/sim/play"), "play"
            elif op == "save":
                r = c.post("/api/network/save", json={"path": f"soak-{seed}.json", "overwrite": True})
            elif op == "invalid":
                op, r = _invalid(c, rng, max_body)
            else:
                op, r = "state", c.get("/api/state")
            tally.record(op, r)


def _invalid(c: httpx.Client, rng: random.Random, max_body: int) -> tuple[str, httpx.Response]:
    kind = rng.choice(["weight", "nan", "string_number", "unknown_unit", "newer_version", "oversize", "foreign_host",
                       "cross_origin", "unknown_key", "bad_save_path"])
    if kind == "weight":
        return kind, c.post("/api/links", json={"source": "speed", "target": "speed", "weight": 3})
    if kind == "nan":
        return kind, c.put("/api/network", content=b'{"format": "finegrain.network", "version": 1, "units": '
                                                    b'[{"id": "x", "position": [NaN, 1]}], "links": []}',
                           headers={"Content-Type": "application/json"})
    if kind == "string_number":
        return kind, c.post("/api/links", json={"source": "speed", "target": "speed", "weight": "0.5"})
    if kind == "unknown_unit":
        return kind, c.patch("/api/units/no.such.unit", json={"output": {"fn": "identity"}})
    if kind == "newer_version":
        return kind, c.put("/api/network", json={"format": "finegrain.network", "version": 7, "units": [], "links": []})
    if kind == "oversize":
        return kind, c.put("/api/network", content=b" " * (max_body + 1), headers={"Content-Type": "application/json"})
    if kind == "foreign_host":
        return kind, c.get("/api/state", headers={"Host": "evil.example.com"})
    if kind == "cross_origin":
        return kind, c.post("/api/sim/pause", headers={"Origin": "http://evil.example.com"})
    if kind == "unknown_key":
        return kind, c.post("/api/units", json={"id": "x.y", "colour": "red"})
    return kind, c.post("/api/network/save", json={"path": "../../escape.json"})


async def _ui_clients(port: int, seed: int, stop: threading.Event, out: Counter) -> None:
    rng = random.Random(seed)
    origin = f"http://127.0.0.1:{port}"
    while not stop.is_set():
        try:
            async with viser_browser(port, origin=origin) as ws:
                out["ui_connects"] += 1
                until = time.monotonic() + rng.uniform(0.2, 1.5)
                while time.monotonic() < until:
                    out["ui_bytes"] += len(await asyncio.wait_for(ws.recv(), 5.0))
                if rng.random() < 0.5:
                    ws.transport.abort()  # gone mid-stream, no closing handshake
                    out["ui_dropped"] += 1
        except (OSError, asyncio.TimeoutError, websockets.WebSocketException) as exc:
            out[f"ui_error {type(exc).__name__}"] += 1


def run(seconds: float = 120.0, http_clients: int = 3, seed: int = 0, max_body: int = 256 * 1024) -> dict[str, Any]:
    from finegrain.api.security import Access
    from finegrain.server import LiveServer

    folder = tempfile.mkdtemp(prefix="finegrain-soak-")
    api_port, ui_port = free_port(), free_port()
    access = Access(frozenset({"127.0.0.1", "localhost"}), max_body_bytes=max_body)
    live = LiveServer(load_network(PAPER), seed=seed, port=api_port, viser_port=ui_port, networks_dir=folder,
                      access=access).start()
    rest = threading.Thread(target=live.rest.run, name="soak-rest", daemon=True)
    rest.start()
    while not (live.rest.started and live.gate.started):
        time.sleep(0.05)
    runtime = live.runtime
    behaviors = [b.id for b in runtime.snapshot().network.behaviors]
    time.sleep(2.0)  # the UI drew its first frames
    start = {"rss_mb": rss_mb(), "threads": threading.active_count(),
             "scene_nodes": len(scene_nodes(live.viser)), "ticks": runtime.ticks_run}
    nodes_before = set(scene_nodes(live.viser))
    tally, ui = _Tally(), Counter[str]()
    stop = threading.Event()
    stalls = {"max_snapshot_age_s": 0.0}
    rss_timeline: list[tuple[float, float]] = []

    def watch() -> None:  # the loop never stops: while playing, the newest snapshot stays fresh
        k = 0
        while not stop.wait(0.05):
            k += 1
            if k % 100 == 0:  # RSS every 5 s
                rss_timeline.append((round(time.monotonic() - t0, 1), round(rss_mb(), 1)))
            s = runtime.snapshot()
            if s.playing:
                stalls["max_snapshot_age_s"] = max(stalls["max_snapshot_age_s"], time.time() - s.wall_time)

    workers = [threading.Thread(target=_http_client, args=(f"http://127.0.0.1:{api_port}", seed * 100 + k, stop,
                                                           tally, behaviors, max_body), daemon=True)
               for k in range(http_clients)]
    workers.append(threading.Thread(target=lambda: asyncio.run(_ui_clients(ui_port, seed, stop, ui)), daemon=True))
    workers.append(threading.Thread(target=watch, daemon=True))
    t0 = time.monotonic()
    for w in workers:
        w.start()
    time.sleep(seconds)
    stop.set()
    for w in workers:
        w.join(30)
    elapsed = time.monotonic() - t0
    time.sleep(2.0)  # disconnects handled, idle pool threads settle
    snap = runtime.snapshot()
    final = httpx.get(f"http://127.0.0.1:{api_port}/api/network", timeout=30).json()
    validate_network(final)
    end = {"rss_mb": rss_mb(), "threads": threading.active_count(),
           "scene_nodes": len(scene_nodes(live.viser)), "ticks": runtime.ticks_run}
    nodes_after = set(scene_nodes(live.viser))
    result = {
        "seconds": round(elapsed, 1), "requests": tally.requests, "statuses": dict(sorted(tally.statuses.items())),
        "by_kind": dict(sorted(tally.by_kind.items())), "server_errors": tally.server_errors[:10],
        "accepted_changes": tally.accepted_changes, "revision": snap.revision,
        "runtime_alive": runtime.alive, "ticks_run": end["ticks"] - start["ticks"], "overruns": snap.overruns,
        "faults": snap.faults, "max_snapshot_age_s": round(stalls["max_snapshot_age_s"], 3),
        "ui_connects": ui["ui_connects"], "ui_dropped": ui["ui_dropped"], "ui_mb": round(ui["ui_bytes"] / 2**20, 1),
        "ui_errors": {k: v for k, v in ui.items() if k.startswith("ui_error")},
        "ui_clients_left": len(live.viser.get_clients()), "ui_client_state_left": live.view.client_state_count(),
        "scene_nodes": [start["scene_nodes"], end["scene_nodes"]],
        "scene_nodes_added": sorted(nodes_after - nodes_before),
        "scene_nodes_removed": sorted(nodes_before - nodes_after),
        "threads": [start["threads"], end["threads"]],
        "rss_mb": [round(start["rss_mb"], 1), round(end["rss_mb"], 1)], "rss_timeline": rss_timeline,
        "final_units": len(final["units"]),
    }
    live.rest.should_exit = True
    rest.join(15)
    shutil.rmtree(folder, ignore_errors=True)  # the saves made by the soak's clients
    return result


def format(r: dict[str, Any]) -> str:
    errors = {k: v for k, v in r["by_kind"].items() if not k.endswith(" 200")}
    return "\n".join([
        f"{r['seconds']} s: {r['requests']} requests, statuses {r['statuses']}",
        f"refused by kind: {json.dumps(errors)}",
        f"changes accepted {r['accepted_changes']}, revision {r['revision']}; 5xx: {len(r['server_errors'])}",
        f"control loop: alive {r['runtime_alive']}, {r['ticks_run']} ticks, {r['overruns']} overruns, "
        f"{r['faults']} faults, newest snapshot at most {r['max_snapshot_age_s']} s old while playing",
        f"UI: {r['ui_connects']} websocket clients ({r['ui_dropped']} dropped mid-stream), {r['ui_mb']} MB received, "
        f"errors {r['ui_errors']}; left behind: {r['ui_clients_left']} clients, {r['ui_client_state_left']} "
        f"per-client states",
        f"scene nodes {r['scene_nodes'][0]} -> {r['scene_nodes'][1]} (came {r['scene_nodes_added'] or 'none'}, went "
        f"{r['scene_nodes_removed'] or 'none'}), threads {r['threads'][0]} -> "
        f"{r['threads'][1]}, RSS {r['rss_mb'][0]} -> {r['rss_mb'][1]} MB",
        "RSS over time (s, MB): " + ", ".join(f"{t:g}: {m:g}" for t, m in r["rss_timeline"]),
    ])


# --- finegrain bench soak --------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    seconds_flag(parser, "the clients use the server", 120.0)
    json_flag(parser)


def main(args: argparse.Namespace) -> int:
    return report(args, run(seconds=args.seconds), format)
