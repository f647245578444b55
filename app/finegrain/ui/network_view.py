"""The network in the viser scene: activation circles, links, tags in flight, group and heading labels.

Laid out beside the field by ``layout`` (each unit's ``position``; units
without one get a row per group, in order). Each unit is an
activation circle whose diameter shows |output|: a filled disc when the
output is positive, an open ring when it is negative, over a light base disc
(purple: gated; gold: the winner of its ``wta`` group; teal: clamped) that
takes the clicks and drags. The base discs are plain meshes, one a color
(the unit under the pointer is found from where the click or drag hit the
ground), since software WebGL pays for each instance of a batched mesh; the
discs and rings are two batched meshes; the scales are quantized (1/32 of the
full circle) so that a frame re-sends them only when a circle visibly
changes (viser skips an array equal to the last one sent), and a disc or
ring with nothing to show is moved out of view, where viser's client culls
it, rather than drawn at size 0 (software WebGL pays for its triangles all
the same). Links are flat quads merged into one plain mesh per color
(positive, negative, back, each in ``SHADES`` shades of the weight's size):
a few draws instead of one instance a link, re-sent only when the network
changes; tags in flight are one point cloud with a color per tag. Group labels sit left of their rows,
heading labels (degrees, left turns on the left) under the choice columns.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import viser

from finegrain.model import Network, link_ends
from finegrain.runtime import Snapshot

from .layout import SCALE, group_labels, layout, nearest_unit
from .shapes import disc, discs_mesh, plain_color, ring, segments_mesh
from .text import plain

LABEL_SCALE = 0.75  # labels a little smaller than viser's default: a row is 15 px apart at 1280x720
WIRE_MODIFIER: Literal["shift"] = "shift"  # a drag from a unit with this key held draws a link to where it is released

RADIUS = 0.45  # layout units: the circle of |output| = 1
LINK_WIDTH_M = 0.6  # a link's width: 1.5 px at the fitted view of a 1280x720 window
SHADES = 4  # shades of a link's color, by |weight|: 0.25, 0.5, 0.75 and 1 (each link shown at its bucket's top)
CULL_MAX = 1024  # unit meshes with at most this many instances move the circles with nothing to show out of view
HIDDEN_M = -1000.0  # where instances with nothing to show go: out of every view, so the client culls them
STEPS = 32  # circle sizes shown: |output| rounded to 1/32 (a pixel or less at the default zoom)
POSITIVE, NEGATIVE, BASE = (30, 110, 220), (220, 60, 40), (222, 222, 222)
GATED, WINNER, CLAMPED = (190, 160, 215), (240, 190, 40), (0, 170, 170)
LINK_POS, LINK_NEG, LINK_BACK = np.array([40, 150, 70]), np.array([200, 70, 60]), np.array([150, 90, 200])
TAG_COLORS = [(230, 120, 0), (0, 160, 200), (200, 0, 120), (110, 170, 0), (120, 80, 220), (0, 120, 120)]


class NetworkView:
    """Draws the network part of each snapshot. Called from the UI's one writer thread."""

    def __init__(self, server: viser.ViserServer, on_unit_click=None, on_unit_drag=None, on_unit_wire=None):
        self.server = server
        self.on_unit_click, self.on_unit_drag, self.on_unit_wire = on_unit_click, on_unit_drag, on_unit_wire
        self._moves: dict[int, tuple[float, float]] = {}  # unit index -> world (x, y) while being dragged
        self._network: Network | None = None
        self._index: dict[str, int] = {}
        self._meshes: tuple = ()  # positive discs and negative rings, one instance per unit
        self._bases: dict[str, Any] = {}  # base disc meshes by color: plain and gated (they take clicks and drags)
        self._marks: Any = None  # wta winners and clamped units: a few base discs recolored, one batched mesh
        self._marks_shown: tuple | None = None  # (units, colors) drawn
        self._drags: dict[tuple[int, str], int | None] = {}  # (browser, move or wire) -> the unit its drag holds
        self._capacity = 0  # their instances: at least one per unit, the rest out of view
        self._shown_key: tuple | None = None  # which units' discs and rings are in view
        self._links: dict[str, Any] = {}  # link meshes by name (one a color)
        self._labels: list = []
        self._labels_shown: list | None = None
        self._tags = server.scene.add_point_cloud("/network/tags", points=np.full((1, 3), HIDDEN_M, np.float32),
                                                  colors=np.zeros((1, 3), dtype=np.uint8), point_size=SCALE * 0.35,
                                                  point_shape="circle")
        self._legend: Any = None  # where the legend goes (anything with a ``content``)
        self.positions = np.zeros((0, 2))
        self.tag_names: list[str] = []

    def shows(self, network: Network) -> bool:
        """Whether the scene shows ``network`` (the very object: each revision is a new one)."""
        return network is self._network

    def legend_to(self, target: Any) -> None:
        """Write the legend (colors, tags in flight) into ``target.content``; it follows each new network."""
        self._legend = target

    @property
    def index(self) -> dict[str, int]:
        """Unit id -> index in ``positions``, for the network drawn."""
        return self._index

    def rebuild(self, snap: Snapshot) -> None:
        """Lay out a new network (an edit, an import, an undo) and update the nodes in place: the unit meshes are
        made anew only when the number of units changed, the labels only when they changed, the links keep
        their node. (Removing and re-adding viser's instanced meshes within a few frames, as quick edits did,
        left its client drawing a mesh whose instance-index attribute was not bound yet: the WebGL
        GL_INVALID_OPERATION errors in the console.)"""
        net = snap.network
        self._network = net
        self.positions = layout(net)
        self.tag_names = sorted({u.emitted_tag for u in net.units if u.is_input})
        if self._legend is not None:
            self._legend.content = self.legend()
        self._index = net.unit_index()
        n = len(net.units)
        self._wta_groups: dict[str | None, list[int]] = {}
        for i, u in enumerate(net.units):
            if u.activation == "wta":
                self._wta_groups.setdefault(u.group, []).append(i)
        self._moves = {}
        self._gated = np.asarray(snap.gated, dtype=bool).reshape(-1)
        if n > self._capacity or (n == 0) != (self._capacity == 0):
            self._build_units(capacity(n))
        self._place_units()
        self._draw_links(snap)
        self._draw_labels(net)

    def _pad(self, values: np.ndarray, fill) -> np.ndarray:
        """Per-unit ``values`` for every instance: the instances past the last unit get ``fill``."""
        out = np.full((self._capacity, *values.shape[1:]), fill, dtype=values.dtype)
        out[:len(values)] = values
        return out

    def _place_units(self) -> None:
        """The base discs at their units (moved in place when their number is the same); the discs, rings and marks
        above them follow at the next ``draw``."""
        for name, sel, color in (("plain", ~self._gated, BASE), ("gated", self._gated, GATED)):
            v, f = discs_mesh(self.positions[sel], SCALE * RADIUS, 0.05)
            h = self._bases.get(name)
            if h is not None and len(f) == len(h.faces) and len(f):
                h.vertices = v
                continue
            if h is not None:
                self._bases.pop(name).remove()
            if len(f):
                self._bases[name] = self._base_mesh(f"/network/base_{name}", v, f, color)
        self._shown_key = None
        self._marks_shown = None
        if not len(self.positions) and self._marks is not None:  # no units (draw skips them): no marks either
            self._draw_marks([], set())

    def _base_mesh(self, name: str, v: np.ndarray, f: np.ndarray, color) -> Any:
        """A plain mesh of base discs that takes clicks and drags for the unit under the pointer."""
        h = self.server.scene.add_mesh_simple(name, v, f, color=plain_color(color), material="toon3", cast_shadow=False,
                                              receive_shadow=False)
        click, drag, wire = self.on_unit_click, self.on_unit_drag, self.on_unit_wire
        if click is not None:
            h.on_click(lambda event: click(event.client, self._unit_on_ray(event.ray_origin, event.ray_direction)))
        if drag is not None:
            h.on_drag(lambda event: drag(event.client, self._dragged(event, "move"), event.phase, event.end_position))
        if wire is not None:
            h.on_drag("left", modifier=WIRE_MODIFIER)(
                lambda event: wire(event.client, self._dragged(event, "wire"), event.phase, event.end_position))
        return h

    def _dragged(self, event, kind: str) -> int | None:
        """The unit a drag holds: the one under the pointer where it started, kept to its end (the unit follows
        the pointer, so the start point is soon off its circle)."""
        key = (event.client_id, kind)
        if event.phase == "start" or key not in self._drags:
            self._drags[key] = self._unit_at(event.start_position)
        return self._drags.pop(key) if event.phase == "end" else self._drags[key]

    def forget(self, client_id: int) -> None:
        """A browser left: the drags it held go (one that left mid-drag sends no end)."""
        for key in [k for k in list(self._drags) if k[0] == client_id]:
            self._drags.pop(key, None)

    def _unit_at(self, world) -> int | None:
        """The unit whose circle holds the ground point ``world`` (where a drag started), if any."""
        return None if world is None else nearest_unit(self.positions, (world[0], world[1]))

    def _unit_on_ray(self, origin, direction) -> int | None:
        """The unit whose circle a click's ray meets on the ground, if any."""
        if origin is None or direction is None or abs(direction[2]) < 1e-9:
            return None
        t = -origin[2] / direction[2]
        return self._unit_at((origin[0] + t * direction[0], origin[1] + t * direction[1]))

    def _at(self, z: float) -> np.ndarray:
        return np.c_[self.positions, np.full(len(self.positions), z)].astype(np.float32)

    def _build_units(self, cap: int) -> None:
        """The discs and rings of |output|, ``cap`` instances each, all out of view until the next ``draw``."""
        for h in self._meshes:
            h.remove()
        self._meshes, self._capacity = (), cap
        if cap == 0:
            return
        scene = self.server.scene
        hidden = np.full((cap, 3), HIDDEN_M, dtype=np.float32)
        wxyz = np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (cap, 1))
        disc_v, disc_f = disc()
        ring_v, ring_f = ring()
        common: dict[str, Any] = dict(material="toon3", cast_shadow=False, receive_shadow=False, lod="off")
        self._disc = scene.add_batched_meshes_simple(
            "/network/positive", disc_v, disc_f, batched_wxyzs=wxyz, batched_positions=hidden,
            batched_scales=np.zeros(cap, dtype=np.float32), batched_colors=POSITIVE, **common)
        self._ring = scene.add_batched_meshes_simple(
            "/network/negative", ring_v, ring_f, batched_wxyzs=wxyz, batched_positions=hidden,
            batched_scales=np.zeros(cap, dtype=np.float32), batched_colors=NEGATIVE, **common)
        self._meshes = (self._disc, self._ring)
        self._shown_key = None

    def _draw_links(self, snap: Snapshot) -> None:
        """All links as flat quads, one mesh a color (its kind and shade); the meshes of colors gone are removed."""
        net = snap.network
        meshes: dict[str, tuple] = {}
        if net.links:
            ends = link_ends(net)  # (arrays: a big network's Link objects are not made)
            src, tgt, w = ends.source, ends.target, ends.weight
            kind = np.where(snap.back_links, 2, np.where(w >= 0, 0, 1))
            level = np.clip(np.ceil(np.abs(w) * SHADES), 1, SHADES).astype(int)
            for k, base in enumerate((LINK_POS, LINK_NEG, LINK_BACK)):
                for lv in range(1, SHADES + 1):
                    sel = (kind == k) & (level == lv)
                    if sel.any():
                        # Shade by the size of the weight: faint for small, full for |w| = 1.
                        color = plain_color(255 - (255 - base) * (0.35 + 0.65 * lv / SHADES))
                        v, f = segments_mesh(self.positions[src[sel]], self.positions[tgt[sel]], LINK_WIDTH_M, 0.0)
                        meshes[f"/network/links/{k}_{lv}"] = (v, f, color)
        for name in set(self._links) - set(meshes):
            self._links.pop(name).remove()
        for name, (v, f, color) in meshes.items():
            self._links[name] = self.server.scene.add_mesh_simple(name, v, f, color=color, material="toon3",
                                                                  cast_shadow=False, receive_shadow=False)

    def _draw_labels(self, net: Network) -> None:
        """Group labels beside their rows, heading labels under the columns: re-made only when they changed."""
        labels = [(f"/network/labels/{gid}", text, x, y, anchor)
                  for gid, text, x, y, anchor in group_labels(net, self.positions)]
        labels += [(f"/network/headings/{k}", text, x, y, "top-center")
                   for k, (x, y, text) in enumerate(heading_labels(net, self.positions))]
        if labels == self._labels_shown:
            return
        for h in self._labels:
            h.remove()
        self._labels_shown = labels
        self._labels = [self.server.scene.add_label(name, text, position=(x, y, 0.2), anchor=anchor,
                                                    font_screen_scale=LABEL_SCALE)
                        for name, text, x, y, anchor in labels]

    def preview_move(self, index: int, world_xy: tuple[float, float]) -> None:
        """Show a unit being dragged at ``world_xy`` until the edit that moves it arrives (drawn by the next
        frame: this is called from viser's threads, the scene is written by the UI's one writer)."""
        self._moves[index] = world_xy

    def draw(self, snap: Snapshot) -> None:
        """Per frame: circle sizes, wta winners, tags in flight; a dragged unit's circles."""
        if not self.shows(snap.network):
            self.rebuild(snap)
        if not len(self.positions):
            return
        if self._moves:
            moves, self._moves = self._moves, {}
            for i, xy in moves.items():
                if i < len(self.positions):
                    self.positions[i] = xy
            self._place_units()
        o = np.asarray(snap.outputs)
        size = (SCALE * RADIUS / STEPS * np.round(STEPS * np.clip(np.abs(o), 0.0, 1.0))).astype(np.float32)
        positive, negative = (o > 0) & (size > 0), (o < 0) & (size > 0)
        self._disc.batched_scales = self._pad(np.where(positive, size, 0).astype(np.float32), 0.0)
        self._ring.batched_scales = self._pad(np.where(negative, size, 0).astype(np.float32), 0.0)
        # Only the circles with something to show are in view (re-sent when that changes; past CULL_MAX units the
        # positions would cost more on the wire than the culling saves: all stay at their units).
        cull = self._capacity <= CULL_MAX
        key = (positive.tobytes(), negative.tobytes()) if cull else (b"", b"")
        if key != self._shown_key:
            self._shown_key = key
            top = self._at(0.07)
            show_disc, show_ring = (positive, negative) if cull else (np.ones(len(o), bool),) * 2
            self._disc.batched_positions = self._pad(np.where(show_disc[:, None], top, HIDDEN_M), HIDDEN_M)
            self._ring.batched_positions = self._pad(np.where(show_ring[:, None], top, HIDDEN_M), HIDDEN_M)
        acts = np.asarray(snap.activations)
        winners = {members[int(np.argmax(acts[members]))] for members in self._wta_groups.values() if len(acts)}
        # A clamped unit (held at a value: an experiment setting) is teal, over a winner's gold.
        clamped = {self._index[uid] for uid in snap.clamps if uid in self._index}
        self._draw_marks(sorted(winners | clamped), clamped)
        pts, cols = [], []
        for uid, tags in snap.tags.items():
            at = self._index.get(uid)
            if at is None or not tags:
                continue
            k = self.tag_names.index(tags[0]) if tags[0] in self.tag_names else 0
            x, y = self.positions[at]
            pts.append((x + SCALE * 0.35, y + SCALE * 0.35, 0.3))
            cols.append(TAG_COLORS[k % len(TAG_COLORS)])
        if pts:
            self._tags.points = np.array(pts, dtype=np.float32)
            self._tags.colors = np.array(cols, dtype=np.uint8)
        else:
            self._tags.points = np.full((1, 3), HIDDEN_M, dtype=np.float32)  # none in flight: out of view

    def _draw_marks(self, units: list[int], clamped: set[int]) -> None:
        """Base discs recolored (gold: wta winners; teal: clamped units, over a winner's gold): a batched mesh of a
        few instances (one a wta group and a clamp) over the base discs, moved only when the units change."""
        colors = tuple(CLAMPED if i in clamped else WINNER for i in units)
        if (tuple(units), colors) == self._marks_shown:
            return
        self._marks_shown = (tuple(units), colors)
        cap = capacity(len(units))
        if self._marks is None or len(self._marks.batched_positions) < cap:
            if self._marks is not None:
                self._marks.remove()
            v, f = disc()
            self._marks = self.server.scene.add_batched_meshes_simple(
                "/network/marks", v, f, batched_wxyzs=np.tile(np.array([1, 0, 0, 0], np.float32), (cap, 1)),
                batched_positions=np.full((cap, 3), HIDDEN_M, np.float32),
                batched_scales=np.full(cap, SCALE * RADIUS, np.float32), batched_colors=np.zeros((cap, 3), np.uint8),
                material="toon3", cast_shadow=False, receive_shadow=False, lod="off")
        cap = len(self._marks.batched_positions)
        pos = np.full((cap, 3), HIDDEN_M, np.float32)
        col = np.zeros((cap, 3), np.uint8)
        if units:
            pos[:len(units)] = np.c_[self.positions[units], np.full(len(units), 0.06)]
            col[:len(units)] = colors
        self._marks.batched_positions, self._marks.batched_colors = pos, col

    def legend(self) -> str:
        swatch = lambda c: f"<span style='color:rgb{c}'>&#9679;</span>"  # noqa: E731
        tags = " ".join(f"{swatch(TAG_COLORS[k % len(TAG_COLORS)])} {plain(t)}" for k, t in enumerate(self.tag_names))
        return (f"{swatch(POSITIVE)} output > 0 (filled) &nbsp; {swatch(NEGATIVE)} output < 0 (ring)  \n"
                f"{swatch(GATED)} gated (update\\_on) &nbsp; {swatch(WINNER)} wta winner &nbsp; "
                f"{swatch(CLAMPED)} clamped  \n"
                f"links: {swatch(tuple(map(int, LINK_POS)))} positive {swatch(tuple(map(int, LINK_NEG)))} negative "
                f"{swatch(tuple(map(int, LINK_BACK)))} back  \ntags in flight: {tags or 'none'}")


