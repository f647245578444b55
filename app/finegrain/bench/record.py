"""``finegrain bench record``: what recording every tick costs, and how fast going back and scrubbing are.

For each network a real runtime (its thread not started: commands run here, as
tests do) plays a seeded episode of the default scenario, recording:

- ``paper``: ``networks/paper.json`` (168 units);
- ``random 5000``: a generated network of 5,000 units and 20,000 links
  (``finegrain/build/random_network.py``); it has no vehicle inputs, so the vehicle
  waits and the network settles in 0 steps: a tick is little more than physics;
- ``paper fan 455``: the paper's network with 455 headings (5,008 units),
  drivable, so its 5,000 units step every tick.

Reported: bytes per recorded tick and per simulated minute; the recorder's share
of a tick measured side by side (the same seeded episode played with the
recorder on and off in one process, 50 ticks of each in turn, three times) and
its own time per tick
(its keyframes included) against the rest of the tick; going back to a
tick (``Runtime.rewind``: a keyframe restored and up to 9 ticks replayed; random ticks and those furthest
from a keyframe), serving
one recorded tick (``GET /api/recording/ticks/{tick}``, through the ASGI app) and
its network steps (re-derived, and again from the cache), and one scrubbed frame
(``recorded_snapshot`` and ``LiveView.draw`` on a real viser server).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.bench import json_flag, report
from finegrain.bench.clients import free_port
from finegrain.build.paper import paper
from finegrain.build.random_network import random_network
from finegrain.model import Network, load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime
from finegrain.ui.scene import LiveView

TICKS = 1200  # one simulated minute at 20 Hz


def _timed(fn: Callable, into: list[float]) -> Callable:
    def inner(*a, **k):
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            into.append(time.perf_counter() - t0)
    return inner


def _ms(samples: list[float]) -> dict[str, float]:
    s = sorted(samples)
    return {"median_ms": statistics.median(s) * 1e3, "max_ms": s[-1] * 1e3}


def _off(*args: Any, **kwargs: Any) -> None:
    return None


def side_by_side(network: Network, ticks: int, seed: int, rounds: int = 3, chunk: int = 50) -> dict[str, float]:
    """The same episode played with the recorder on and off (its two hooks replaced by nothing) in one process,
    interleaved ``chunk`` ticks at a time so that both see the same load (the same ticks: the same seed);
    ``rounds`` episodes each. The median wall time per tick of each, and the recorder's share of a tick: the
    median over all chunks of on / off - 1."""
    per: dict[str, list[float]] = {"on": [], "off": []}
    ratios = []
    for _ in range(rounds):
        runs = {mode: Runtime(network, seed=seed, playing=False) for mode in ("off", "on")}
        runs["off"].recorder.before_tick = runs["off"].recorder.after_tick = _off  # type: ignore[method-assign]
        spent = {"on": 0.0, "off": 0.0}
        for _ in range(0, ticks, chunk):
            if runs["on"].snapshot().metrics.get("end", "running") != "running":
                break  # the episode is over (the goal): no more ticks to compare
            took = {}
            for mode, rt in runs.items():
                t0 = time.perf_counter()
                rt.single_step(chunk)
                took[mode] = time.perf_counter() - t0
                spent[mode] += took[mode]
            ratios.append(took["on"] / took["off"])
        for mode, rt in runs.items():
            per[mode].append(spent[mode] / max(1, rt.snapshot().tick))
    return {"tick_on_ms": statistics.median(per["on"]) * 1e3, "tick_off_ms": statistics.median(per["off"]) * 1e3,
            "share_side_by_side": statistics.median(ratios) - 1.0}


def measure(name: str, network: Network, ticks: int = TICKS, seed: int = 0, trials: int = 10) -> dict[str, Any]:
    pair = side_by_side(network, ticks, seed)
    rt = Runtime(network, seed=seed, playing=False)
    rec = rt.recorder
    spent: list[float] = []
    rec.before_tick = _timed(rec.before_tick, spent)  # type: ignore[method-assign]  # on purpose
    rec.after_tick = _timed(rec.after_tick, spent)  # type: ignore[method-assign]  # on purpose
    start_bytes = rt.recording()["bytes"]
    t0 = time.perf_counter()
    rt.single_step(ticks)
    wall = time.perf_counter() - t0
    info = rt.recording()
    ticks = info["last_tick"]  # fewer when the episode ended (the goal)
    per_tick_bytes = (info["bytes"] - start_bytes) / ticks
    recording_s = sum(spent)
    tick_s = (wall - recording_s) / ticks
    rng = np.random.default_rng(seed)
    back: list[float] = []
    kf = {k.tick for k in rec.recording.keyframes} if rec.recording else set()
    # Random ticks, and the ones furthest from their keyframe (the most ticks to replay): the worst case.
    far = [k - 1 for k in sorted(kf) if ticks // 2 < k <= ticks][-max(1, trials // 2):] or [ticks - 1]
    for target in [int(t) for t in rng.integers(ticks // 2, ticks, trials)] + far:
        t0 = time.perf_counter()
        rt.rewind(target)
        back.append(time.perf_counter() - t0)
        rt.single_step(ticks - target)  # the recording is whole again for the next trial
    client = TestClient(create_app(rt), base_url="http://127.0.0.1")
    served: list[float] = []
    steps_first: list[float] = []
    steps_cached: list[float] = []
    for _ in range(trials):
        t = int(rng.integers(1, ticks))
        t0 = time.perf_counter()
        assert client.get(f"/api/recording/ticks/{t}").status_code == 200
        served.append(time.perf_counter() - t0)
        for into in (steps_first, steps_cached):
            t0 = time.perf_counter()
            assert client.get(f"/api/recording/ticks/{t}/steps").status_code == 200
            into.append(time.perf_counter() - t0)
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: not this benchmark's output
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = LiveView(server, rt)
        view.draw(rt.snapshot())  # the scene is built once; frames then update it
        frames, step_frames = [], []
        for _ in range(trials * 3):
            t = int(rng.integers(1, ticks))
            t0 = time.perf_counter()
            view.draw(rt.recorded_snapshot(t))
            frames.append(time.perf_counter() - t0)
            last_step = len(rec.steps(t)) - 1  # derived before: stepping through a tick draws from the cache
            t0 = time.perf_counter()
            view.draw(rt.recorded_snapshot(t, step=min(1, last_step)))
            step_frames.append(time.perf_counter() - t0)
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    assert rec.recording is not None  # recorded since the runtime began
    return {"network": name, "units": len(network.units), "ticks": ticks, **pair,
            "keyframe_every": rec.interval(len(network.units)),
            "bytes_per_tick": per_tick_bytes, "mb_per_minute": per_tick_bytes * 60 / info["dt"] / 1e6,
            "tick_ms": tick_s * 1e3, "recording_ms_per_tick": recording_s / ticks * 1e3,
            "recording_share": recording_s / ticks / tick_s, "keyframes": len(rec.recording.keyframes),
            "rewind": _ms(back), "serve_tick": _ms(served), "serve_steps_first": _ms(steps_first),
            "serve_steps_cached": _ms(steps_cached), "scrubbed_frame": _ms(frames),
            "scrubbed_step_frame": _ms(step_frames)}


def run(ticks: int = TICKS, seed: int = 0) -> dict[str, Any]:
    cases = (("paper", load_network(default_network())), ("random 5000", random_network(5000, 20000, seed=seed)),
             ("paper fan 455", paper(k=455)))
    return {"rows": [measure(name, net, ticks, seed) for name, net in cases]}


def _times_of(row: dict[str, Any]) -> Callable[[str], str]:
    return lambda key: f"{row[key]['median_ms']:.2f} ms [{row[key]['max_ms']:.2f}]"


def format(result: dict[str, Any]) -> str:
    lines = ["recording every tick (medians; max in brackets)"]
    for r in result["rows"]:
        ms = _times_of(r)
        lines += [
            f"{r['network']} ({r['units']} units, {r['ticks']} ticks):",
            f"  {r['bytes_per_tick'] / 1e3:.1f} KB per tick, {r['mb_per_minute']:.1f} MB per simulated minute",
            f"  recorder on vs off, same seed, interleaved (median of 3): {r['tick_on_ms']:.3f} vs "
            f"{r['tick_off_ms']:.3f} ms a tick = {r['share_side_by_side'] * 100:+.1f}% (target < 10%)",
            f"  recorder's own time {r['recording_ms_per_tick']:.3f} ms per tick = {r['recording_share'] * 100:.1f}%"
            f" of the tick's other {r['tick_ms']:.3f} ms (keyframes every {r['keyframe_every']} ticks: "
            f"{r['keyframes']} kept; a tick's period is 50 ms)",
            f"  rewind median {r['rewind']['median_ms']:.1f} ms, worst {r['rewind']['max_ms']:.1f} ms "
            f"(target < 50 ms for the paper network; random ticks and those furthest from a keyframe)",
            f"  serve a tick {ms('serve_tick')}; its steps {ms('serve_steps_first')} re-derived, "
            f"{ms('serve_steps_cached')} cached",
            f"  scrubbed frame {ms('scrubbed_frame')}; a network step's frame {ms('scrubbed_step_frame')}",
        ]
    return "\n".join(lines)


# --- finegrain bench record ------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    json_flag(parser)


def main(args: argparse.Namespace) -> int:
    return report(args, run(), format)
