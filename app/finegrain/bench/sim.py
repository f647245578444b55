"""``finegrain bench sim``: headless speed of the paper network's episodes.

Runs ``networks/paper.json`` with fusion on the default difficulty, one
episode per seed, with the static planner map and with the learning map (the
default), each on the compiled engine and on the numpy engine, and reports
simulated seconds per wall-clock second (the median of ``repeat`` passes over
the seeds; the targets: at least 500x with the static map and 300x with the
learning map, issue 13, and at least 150x with the learning map, issue 17),
also per CPU second of this process (what one core gives when others share
the machine) and with the episodes' resets counted. A last pass of each
configuration, timed piece by piece, gives where the time goes: the VMT, the
physics (pymunk steps), the planner (the learning map's observations and
recomputes, and the gradient field's inputs), the network (setting inputs and
settling the engine) and the rest of the loop (the env's and the
controller's own work). The speeds come from passes without that timing.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from finegrain.bench import json_flag, report
from finegrain.cli import UsageError, engine_flag, parse_seeds, use_engine
from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.sim.controller import network_episode
from finegrain.sim.episode import EpisodeSettings

PAPER = default_network()
MAPS = ("static", "learn")
BACKENDS = ("compiled", "numpy")
TARGETS = {"static": 500.0, "learn": 300.0}  # issue 13, x real time
ONE_ENGINE = {"static": 1000.0, "learn": 800.0}  # issue 24, compiled
LEARN_FLOOR = 150.0  # issue 17: the learning map
SHARES = ("vmt", "physics", "planner", "network")


def run(seeds: list[int], network: Path = PAPER, backends: tuple[str, ...] = BACKENDS,
        repeat: int = 3) -> dict[str, Any]:
    """Every (map, backend) over ``seeds``: ``repeat`` plain passes for the speed, one timed piece by piece."""
    net = load_network(network)
    rows = [_measure(net, map_, backend, seeds, repeat) for map_ in MAPS for backend in backends]
    return {"network": str(network), "units": len(net.units), "seeds": seeds, "repeat": repeat,
            "load_average": os.getloadavg()[0], "rows": rows,
            "targets": {"static": TARGETS["static"], "learn": TARGETS["learn"], "learn_floor": LEARN_FLOOR,
                        "compiled_static": ONE_ENGINE["static"], "compiled_learn": ONE_ENGINE["learn"]}}


def _measure(net, map_: str, backend: str, seeds: list[int], repeat: int) -> dict[str, Any]:
    env, controller = network_episode(net, EpisodeSettings(map=map_), engine_backend=backend)

    def episode(seed: int) -> dict[str, Any]:
        t0, c0 = time.perf_counter(), time.process_time()
        obs, _ = env.reset(seed=seed)
        controller.reset()
        t1, c1 = time.perf_counter(), time.process_time()
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(controller.act(obs))
            done = terminated or truncated
        t2, c2 = time.perf_counter(), time.process_time()
        m, learned = env.metrics, env.planner_map
        return {"seed": seed, "sim_s": m.time_s, "ticks": env.tick, "reset_s": t1 - t0, "wall_s": t2 - t1,
                "cpu_s": c2 - c1, "reset_cpu_s": c1 - c0, "end": m.end,
                "recomputes": learned.recomputes if learned else 0,
                "recompute_s": learned.recompute_s if learned else 0.0}

    episode(seeds[0])  # warm: the kernels loaded, the caches filled
    passes = [[episode(s) for s in seeds] for _ in range(max(1, repeat))]
    totals = [{k: sum(e[k] for e in p) for k in ("sim_s", "ticks", "reset_s", "wall_s", "cpu_s", "reset_cpu_s")}
              for p in passes]
    sim = totals[0]["sim_s"]
    timed = _pass_by_piece(env, controller, episode, seeds)
    return {
        "map": map_, "backend": controller.engine.backend, "episodes": passes[-1], "sim_s": sim,
        "speedup": statistics.median(sim / t["wall_s"] for t in totals),
        "speedup_cpu": statistics.median(sim / t["cpu_s"] for t in totals),
        "speedup_with_reset": statistics.median(sim / (t["wall_s"] + t["reset_s"]) for t in totals),
        "tick_us": statistics.median(1e6 * t["wall_s"] / t["ticks"] for t in totals),
        "reset_ms": statistics.median(1e3 * t["reset_s"] / len(seeds) for t in totals),
        "recomputes": sum(e["recomputes"] for e in passes[-1]),
        "recompute_ms": _per(sum(e["recompute_s"] for e in passes[-1]), sum(e["recomputes"] for e in passes[-1])),
        **timed,
    }


def _per(total_s: float, count: int) -> float:
    return 1000 * total_s / count if count else 0.0


# The env's planner steps, timed by name as profile points (wrapped on one env, then removed).
_PLANNER_POINTS = ("_learn", "_gradient_inputs", "_measure_progress")


def _pass_by_piece(env, controller, episode: Callable[[int], dict], seeds: list[int]) -> dict[str, float]:
    """One more pass with the pieces of the loop timed: each one's share of the loop's wall time."""
    spent = dict.fromkeys(SHARES, 0.0)

    def timed(obj, name: str, key: str) -> None:
        fn = getattr(obj, name)

        def inner(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t0
        setattr(obj, name, inner)  # on this object only, not its class

    # The env lives across episodes; its world and the controller's engine are new at every reset.
    for name in _PLANNER_POINTS:
        timed(env, name, "planner")
    reset = env.reset

    def reset_and_time(*a, **k):
        out = reset(*a, **k)
        timed(env.world, "vmt", "vmt")
        timed(env.world, "drive", "physics")
        return out
    env.reset = reset_and_time
    controller_reset = controller.reset

    def controller_reset_and_time() -> None:
        controller_reset()
        for name in ("set_input_array", "settle", "step"):
            timed(controller.engine, name, "network")
    controller.reset = controller_reset_and_time
    try:
        episodes = [episode(s) for s in seeds]
    finally:
        del env.reset, controller.reset
        for name in _PLANNER_POINTS:  # the wrappers set on this env come off (its class's methods show again)
            delattr(env, name)
    wall = sum(e["wall_s"] for e in episodes)  # the loop's (the field planned at reset is in neither)
    shares = {f"share_{k}": v / wall for k, v in spent.items()}
    shares["share_rest"] = max(0.0, 1.0 - sum(shares.values()))
    return shares


def format(result: dict[str, Any]) -> str:
    seeds = result["seeds"]
    span = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ",".join(map(str, seeds))
    lines = [f"bench sim: {Path(result['network']).name} ({result['units']} units), fusion, default difficulty, "
             f"seeds {span}; x real time = simulated s per wall s of the episodes' loop, median of "
             f"{result['repeat']} passes; load average {result['load_average']:.2f}",
             "",
             "| map | engine | x real time | per CPU s | with resets | us/tick | reset ms | VMT | physics | planner "
             "| network | rest of loop | map recomputes | target |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in result["rows"]:
        target = TARGETS[r["map"]]
        verdict = f">= {target:.0f}x: {'met' if r['speedup'] >= target else 'not met'}"
        if r["backend"] == "compiled":
            goal = ONE_ENGINE[r["map"]]
            verdict += f"; issue 24 >= {goal:.0f}x: {'met' if r['speedup'] >= goal else 'not met'}"
        if r["map"] == "learn":
            verdict += f"; >= {LEARN_FLOOR:.0f}x: {'met' if r['speedup'] >= LEARN_FLOOR else 'not met'}"
        recomputes = f"{r['recomputes']} x {r['recompute_ms']:.1f} ms" if r["map"] == "learn" else "-"
        share = "".join(f" {100 * r[f'share_{k}']:.0f}% |" for k in (*SHARES, "rest"))
        lines.append(f"| {r['map']} | {r['backend']} | {r['speedup']:.0f}x | {r['speedup_cpu']:.0f}x "
                     f"| {r['speedup_with_reset']:.0f}x | {r['tick_us']:.0f} | {r['reset_ms']:.1f} |{share} "
                     f"{recomputes} | {verdict} |")
    ends: dict[str, int] = {}
    for r in result["rows"]:
        for e in r["episodes"]:
            ends[e["end"]] = ends.get(e["end"], 0) + 1
    lines.append("")
    lines.append(f"{result['rows'][0]['sim_s']:.1f} s simulated per pass; ends of the last passes: "
                 + ", ".join(f"{k} {v}" for k, v in sorted(ends.items())))
    return "\n".join(lines)


# --- finegrain bench sim ---------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default="0-4", help="the episodes, for example 0-4 or 1,5,9 (default 0-4)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="passes over the seeds; the median is reported (default 3)")
    engine_flag(parser, "auto here runs both, side by side, where numba imports")
    json_flag(parser)


def main(args: argparse.Namespace) -> int:
    used = use_engine(args)
    backends = BACKENDS if args.engine == "auto" and used == "compiled" else (used,)
    if args.repeat < 1:
        raise UsageError("--repeat must be at least 1")
    return report(args, run(parse_seeds(args.seeds), backends=backends, repeat=args.repeat), format)
