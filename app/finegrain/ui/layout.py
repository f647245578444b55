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

from typing import Literal

import numpy as np

from finegrain.model import Network

FIELD_M = 100.0  # the side of the field the network is placed beside (every scenario's terrain)
GAP_M = 64.0  # between the field's right edge and the network's first column: room for the group labels (the
# longest, UNSAFE RIGHT NEIGHBOR, at the first view of a 1280x720 window)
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


# A label's characters: viser draws labels at a fixed screen size, 5.8 px a character at the UI's LABEL_SCALE
# (0.75); the first view of a 1280x720 window shows the shipped networks at 1.8-2.1 px a metre.
LABEL_CHAR_PX = 5.8
LABEL_CHAR_M = 3.2


Anchor = Literal["center-left", "center-right", "bottom-center", "top-center"]  # "top-center": the heading labels


def group_labels(net: Network, positions: np.ndarray) -> list[tuple[str, str, float, float, Anchor]]:
    """(group id, text, x, y, anchor) of every group's label, placed so that it covers no unit's circle:

    - a row (a place-coded group) and a single unit with nothing left of it in its row: left of it;
    - a single unit beside the network (right of every row's last column, as level 1's memory and level 3's
      units are): right of it, when its row is free that far; so no label of them crosses the links that run
      from them into the rows;
    - otherwise above it (MOVEMENT beside SAFE TRAJECTORY)."""
    members: dict[str, list[int]] = {}
    for i, u in enumerate(net.units):
        if u.group is not None:
            members.setdefault(u.group, []).append(i)
    in_rows = [i for m in members.values() if len(m) > 2 for i in m]
    rows_end = float(positions[in_rows, 0].max()) if in_rows else -np.inf
    out: list[tuple[str, str, float, float, Anchor]] = []
    for g in net.groups:
        m = members.get(g.id)
        if not m:
            continue
        text = g.label or g.id
        x0, x1 = positions[m, 0].min(), positions[m, 0].max()
        y = float(np.median(positions[m, 1]))
        others = np.delete(positions, m, axis=0)
        in_row = np.abs(others[:, 1] - y) < SCALE * 0.5 if len(others) else np.zeros(0, bool)
        if len(m) == 1 and x0 > rows_end:
            reach = x1 + SCALE * 0.7 + LABEL_CHAR_M * len(text) + SCALE * 0.5
            if not np.any(in_row & (others[:, 0] > x1) & (others[:, 0] < reach)):
                out.append((g.id, text, float(x1 + SCALE * 0.7), y, "center-left"))
                continue
        if np.any(in_row & (others[:, 0] < x0)):
            out.append((g.id, text, float((x0 + x1) / 2), float(positions[m, 1].max() + SCALE * 0.5), "bottom-center"))
        else:
            out.append((g.id, text, float(x0 - SCALE * 0.7), y, "center-right"))
    return out


def nearest_unit(positions: np.ndarray, xy, within: float = SCALE * 0.45) -> int | None:
    """The index of the unit whose circle holds ``xy``, if any."""
    if not len(positions):
        return None
    dist = np.linalg.norm(positions - np.asarray(xy)[:2], axis=1)
    k = int(np.argmin(dist))
    return k if dist[k] <= within else None
