"""``finegrain bench studies``: what the study machinery costs over bare episodes, and the live loop's rate with a
study running beside it.

Side by side in one run: the same episodes (the paper network, seeds 0 to N-1) run bare in a loop and as a study
in one process (``run_study`` with one worker: specs, versions, rows written to SQLite as they end); then the
live runtime's control loop in real time for some seconds alone, and as long again while a study runs on the
server's default workers (one fewer than the cores). Ratios, never a limit.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from . import json_flag, report, seconds_flag


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=8, help="episodes of each side (default 8)")
    seconds_flag(parser, "the live loop runs, alone and beside a study", 10.0)
    json_flag(parser)


def _episodes(n: int, folder: Path) -> dict[str, Any]:
    from finegrain.model import load_network
    from finegrain.resources import default_network
    from finegrain.studies import Store, resolve, run_study, validate_spec
    from finegrain.studies.runner import episode_metrics

    path = default_network()
    net = load_network(path)
    spec = validate_spec({"name": "bench", "networks": [str(path)], "seeds": f"0-{n - 1}"})
    settings = spec.episode_settings()
    episode_metrics(net, settings, 0)  # warm: numba's kernels loaded, the planner's code paths run once
    t0 = time.perf_counter()
    bare = [episode_metrics(net, settings, seed) for seed in range(n)]
    bare_s = time.perf_counter() - t0
    store = Store(folder / "bench.db")
    t0 = time.perf_counter()
    study = resolve(spec, store)
    run_study(study, store, workers=1)
    study_s = time.perf_counter() - t0
    rows = store.rows(study.id)
    same = [r["metrics"] for r in rows] == bare
    return {"episodes": n, "bare_s": round(bare_s, 3), "study_s": round(study_s, 3),
            "study_over_bare": round(study_s / bare_s, 4), "rows_equal_bare": same,
            "simulated_s": round(sum(m["time_s"] for m in bare), 1)}


def _loop_rate(seconds: float, folder: Path) -> dict[str, Any]:
    from finegrain.model import load_network
    from finegrain.resources import default_network
    from finegrain.runtime import Runtime
    from finegrain.studies import Store, validate_spec
    from finegrain.studies.service import StudyService

    service = StudyService(Store(folder / "live.db"))
    out: dict[str, Any] = {"study_workers": service.workers}
    for side in ("alone", "beside_a_study"):
        with Runtime(load_network(default_network()), seed=1, playing=True) as rt:
            study = None
            if side == "beside_a_study":
                study = service.start(validate_spec({"name": "beside", "networks": [str(default_network())],
                                                     "seeds": "0-999"}))
            ticks0, over0, t0 = rt.ticks_run, rt.overruns, time.monotonic()
            time.sleep(seconds)  # the loop runs in real time meanwhile: time passes on purpose
            elapsed = time.monotonic() - t0
            out[side] = {"ticks_per_s": round((rt.ticks_run - ticks0) / elapsed, 2),
                         "overruns": rt.overruns - over0}
            if study is not None:
                out[side]["study_episodes_done"] = service.store.study(study)["done"]
                service.cancel(study)
    service.close()
    out["rate_beside_over_alone"] = round(out["beside_a_study"]["ticks_per_s"] / out["alone"]["ticks_per_s"], 4)
    return out


def main(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise SystemExit("error: --episodes: expected at least 1")
    with tempfile.TemporaryDirectory(prefix="finegrain-bench-studies-") as tmp:
        folder = Path(tmp)
        result = {"episodes": _episodes(args.episodes, folder), "live_loop": _loop_rate(args.seconds, folder)}
    return report(args, result, _text)


def _text(r: dict[str, Any]) -> str:
    e, live = r["episodes"], r["live_loop"]
    return "\n".join([
        f"{e['episodes']} episodes ({e['simulated_s']} simulated s): bare {e['bare_s']} s, as a study "
        f"{e['study_s']} s: the study costs {100 * (e['study_over_bare'] - 1):+.1f} % "
        f"(rows equal to the bare metrics: {e['rows_equal_bare']})",
        f"live loop: alone {live['alone']['ticks_per_s']} ticks/s ({live['alone']['overruns']} overruns), beside a "
        f"study on {live['study_workers']} workers {live['beside_a_study']['ticks_per_s']} ticks/s "
        f"({live['beside_a_study']['overruns']} overruns, {live['beside_a_study']['study_episodes_done']} "
        f"episodes done): {live['rate_beside_over_alone']:.3f} of the rate alone (real time: 20 ticks/s)"])
