"""A study's plot (matplotlib, Agg: no display needed): success with its interval and median time per cell."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def _label(cell: dict[str, Any], varying: list[str]) -> str:
    return "\n".join(str(cell[k]) for k in varying) or cell["network"]


def _bars(cells: list[dict[str, Any]], value: str, low: str, high: str,
          scale: float = 1.0) -> tuple[list[float], list[list[float]]]:
    """Bar heights and their error bars below and above (none where a cell has no interval)."""
    heights, below, above = [], [], []
    for c in cells:
        v = scale * (c[value] or 0.0)
        heights.append(v)
        below.append(v - scale * c[low] if c[low] is not None else 0.0)
        above.append(scale * c[high] - v if c[high] is not None else 0.0)
    return heights, [below, above]


def figure(summary: dict[str, Any], title: str = ""):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    cells = summary["cells"]
    varying = [k for k in ("network", "arbitration", "scenario", "difficulty", "faults")
               if len({c[k] for c in cells}) > 1]
    labels = [_label(c, varying) for c in cells]
    fig = Figure(figsize=(max(6.0, 1.1 * len(cells) + 3), 4.5))
    ax_ok, ax_time = fig.subplots(1, 2)
    xs = range(len(cells))
    rate, rate_err = _bars(cells, "success_rate", "success_low", "success_high", scale=100.0)
    ax_ok.bar(xs, rate, yerr=rate_err, capsize=4, color="#4c72b0")
    ax_ok.set_ylabel("reached the goal (%), 95 % Wilson interval")
    ax_ok.set_ylim(0, 105)
    med, med_err = _bars(cells, "median_time_s", "median_time_low", "median_time_high")
    ax_time.bar(xs, med, yerr=med_err, capsize=4, color="#55a868")
    ax_time.set_ylabel("median time to the goal (s), 95 % bootstrap")
    for ax in (ax_ok, ax_time):
        ax.set_xticks(list(xs), labels, fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot(summary: dict[str, Any], path: Path, title: str = "") -> None:
    figure(summary, title).savefig(path, dpi=80)
