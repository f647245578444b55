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
from pydantic import TypeAdapter

from finegrain.model import Network
from finegrain.runtime import Breakpoint, Runtime, Snapshot, contributions_of, function_text, update_state

from .commands import send
from .text import plain

_breakpoint = TypeAdapter(Breakpoint).validate_python
HISTORY = 300  # samples of every unit kept for the selected-unit plot: 75 s at 4 Hz


def describe(snap: Snapshot, uid: str) -> str:
    """The inspector's markdown for unit ``uid`` in ``snap``: its functions as a person writes them, its state,
    whether it updated or holds (since which step and tick, waiting for which tags), a clamp, and every incoming
    link with its weight and its contribution ``O_i * W_ij`` at the unit's last update beside the one now."""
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
        lines.append(f"activation `{u.activation_fn}`, output `{function_text(u)}`")
    tags = plain(", ".join(snap.tags.get(uid, []))) or "none"
    lines.append(f"A = {snap.activations[i]:+.3f}, O = {o[i]:+.3f}, tags {tags}")
    known = len(snap.updated_at) == len(units)
    if known:
        state = update_state(snap, uid)
        lines.append(f"**{plain(state)}**" if uid in snap.clamps else plain(state))
    rows = contributions_of(snap, uid) if known else []
    if rows:
        held = not u.is_input and u.update_on is not None and int(snap.updated_tick[i]) != snap.tick
        head = "at its update" + (" (what A holds)" if held else "")
        lines.append(f"| from | weight | O*W {head} | O*W now |\n| --- | --- | --- | --- |")
        lines[-1] += "".join(f"\n| {plain(r['source'])} | {r['weight']:+.3f} | {r['at_update']:+.3f} | "
                             f"{r['now']:+.3f} |" for r in rows[:20])
        if u.activation_fn in ("sum", "wta"):
            lines.append(f"sum at its update {sum(r['at_update'] for r in rows):+.3f} "
                         f"(A before clipping), now {sum(r['now'] for r in rows):+.3f}")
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

    def __init__(self, runtime: Runtime | None = None) -> None:
        """With ``runtime``, each browser's folder also clamps the selected unit and sets breakpoints on it."""
        self.runtime = runtime
        self._controls: dict[int, UnitExperiment] = {}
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
            controls = None if self.runtime is None else UnitExperiment(client, self.runtime, self.selected_of)
        with self._lock:
            self._markdowns[client.client_id], self._plots[client.client_id] = markdown, plot
            if controls is not None:
                self._controls[client.client_id] = controls

    def disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            for held in (self._selected, self._markdowns, self._plots, self._controls):
                held.pop(client.client_id, None)

    def select(self, client: viser.ClientHandle, uid: str) -> None:
        """``client`` inspects ``uid`` from the next frame on."""
        with self._lock:
            if client.client_id in self._markdowns:  # not a browser that already left
                self._selected[client.client_id] = uid

    def client_state_count(self) -> int:
        with self._lock:
            return len(self._selected) + len(self._markdowns) + len(self._plots) + len(self._controls)

    def selected_of(self, client_id: int) -> str | None:
        with self._lock:
            return self._selected.get(client_id)

    def _shown(self, handles: dict) -> list:
        """(handle, selected unit) of every browser with a selection."""
        with self._lock:
            return [(handles[cid], uid) for cid, uid in self._selected.items() if cid in handles]

    def draw(self, snap: Snapshot) -> None:
        """Each browser's inspector, every frame."""
        for markdown, uid in self._shown(self._markdowns):
            markdown.content = describe(snap, uid)
        for controls, uid in self._shown(self._controls):
            controls.draw(snap, uid)

    def show_histories(self, history_of) -> None:
        """Each browser's history plot from ``history_of(uid) -> (time, activation, output)`` instead (a
        recorded stretch while the timeline shows a past tick); live samples take over again after."""
        for plot, uid in self._shown(self._plots):
            plot.data = history_of(uid)

    def sample(self, snap: Snapshot) -> None:
        """Keep every unit's values; redraw each browser's history plot when there is something new."""
        if self.history.sample(snap):
            for plot, uid in self._shown(self._plots):
                plot.data = self.history.of(uid)


class UnitExperiment:
    """One browser's controls on its selected unit: a clamp slider over [-1, 1] (moving it clamps the unit),
    release, and breakpoints on the unit (its output rising above or falling below a value, a tag arriving)."""

    def __init__(self, client: viser.ClientHandle, runtime: Runtime, selected_of):
        gui, self.runtime = client.gui, runtime
        self._selected = lambda: selected_of(client.client_id)
        self.clamp = gui.add_slider("Clamp to", min=-1.0, max=1.0, step=0.01, initial_value=0.0)
        self.clamp.on_update(lambda event: send(event.client, self._clamp, "clamp"))
        gui.add_button("Release clamp").on_click(lambda event: send(event.client, self._release, "release"))
        self.at = gui.add_slider("Break at", min=-1.0, max=1.0, step=0.01, initial_value=0.5)
        gui.add_button("Break when above").on_click(
            lambda event: send(event.client, lambda: self._break("unit_above"), "breakpoint"))
        gui.add_button("Break when below").on_click(
            lambda event: send(event.client, lambda: self._break("unit_below"), "breakpoint"))
        tags = sorted(runtime.snapshot().network.input_tags()) or ["-"]
        self.tag = gui.add_dropdown("Tag", tuple(tags), initial_value=tags[0])
        gui.add_button("Break when the tag arrives").on_click(
            lambda event: send(event.client, lambda: self._break("tag_arrives"), "breakpoint"))
        self._network: Network | None = None

    def _unit(self) -> str:
        uid = self._selected()
        if uid is None:
            raise ValueError("select a unit first (click it)")
        return uid

    def _clamp(self) -> None:
        self.runtime.clamp(self._unit(), float(self.clamp.value))

    def _release(self) -> None:
        self.runtime.release(self._unit())

    def _break(self, kind: str) -> None:
        fields = {"tag": self.tag.value} if kind == "tag_arrives" else {"value": float(self.at.value)}
        self.runtime.add_breakpoint(_breakpoint({"kind": kind, "unit": self._unit(), **fields}))

    def draw(self, snap: Snapshot, uid: str) -> None:
        """The tag choices follow the network's input tags."""
        if snap.network is not self._network:
            self._network = snap.network
            tags = tuple(sorted(snap.network.input_tags())) or ("-",)
            if tuple(self.tag.options) != tags:
                self.tag.options = tags
