"""The benchmarks behind ``finegrain bench NAME``, one module a bench.

Each module ``finegrain/bench/NAME.py`` named in ``BENCHES`` has
``add_arguments(parser)`` (its own flags, each with help text) and
``main(args) -> int``. Its docstring's first line (after a leading
"``finegrain bench NAME``:") is its line in ``finegrain bench --help``, and
the whole docstring heads its ``--help``. ``finegrain.cli`` imports the
module only when that bench runs or its ``--help`` is asked, so this file
imports nothing heavy.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any

BENCHES: tuple[str, ...] = ("engine", "sim", "serve", "ui", "soak", "record", "memory", "studies")


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def seconds_flag(parser: argparse.ArgumentParser, what: str, default: float | None) -> None:
    """``--seconds``: how long the bench measures ``what``."""
    parser.add_argument("--seconds", type=_seconds, default=default,
                        help=f"how long {what}" + ("" if default is None else f" (default {default:g})"))


def json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the results as JSON")


def report(args: argparse.Namespace, result: Any, format: Callable[[Any], str]) -> int:
    """Print the bench's result, as JSON with ``--json``, else as its ``format`` writes it."""
    print(json.dumps(result, indent=2) if args.json else format(result))
    return 0
