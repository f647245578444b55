"""The 2D view: a camera straight above the scene, fitted to the field and the network, that Reset View and the
"Top view" command return to.

viser has no orthographic camera, so the view is a perspective camera high
above the ground looking straight down with a narrow field of view. The two
docked panels inset viser's canvas, so the canvas is the free area: the view
fits the field and the network side by side into the canvas's aspect. One
camera, fitted for the narrowest canvas of a window of 1280x720 or more
(``REF_ASPECT``), is viser's ``initial_camera`` (what a new browser starts
with and what Reset View returns to) and what Top view gives every browser
whose canvas is at least that wide; a narrower (taller) canvas gets the
same centre, farther away.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import viser

from finegrain.model import Network

from .layout import LABEL_CHAR_PX, SCALE, Anchor, group_labels, layout

FOV_DEG = 30.0  # a narrow field of view from high above looks nearly orthographic
REF_ASPECT = 0.9  # the canvas between the two panels of a 1280x720 window (652x720 px)
REF_PX = 648.0  # that canvas's width in pixels
MARGIN = 1.05  # room around the content
LABEL_ROOM_M = 1.2 * SCALE  # below the lowest row: the heading labels


@dataclass(frozen=True)
class TopView:
    """A camera straight above the scene (viser's camera fields)."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up_direction: tuple[float, float, float]
    fov: float  # radians, vertical

    def half_height_m(self) -> float:
        """Half the height of the ground (z = 0) the camera sees, in metres."""
        return (self.position[2] - self.look_at[2]) * math.tan(self.fov / 2)

    def project(self, world_xy, width: float, height: float) -> tuple[float, float]:
        """Where the ground point ``world_xy`` is on a canvas of ``width`` x ``height`` pixels (from its top left)."""
        half = self.half_height_m()
        px_per_m = height / 2 / half
        return (width / 2 + (world_xy[0] - self.look_at[0]) * px_per_m,
                height / 2 - (world_xy[1] - self.look_at[1]) * px_per_m)


def content_bounds(field_size: tuple[float, float], units_xy: np.ndarray,
                   labels: Iterable[tuple[str, str, float, float, Anchor]] = ()) -> tuple[float, float, float, float]:
    """(x min, y min, x max, y max) in metres of what the view must show: the field and every unit's circle, with
    the heading labels under the rows, room on the right for a label centred over the last unit, and the labels
    that start right of a unit (``layout.group_labels``' "center-left" ones) whole at the reference canvas."""
    w, h = field_size
    lo, hi = np.array([0.0, 0.0]), np.array([w, h])
    if len(units_xy):
        lo = np.minimum(lo, units_xy.min(axis=0) - [SCALE * 0.6, LABEL_ROOM_M])
        hi = np.maximum(hi, units_xy.max(axis=0) + [SCALE * 2.0, SCALE * 0.6])  # right: a label over the last unit
    x1 = float(hi[0])
    for _, text, x, _, anchor in labels:
        if anchor == "center-left":
            # The text is a fixed number of pixels: at the reference canvas (REF_PX wide, the view MARGIN times
            # the bounds) its metres are k times the bounds' width, so x + k (x1 - x0) <= x1 holds from this x1.
            k = len(text) * LABEL_CHAR_PX * MARGIN / REF_PX
            x1 = max(x1, (x - k * float(lo[0])) / (1.0 - k))
    return float(lo[0]), float(lo[1]), x1, float(hi[1])


def top_view(bounds: tuple[float, float, float, float], aspect: float = REF_ASPECT) -> TopView:
    """The camera that shows ``bounds`` whole on a canvas of ``aspect`` (width / height), or of ``REF_ASPECT`` when
    it is wider: every canvas at least that wide gets the very same view."""
    x0, y0, x1, y1 = bounds
    a = min(aspect, REF_ASPECT) if aspect > 0 else REF_ASPECT
    half = MARGIN * max((y1 - y0) / 2, (x1 - x0) / (2 * a))
    fov = math.radians(FOV_DEG)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return TopView(position=(cx, cy, half / math.tan(fov / 2)), look_at=(cx, cy, 0.0), up_direction=(0.0, 1.0, 0.0),
                   fov=fov)


def fitted_view(field_size: tuple[float, float], net: Network, aspect: float = REF_ASPECT) -> TopView:
    """The 2D view of ``net`` beside a field of ``field_size``: every circle and label, on a canvas of ``aspect``."""
    units = layout(net)
    return top_view(content_bounds(field_size, units, group_labels(net, units)), aspect)


def set_initial(server: viser.ViserServer, view: TopView) -> None:
    """New browsers start with ``view`` and Reset View returns to it."""
    cam = server.initial_camera
    cam.fov, cam.position, cam.look_at, cam.up = view.fov, view.position, view.look_at, view.up_direction


def set_client(client: viser.ClientHandle, view: TopView) -> None:
    """Move one browser's camera to ``view`` (all four fields in one batch)."""
    with client.atomic():
        client.camera.fov = view.fov
        client.camera.position = view.position
        client.camera.look_at = view.look_at
        client.camera.up_direction = view.up_direction


def client_aspect(client: viser.ClientHandle) -> float:
    """The aspect of one browser's canvas, or ``REF_ASPECT`` before it reported one."""
    try:
        return float(client.camera.aspect)
    except (AssertionError, ZeroDivisionError):  # no camera message from that browser yet
        return REF_ASPECT
