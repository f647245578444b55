"""Many episodes: seeds x arbitrations, run one by one, in processes, or on a Ray cluster.

Every episode is a pure function of (network file, settings, seed), so the
rows do not depend on the backend, the number of workers or their order;
a test checks that a parallel sweep gives the same rows as a serial one.
A worker that fails is reported with its seed, and the other rows are kept.
"""

from __future__ import annotations

import contextlib
import csv
import importlib
import math
import os
import signal
import statistics
import threading
from collections.abc import Callable, Collection, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from finegrain.model import load_network

from .controller import network_episode
from .env import VehicleEnv
from .episode import EpisodeSettings, run_episode
from .planner import Grid
from .terrain import Terrain

METRIC_KEYS = ("reached_goal", "collisions", "time_s", "path_length_m", "min_clearance_m", "mean_speed_mps",
               "vmt_count", "clipped_inputs", "end", "open_standstill_s", "shortest_m")
COLUMNS = ("network", "arbitration", "scenario", "difficulty", "faults", "seed", *METRIC_KEYS, "error")


def run_one(network_path: str, settings: dict[str, Any], seed: int, policy: str | None = None) -> dict[str, Any]:
    """One episode as a row; never raises (a failure becomes the row's ``error``). ``policy``
    (``module:callable``, a factory called with the env) drives instead of the network."""
    s = EpisodeSettings(**settings)
    row: dict[str, Any] = {"network": policy or Path(network_path).name, "arbitration": s.arbitration,
                           "scenario": s.scenario, "difficulty": s.difficulty, "seed": seed,
                           "faults": s.faults.model_dump_json(exclude_defaults=True) if s.faults else ""}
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
        raise ValueError(f"policy {spec!r}: expected module:callable, e.g. finegrain.sim.controller:random_policy")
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
          progress: Callable[[dict], None] | None = None, policy: str | None = None,
          skip: Collection[tuple[str, int]] = ()) -> list[dict[str, Any]]:
    """All rows, sorted by (arbitration order, seed); ``progress`` sees each row as its episode ends.
    ``policy``: see ``run_one``.

    ``skip`` holds (arbitration, seed) pairs already done (a resumed sweep): they are not run."""
    todo = [job for job in jobs(network_path, settings, seeds, arbitrations, policy)
            if (job[1]["arbitration"], job[2]) not in skip]
    rows: list[dict[str, Any]] = []
    if backend == "ray":
        rows = _ray_sweep(todo, ray_address, progress)
    elif workers <= 1:
        with _ctrl_c_between_episodes() as interrupted:
            for job in todo:
                rows.append(run_one(*job))
                if progress:
                    progress(rows[-1])
                if interrupted.is_set():
                    raise KeyboardInterrupt
    else:
        # Ctrl-C reaches the workers too (one process group): they finish the episode they run, this process
        # stops collecting and drops the rest.
        pool = ProcessPoolExecutor(max_workers=workers, initializer=signal.signal,
                                   initargs=(signal.SIGINT, signal.SIG_IGN))
        try:
            futures = {pool.submit(run_one, *job): job for job in todo}
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # the worker process itself died
                    row = _crashed(futures[fut], exc)
                rows.append(row)
                if progress:
                    progress(row)
        finally:  # interrupted (Ctrl-C): the episodes not started are dropped, not run first
            pool.shutdown(wait=True, cancel_futures=True)
    order = {a: i for i, a in enumerate(arbitrations)}
    rows.sort(key=lambda r: (order[r["arbitration"]], r["seed"]))
    return rows


@contextlib.contextmanager
def _ctrl_c_between_episodes() -> Iterator[threading.Event]:
    """Ctrl-C ends a sweep in this process after the episode it interrupts: the handler only sets a flag, so no
    KeyboardInterrupt is raised inside an episode (one was lost there now and then: a test found the sweep still
    running episodes a minute after Ctrl-C; where it was swallowed was not found), and no row is left half made.
    Outside the main thread (where handlers cannot be set) Ctrl-C is left as it is."""
    interrupted = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield interrupted
        return
    before = signal.signal(signal.SIGINT, lambda *_: interrupted.set())
    try:
        yield interrupted
    finally:
        signal.signal(signal.SIGINT, before)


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


