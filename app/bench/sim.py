"""``python -m app bench sim``: headless speed of the paper network's episodes.

Runs ``networks/paper.json`` with fusion on the default difficulty and the
learning map (the default), one episode per seed, and reports simulated
seconds per wall-clock second (the target is at least 150), with the share of
time spent in the network, the VMT and the physics, and what the learning map
cost: recomputes of the gradient field per episode and milliseconds each.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from app.model import load_network
from app.resources import default_network
from app.sim.controller import network_episode
from app.sim.episode import EpisodeSettings

PAPER = default_network()


def run(seeds: list[int], network: Path = PAPER) -> dict[str, Any]:
    env, controller = network_episode(load_network(network), EpisodeSettings())
    world_time = {"vmt": 0.0, "drive": 0.0}
    rows: list[dict[str, Any]] = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        controller.reset()
        w = env.world
        assert w is not None  # set by reset
        vmt, drive = w.vmt, w.drive

        def timed(fn, key):
            def inner(*a, **k):
                t0 = time.perf_counter()
                try:
                    return fn(*a, **k)
                finally:
                    world_time[key] += time.perf_counter() - t0
            return inner

        # Wrap this episode's world (not the class) to time sensing and physics apart from the network.
        w.vmt, w.drive = timed(vmt, "vmt"), timed(drive, "drive")  # type: ignore[method-assign]  # on purpose
        t0 = time.perf_counter()
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(controller.act(obs))
            done = terminated or truncated
        wall = time.perf_counter() - t0
        m = env.metrics
        learned = env.planner_map
        rows.append({"seed": seed, "sim_s": m.time_s, "wall_s": wall, "speedup": m.time_s / wall, "end": m.end,
                     "recomputes": learned.recomputes if learned else 0,
                     "recompute_s": learned.recompute_s if learned else 0.0})
    sim = sum(r["sim_s"] for r in rows)
    wall = sum(r["wall_s"] for r in rows)
    recomputes = sum(r["recomputes"] for r in rows)
    recompute_s = sum(r["recompute_s"] for r in rows)
    return {"episodes": rows, "sim_s": sim, "wall_s": wall, "speedup": sim / wall,
            "recomputes": recomputes, "recompute_ms": 1000 * recompute_s / recomputes if recomputes else 0.0,
            "share_recompute": recompute_s / wall,
            "share_vmt": world_time["vmt"] / wall, "share_physics": world_time["drive"] / wall,
            "share_network_and_loop": 1 - (world_time["vmt"] + world_time["drive"]) / wall}


def format(result: dict[str, Any]) -> str:
    lines = [f"seed {r['seed']:>3}: {r['sim_s']:7.1f} s simulated in {r['wall_s']:6.2f} s wall = {r['speedup']:6.0f}x "
             f"({r['end']}, {r['recomputes']} map recomputes)" for r in result["episodes"]]
    shares = (f"time in VMT {result['share_vmt'] * 100:.0f}%, physics {result['share_physics'] * 100:.0f}%, "
              f"network and loop {result['share_network_and_loop'] * 100:.0f}%")
    lines.append(f"total: {result['sim_s']:.1f} s simulated in {result['wall_s']:.2f} s = {result['speedup']:.0f}x "
                 f"real time (target >= 150x); {shares}")
    lines.append(f"learning map: {result['recomputes']} recomputes of the gradient field, "
                 f"{result['recompute_ms']:.1f} ms each, {result['share_recompute'] * 100:.0f}% of the time")
    return "\n".join(lines)
