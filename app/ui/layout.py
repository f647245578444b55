"""Where things sit in the one viser scene: the field at the origin, the network to its right, the camera above.

World units are metres, z up. The field (the terrain) covers x and y from 0
to its size; the network is laid out right of it, a layout unit (a unit's
``position``) being ``SCALE`` metres. Units without a ``position`` get a row
per group of ``2 * HALF_ROW + 1`` columns, centred on layout x = 0, as in the
paper's figures. The camera looks straight down with a narrow field of view
(viser has no orthographic camera) at a centre chosen so that the field and
the network's rows sit left of the control panel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.model import Network

FIELD_M = 100.0  # the side of the field the network is placed beside (every scenario's terrain)
GAP_M = 10.0  # between the field's right edge and the network's first column
SCALE = 6.0  # metres per layout unit
HALF_ROW = 7.0  # layout x of a row's columns: -HALF_ROW .. +HALF_ROW (the paper's 15 headings)
ORIGIN = np.array([FIELD_M + GAP_M + SCALE * HALF_ROW, 8.0])  # world position of layout (0, 0)
NETWORK_RIGHT_M = ORIGIN[0] + SCALE * HALF_ROW  # world x of a row's last column
PANEL_SHIFT_M = 30.0  # the view's centre moves right by this much: the control panel covers the view's right
CAMERA_X = float((0.0 + NETWORK_RIGHT_M) / 2 + PANEL_SHIFT_M)  # the field's left edge to the rows' right end
FOV_DEG = 30.0  # a narrow field of view from high above looks nearly orthographic
HEIGHT_PER_M = 2.8  # the camera's height per metre of the field's longer side


@dataclass(frozen=True)
class TopView:
    """A camera straight above the scene (viser's ``client.camera`` fields)."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up_direction: tuple[float, float, float]
    fov: float  # radians, vertical

    def half_height_m(self) -> float:
        """Half the height of the ground (z = 0) the camera sees, in metres."""
        return (self.position[2] - self.look_at[2]) * math.tan(self.fov / 2)


def top_view(field_size: tuple[float, float]) -> TopView:
    """The camera that frames the field (of ``field_size`` metres) and the network from above."""
    w, h = field_size
    cy = h / 2
    return TopView(position=(CAMERA_X, cy, HEIGHT_PER_M * max(w, h)), look_at=(CAMERA_X, cy, 0.0),
                   up_direction=(0.0, 1.0, 0.0), fov=math.radians(FOV_DEG))


def to_layout(world_xy) -> list[float]:
    """A world position in the scene as a unit's ``position`` (layout units)."""
    return [round((world_xy[0] - ORIGIN[0]) / SCALE, 2), round((world_xy[1] - ORIGIN[1]) / SCALE, 2)]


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