def _row_text(row: dict[str, Any]) -> dict[str, Any]:
    return {k: row.get(k) for k in COLUMNS}


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """All of ``rows`` to ``path`` at once: a temporary file beside it renamed over it."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(map(_row_text, rows))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class RowLog:
    """The sweep's CSV, open for appending: each row is written and flushed as its episode ends,
    so an interrupted sweep keeps every finished episode."""

    def __init__(self, path: Path):
        self.path = path
        new = not path.exists() or path.stat().st_size == 0
        self._file = path.open("a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=COLUMNS)
        if new:
            self._writer.writeheader()
            self._file.flush()

    def write(self, row: dict[str, Any]) -> None:
        self._writer.writerow(_row_text(row))
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "RowLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _parse_bool(text: str) -> bool:
    if text not in ("True", "False"):
        raise ValueError(f"{text!r} is not True or False")
    return text == "True"


def _parse_optional_float(text: str) -> float | None:
    return None if text == "" else float(text)


# How each metric column reads back from the CSV (a column not listed stays text; a failed episode: None).
_READ: dict[str, Callable[[str], Any]] = {
    "reached_goal": _parse_bool, "collisions": int, "time_s": float, "path_length_m": float,
    "min_clearance_m": _parse_optional_float, "mean_speed_mps": float, "vmt_count": int,
    "clipped_inputs": int, "end": str, "seed": int, "open_standstill_s": _parse_optional_float,
    "shortest_m": _parse_optional_float}


class ResultsError(ValueError):
    """A CSV a sweep cannot resume: not one of ours, or of another sweep."""


def read_csv(path: Path) -> list[dict[str, Any]]:
    """The finished rows of a sweep's CSV, typed as ``run_one`` returns them.

    A row cut short (the sweep was killed while writing it) is left out."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None:
            return []
        if tuple(reader.fieldnames) != COLUMNS:
            raise ResultsError(f"{path}: not a sweep CSV (columns {', '.join(reader.fieldnames)}; "
                               f"expected {', '.join(COLUMNS)})")
        rows = []
        for line in reader:
            if None in line or any(v is None for v in line.values()):
                continue  # cut short, or one cell too many
            row: dict[str, Any] = dict(line)
            try:
                row["seed"] = int(row["seed"])
                if not row["error"]:
                    row.update({k: _READ.get(k, str)(row[k]) for k in METRIC_KEYS})
                else:
                    row.update({k: None for k in METRIC_KEYS})
            except ValueError:
                continue
            rows.append(row)
    return rows


def resumable_rows(path: Path, network: str, settings: EpisodeSettings) -> list[dict[str, Any]]:
    """The rows of an earlier run of this very sweep that finished without error.

    Failed episodes are left out, so a resumed sweep runs them again."""
    rows = read_csv(path)
    want = {"network": network, "scenario": settings.scenario, "difficulty": settings.difficulty}
    for row in rows:
        other = {k: row[k] for k in want}
        if other != want:
            said = ", ".join(f"{k} {v!r}" for k, v in other.items())
            raise ResultsError(f"{path} holds rows of another sweep ({said}); resume with the same flags, "
                               f"or choose another --out")
    return [r for r in rows if not r["error"]]


def open_results(path: Path, network_path: str, settings: EpisodeSettings,
                 resume: bool) -> tuple[RowLog, list[dict[str, Any]]]:
    """Check the output before the first episode: its folder is made, the file opened for writing.

    Returns the log to append rows to, and (``resume``) the rows already done, kept in the file.
    Raises ``OSError`` for a path that cannot be written, ``ResultsError`` for a CSV that cannot be resumed."""
    for folder in (path.parent, *path.parent.parents):  # mkdir would only say "File exists"
        if folder.exists():
            if not folder.is_dir():
                raise NotADirectoryError(20, f"{folder} is a file, not a folder", str(folder))
            break
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_dir():
        raise IsADirectoryError(21, "it is a folder, not a file", str(path))
    done: list[dict[str, Any]] = []
    if resume and path.exists():
        done = resumable_rows(path, Path(network_path).name, settings)
    write_csv(done, path)  # a fresh file, or the resumed rows without a row cut short
    return RowLog(path), done


def sort_rows(rows: list[dict[str, Any]], arbitrations: list[str]) -> list[dict[str, Any]]:
    order = {a: i for i, a in enumerate(arbitrations)}
    return sorted(rows, key=lambda r: (order.get(r["arbitration"], len(order)), r["arbitration"], r["seed"]))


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



def figure(rows: list[dict[str, Any]]):
    """A matplotlib figure with, per seed and one series per arbitration, the time to the goal, the
    collisions and the path length, and how the episodes ended. Agg backend: no display needed."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 8))
    axes = fig.subplots(2, 2)
    (ax_time, ax_coll), (ax_path, ax_ends) = axes
    arbitrations = list(dict.fromkeys(r["arbitration"] for r in rows))
    for arb in arbitrations:
        rs = [r for r in rows if r["arbitration"] == arb and not r["error"]]
        seeds = [r["seed"] for r in rs]
        ax_time.scatter(seeds, [r["time_s"] if r["reached_goal"] else math.nan for r in rs], s=12, label=arb)
        ax_coll.scatter(seeds, [r["collisions"] for r in rs], s=12, label=arb)
        ax_path.scatter(seeds, [r["path_length_m"] if r["reached_goal"] else math.nan for r in rs], s=12,
                        label=arb)
        ends = [r["end"] for r in rs]
        labels = sorted(set(ends))
        ax_ends.bar([f"{arb}\n{e}" for e in labels], [ends.count(e) for e in labels])
    for ax, ylabel, title in ((ax_time, "time to goal (s)", "time to the goal (episodes that reached it)"),
                              (ax_coll, "collisions", "collisions per episode"),
                              (ax_path, "path length (m)", "path length (episodes that reached the goal)")):
        ax.set_xlabel("seed")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        if arbitrations:
            ax.legend()
    ax_ends.set_ylabel("episodes")
    ax_ends.set_title("how episodes ended")
    fig.tight_layout()
    return fig


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """``figure(rows)`` as a PNG at ``path``."""
    figure(rows).savefig(path, dpi=80)