def capacity(n: int) -> int:
    """Instances of the unit meshes for ``n`` units: room to grow (a power of two, at least 64), so that adding
    units does not re-make them."""
    return 0 if n == 0 else max(64, 1 << math.ceil(math.log2(n * 1.25)))


def heading_labels(net: Network, positions: np.ndarray) -> list[tuple[float, float, str]]:
    """(x, y, text) of the heading labels: the degrees of every other column of the network's choice group
    (``meta.arbitration.fusion_group``, one unit per ``meta.headings_deg``), under the lowest unit of the column,
    and a line that says which side is left."""
    meta = net.meta or {}
    headings = meta.get("headings_deg")
    group = (meta.get("arbitration") or {}).get("fusion_group")
    members = [i for i, u in enumerate(net.units) if u.group == group] if group else []
    if not isinstance(headings, list) or len(members) != len(headings) or len(members) < 2:
        return []
    bottom = positions[:, 1].min() - SCALE * 0.55
    out = [(float(positions[i, 0]), float(bottom), f"{h:+g}°" if h else "0°")
           for k, (i, h) in enumerate(zip(members, headings, strict=True)) if k % 2 == 0 or k == len(members) - 1]
    xs = positions[members, 0]
    left_first = headings[int(np.argmin(xs))] > headings[int(np.argmax(xs))]
    side = "◀ left turns (+)        right turns (−) ▶" if left_first else "◀ right turns (−)        left turns (+) ▶"
    out.append((float(xs.mean()), float(bottom - SCALE * 0.6), side))
    return out
