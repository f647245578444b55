"""Run a study: every episode of its spec on a process pool (or Ray), each row written to the store as it ends.

A study's id is a hash of its spec with every network resolved to a version id, so the same spec on the same
networks is the same study: running it again resumes it (only the rows not yet written run). Each row holds all
that replays it exactly: the version id, the episode's settings, the seed and the package's version.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

from finegrain import __version__
from finegrain.model import Network, load_network, parse_network
from finegrain.sim.controller import network_episode
from finegrain.sim.episode import EpisodeSettings, run_episode
from finegrain.sim.faults import Faults
from finegrain.sim.sweep import shortest_path_m

from .spec import StudySpec
from .store import Store, StoreError
from .versions import SHORT

BACKENDS = ("process", "ray")
K = TypeVar("K")  # what a job is known by (an episode of a study, a suite's episode)
METRIC_KEYS = ("reached_goal", "collisions", "time_s", "path_length_m", "min_clearance_m", "mean_speed_mps",
               "vmt_count", "clipped_inputs", "end", "open_standstill_s", "shortest_m")


@dataclass(frozen=True)
class Cell:
    """One combination of a study's dimensions; its episodes differ only by seed."""

    network: str  # the label shown (the file's stem, or the version's name or short id)
    version: str
    arbitration: str
    scenario: str
    difficulty: str
    faults: Faults | None

    @property
    def faults_text(self) -> str:
        return self.faults.model_dump_json(exclude_defaults=True) if self.faults else ""


@dataclass(frozen=True)
class Episode:
    row: int
    cell: Cell
    seed: int
    settings: EpisodeSettings


@dataclass(frozen=True)
class ResolvedStudy:
    """A spec with its networks stored as versions: the study's id, cells and numbered episodes."""

    id: str
    spec: StudySpec
    networks: tuple[tuple[str, str], ...]  # (label, version id), in the spec's order
    episodes: tuple[Episode, ...]

    @property
    def cells(self) -> list[Cell]:
        return list(dict.fromkeys(e.cell for e in self.episodes))

    def record(self) -> dict[str, Any]:
        """The spec as stored: its networks as version ids, beside the labels they are shown with."""
        return {**self.spec.model_dump(mode="json"), "versions": [{"label": lb, "version": v}
                                                                  for lb, v in self.networks]}


def resolve(spec: StudySpec, store: Store, base: Path | None = None) -> ResolvedStudy:
    """Store every network file of ``spec`` as a version (a version id or name is looked up) and number the
    episodes: networks x arbitrations x scenarios x difficulties x faults x seeds, in that order."""
    base = Path.cwd() if base is None else base
    networks: list[tuple[str, str]] = []
    for i, ref in enumerate(spec.networks):
        path = base / ref
        if ref.endswith(".json") or path.is_file():
            if not path.is_file():
                raise StoreError(f"networks[{i}]: no network file {ref!r}")
            version = store.add_version(load_network(path), message=f"study {spec.name!r}: {path.name}")
            label = path.stem
        else:
            version = store.version(ref)
            label = ref if ref in version.names else version.short
        networks.append((label, version.id))
    labels = [lb for lb, _ in networks]
    networks = [(lb if labels.count(lb) == 1 else f"{lb}@{v[:SHORT]}", v) for lb, v in networks]
    shared = spec.episode_settings()
    episodes: list[Episode] = []
    for label, vid in networks:
        for arb in spec.arbitrations:
            for scenario in spec.scenarios:
                for difficulty in spec.difficulties:
                    for faults in spec.fault_list():
                        cell = Cell(label, vid, arb, scenario, difficulty, faults)
                        settings = replace(shared, arbitration=arb, scenario=scenario, difficulty=difficulty,
                                           faults=faults)
                        for seed in spec.seed_list():
                            episodes.append(Episode(len(episodes), cell, seed, settings))
    keyed = {**spec.model_dump(mode="json"), "networks": [v for _, v in networks]}
    study_id = hashlib.sha256(json.dumps(keyed, sort_keys=True).encode()).hexdigest()[:SHORT]
    return ResolvedStudy(study_id, spec, tuple(networks), tuple(episodes))


