"""Per browser: the selection (a unit or a link), wiring links by dragging or in link mode, and the selected
link's weight and delete.

- A drag from a unit with Shift held draws a rubber band from that unit to
  the pointer; released on another unit it adds the link (weight
  ``NEW_WEIGHT``), which is then selected.
- Link mode (a checkbox, or the L key): a click on a unit picks the source,
  the next the target. The pending end is always shown (in the panel, and as
  an orange ring on the source); Esc cancels. Outside link mode a click only
  selects (an inspect click never uses up an end).
- A click near a link (on the ground, not on a unit) selects the link: its
  weight as a slider over [-1, 1] and a text field parsed here (so ``-0.6``
  is -0.6: viser's number input drops a leading minus before a 0), and
  Delete. Slider and text settle for ``SETTLE_S`` before one edit is sent,
  so a slider's drag is one undoable change.

The selection and the rubber band are drawn in that browser's own scene
(``client.scene``) by the UI's frame thread; viser's threads only note state.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
import viser

from finegrain.model import Link, Network, link_ends
from finegrain.runtime import Runtime, Snapshot, edits

from .commands import send
from .layout import SCALE, nearest_unit
from .shapes import ring
from .text import plain

NEW_WEIGHT = 0.5  # a new link's weight: excitatory, half strength (change it in the selected link's fields)
SETTLE_S = 0.35  # a weight field is sent once it stopped changing this long
NEAR_LINK_M = 1.5  # a ground click this close to a link (and not on a unit) selects it
SELECTED, PENDING = (20, 200, 220), (240, 120, 0)
_HIDDEN = np.full((1, 2, 3), -1000.0, dtype=np.float32)


def parse_weight(text: str) -> float:
    """A typed weight: any number from -1 to 1 (``-0.6``, ``-.6``, ``+1``, ``0.5e0``); ValueError otherwise."""
    try:
        w = float(text.strip().replace("\u2212", "-"))
    except ValueError:
        raise ValueError(f"weight: {text.strip()!r} is not a number") from None
    if not math.isfinite(w) or not -1.0 <= w <= 1.0:
        raise ValueError(f"weight: expected a number from -1 to 1, got {text.strip()}")
    return w


def nearest_link(net: Network, positions: np.ndarray, xy, within: float = NEAR_LINK_M) -> int | None:
    """The index of the link whose segment passes nearest ``xy`` (world metres), if within ``within``."""
    if not net.links:
        return None
    ends = link_ends(net)
    a = positions[ends.source]
    b = positions[ends.target]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", np.asarray(xy) - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0, 1)
    dist = np.linalg.norm(a + t[:, None] * d - np.asarray(xy), axis=1)
    k = int(np.argmin(dist))
    return k if dist[k] <= within else None


@dataclass
class Drawn:
    """What a browser's overlay shows, to re-send only changes."""

    unit: tuple | None = None
    source: tuple | None = None
    lines: tuple | None = None


