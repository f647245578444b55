"""Many episodes: seeds x arbitrations, run one by one, in processes, or on a Ray cluster.

Every episode is a pure function of (network file, settings, seed), so the
rows do not depend on the backend, the number of workers or their order;
a test checks that a parallel sweep gives the same rows as a serial one.
A worker that fails is reported with its seed, and the other rows are kept.
"""

from __future__ import annotations

import csv
import importlib
import math
import statistics
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from app.model import load_network

from .controller import network_episode
from .env import VehicleEnv
from .episode import EpisodeSettings, run_episode
from .planner import Grid
from .terrain import Terrain

METRIC_KEYS = ("reached_goal", "collisions", "time_s", "path_length_m", "min_clearance_m", "mean_speed_mps",
               "vmt_count", "clipped_inputs", "end", "open_standstill_s", "shortest_m")
COLUMNS = ("network", "arbitration", "scenario", "difficulty", "seed", *METRIC_KEYS, "error")


def run_one(network_path: str, settings: dict[str, Any], seed: int, policy: str | None = None) -> dict[str, Any]:
    """One episode as a row; never raises (a failure becomes the row's ``error``). ``policy``
    (``module:callable``, a factory called with the env) drives instead of the network."""
    s = EpisodeSettings(**settings)
    row: dict[str, Any] = {"network": policy or Path(network_path).name, "arbitration": s.arbitration,
                           "scenario": s.scenario, "difficulty": s.difficulty, "seed": seed}
    try:
        if policy:
            env = VehicleEnv(s)
            metrics = run_episode(env, load_policy(policy)(env), seed)
        else:
            env, controller = network_episode(load_network(network_path), s)
            metrics = run_episode(env, controller, seed)
        metrics["shortest_m"] = round(shortest_path_m(env.terrain), 4)
        row.update({k: metrics.get(k) for k in METRIC_KEYS}, error="")
    except Exception as exc:  # reported per seed, the sweep goes on
        row.update({k: None for k in METRIC_KEYS}, error=f"{type(exc).__name__}: {exc}")
    return row


def shortest_path_m(terrain: Terrain) -> float:
    """The shortest path from start to goal on the planner's grid of all obstacles, known or not (m)."""
    grid = Grid.of(terrain, known_only=False)
    return float(grid.cost_to_go(terrain.goal)[grid.cell(terrain.start[:2])])


def load_policy(spec: str) -> Callable[[VehicleEnv], Any]:
    """The policy factory named ``module:callable``; it is called with the env and returns an object with
    ``act(obs) -> action`` (and optionally ``reset()``)."""
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ValueError(f"policy {spec!r}: expected module:callable, e.g. app.sim.controller:random_policy")
    try:
        factory = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"policy {spec!r}: {exc}") from None
    if not callable(factory):
        raise ValueError(f"policy {spec!r}: {name} is not callable")
    return factory


def jobs(network_path: str, settings: EpisodeSettings, seeds: Iterable[int], arbitrations: Iterable[str],
         policy: str | None = None):
    for arb in arbitrations:
        for seed in seeds:
            yield network_path, asdict(replace(settings, arbitration=arb)), seed, policy


def sweep(network_path: str, settings: EpisodeSettings, seeds: list[int], arbitrations: list[str],
          workers: int = 1, backend: str = "process", ray_address: str | None = None,
          progress: Callable[[dict], None] | None = None, policy: str | None = None) -> list[dict[str, Any]]:
    """All rows, sorted by (arbitration order, seed). ``policy``: see ``run_one``."""
    todo = list(jobs(network_path, settings, seeds, arbitrations, policy))
    rows: list[dict[str, Any]] = []
    if backend == "ray":
        rows = _ray_sweep(todo, ray_address, progress)
    elif workers <= 1:
        for job in todo:
            rows.append(run_one(*job))
            if progress:
                progress(rows[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(run_one, *job): job for job in todo}
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # the worker process itself died
                    row = _crashed(futures[fut], exc)
                rows.append(row)
                if progress:
                    progress(row)
    order = {a: i for i, a in enumerate(arbitrations)}
    rows.sort(key=lambda r: (order[r["arbitration"]], r["seed"]))
    return rows


def _ray_sweep(todo: list, address: str | None, progress) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise RuntimeError("the ray backend needs Ray: pip install -e '.[cluster]'") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(run_one)
        job_of = {remote.remote(*job): job for job in todo}
        pending, rows = list(job_of), []
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    row = ray.get(ref)
                except Exception as exc:  # a worker died
                    row = _crashed(job_of[ref], exc)
                rows.append(row)
                if progress:
                    progress(row)
        return rows
    finally:
        if started:
            ray.shutdown()


def _crashed(job: tuple, exc: BaseException) -> dict[str, Any]:
    path, s, seed, policy = job
    return {"network": policy or Path(path).name, "arbitration": s["arbitration"], "scenario": s["scenario"],
            "difficulty": s["difficulty"], "seed": seed, **{k: None for k in METRIC_KEYS},
            "error": f"worker crashed: {type(exc).__name__}: {exc}"}


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for row in rows:
            w.writerow({k: row.get(k) for k in COLUMNS})


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per network and arbitration: success rate with its 95 % Wilson interval, episodes with collisions,
    medians of time, path and path over the shortest path (reached episodes), the longest open standstill."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["network"], r["arbitration"]), []).append(r)
    out = []
    for (net, arb), rs in groups.items():
        ok = [r for r in rs if not r["error"]]
        reached = [r for r in ok if r["reached_goal"]]
        out.append({
            "network": net, "arbitration": arb, "episodes": len(rs), "failed_runs": len(rs) - len(ok),
            "success_rate": len(reached) / len(ok) if ok else math.nan,
            "with_collisions": sum(1 for r in ok if r["collisions"]),
            "collisions": sum(r["collisions"] for r in ok),
            "median_time_s": statistics.median(r["time_s"] for r in reached) if reached else math.nan,
            "median_path_m": statistics.median(r["path_length_m"] for r in reached) if reached else math.nan,
            "success_ci95": wilson(len(reached), len(ok)),
            "median_path_ratio": statistics.median(r["path_length_m"] / r["shortest_m"] for r in reached
                                                   if r.get("shortest_m")) if reached else math.nan,
            "max_open_standstill_s": max((r.get("open_standstill_s") or 0.0 for r in ok), default=math.nan),
            "ends": {e: sum(1 for r in ok if r["end"] == e) for e in sorted({r["end"] for r in ok})},
        })
    return out


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (nan, nan with no trials)."""
    if n == 0:
        return math.nan, math.nan
    from scipy.stats import binomtest

    ci = binomtest(successes, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def plot(rows: list[dict[str, Any]], path: Path) -> bool:
    """A PNG of time to goal per seed, one series per arbitration; False without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for arb in sorted({r["arbitration"] for r in rows}):
        rs = [r for r in rows if r["arbitration"] == arb and not r["error"]]
        ax1.scatter([r["seed"] for r in rs], [r["time_s"] if r["reached_goal"] else math.nan for r in rs], s=12,
                    label=arb)
        ends = [r["end"] for r in rs]
        labels = sorted(set(ends))
        ax2.bar([f"{arb}\n{e}" for e in labels], [ends.count(e) for e in labels])
    ax1.set_xlabel("seed")
    ax1.set_ylabel("time to goal (s)")
    ax1.legend()
    ax2.set_ylabel("episodes")
    ax2.set_title("how episodes ended")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return True
