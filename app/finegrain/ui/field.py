"""The field in the viser scene: terrain, goal, vehicle and its trail, the VMT fan, the gradient field, the heading.

The terrain is drawn once per episode (a snapshot's terrain is immutable: a
new one means a reset): the ground, the rocks as flat discs merged into one
plain mesh per color (a top view needs no cylinders), a box per wall.
The gradient field is one flat mesh of arrows, three triangles each (as
screen-space line segments, 18 triangles an arrow, its 350 arrows were a
quarter of a software render).
Each frame moves the vehicle and rewrites only the overlays whose data
changed, and a pose is re-sent only when it moved by more than a few
centimetres or a degree (less is not a pixel at the fitted view), so a paused
or stopped vehicle costs no render. Called from the UI's one writer thread.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser

from finegrain.runtime import Snapshot

from .shapes import arrows_mesh, discs_mesh, plain_color

KNOWN, UNKNOWN, VEHICLE, GOAL = (70, 70, 70), (235, 140, 30), (30, 90, 200), (210, 30, 30)
TRAIL, VMT_CLEAR, VMT_BLOCKED = (90, 140, 230), (60, 170, 90), (220, 50, 40)
FIELD, HEADING, GROUND = (165, 165, 210), (20, 20, 20), (235, 235, 225)
FIELD_ARROW_M, FIELD_WIDTH_M = 2.5, 0.4  # a gradient arrow's length and its shaft's width (a pixel at 1280x720)
_TRAIL_POINTS = 400
TRAIL_DOT_M = 0.8  # the trail's dots (2 px at 1280x720), 0.5 m apart
POSE_M = 0.1  # a pose is re-sent when it moved this much (a third of a pixel at the fitted view) or a degree
_HIDDEN = np.full((1, 2, 3), -1000.0, dtype=np.float32)  # a line-segments node with nothing to show
_FLAT: dict[str, Any] = dict(material="toon3", cast_shadow=False, receive_shadow=False)  # flat, no shadow stripes


def _segments(a: np.ndarray, b: np.ndarray, z: float) -> np.ndarray:
    """(N, 2, 3) float32 segments from 2D start and end points, at height z."""
    n = len(a)
    if n == 0:
        return _HIDDEN
    return np.stack([np.c_[a, np.full(n, z)], np.c_[b, np.full(n, z)]], axis=1).astype(np.float32)


def _arrows(arrows: np.ndarray, length: float = 2.5, z: float = 0.02) -> np.ndarray:
    """Arrows (x, y, dx, dy; unit directions) centred on their points, as three line segments each: the shaft and
    the two strokes of its head (the chosen heading: one arrow, a constant width on screen)."""
    d = arrows[:, 2:]
    tail, tip = arrows[:, :2] - d * length / 2, arrows[:, :2] + d * length / 2
    side = np.c_[-d[:, 1], d[:, 0]]
    back = tip - d * length * 0.35
    return np.concatenate([_segments(tail, tip, z), _segments(tip, back + side * length * 0.22, z),
                           _segments(tip, back - side * length * 0.22, z)])


def _yaw(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


class FieldView:
    """Draws the vehicle's world of each snapshot: what the field holds and what the vehicle senses and chose."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        scene = server.scene
        self._terrain: object = None  # the terrain drawn (the very object)
        self._obstacles: list = []
        self._vehicle = scene.add_box("/vehicle", color=VEHICLE, dimensions=(2.5, 1.5, 0.6), **_FLAT)
        self._goal = scene.add_icosphere("/goal", radius=1.2, color=GOAL, **_FLAT)
        lines: dict[str, Any] = dict(thickness_units="screen")
        # The trail as dots every 0.5 m that touch (one plain draw; as 400 line segments, one instance each, it
        # cost software WebGL a fifth of a render by the end of an episode).
        self._trail = scene.add_point_cloud("/trail", points=_HIDDEN[0, :1], colors=TRAIL, point_size=TRAIL_DOT_M,
                                            point_shape="circle")
        self._vmt = scene.add_line_segments("/vmt/fan", _HIDDEN, VMT_CLEAR, thickness=1.5, **lines)
        self._vmt_hits = scene.add_point_cloud("/vmt/hits", points=_HIDDEN[0, :1], colors=VMT_BLOCKED,
                                               point_size=0.8, point_shape="diamond")
        self._field: Any = None  # the gradient field's mesh, when there is one
        self._heading = scene.add_line_segments("/heading", _HIDDEN, HEADING, thickness=3.0, **lines)
        self._trail_xy: list[tuple[float, float]] = []
        self._pose_key: tuple | None = None  # the quantized pose drawn
        self._heading_key: tuple | None = None
        self._vmt_key: list | None = None  # the pose of the VMT drawn
        self._field_key: np.ndarray | None = None  # the arrows drawn

    def draw(self, snap: Snapshot) -> None:
        """The terrain when it is new, the vehicle's pose, then the overlays."""
        if snap.terrain is not self._terrain:
            self._draw_terrain(snap.terrain)
            self._terrain = snap.terrain
        x, y, a = snap.pose
        key = (round(x / POSE_M), round(y / POSE_M), round(math.degrees(a)))
        if key != self._pose_key:
            self._pose_key = key
            self._vehicle.position = (x, y, 0.3)
            self._vehicle.wxyz = _yaw(a)
        self._draw_trail(x, y, snap.time_s)
        self._draw_vmt(snap.vmt)
        if snap.field_arrows is not self._field_key:
            self._field_key = snap.field_arrows
            self._draw_field(snap.field_arrows)
        # The chosen heading, its length by the speed command (quantized like the pose).
        heading = (key, round(snap.chosen_deg), round(20 * max(0.0, snap.speed_command)))
        if heading != self._heading_key:
            self._heading_key = heading
            h = a + math.radians(snap.chosen_deg)
            length = 1.5 + 8.0 * max(0.0, snap.speed_command)
            c, sn = math.cos(h), math.sin(h)
            self._heading.points = _arrows(np.array([[x + c * length / 2, y + sn * length / 2, c, sn]]), length, 0.7)

    def _draw_field(self, arrows: np.ndarray | None) -> None:
        """The gradient field as one mesh (made anew for each field: a field changes with the goal or the map)."""
        if self._field is not None:
            self._field.remove()
            self._field = None
        if arrows is not None and len(arrows):
            v, f = arrows_mesh(arrows, FIELD_ARROW_M, FIELD_WIDTH_M, 0.02)
            self._field = self.server.scene.add_mesh_simple("/field", v, f, color=plain_color(FIELD), **_FLAT)

    def _draw_terrain(self, terrain) -> None:
        scene = self.server.scene
        for handle in self._obstacles:
            handle.remove()
        self._obstacles = []
        w, h = terrain.size
        self._obstacles.append(scene.add_box("/terrain/ground", color=GROUND, dimensions=(w, h, 0.05),
                                             position=(w / 2, h / 2, -0.05), **_FLAT))
        for known, color in ((True, KNOWN), (False, UNKNOWN)):  # one plain mesh of discs per color: one draw each
            rocks = [r for r in terrain.rocks if r.known == known]
            if rocks:
                v, f = discs_mesh(np.array([r.center for r in rocks]), np.array([r.radius for r in rocks]), 0.02)
                self._obstacles.append(scene.add_mesh_simple(f"/terrain/rocks_{'known' if known else 'unknown'}",
                                                             v, f, color=plain_color(color), **_FLAT))
        for i, wall in enumerate(terrain.walls):
            a, b = np.array(wall.a), np.array(wall.b)
            length = float(np.linalg.norm(b - a))
            mid = (a + b) / 2
            self._obstacles.append(scene.add_box(
                f"/terrain/wall_{i}", color=KNOWN if wall.known else UNKNOWN,
                dimensions=(length, wall.thickness, 1.0), position=(mid[0], mid[1], 0.5),
                wxyz=_yaw(math.atan2(b[1] - a[1], b[0] - a[0])), **_FLAT))
        self._goal.position = (terrain.goal[0], terrain.goal[1], 0.6)

    def _draw_trail(self, x: float, y: float, time_s: float) -> None:
        """Where the vehicle went: a point every 0.5 m, the last 400; a reset (or a jump) starts over."""
        if time_s == 0.0 or (self._trail_xy and math.dist(self._trail_xy[-1], (x, y)) > 20.0):
            self._trail_xy = []
        if not self._trail_xy or math.dist(self._trail_xy[-1], (x, y)) > 0.5:
            self.set_trail(self._trail_xy + [(x, y)])

    def set_trail(self, xy: list[tuple[float, float]]) -> None:
        """Show ``xy`` as where the vehicle went (a recorded tick's trail up to it); frames extend it."""
        self._trail_xy = list(xy)[-_TRAIL_POINTS:]
        if len(self._trail_xy) >= 2:
            t = np.array(self._trail_xy)
            self._trail.points = np.c_[t, np.full(len(t), 0.01)].astype(np.float32)
        else:
            self._trail.points = _HIDDEN[0, :1]

    def _draw_vmt(self, vmt: dict | None) -> None:
        """The last VMT fan: each trajectory to its safe length, green when clear, red with a diamond at its end
        when blocked; redrawn only when a new VMT came."""
        if vmt is not None and vmt["pose"] != self._vmt_key:
            self._vmt_key = vmt["pose"]
            vx, vy, va = vmt["pose"]
            h = va + np.radians(vmt["headings_deg"])
            d = np.asarray(vmt["distance_m"]) + 1.25  # from the vehicle's centre to its front's safe end
            ends = np.c_[vx + d * np.cos(h), vy + d * np.sin(h)]
            blocked = np.asarray(vmt["blocked"], dtype=bool)
            self._vmt.points = _segments(np.tile([vx, vy], (len(h), 1)), ends, 0.03)
            self._vmt.colors = np.repeat(np.where(blocked[:, None], VMT_BLOCKED, VMT_CLEAR)[:, None, :], 2,
                                         axis=1).astype(np.uint8)
            hits = ends[blocked]
            self._vmt_hits.points = (np.c_[hits, np.full(len(hits), 0.1)].astype(np.float32) if len(hits)
                                     else _HIDDEN[0, :1])
        elif vmt is None and self._vmt_key is not None:
            self._vmt_key = None
            self._vmt.points, self._vmt_hits.points = _HIDDEN, _HIDDEN[0, :1]