class ClientWiring:
    """One browser's selection, link mode and rubber band, its link panel and its overlay nodes."""

    def __init__(self, client: viser.ClientHandle, runtime: Runtime):
        self.client, self.runtime = client, runtime
        self._lock = threading.Lock()
        self.selected_unit: str | None = None
        self.selected_link: tuple[str, str] | None = None
        self.source: str | None = None  # link mode's pending source
        self.band: tuple[int, tuple[float, float]] | None = None  # (source index, pointer) while wiring by drag
        self._timer: threading.Timer | None = None
        self._shown_link: tuple | None = None  # (source, target, weight) shown in the fields
        gui = client.gui
        with gui.add_folder("Link"):
            self.mode = gui.add_checkbox("Link mode (L)", initial_value=False,
                                         hint="click the source unit, then the target; Esc cancels")
            self.mode.on_update(lambda event: self._mode_changed(event.client))
            self.pending = gui.add_markdown(self._pending_text())
            self.link_md = gui.add_markdown("*click a link (near its line) to select it*")
            self.slider = gui.add_slider("Weight", min=-1.0, max=1.0, step=0.01, initial_value=0.0, disabled=True)
            self.text = gui.add_text("Weight (typed)", initial_value="", disabled=True,
                                     hint="any number from -1 to 1, e.g. -0.6")
            self.delete = gui.add_button("Delete link", disabled=True, color="red")
        self.slider.on_update(lambda event: self._weight_from(event.client, str(self.slider.value)))
        self.text.on_update(lambda event: self._weight_from(event.client, self.text.value))
        self.delete.on_click(lambda event: send(event.client, self.delete_link, "delete link"))
        scene = client.scene
        rv, rf = ring(0.8)
        self._unit_ring = scene.add_mesh_simple("/selection/unit", rv, rf, color=SELECTED, scale=SCALE * 0.62,
                                                position=(0, 0, -1000.0), material="toon3", cast_shadow=False,
                                                receive_shadow=False)
        self._source_ring = scene.add_mesh_simple("/selection/source", rv, rf, color=PENDING, scale=SCALE * 0.72,
                                                  position=(0, 0, -1000.0), material="toon3", cast_shadow=False,
                                                  receive_shadow=False)
        self._lines = scene.add_line_segments("/selection/lines", _HIDDEN, SELECTED, thickness=4.0,
                                              thickness_units="screen")
        self._drawn = Drawn()

    # --- selection (viser's threads) ------------------------------------------------------------

    def unit_clicked(self, uid: str) -> None:
        """A click on a unit selects it; in link mode it is also the source, or the target of a new link."""
        with self._lock:
            self.selected_unit, self.selected_link = uid, None
            source = self.source
            picking = bool(self.mode.value)
            if picking and source is None:
                self.source = uid
            elif picking:
                self.source = None
        if picking and source is not None:
            self.add_link(source, uid)
        self.pending.content = self._pending_text()

    def select_link(self, source: str, target: str) -> None:
        with self._lock:
            self.selected_link, self.selected_unit = (source, target), None
        self._shown_link = None  # the fields take the link's weight at the next frame

    def clear(self) -> bool:
        """Esc: cancel a pending end or a band first; else drop the selection. True when something went."""
        with self._lock:
            if self.source is not None or self.band is not None:
                self.source, self.band = None, None
                done = True
            else:
                done = self.selected_unit is not None or self.selected_link is not None
                self.selected_unit, self.selected_link = None, None
        self.pending.content = self._pending_text()
        return done

    def toggle_mode(self) -> None:
        self.mode.value = not self.mode.value  # type: ignore[misc]  # viser: setter hidden from mypy
        self._mode_changed(None)

    def _mode_changed(self, _client) -> None:
        with self._lock:
            self.source = None
        self.pending.content = self._pending_text()

    def _pending_text(self) -> str:
        if not self.mode.value:
            return "*Shift-drag from a unit to another to link them, or turn on link mode*"
        if self.source is None:
            return "**link mode:** click the **source** unit (Esc cancels)"
        return f"**link mode:** from **{plain(self.source)}**, click the **target** unit (Esc cancels)"

    # --- wiring by drag ---------------------------------------------------------------------

    def wire(self, index: int, phase: str, world, snap: Snapshot, positions: np.ndarray) -> None:
        """A Shift-drag from unit ``index``: the band follows the pointer; released on a unit, the link is made."""
        xy = (float(world[0]), float(world[1]))
        if phase != "end":
            with self._lock:
                self.band = (index, xy)
            return
        with self._lock:
            self.band = None
        target = nearest_unit(positions, xy)
        ids = snap.unit_ids
        if target is not None and target != index and target < len(ids) and index < len(ids):
            self.add_link(ids[index], ids[target])

    def add_link(self, source: str, target: str) -> None:
        def run() -> None:
            self.runtime.apply(edits.AddLink(link=Link(source=source, target=target, weight=NEW_WEIGHT)))
            self.select_link(source, target)
        send(self.client, run, f"link {source} -> {target}")

    # --- the selected link's fields ---------------------------------------------------------

    def _weight_from(self, client, text: str) -> None:
        """A weight field changed: sent once it settles (a field update of ours has no client: not sent)."""
        if client is None or self.selected_link is None:
            return
        try:
            w = parse_weight(text)
        except ValueError as exc:
            self.link_md.content = self._link_text() + f"  \n*{plain(str(exc))}*"
            return
        if self._timer is not None:
            self._timer.cancel()
        link = self.selected_link
        self._timer = threading.Timer(SETTLE_S, lambda: send(self.client, lambda: self.set_weight(link, w),
                                                             f"link {link[0]} -> {link[1]}"))
        self._timer.daemon = True
        self._timer.start()

    def set_weight(self, link: tuple[str, str], weight: float) -> None:
        self.runtime.apply(edits.PatchLink(source=link[0], target=link[1], weight=weight))
        self._shown_link = None

    def delete_link(self) -> None:
        link = self.selected_link
        if link is None:
            return
        self.runtime.apply(edits.DeleteLink(source=link[0], target=link[1]))
        with self._lock:
            self.selected_link = None

    def delete_selection(self) -> None:
        """The Delete key: the selected link, else the selected unit (its links go with it)."""
        if self.selected_link is not None:
            send(self.client, self.delete_link, "delete link")
        elif self.selected_unit is not None:
            uid = self.selected_unit
            send(self.client, lambda: self.runtime.apply(edits.DeleteUnit(id=uid)), f"unit {uid!r}")

    def _link_text(self) -> str:
        if self.selected_link is None:
            return "*click a link (near its line) to select it*"
        return f"**{plain(self.selected_link[0])} → {plain(self.selected_link[1])}**"

    # --- drawing (the UI's frame thread) ----------------------------------------------------------

    def draw(self, snap: Snapshot, positions: np.ndarray, index: dict[str, int]) -> None:
        """The selection ring, the pending source, the band and the selected link; the link's fields."""
        with self._lock:
            unit, source, band, link = self.selected_unit, self.source, self.band, self.selected_link
        weight = None
        if link is not None:
            weight = next((lk.weight for lk in snap.network.links if (lk.source, lk.target) == link), None)
            if weight is None:  # deleted (here, elsewhere, or by an undo)
                with self._lock:
                    self.selected_link = link = None
        if (link, weight) != self._shown_link:
            self._shown_link = (link, weight)
            self.link_md.content = self._link_text()
            for field in (self.slider, self.text, self.delete):
                field.disabled = link is None
            if weight is not None:
                self.slider.value = round(float(weight), 2)  # type: ignore[misc]  # viser: setter hidden from mypy
                self.text.value = f"{weight:g}"  # type: ignore[misc]  # viser: setter hidden from mypy
        self._place(self._unit_ring, index.get(unit) if unit else None, positions, "unit")
        self._place(self._source_ring, index.get(source) if source else None, positions, "source")
        segs = []
        if band is not None and band[0] < len(positions):
            segs.append((positions[band[0]], band[1]))
        if link is not None and link[0] in index and link[1] in index:
            segs.append((positions[index[link[0]]], positions[index[link[1]]]))
        key = tuple((tuple(np.round(a, 2)), tuple(np.round(b, 2))) for a, b in segs)
        if key != self._drawn.lines:
            self._drawn.lines = key
            self._lines.points = (np.array([[[a[0], a[1], 0.15], [b[0], b[1], 0.15]] for a, b in segs], np.float32)
                                  if segs else _HIDDEN)

    def _place(self, node, i: int | None, positions: np.ndarray, which: str) -> None:
        at = (float(positions[i, 0]), float(positions[i, 1]), 0.12) if i is not None and i < len(positions) \
            else (0.0, 0.0, -1000.0)
        if getattr(self._drawn, which) != at:
            setattr(self._drawn, which, at)
            node.position = at


class Wirings:
    """Every connected browser's ``ClientWiring``, by client id; dropped when the browser leaves."""

    def __init__(self, runtime: Runtime):
        self.runtime = runtime
        self._lock = threading.Lock()
        self._wirings: dict[int, ClientWiring] = {}

    def connect(self, client: viser.ClientHandle) -> ClientWiring:
        wiring = ClientWiring(client, self.runtime)
        with self._lock:
            self._wirings[client.client_id] = wiring
        return wiring

    def disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._wirings.pop(client.client_id, None)

    def of(self, client_id: int) -> ClientWiring | None:
        with self._lock:
            return self._wirings.get(client_id)

    def all(self) -> list[ClientWiring]:
        with self._lock:
            return list(self._wirings.values())

    def client_state_count(self) -> int:
        with self._lock:
            return len(self._wirings)
