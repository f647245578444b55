"""Per browser: the selected unit, its inspector (functions, state, incoming links) and its history plot.

Each browser has its own selection and its own "Selected unit" folder
(viser's ``client.gui``); they are dropped when the browser leaves. Every
unit is sampled (4 times a second, the last 75 s), so a unit's history is
there the moment it is clicked, and it follows the unit by id across edits.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np
import viser

from app.runtime import Snapshot

from .text import plain

HISTORY = 300  # samples of every unit kept for the selected-unit plot: 75 s at 4 Hz


def describe(snap: Snapshot, uid: str) -> str:
    """The inspector's markdown for unit ``uid`` in ``snap``: its functions, state, tags and every incoming link
    with its weight and its contribution ``O_i * W_ij`` now."""
    net = snap.network
    units = {u.id: (i, u) for i, u in enumerate(net.units)}
    if uid not in units:
        return f"*unit {plain(uid)} is gone*"
    i, u = units[uid]
    groups = {g.id: g for g in net.groups}
    behavior = groups[u.group].behavior if u.group in groups else None
    o = np.asarray(snap.outputs)
    lines = [f"**{plain(uid)}** ({u.kind})", f"group {plain(u.group or '-')}, behavior {plain(behavior or '-')}"]
    if u.is_input:
        lines.append(f"emits tag `{u.emitted_tag}`")
    else:
        out = u.output_fn.model_dump(exclude_unset=True)
        lines.append(f"activation `{u.activation_fn}`, output `{out}`")
        lines.append(f"update\\_on {plain(', '.join(u.update_on)) if u.update_on else 'always'}")
    tags = plain(", ".join(snap.tags.get(uid, []))) or "none"
    lines.append(f"A = {snap.activations[i]:+.3f}, O = {o[i]:+.3f}, tags {tags}")
    incoming = [(link.source, link.weight) for link in net.links if link.target == uid]
    if incoming:
        lines.append("| from | weight | O*W now |\n| --- | --- | --- |")
        lines[-1] += "".join(f"\n| {plain(s)} | {w:+.3f} | {o[units[s][0]] * w:+.3f} |" for s, w in incoming[:20])
    return "  \n".join(lines)


class UnitHistory:
    """Time, activation and output of every unit, sampled from snapshots (the last ``HISTORY`` samples)."""

    def __init__(self, depth: int = HISTORY):
        self._samples: deque = deque(maxlen=depth)  # (time, unit ids, activations, outputs)

    def sample(self, snap: Snapshot) -> bool:
        """Keep ``snap``'s values; a reset (time went back) starts over. False when paused (nothing new)."""
        if self._samples and snap.time_s < self._samples[-1][0]:
            self._samples.clear()
        if self._samples and snap.time_s == self._samples[-1][0]:
            return False
        self._samples.append((snap.time_s, snap.unit_ids, np.asarray(snap.activations, dtype=np.float32),
                              np.asarray(snap.outputs, dtype=np.float32)))
        return True

    def of(self, uid: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Time, activation and output of one unit over the kept samples (across edits, by id)."""
        rows, index_of = [], {}
        for t, ids, acts, outs in self._samples:
            if ids not in index_of:
                index_of[ids] = {u: k for k, u in enumerate(ids)}.get(uid)
            i = index_of[ids]
            if i is not None:
                rows.append((t, acts[i], outs[i]))
        h = np.array(rows if len(rows) >= 2 else [(0.0, 0.0, 0.0)] * 2)
        return h[:, 0], h[:, 1], h[:, 2]


class Inspector:
    """Every browser's selected unit, its inspector markdown and its history plot."""

    def __init__(self) -> None:
        self._lock = threading.Lock()  # connects, clicks and leaves come from viser's threads; draws from ours
        self._selected: dict[int, str] = {}  # client id -> selected unit id (per-user state)
        self._markdowns: dict[int, viser.GuiMarkdownHandle] = {}
        self._plots: dict[int, viser.GuiUplotHandle] = {}
        self.history = UnitHistory()

    def connect(self, client: viser.ClientHandle) -> None:
        """Add this browser's "Selected unit" folder."""
        with client.gui.add_folder("Selected unit"):
            markdown = client.gui.add_markdown("*click a unit to inspect it*")
            plot = client.gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1)),
                series=({"label": "time (s)"}, {"label": "activation", "stroke": "#7040c0"},
                        {"label": "output", "stroke": "#1f6fd0"}),
                scales={"x": {"time": False, "auto": True}, "y": {"range": [-1, 1]}}, aspect=1.6)
        with self._lock:
            self._markdowns[client.client_id], self._plots[client.client_id] = markdown, plot

    def disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            for held in (self._selected, self._markdowns, self._plots):
                held.pop(client.client_id, None)

    def select(self, client: viser.ClientHandle, uid: str) -> None:
        """``client`` inspects ``uid`` from the next frame on."""
        with self._lock:
            if client.client_id in self._markdowns:  # not a browser that already left
                self._selected[client.client_id] = uid

    def client_state_count(self) -> int:
        with self._lock:
            return len(self._selected) + len(self._markdowns) + len(self._plots)

    def _shown(self, handles: dict) -> list:
        """(handle, selected unit) of every browser with a selection."""
        with self._lock:
            return [(handles[cid], uid) for cid, uid in self._selected.items() if cid in handles]

    def draw(self, snap: Snapshot) -> None:
        """Each browser's inspector, every frame."""
        for markdown, uid in self._shown(self._markdowns):
            markdown.content = describe(snap, uid)

    def sample(self, snap: Snapshot) -> None:
        """Keep every unit's values; redraw each browser's history plot when there is something new."""
        if self.history.sample(snap):
            for plot, uid in self._shown(self._plots):
                plot.data = self.history.of(uid)