def settings_data(settings: EpisodeSettings) -> dict[str, Any]:
    """An episode's settings as JSON data (``settings_of`` reads them back equal)."""
    data = asdict(replace(settings, faults=None))
    data["faults"] = settings.faults.model_dump(mode="json") if settings.faults else None
    return data


def settings_of(data: dict[str, Any]) -> EpisodeSettings:
    faults = data.get("faults")
    return EpisodeSettings(**{**data, "faults": Faults(**faults) if faults else None})


# --- the episode, in a worker ---------------------------------------------------------------------

_NETWORKS: dict[str, Network] = {}  # per worker process: version id -> parsed network


def episode_metrics(network: Network, settings: EpisodeSettings, seed: int) -> dict[str, Any]:
    """One episode's metrics, exactly as ``sweep`` computes them (the same code path and the same seed)."""
    env, controller = network_episode(network, settings)
    try:
        metrics = run_episode(env, controller, seed)
        metrics["shortest_m"] = round(shortest_path_m(env.terrain), 4)
        return metrics
    finally:
        env.close()


def run_job(version: str, text: str, settings: dict[str, Any], seed: int) -> dict[str, Any]:
    """A worker's job: the metrics of one episode (an exception becomes the row's ``error``)."""
    try:
        network = _NETWORKS.get(version)
        if network is None:
            if len(_NETWORKS) > 16:
                _NETWORKS.clear()
            network = _NETWORKS[version] = parse_network(text)
        return {"metrics": episode_metrics(network, settings_of(settings), seed), "error": ""}
    except Exception as exc:  # reported in its row; the study goes on
        return {"metrics": {}, "error": f"{type(exc).__name__}: {exc}"}


def make_row(study: ResolvedStudy, ep: Episode, result: dict[str, Any]) -> dict[str, Any]:
    metrics = result["metrics"]
    c = ep.cell
    return {
        "row": ep.row, "study": study.id, "network": c.network, "version": c.version, "arbitration": c.arbitration,
        "scenario": c.scenario, "difficulty": c.difficulty, "faults": c.faults_text, "seed": ep.seed,
        "settings": settings_data(ep.settings), "package_version": __version__,
        **{k: metrics.get(k) for k in METRIC_KEYS},
        "stuck_reason": metrics.get("stuck_reason"), "longest_standstill_s": metrics.get("longest_standstill_s"),
        "failure_tick": metrics.get("failure_tick"), "metrics": metrics, "error": result["error"],
    }


# --- running ----------------------------------------------------------------------------------------

class Cancelled(Exception):
    """The study was cancelled; the rows written so far stay."""


def default_workers(leave_one: bool = False) -> int:
    n = os.cpu_count() or 1
    return max(1, n - 1) if leave_one else n


def run_study(study: ResolvedStudy, store: Store, workers: int | None = None, backend: str = "process",
              progress: Callable[[int, int, dict[str, Any] | None], None] | None = None,
              cancel: threading.Event | None = None, ray_address: str | None = None) -> dict[str, Any]:
    """Run the episodes of ``study`` not yet in ``store`` and write each row as it ends; return the study's
    record. ``progress(done, total, row)`` sees each row (and once at the start with ``row`` None). Setting
    ``cancel`` stops it after the episodes under way; Ctrl-C in the main thread does the same."""
    workers = default_workers() if workers is None else workers
    store.create_study(study.id, study.spec.name, study.record(), len(study.episodes), __version__)
    done = store.done_rows(study.id)
    todo = [ep for ep in study.episodes if ep.row not in done]
    texts = {v: store.network_text(v) for _, v in study.networks}
    cancel = cancel if cancel is not None else threading.Event()
    count = len(study.episodes) - len(todo)
    if progress:
        progress(count, len(study.episodes), None)
    store.set_status(study.id, "running")

    def finished(ep: Episode, result: dict[str, Any]) -> None:
        nonlocal count
        row = make_row(study, ep, result)
        store.add_row(study.id, row)
        count += 1
        if progress:
            progress(count, len(study.episodes), row)

    jobs = [(ep, (ep.cell.version, texts[ep.cell.version], settings_data(ep.settings), ep.seed)) for ep in todo]
    try:
        execute(jobs, finished, workers, backend, cancel, ray_address)
    except Exception as exc:
        store.set_status(study.id, "failed", f"{type(exc).__name__}: {exc}")
        raise
    store.set_status(study.id, "cancelled" if cancel.is_set() and count < len(study.episodes) else "done")
    return store.study(study.id)


