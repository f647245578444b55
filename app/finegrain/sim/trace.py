"""The trace of an episode, one row per control tick: what ``run --trace`` writes and the recording exports.

Columns, in this order (``TRACE_COLUMNS``, then one per unit, by id):
``tick``, ``time_s``, ``x``, ``y`` (m), ``heading_rad`` (not wrapped),
``turn_cmd_deg`` (the heading to turn to, relative to the vehicle's heading:
the env action's turn times 180), ``speed_cmd_mps`` (the commanded speed: the
action's speed times the vehicle's maximum), ``vmt_new`` (1: a VMT was taken
at the end of this tick; its distances are the LENGTH units' outputs times
the sensor range from the next tick on), then every unit's output after the
tick. A unit that did not exist at a tick (the network was edited) is empty
in CSV and NaN in ``.npz``.

``.csv``: a header row of the column names, numbers with 10 significant
digits. ``.npz`` (compressed, exact): one array per column of
``TRACE_COLUMNS``, ``outputs`` (ticks x units) and ``unit_ids``.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

TRACE_COLUMNS = ("tick", "time_s", "x", "y", "heading_rad", "turn_cmd_deg", "speed_cmd_mps", "vmt_new")
TRACE_FORMATS = ("csv", "npz")


def write_trace(out: str | Path | BinaryIO, fmt: str, columns: Mapping[str, np.ndarray], unit_ids: Sequence[str],
                outputs: np.ndarray) -> None:
    """Write one row per tick: ``columns`` (every name of ``TRACE_COLUMNS``, one value per tick) and
    ``outputs`` (ticks x units, in ``unit_ids`` order) as ``fmt`` (``csv`` or ``npz``) to a path or a
    binary file."""
    if fmt not in TRACE_FORMATS:
        raise ValueError(f"trace format: expected one of {', '.join(TRACE_FORMATS)}, got {fmt!r}")
    missing = [c for c in TRACE_COLUMNS if c not in columns]
    if missing:
        raise ValueError(f"trace columns: missing {', '.join(missing)}")
    n = len(columns["tick"])
    outputs = np.asarray(outputs).reshape(n, len(unit_ids))
    if fmt == "npz":
        # Any: mypy cannot tell these keys from savez's own keywords (allow_pickle)
        arrays: dict[str, Any] = {c: np.asarray(columns[c]) for c in TRACE_COLUMNS}
        np.savez_compressed(out, **arrays, outputs=outputs, unit_ids=np.array(list(unit_ids), dtype=str))
        return
    table = np.column_stack([np.asarray(columns[c], dtype=np.float64) for c in TRACE_COLUMNS]
                            + [outputs.astype(np.float64)]) if n else np.zeros((0, len(TRACE_COLUMNS) + len(unit_ids)))
    text = io.StringIO()
    np.savetxt(text, table, delimiter=",", fmt="%.10g")
    body = text.getvalue().replace("nan", "")  # numbers only here: a unit that did not exist is empty
    data = (",".join([*TRACE_COLUMNS, *unit_ids]) + "\n" + body).encode()
    if isinstance(out, (str, Path)):
        Path(out).write_bytes(data)
    else:
        out.write(data)


def trace_bytes(fmt: str, columns: Mapping[str, np.ndarray], unit_ids: Sequence[str], outputs: np.ndarray) -> bytes:
    """``write_trace`` into memory (a download)."""
    buf = io.BytesIO()
    write_trace(buf, fmt, columns, unit_ids, outputs)
    return buf.getvalue()
