"""The viser UI of one server: ``LiveView`` composes its parts and owns the frame thread.

The parts, one concept each: the field (``field``), the network
(``network_view``), the episode's end (``episode``), the shared controls
(``controls``: run, behaviors, undo, redo, templates), network files and the
resume offer (``files``), the status line and the turn and speed plot
(``plots``), the legend, help and tour (``help``), the keys (``keys``), and
per browser the selection and wiring (``wiring``), the inspector
(``inspector``) and the editing forms (``editor``); where things sit is
``layout``, the 2D view ``camera``. Each part draws snapshots and sends
commands, nothing else.

The shared panel is docked left, each browser's own panel (selection, edit,
help) docked right: docked panels inset viser's canvas, so the camera fits
the view into what is left.

One writer: the frame thread draws every part of each snapshot in one short
``server.atomic()`` block under one lock, so scene writes never race. viser's
threads only send commands and note per-browser state (selections, drags).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import viser

from finegrain.model import Network
from finegrain.runtime import Runtime, Snapshot

from . import camera, keys
from .controls import BehaviorSwitches, EditControls, RunControls
from .decision import DecisionView
from .editor import Editors
from .episode import EpisodeEnd
from .experiment import BreakpointControls, FaultControls, PauseNotice
from .field import FieldView
from .files import Files, ResumeOffer
from .help import ClientHelp, Legend
from .inspector import HISTORY, Inspector
from .layout import nearest_unit
from .network_view import NetworkView
from .plots import StatusLine, TurnSpeedPlot
from .timeline import Timeline
from .wiring import Wirings, nearest_link

SAMPLE_EVERY = 5  # frames between plot samples: 4 Hz at 20 frames a second, enough to read, light on the wire
PANEL_PX = 300  # the width of each docked panel
AMBIENT = 2.2  # bright enough that the colors read as given through viser's tone mapping


@dataclass(frozen=True)
class Resumed:
    """``serve`` started on its autosave: what to say, and the network it would have started with."""

    note: str
    original: Network


class LiveView:
    """The vehicle's field, the network, the controls and the per-browser panels of one viser server, fed by
    one runtime."""

    def __init__(self, server: viser.ViserServer, runtime: Runtime, fps: float = 20.0,
                 max_upload_bytes: int = 5 * 1024 * 1024, resumed: Resumed | None = None):
        self.server, self.runtime, self.period = server, runtime, 1.0 / fps
        self.max_upload_bytes = max_upload_bytes
        self._lock = threading.Lock()  # one writer of the scene at a time
        scene = server.scene
        scene.set_up_direction("+z")
        # Nothing casts a shadow and the materials are flat: the shadow pass and the environment map only cost
        # render time (a quarter and a sixth of a software-WebGL frame).
        scene.configure_default_lights(enabled=False, cast_shadow=False)
        scene.configure_environment_map(None)
        # Flat colors as given, from one even ambient light (the cheapest light: no direction, no shadow).
        scene.add_light_ambient("/lights/ambient", intensity=AMBIENT)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        gui = server.gui  # shared by all browsers, in this order
        gui.main_panel.dock_left()
        gui.main_panel.set_width(PANEL_PX)
        self.resume = ResumeOffer(gui, runtime, resumed.note, resumed.original) if resumed else None
        self.episode_end = EpisodeEnd(gui, runtime)
        self.run_controls = RunControls(gui, runtime)
        self.status = StatusLine(gui)
        self.legend = Legend(gui)
        self.behaviors = BehaviorSwitches(gui, runtime)
        with gui.add_folder("Edits"):
            self.edit_controls = EditControls(gui, runtime)
            self.files = Files(gui, runtime, max_upload_bytes)
        self.timeline = Timeline(server, runtime)  # the recording: scrubbing, network steps, going back
        self.plot = TurnSpeedPlot(gui)
        self.field = FieldView(server)
        self.network = NetworkView(server, on_unit_click=self._unit_clicked, on_unit_drag=self._unit_dragged,
                                   on_unit_wire=self._unit_wired)
        self.network.legend_to(self.legend)
        # Explaining and experimenting: the decision view, breakpoints, faults.
        self.decision = DecisionView(server, gui)
        self.breakpoints = BreakpointControls(gui, runtime)
        self.fault_controls = FaultControls(gui, runtime)
        self.pause_notice = PauseNotice(server)
        self.inspector = Inspector(runtime)
        self.editors = Editors(runtime)
        self.wirings = Wirings(runtime)
        self._helps: dict[int, ClientHelp] = {}
        actions: dict[str, Callable[[viser.ClientHandle | None], object]] = {
            "undo": lambda _: runtime.undo(), "redo": lambda _: runtime.redo(), "play_pause": self._play_pause,
            "step": lambda _: runtime.single_step(), "top_view": self.top_view, "link_mode": self._link_mode,
            "delete": self._delete_selection, "escape": self._escape, "help": self._help}
        self.keys = keys.register(gui, actions)
        self._view = self._fit(runtime.snapshot())
        camera.set_initial(server, self._view)
        scene.on_click()(self._canvas_click)
        self._frame = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="finegrain-ui", daemon=True)

    def start(self) -> "LiveView":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)

    def client_state_count(self) -> int:
        """Per-browser state held (selections, inspectors, plots, forms): 0 once every browser left."""
        with self._lock:
            helps = len(self._helps)
        return (self.inspector.client_state_count() + self.editors.client_state_count()
                + self.wirings.client_state_count() + helps)

    # --- browsers (viser's threads) ---------------------------------------------------------

    def _on_connect(self, client: viser.ClientHandle) -> None:
        """This browser's own panel, docked right: its selection and wiring, the editing forms, the help; then
        the tour on a first visit, and the camera fitted to its canvas once it reported its size."""
        panel = client.gui.add_panel()
        with panel.add_tab("Selection"):
            self.wirings.connect(client)
            self.inspector.connect(client)
        with panel.add_tab("Edit"):
            self.editors.connect(client)
        with panel.add_tab("Help"):
            help_ = ClientHelp(client)
        panel.dock_right()
        panel.set_width(PANEL_PX)
        with self._lock:
            self._helps[client.client_id] = help_
        help_.first_visit()
        fitted: list[bool] = []

        def fit_once(_cam) -> None:  # a canvas narrower than the reference one: the view moves back to fit
            if not fitted and camera.client_aspect(client) < camera.REF_ASPECT - 0.01:
                fitted.append(True)
                self.top_view(client)
        client.camera.on_update(fit_once)
        # viser runs connect and leave callbacks on its pool: a browser that left while this ran was already
        # dropped from get_clients(), and its leave may have found nothing to drop yet.
        if client.client_id not in self.server.get_clients():
            self._on_disconnect(client)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.network.forget(client.client_id)
        self.inspector.disconnect(client)
        self.editors.disconnect(client)
        self.wirings.disconnect(client)
        with self._lock:
            self._helps.pop(client.client_id, None)

    def _fit(self, snap: Snapshot, aspect: float = camera.REF_ASPECT) -> camera.TopView:
        return camera.fitted_view(snap.terrain.size, snap.network, aspect)

    def top_view(self, client: viser.ClientHandle | None) -> None:
        """Back to the 2D view from above, fitted to this browser's canvas (from any tilt, pan or zoom)."""
        if client is not None:
            camera.set_client(client, self._fit(self.runtime.snapshot(), camera.client_aspect(client)))

    def _play_pause(self, _client) -> None:
        self.timeline.play_pause()  # while replaying: back to live, and play

    def _link_mode(self, client) -> None:
        wiring = self.wirings.of(client.client_id) if client is not None else None
        if wiring is not None:
            wiring.toggle_mode()

    def _delete_selection(self, client) -> None:
        wiring = self.wirings.of(client.client_id) if client is not None else None
        if wiring is not None:
            wiring.delete_selection()

    def _escape(self, client) -> None:
        wiring = self.wirings.of(client.client_id) if client is not None else None
        if wiring is not None:
            wiring.clear()

    def _help(self, client) -> None:
        if client is not None:
            client.add_notification(title="Help", body="The Help tab of the right-hand panel lists what you see "
                                    "and every key; its button reopens the tour.", auto_close_seconds=6.0)

    def _unit_id(self, client, index: int | None) -> str | None:
        """The id of the unit at ``index`` of the running network (None: no browser, or no such unit)."""
        ids = self.runtime.snapshot().unit_ids
        if client is None or index is None or index >= len(ids):
            return None
        return ids[index]

    def _unit_clicked(self, client, index: int | None) -> None:
        """A click on a unit: that browser selects and inspects it (in link mode, it is also a link's end)."""
        uid = self._unit_id(client, index)
        if uid is None:
            return
        self.inspector.select(client, uid)
        editor, wiring = self.editors.of(client.client_id), self.wirings.of(client.client_id)
        if editor is not None:
            editor.unit_clicked(uid)
        if wiring is not None:
            wiring.unit_clicked(uid)

    def _unit_dragged(self, client, index: int | None, phase: str, world) -> None:
        """A unit's circles follow the pointer; at release the browser's forms move it (one edit)."""
        uid = self._unit_id(client, index)
        if uid is None or index is None:
            return
        self.network.preview_move(index, (world[0], world[1]))
        editor = self.editors.of(client.client_id)
        if phase == "end" and editor is not None:
            editor.move_unit(uid, world)

    def _unit_wired(self, client, index: int | None, phase: str, world) -> None:
        """A Shift-drag from a unit: the browser's rubber band, and a link at release on another unit."""
        wiring = self.wirings.of(client.client_id) if client is not None else None
        if wiring is not None and index is not None:
            wiring.wire(index, phase, world, self.runtime.snapshot(), self.network.positions.copy())

    def _canvas_click(self, event) -> None:
        """A click on the ground: near a link (not on a unit) it selects the link; the editor notes the place."""
        o, d = event.ray_origin, event.ray_direction
        if o is None or d is None or abs(d[2]) < 1e-9:
            return
        t = -o[2] / d[2]
        xy = (o[0] + t * d[0], o[1] + t * d[1])
        snap = self.runtime.snapshot()
        positions = self.network.positions.copy()
        if len(positions) != len(snap.unit_ids):
            return  # the scene is a network behind: the next click
        wiring, editor = self.wirings.of(event.client_id), self.editors.of(event.client_id)
        if nearest_unit(positions, xy) is None:
            k = nearest_link(snap.network, positions, xy)
            if k is not None and wiring is not None:
                link = snap.network.links[k]
                wiring.select_link(link.source, link.target)
                return
        if editor is not None:
            editor.canvas_click(xy, snap.network)

    # --- frames (the one writer) ------------------------------------------------------------

    def draw(self, snap: Snapshot, replaying: bool = False, trail: list | None = None) -> None:
        """Draw every part of ``snap`` in one batch of messages. ``replaying``: ``snap`` is a recorded tick (the
        histories are not sampled from it); ``trail``: the vehicle's trail to show from now on."""
        with self._lock, self.server.atomic():
            if trail is not None:
                self.field.set_trail(trail)
            self.field.draw(snap)
            self.network.draw(snap)
            for wiring in self.wirings.all():
                wiring.draw(snap, self.network.positions, self.network.index)
            self.episode_end.draw(snap)
            self.behaviors.draw(snap)
            self.edit_controls.draw(snap)
            self.run_controls.draw(snap)
            self.inspector.draw(snap)
            self.timeline.draw(snap)
            self.breakpoints.draw(snap)
            self.fault_controls.draw(snap)
            self.pause_notice.draw(snap)
            self._frame += 1
            sample = self._frame % SAMPLE_EVERY == 0
            self.decision.draw(snap, text=sample)
            if replaying and trail is not None:
                self.status.draw(snap, True)
                self._plot_recorded(snap.tick)
            elif not replaying and sample:
                self.inspector.sample(snap)
                self.plot.sample(snap)
                self.status.draw(snap, sample)
            elif not replaying:
                self.status.draw(snap, sample)

    def _plot_recorded(self, tick: int) -> None:
        """The plots from the recording, up to the tick shown: turn and speed, each browser's unit (75 s)."""
        rt, first = self.runtime, self.runtime.recording()["first_tick"]
        series = rt.recorded_series(first, tick)
        self.plot.show(series["time_s"], series["chosen_deg"], series["speed_out"])
        start = max(first, tick - HISTORY * SAMPLE_EVERY)
        self.inspector.show_histories(lambda uid: rt.recorded_unit_series(uid, start, tick, SAMPLE_EVERY))

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            view = self.timeline.view()  # a recorded tick while scrubbing, else the present
            live = view.snapshot is None
            self.draw(view.snapshot or self.runtime.snapshot(), replaying=not live, trail=view.trail)
            self._stop.wait(max(0.0, self.period - (time.monotonic() - t0)))