def execute(jobs: Sequence[tuple[K, tuple]], finished: Callable[[K, dict[str, Any]], None], workers: int,
            backend: str = "process", cancel: threading.Event | None = None, ray_address: str | None = None) -> None:
    """Run ``run_job(*args)`` for each ``(key, args)`` of ``jobs`` in this process (one worker), on a process
    pool or on Ray, and call ``finished(key, result)`` in this thread as each ends, in the order they end.
    ``cancel`` (or Ctrl-C in the main thread) stops it after the jobs under way."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")
    if workers < 1:
        raise ValueError(f"workers: expected at least 1, got {workers}")
    cancel = cancel if cancel is not None else threading.Event()
    with _ctrl_c_sets(cancel):
        if backend == "ray":
            _run_on_ray(jobs, finished, cancel, ray_address)
        elif workers == 1:
            for key, args in jobs:
                if cancel.is_set():
                    break
                finished(key, run_job(*args))
        else:
            _run_on_pool(jobs, finished, cancel, workers)


def _run_on_pool(jobs: Sequence[tuple[K, tuple]], finished: Callable[[K, dict], None],
                 cancel: threading.Event, workers: int) -> None:
    # Workers ignore Ctrl-C (one process group): they finish their episode; this process stops handing out.
    pool = ProcessPoolExecutor(max_workers=workers, initializer=signal.signal, initargs=(signal.SIGINT, signal.SIG_IGN))
    try:
        pending = list(jobs)
        running: dict[Future, K] = {}
        while pending or running:
            while pending and len(running) < 2 * workers and not cancel.is_set():
                key, args = pending.pop(0)
                running[pool.submit(run_job, *args)] = key
            if not running:
                break
            ready, _ = wait(running, timeout=0.25, return_when=FIRST_COMPLETED)
            for fut in ready:
                key = running.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:  # the worker process itself died
                    result = {"metrics": {}, "error": f"worker crashed: {type(exc).__name__}: {exc}"}
                finished(key, result)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_on_ray(jobs: Sequence[tuple[K, tuple]], finished: Callable[[K, dict], None],
                cancel: threading.Event, address: str | None) -> None:
    try:
        import ray
    except ImportError:
        raise RuntimeError("the ray backend needs Ray: pip install 'finegrain[cluster]'") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(run_job)
        key_of = {remote.remote(*args): key for key, args in jobs}
        pending = list(key_of)
        while pending and not cancel.is_set():
            ready, pending = ray.wait(pending, num_returns=1, timeout=0.25)
            for ref in ready:
                try:
                    result = ray.get(ref)
                except Exception as exc:  # a worker died
                    result = {"metrics": {}, "error": f"worker crashed: {type(exc).__name__}: {exc}"}
                finished(key_of[ref], result)
        for ref in pending:
            ray.cancel(ref)
    finally:
        if started:
            ray.shutdown()


@contextlib.contextmanager
def _ctrl_c_sets(cancel: threading.Event) -> Iterator[None]:
    """In the main thread, Ctrl-C sets ``cancel`` instead of raising inside an episode (no row half made)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, lambda *_: cancel.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)
