"""Text for viser's markdown: ids shown as typed, numbers as plain numbers."""

from __future__ import annotations

from collections.abc import Iterable


def plain(text: str) -> str:
    """``text`` shown as is in markdown (ids such as cul_de_sac keep their underscores)."""
    return "".join("\\" + c if c in "\\`*_{}[]<>()#+-.!|" else c for c in str(text))


def numbers(values: Iterable[float], digits: int = 2) -> str:
    """A list of numbers as plain text: ``[5.35, 1]``, not ``[np.float64(5.35), ...]``."""
    return "[" + ", ".join(f"{round(float(v), digits):g}" for v in values) + "]"
