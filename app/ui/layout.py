"""Where things sit in the one viser scene: the field at the origin, the network to its right.

World units are metres, z up. The field (the terrain) covers x and y from 0
to its size; the network is laid out right of it, a layout unit (a unit's
``position``) being ``SCALE`` metres, layout x to the right and y up as on
screen. Units without a ``position`` get a row per group of
``2 * HALF_ROW + 1`` columns, centred on layout x = 0, as in the paper's
figures. The gap between the field and the network holds the group labels
(beside their rows). The camera is ``camera``'s.
"""

from __future__ import annotations

import numpy as np

from app.model import Network

FIELD_M = 100.0  # the side of the field the network is placed beside (every scenario's terrain)
GAP_M = 50.0  # between the field's right edge and the network's first column: room for the group labels
SCALE = 6.0  # metres per layout unit
HALF_ROW = 7.0  # layout x of a row's columns: -HALF_ROW .. +HALF_ROW (the paper's 15 headings)
ORIGIN = np.array([FIELD_M + GAP_M + SCALE * HALF_ROW, 8.0])  # world position of layout (0, 0)


def to_layout(world_xy) -> list[float]:
    """A world position in the scene as a unit's ``position`` (layout units)."""
    return [round(float(world_xy[0] - ORIGIN[0]) / SCALE, 2), round(float(world_xy[1] - ORIGIN[1]) / SCALE, 2)]


def layout(net: Network) -> np.ndarray:
    """World (x, y) of every unit: its ``position``, else a row per group in order."""
    pos = np.zeros((len(net.units), 2))
    rows: dict[str | None, int] = {}
    counts: dict[str | None, int] = {}
    known = [u.position for u in net.units if u.position is not None]
    top = max((p[1] for p in known), default=-1.0) + 1.5
    for i, u in enumerate(net.units):
        if u.position is not None:
            pos[i] = u.position
            continue
        row = rows.setdefault(u.group, len(rows))
        k = counts.get(u.group, 0)
        counts[u.group] = k + 1
        pos[i] = (k - HALF_ROW, top + 1.2 * row)
    return ORIGIN + SCALE * pos


def nearest_unit(positions: np.ndarray, xy, within: float = SCALE * 0.45) -> int | None:
    """The index of the unit whose circle holds ``xy``, if any."""
    if not len(positions):
        return None
    dist = np.linalg.norm(positions - np.asarray(xy)[:2], axis=1)
    k = int(np.argmin(dist))
    return k if dist[k] <= within else None
