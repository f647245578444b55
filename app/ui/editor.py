"""Per-browser editing forms: add a unit where the user clicked, add a link by clicking two units, move a unit
by dragging it.

Each browser has its own forms and its own picks (viser's ``client.gui``);
every change goes to the runtime as an edit, and a refused edit is shown to
that browser with the paths of what is wrong. Nothing here touches the engine.
"""

from __future__ import annotations

import threading

import viser

from app.model import ACTIVATIONS, OUTPUT_FUNCTIONS, Group, Link, Unit
from app.runtime import Runtime, edits

from .commands import send
from .layout import to_layout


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
        self._next_end = "source"
        gui = client.gui
        with gui.add_folder("Add unit", expand_by_default=False):
            self.unit_id = gui.add_text("Unit id", initial_value="")
            self.kind = gui.add_dropdown("Kind", ("compute", "input"), initial_value="compute")
            self.group = gui.add_text("Group", initial_value="", hint="an existing group id, or empty")
            self.activation = gui.add_dropdown("Activation", ACTIVATIONS, initial_value="sum")
            self.output = gui.add_dropdown("Output", OUTPUT_FUNCTIONS, initial_value="identity")
            self.param = gui.add_number("Output gain / theta", initial_value=1.0, step=0.05)
            self.where = gui.add_markdown("*placed where you last clicked in the scene*")
            gui.add_button("Add unit").on_click(lambda _: self.add_unit())
        with gui.add_folder("Edit selected unit", expand_by_default=False):
            self.selected = gui.add_markdown("*click a unit first*")
            self.new_output = gui.add_dropdown("New output", OUTPUT_FUNCTIONS, initial_value="identity")
            self.gain = gui.add_number("gain / theta", initial_value=1.0, step=0.05)
            gui.add_button("Set output function").on_click(lambda _: self.set_output())
            self.new_activation = gui.add_dropdown("New activation", ACTIVATIONS, initial_value="sum")
            gui.add_button("Set activation function").on_click(lambda _: self.set_activation())
            gui.add_button("Delete unit").on_click(lambda _: self.delete_unit())
        with gui.add_folder("Add group", expand_by_default=False):
            self.group_id = gui.add_text("Group id", initial_value="")
            self.group_label = gui.add_text("Group label", initial_value="")
            gui.add_button("Add group").on_click(lambda _: self.add_group())
        with gui.add_folder("Add link", expand_by_default=False):
            self.source = gui.add_text("Source", initial_value="", hint="click a unit, then another")
            self.target = gui.add_text("Target", initial_value="")
            self.weight = gui.add_number("Weight", initial_value=0.5, min=-1.0, max=1.0, step=0.05)
            gui.add_button("Add link").on_click(lambda _: self.add_link())
            gui.add_button("Set link weight").on_click(lambda _: self.set_link_weight())
            gui.add_button("Delete link").on_click(lambda _: self.delete_link())

    def canvas_click(self, ray_origin, ray_direction) -> None:
        """Remember where on the ground (z = 0) the user clicked, in layout units."""
        if ray_origin is None or ray_direction is None or abs(ray_direction[2]) < 1e-9:
            return
        t = -ray_origin[2] / ray_direction[2]
        x, y = ray_origin[0] + t * ray_direction[0], ray_origin[1] + t * ray_direction[1]
        self.position = to_layout((x, y))
        self.where.content = f"*at layout position {self.position}*"

    def unit_clicked(self, unit_id: str) -> None:
        """Clicks on units select one for editing and fill the link's source, then its target."""
        self.selected_id = unit_id
        self.selected.content = f"**{unit_id}**"
        # viser defines a method between value's getter and setter, so mypy sees the property as read-only
        (self.source if self._next_end == "source" else self.target).value = unit_id  # type: ignore[misc]
        self._next_end = "target" if self._next_end == "source" else "source"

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
        link = {"source": self.source.value.strip(), "target": self.target.value.strip(),
                "weight": float(self.weight.value)}
        self._edit(f"link {link['source']} -> {link['target']}", lambda: edits.AddLink(link=Link.model_validate(link)))

    def set_link_weight(self) -> None:
        s, t, w = self.source.value.strip(), self.target.value.strip(), float(self.weight.value)
        self._edit(f"link {s} -> {t}", lambda: edits.PatchLink(source=s, target=t, weight=w))

    def delete_link(self) -> None:
        s, t = self.source.value.strip(), self.target.value.strip()
        self._edit(f"link {s} -> {t}", lambda: edits.DeleteLink(source=s, target=t))

    def _edit(self, what: str, build) -> None:
        """Build the edit from the form (a bad field is refused like a bad edit) and apply it."""
        send(self.client, lambda: self.runtime.apply(build()), what)

    def set_output(self) -> None:
        """Replace the selected unit's output function (its main parameter from the number field)."""
        uid, out = self.selected_id, _output_fn(self.new_output.value, float(self.gain.value))
        if uid is None:
            return
        self._edit(f"unit {uid!r}", lambda: edits.PatchUnit.model_validate({"unit": uid, "output": out}))

    def set_activation(self) -> None:
        uid, fn = self.selected_id, self.new_activation.value
        if uid is not None:
            self._edit(f"unit {uid!r}", lambda: edits.PatchUnit(unit=uid, activation=fn))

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
