"""Per-browser editing forms: add a unit where the user clicked (its group and id proposed), add a link by typing
its ends, change the selected unit (its output and activation in one edit), move a unit by dragging it.

Each browser has its own forms and its own picks (viser's ``client.gui``);
every change goes to the runtime as an edit, and a refused edit is shown to
that browser with the paths of what is wrong. Nothing here touches the engine.
"""

from __future__ import annotations

import threading

import numpy as np
import viser

from finegrain.model import ACTIVATIONS, OUTPUT_FUNCTIONS, Group, Link, Network, Unit
from finegrain.runtime import Runtime, edits

from .commands import send
from .layout import layout, to_layout
from .text import numbers, plain
from .wiring import NEW_WEIGHT, parse_weight


def _output_fn(fn: str, x: float) -> dict:
    """An output function from the form: ``x`` is its gain (linear, tanh) or threshold; piecewise starts as
    the identity's two points."""
    out: dict = {"fn": fn}
    if fn in ("linear", "tanh"):
        out["gain"] = x
    elif fn == "threshold":
        out["theta"] = max(-1.0, min(1.0, x))
    elif fn == "piecewise":
        out["points"] = [[-1, -1], [1, 1]]
    return out


class ClientEditor:
    """The forms of one connected browser."""

    def __init__(self, client: viser.ClientHandle, runtime: Runtime):
        self.client, self.runtime = client, runtime
        self.position: list[float] | None = None  # layout position of the last click on the canvas
        self.selected_id: str | None = None
        gui = client.gui
        with gui.add_folder("Add unit", expand_by_default=False):
            self.unit_id = gui.add_text("Unit id", initial_value="")
            self.kind = gui.add_dropdown("Kind", ("compute", "input"), initial_value="compute")
            self.group = gui.add_text("Group", initial_value="", hint="an existing group id, or empty")
            self.activation = gui.add_dropdown("Activation", ACTIVATIONS, initial_value="sum")
            self.output = gui.add_dropdown("Output", OUTPUT_FUNCTIONS, initial_value="identity")
            self.param = gui.add_number("Output gain / theta", initial_value=1.0, step=0.05)
            self.where = gui.add_markdown("*click the ground where it goes: its group and id are proposed*")
            gui.add_button("Add unit").on_click(lambda _: self.add_unit())
        with gui.add_folder("Edit selected unit", expand_by_default=False):
            self.selected = gui.add_markdown("*click a unit first*")
            self.new_output = gui.add_dropdown("New output", OUTPUT_FUNCTIONS, initial_value="identity")
            self.gain = gui.add_number("gain / theta", initial_value=1.0, step=0.05)
            self.new_activation = gui.add_dropdown("New activation", ACTIVATIONS, initial_value="sum")
            gui.add_button("Apply to selected unit").on_click(lambda _: self.apply_unit())
            gui.add_button("Delete unit", color="red").on_click(lambda _: self.delete_unit())
        with gui.add_folder("Add group", expand_by_default=False):
            self.group_id = gui.add_text("Group id", initial_value="")
            self.group_label = gui.add_text("Group label", initial_value="")
            gui.add_button("Add group").on_click(lambda _: self.add_group())
        with gui.add_folder("Add link", expand_by_default=False):
            self.source = gui.add_text("Source", initial_value="", hint="a unit id (or Shift-drag between units)")
            self.target = gui.add_text("Target", initial_value="")
            self.weight = gui.add_text("Weight", initial_value=f"{NEW_WEIGHT:g}", hint="a number from -1 to 1")
            gui.add_button("Add link").on_click(lambda _: self.add_link())

    def canvas_click(self, xy, net: Network) -> None:
        """Remember where on the ground the user clicked (world ``xy``, as layout units) and propose the new unit's
        group (the nearest unit's) and id (the next free one)."""
        self.position = to_layout(xy)
        self.where.content = f"*at layout position {numbers(self.position)}*"
        positions = layout(net)
        group = None
        if len(positions):
            near = net.units[int(np.argmin(np.linalg.norm(positions - np.asarray(xy), axis=1)))]
            group = near.group
        self.group.value = group or ""  # type: ignore[misc]  # viser: setter hidden from mypy
        self.unit_id.value = next_free_id(net, group or "unit")  # type: ignore[misc]  # viser: setter hidden from mypy

    def unit_clicked(self, unit_id: str) -> None:
        """A click on a unit selects it for editing (and proposes it as a typed link's source)."""
        self.selected_id = unit_id
        self.selected.content = f"**{plain(unit_id)}**"

    def add_unit(self) -> None:
        unit: dict = {"id": self.unit_id.value.strip(), "kind": self.kind.value}
        if self.group.value.strip():
            unit["group"] = self.group.value.strip()
        if unit["kind"] == "compute":
            unit["activation"] = self.activation.value
            unit["output"] = _output_fn(self.output.value, float(self.param.value))
        if self.position is not None:
            unit["position"] = self.position
        self._edit(f"unit {unit['id']!r}", lambda: edits.AddUnit(unit=Unit.model_validate(unit)))

    def add_link(self) -> None:
        s, t = self.source.value.strip(), self.target.value.strip()
        self._edit(f"link {s} -> {t}", lambda: edits.AddLink(link=Link.model_validate(
            {"source": s, "target": t, "weight": parse_weight(self.weight.value)})))

    def _edit(self, what: str, build) -> None:
        """Build the edit from the form (a bad field is refused like a bad edit) and apply it."""
        send(self.client, lambda: self.runtime.apply(build()), what)

    def apply_unit(self) -> None:
        """Set the selected unit's output function (its main parameter from the number field) and activation
        function: one edit, both fields or neither."""
        uid, out = self.selected_id, _output_fn(self.new_output.value, float(self.gain.value))
        fn = self.new_activation.value
        if uid is None:
            return
        self._edit(f"unit {uid!r}", lambda: edits.PatchUnit.model_validate(
            {"unit": uid, "output": out, "activation": fn}))

    def delete_unit(self) -> None:
        uid = self.selected_id
        if uid is not None:
            self._edit(f"unit {uid!r}", lambda: edits.DeleteUnit(id=uid))

    def move_unit(self, uid: str, world_xy) -> None:
        """A dragged unit released at ``world_xy``: its ``position`` is edited (one undoable edit)."""
        pos = to_layout(world_xy)
        self._edit(f"unit {uid!r}", lambda: edits.PatchUnit(unit=uid, position=list(pos)))

    def add_group(self) -> None:
        group = {"id": self.group_id.value.strip()}
        if self.group_label.value.strip():
            group["label"] = self.group_label.value.strip()
        self._edit(f"group {group['id']!r}", lambda: edits.AddGroup(group=Group.model_validate(group)))


def next_free_id(net: Network, stem: str) -> str:
    """``stem.N`` with the first N not taken by a unit of ``net`` (``stem`` alone when it is free)."""
    taken = {u.id for u in net.units}
    if stem not in taken:
        return stem
    k = 0
    while f"{stem}.{k}" in taken:
        k += 1
    return f"{stem}.{k}"


class Editors:
    """The forms of every connected browser, by client id; dropped when the browser leaves."""

    def __init__(self, runtime: Runtime):
        self.runtime = runtime
        self._lock = threading.Lock()  # connects and leaves come from viser's threads
        self._editors: dict[int, ClientEditor] = {}

    def connect(self, client: viser.ClientHandle) -> None:
        editor = ClientEditor(client, self.runtime)
        with self._lock:
            self._editors[client.client_id] = editor

    def disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._editors.pop(client.client_id, None)

    def of(self, client_id: int) -> ClientEditor | None:
        """The forms of browser ``client_id``, None once it left."""
        with self._lock:
            return self._editors.get(client_id)

    def client_state_count(self) -> int:
        with self._lock:
            return len(self._editors)
