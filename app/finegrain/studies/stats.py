"""What a study's rows say, with intervals: per cell, and paired between cells on the same seeds.

Success rates get Wilson's 95 % score interval; medians a percentile bootstrap (seeded, so a summary is the same
every time it is made); two networks or arbitrations on the same seeds an exact sign test on the seeds where
exactly one of them reached the goal.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np

CELL_KEYS = ("network", "version", "arbitration", "scenario", "difficulty", "faults")
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (nan, nan with no trials)."""
    if n == 0:
        return math.nan, math.nan
    from scipy.stats import binomtest

    ci = binomtest(successes, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def median_interval(values: Sequence[float]) -> tuple[float, float]:
    """A 95 % percentile-bootstrap interval of the median (nan, nan under two values)."""
    if len(values) < 2:
        return math.nan, math.nan
    from scipy.stats import bootstrap

    res = bootstrap((np.asarray(values, dtype=float),), np.median, confidence_level=0.95, method="percentile",
                    n_resamples=BOOTSTRAP_RESAMPLES, rng=np.random.default_rng(BOOTSTRAP_SEED))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def sign_test(wins_a: int, wins_b: int) -> float:
    """Two-sided exact sign test of the discordant pairs (1.0 with none)."""
    n = wins_a + wins_b
    if n == 0:
        return 1.0
    from scipy.stats import binomtest

    return float(binomtest(wins_a, n, 0.5).pvalue)


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _nan_none(x: float) -> float | None:
    return None if math.isnan(x) else x


def cell_key(row: dict[str, Any]) -> tuple:
    return tuple(row[k] for k in CELL_KEYS)


def summarize_cell(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if not r["error"]]
    reached = [r for r in ok if r["reached_goal"]]
    times = [r["time_s"] for r in reached]
    paths = [r["path_length_m"] for r in reached]
    low, high = wilson(len(reached), len(ok))
    t_low, t_high = median_interval(times)
    p_low, p_high = median_interval(paths)
    ends: dict[str, int] = {}
    for r in ok:
        end = r["end"] if r["end"] != "stuck" or not r.get("stuck_reason") else f"stuck: {r['stuck_reason']}"
        ends[end] = ends.get(end, 0) + 1
    return {
        **{k: rows[0][k] for k in CELL_KEYS}, "episodes": len(rows), "errors": len(rows) - len(ok),
        "reached": len(reached), "success_rate": _nan_none(len(reached) / len(ok)) if ok else None,
        "success_low": _nan_none(low), "success_high": _nan_none(high),
        "collision_episodes": sum(1 for r in ok if r["collisions"]),
        "median_time_s": _median(times), "median_time_low": _nan_none(t_low), "median_time_high": _nan_none(t_high),
        "median_path_m": _median(paths), "median_path_low": _nan_none(p_low), "median_path_high": _nan_none(p_high),
        "ends": dict(sorted(ends.items())),
    }


def _differs_in(a: tuple, b: tuple) -> list[str]:
    return [k for k, x, y in zip(CELL_KEYS, a, b, strict=True) if x != y and k != "version"]


def paired(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every two cells that differ in the network alone or in the arbitration alone, on their common seeds:
    who reached the goal where the other did not, the sign test, and the seeds that changed outcome."""
    by_cell: dict[tuple, dict[int, dict[str, Any]]] = {}
    for r in rows:
        if not r["error"]:
            by_cell.setdefault(cell_key(r), {})[r["seed"]] = r
    out = []
    for a, b in combinations(by_cell, 2):
        differs = _differs_in(a, b)
        if differs not in (["network"], ["arbitration"]):
            continue
        seeds = sorted(by_cell[a].keys() & by_cell[b].keys())
        ra, rb = by_cell[a], by_cell[b]
        a_only = [s for s in seeds if ra[s]["reached_goal"] and not rb[s]["reached_goal"]]
        b_only = [s for s in seeds if rb[s]["reached_goal"] and not ra[s]["reached_goal"]]
        changed = [s for s in seeds if (ra[s]["end"], ra[s]["collisions"] > 0) != (rb[s]["end"],
                                                                                   rb[s]["collisions"] > 0)]
        out.append({
            "differs_in": differs[0], "a": dict(zip(CELL_KEYS, a, strict=True)),
            "b": dict(zip(CELL_KEYS, b, strict=True)), "seeds": len(seeds),
            "both_reached": sum(1 for s in seeds if ra[s]["reached_goal"] and rb[s]["reached_goal"]),
            "neither_reached": sum(1 for s in seeds if not ra[s]["reached_goal"] and not rb[s]["reached_goal"]),
            "a_won": len(a_only), "b_won": len(b_only), "p_value": sign_test(len(a_only), len(b_only)),
            "a_won_seeds": a_only, "b_won_seeds": b_only, "changed_seeds": changed,
            "changed_rows": [[ra[s]["row"], rb[s]["row"]] for s in changed],
        })
    return out


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """``{"cells": [...], "paired": [...]}`` of a study's rows (cells in the order their rows come)."""
    cells: dict[tuple, list[dict[str, Any]]] = {}
    for r in sorted(rows, key=lambda r: r["row"]):
        cells.setdefault(cell_key(r), []).append(r)
    return {"cells": [summarize_cell(rs) for rs in cells.values()], "paired": paired(rows)}
