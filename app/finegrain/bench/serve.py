"""``finegrain bench serve``: the control loop's rate while the REST API is under load.

A real runtime runs ``networks/paper.json`` in real time behind a real
uvicorn on a free local port; a client sends 50 requests a second for
``seconds`` seconds (nine of ten ``GET /api/state``, one in ten a unit edit:
add a unit, then remove it). Reported: control ticks run against the ticks
due, overruns per minute, and the median and 95th percentile latency of
``GET /api/state`` and of an edit.
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import uvicorn

from finegrain.api.app import create_app
from finegrain.bench import json_flag, report, seconds_flag
from finegrain.bench.clients import free_port
from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime

PAPER = default_network()


def _pct(values: list[float], q: float) -> float:
    return sorted(values)[min(len(values) - 1, int(q * len(values)))] if values else float("nan")


def run(seconds: float = 20.0, rate: float = 50.0, network: Path = PAPER) -> dict[str, Any]:
    runtime = Runtime(load_network(network), seed=0, scenario="random").start()
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(create_app(runtime), host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    state_ms, edit_ms, errors = [], [], 0
    base = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(base_url=base, timeout=10) as client:
            t_start = time.monotonic()
            ticks_start = runtime.ticks_run
            sent = 0
            while time.monotonic() - t_start < seconds:
                due = t_start + sent / rate
                time.sleep(max(0.0, due - time.monotonic()))
                t0 = time.perf_counter()
                if sent % 10 == 9:
                    a = client.post("/api/units", json={"id": f"bench.{sent}"})
                    b = client.delete(f"/api/units/bench.{sent}")
                    edit_ms.append((time.perf_counter() - t0) * 500)  # per request: two of them
                    errors += (a.status_code != 200) + (b.status_code != 200)
                else:
                    r = client.get("/api/state")
                    state_ms.append((time.perf_counter() - t0) * 1000)
                    errors += r.status_code != 200
                sent += 1
            elapsed = time.monotonic() - t_start
            ticks = runtime.ticks_run - ticks_start
    finally:
        server.should_exit = True
        thread.join(5)
        runtime.stop()
    due_ticks = elapsed / 0.05
    requests = sent + len(edit_ms)
    return {"seconds": round(elapsed, 2), "requests": requests, "requests_per_s": round(requests / elapsed, 1),
            "errors": errors, "ticks_run": ticks, "ticks_due": round(due_ticks),
            "tick_rate_share": round(ticks / due_ticks, 4),
            "overruns_per_minute": round(runtime.overruns / elapsed * 60, 2),
            "state_ms_median": round(statistics.median(state_ms), 3), "state_ms_p95": round(_pct(state_ms, 0.95), 3),
            "edit_ms_median": round(statistics.median(edit_ms), 3), "edit_ms_p95": round(_pct(edit_ms, 0.95), 3)}


def format(r: dict[str, Any]) -> str:
    return (f"{r['requests']} requests in {r['seconds']} s ({r['requests_per_s']}/s, {r['errors']} errors); "
            f"control loop ran {r['ticks_run']} of {r['ticks_due']} ticks due ({r['tick_rate_share'] * 100:.1f} %), "
            f"{r['overruns_per_minute']} overruns/min; GET /api/state median {r['state_ms_median']} ms "
            f"(p95 {r['state_ms_p95']}), unit edit median {r['edit_ms_median']} ms (p95 {r['edit_ms_p95']})")


# --- finegrain bench serve -------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    seconds_flag(parser, "to load the API", 20.0)
    json_flag(parser)


def main(args: argparse.Namespace) -> int:
    return report(args, run(seconds=args.seconds), format)
