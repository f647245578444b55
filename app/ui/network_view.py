"""The network in the viser scene: activation circles, links, tags in flight, group labels.

Laid out beside the field by ``layout`` (each unit's ``position``; units
without one get a row per group, in order). Each unit is an
activation circle whose diameter shows |output|: a filled disc when the
output is positive, an open ring when it is negative. Discs and rings are
two batched meshes whose per-instance scales are updated each frame; links
are one line-segments node re-sent only when the network changes; tags in
flight are one point cloud with a color per tag. Gated units have a square
marker, the winner of each ``wta`` group a gold outline.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser

from app.model import Network
from app.runtime import Snapshot

from .layout import SCALE, layout

RADIUS = 0.45  # layout units: the circle of |output| = 1
POSITIVE, NEGATIVE, OUTLINE = (30, 110, 220), (220, 60, 40), (170, 170, 170)
GATED, WINNER, CLAMPED = (120, 60, 160), (230, 170, 0), (0, 170, 170)
LINK_POS, LINK_NEG, LINK_BACK = np.array([40, 150, 70]), np.array([200, 70, 60]), np.array([150, 90, 200])
TAG_COLORS = [(230, 120, 0), (0, 160, 200), (200, 0, 120), (110, 170, 0), (120, 80, 220), (0, 120, 120)]


def _disc(segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    v = np.vstack([[0, 0, 0], np.c_[np.cos(a), np.sin(a), np.zeros(segments)]]).astype(np.float32)
    f = np.array([[0, 1 + i, 1 + (i + 1) % segments] for i in range(segments)], dtype=np.uint32)
    return v, f


def _ring(inner: float = 0.78, segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    outer = np.c_[np.cos(a), np.sin(a), np.zeros(segments)]
    v = np.vstack([outer, inner * outer]).astype(np.float32)
    f = []
    for i in range(segments):
        j = (i + 1) % segments
        f += [[i, j, segments + i], [j, segments + j, segments + i]]
    return v, np.array(f, dtype=np.uint32)


class NetworkView:
    """Draws the network part of each snapshot. Called from the UI's one writer thread."""

    def __init__(self, server: viser.ViserServer, on_unit_click=None, on_unit_drag=None):
        self.server = server
        self.on_unit_click, self.on_unit_drag = on_unit_click, on_unit_drag
        self._moves: dict[int, tuple[float, float]] = {}  # unit index -> world (x, y) while being dragged
        self._network: Network | None = None
        self._index: dict[str, int] = {}
        self._handles: list = []
        self._legend: viser.GuiMarkdownHandle | None = None
        self.positions = np.zeros((0, 2))
        self.tag_names: list[str] = []

    def _clear(self) -> None:
        for h in self._handles:
            h.remove()
        self._handles = []

    def shows(self, network: Network) -> bool:
        """Whether the scene shows ``network`` (the very object: each revision is a new one)."""
        return network is self._network

    def add_legend(self) -> None:
        """Place the legend (colors, tags in flight) here in the shared panel; it follows each new network."""
        self._legend = self.server.gui.add_markdown(self.legend() if self._network is not None else "")

    def rebuild(self, snap: Snapshot) -> None:
        """Lay out and create the nodes for a new network (an edit, an import, an undo)."""
        self._clear()
        net = snap.network
        self._network = net
        scene = self.server.scene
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
        if n == 0:
            return
        p3 = np.c_[self.positions, np.full(n, 0.05)].astype(np.float32)
        wxyz = np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (n, 1))
        disc_v, disc_f = _disc()
        ring_v, ring_f = _ring()
        common: dict[str, Any] = dict(material="toon3", cast_shadow=False, receive_shadow=False)
        outline = scene.add_batched_meshes_simple(
            "/network/outline", *_ring(0.9), batched_wxyzs=wxyz, batched_positions=p3,
            batched_scales=np.full(n, SCALE * RADIUS, dtype=np.float32),
            batched_colors=np.array([GATED if g else OUTLINE for g in snap.gated], dtype=np.uint8), **common)
        # A click anywhere on a unit's circle (its outline or a transparent pad) selects it.
        pad = scene.add_batched_meshes_simple(
            "/network/pad", disc_v, disc_f, batched_wxyzs=wxyz, batched_positions=p3 - [0, 0, 0.02],
            batched_scales=np.full(n, SCALE * RADIUS, dtype=np.float32), batched_colors=(255, 255, 255),
            opacity=0.02, **common)
        self._disc = scene.add_batched_meshes_simple(
            "/network/positive", disc_v, disc_f, batched_wxyzs=wxyz, batched_positions=p3 + [0, 0, 0.02],
            batched_scales=np.zeros(n, dtype=np.float32), batched_colors=POSITIVE, **common)
        self._ring = scene.add_batched_meshes_simple(
            "/network/negative", ring_v, ring_f, batched_wxyzs=wxyz, batched_positions=p3 + [0, 0, 0.02],
            batched_scales=np.zeros(n, dtype=np.float32), batched_colors=NEGATIVE, **common)
        self._winner = scene.add_batched_meshes_simple(
            "/network/winner", *_ring(0.85), batched_wxyzs=wxyz, batched_positions=p3 + [0, 0, 0.04],
            batched_scales=np.zeros(n, dtype=np.float32), batched_colors=WINNER, **common)
        # A clamped unit (held at a value, an experiment setting) has a thick teal ring inside its outline.
        self._clamped = scene.add_batched_meshes_simple(
            "/network/clamped", *_ring(0.7), batched_wxyzs=wxyz, batched_positions=p3 + [0, 0, 0.05],
            batched_scales=np.zeros(n, dtype=np.float32), batched_colors=CLAMPED, **common)
        self._handles += [outline, pad, self._disc, self._ring, self._winner, self._clamped]
        click, drag = self.on_unit_click, self.on_unit_drag
        for h in (pad, outline):
            if click is not None:
                h.on_click(lambda event: click(event.client, event.instance_index))
            if drag is not None:
                h.on_drag(lambda event: drag(event.client, event.instance_index, event.phase, event.end_position))
        self._meshes = (outline, pad, self._disc, self._ring, self._winner, self._clamped)
        self._moves = {}
        index = net.unit_index()
        if net.links:
            src = np.array([index[link.source] for link in net.links])
            tgt = np.array([index[link.target] for link in net.links])
            w = np.array([link.weight for link in net.links])
            pts = np.stack([np.c_[self.positions[src], np.zeros(len(src))],
                            np.c_[self.positions[tgt], np.zeros(len(tgt))]], axis=1).astype(np.float32)
            base = np.where((w >= 0)[:, None], LINK_POS, LINK_NEG)
            base = np.where(snap.back_links[:, None], LINK_BACK, base)
            # Shade by the size of the weight: faint for small, full for |w| = 1.
            shade = (255 - (255 - base) * (0.35 + 0.65 * np.abs(w))[:, None]).astype(np.uint8)
            colors = np.repeat(shade[:, None, :], 2, axis=1)
            self._handles.append(scene.add_line_segments("/network/links", pts, colors, thickness=1.5,
                                                         thickness_units="screen"))
        for g in net.groups:
            members = [i for i, u in enumerate(net.units) if u.group == g.id]
            if members:
                x, y = self.positions[members].min(axis=0)
                self._handles.append(scene.add_label(f"/network/labels/{g.id}", g.label or g.id,
                                                     position=(x - SCALE * 0.6, y, 0.2)))
        self._tags = scene.add_point_cloud("/network/tags", points=np.zeros((1, 3), dtype=np.float32),
                                           colors=np.zeros((1, 3), dtype=np.uint8), point_size=SCALE * 0.35,
                                           point_shape="circle")
        self._handles.append(self._tags)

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
            for h, z in zip(self._meshes, (0.05, 0.03, 0.07, 0.07, 0.09, 0.10), strict=True):
                h.batched_positions = np.c_[self.positions, np.full(len(self.positions), z)].astype(np.float32)
        o = np.asarray(snap.outputs)
        size = (SCALE * RADIUS * np.abs(o)).astype(np.float32)
        self._disc.batched_scales = np.where(o > 0, size, 0).astype(np.float32)
        self._ring.batched_scales = np.where(o < 0, size, 0).astype(np.float32)
        win = np.zeros(len(o), dtype=np.float32)
        for members in self._wta_groups.values():
            top = members[int(np.argmax(np.asarray(snap.activations)[members]))]
            win[top] = SCALE * RADIUS * 1.15
        self._winner.batched_scales = win
        held = np.zeros(len(o), dtype=np.float32)
        for uid in snap.clamps:
            if uid in self._index:
                held[self._index[uid]] = SCALE * RADIUS * 0.8
        self._clamped.batched_scales = held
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
            self._tags.points = np.full((1, 3), -1000.0, dtype=np.float32)  # none in flight: out of view

    def legend(self) -> str:
        swatch = lambda c: f"<span style='color:rgb{c}'>&#9679;</span>"  # noqa: E731
        tags = " ".join(f"{swatch(TAG_COLORS[k % len(TAG_COLORS)])} {t}" for k, t in enumerate(self.tag_names))
        return (f"{swatch(POSITIVE)} output > 0 (filled) &nbsp; {swatch(NEGATIVE)} output < 0 (ring) &nbsp; "
                f"{swatch(GATED)} gated &nbsp; {swatch(WINNER)} wta winner &nbsp; {swatch(CLAMPED)} clamped"
                f"  \ntags in flight: {tags or 'none'}  \n"
                f"links: {swatch(tuple(map(int, LINK_POS)))} positive {swatch(tuple(map(int, LINK_NEG)))} negative "
                f"{swatch(tuple(map(int, LINK_BACK)))} back")
