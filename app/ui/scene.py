"""The viser UI of one server: ``LiveView`` composes its parts and owns the frame thread.

The parts, one concept each: the field (``field``), the network
(``network_view``), the shared controls (``controls``: run, behaviors, undo,
redo, templates), network files (``files``), the status line and the turn
and speed plot (``plots``), and per browser the inspector (``inspector``) and
the editing forms (``editor``); where they sit and the camera is ``layout``.
Each part draws snapshots and sends commands, nothing else.

One writer: the frame thread draws every part of each snapshot in one short
``server.atomic()`` block under one lock, so scene writes never race. viser's
threads only send commands and note per-browser state (selections, drags).
"""

from __future__ import annotations

import threading
import time

import viser

from app.runtime import Runtime, Snapshot

from .controls import BehaviorSwitches, EditControls, RunControls
from .decision import DecisionView
from .editor import Editors
from .experiment import BreakpointControls, FaultControls, PauseNotice
from .field import FieldView
from .files import Files
from .inspector import HISTORY, Inspector
from .layout import top_view
from .network_view import NetworkView
from .plots import StatusLine, TurnSpeedPlot
from .timeline import Timeline

SAMPLE_EVERY = 5  # frames between plot samples: 4 Hz at 20 frames a second, enough to read, light on the wire


class LiveView:
    """The vehicle's field, the network, the controls and the per-browser panels of one viser server, fed by
    one runtime."""

    def __init__(self, server: viser.ViserServer, runtime: Runtime, fps: float = 20.0,
                 max_upload_bytes: int = 5 * 1024 * 1024):
        self.server, self.runtime, self.period = server, runtime, 1.0 / fps
        self.max_upload_bytes = max_upload_bytes
        self._lock = threading.Lock()  # one writer of the scene at a time
        server.scene.set_up_direction("+z")
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        gui = server.gui  # shared by all browsers, in this order
        self.run_controls = RunControls(gui, runtime)
        self.behaviors = BehaviorSwitches(gui, runtime)
        with gui.add_folder("Edits"):
            self.edit_controls = EditControls(gui, runtime)
            self.files = Files(gui, runtime, max_upload_bytes)
        self.status = StatusLine(gui)
        self.timeline = Timeline(server, runtime)  # the recording: scrubbing, network steps, going back
        self.plot = TurnSpeedPlot(gui)
        self.field = FieldView(server)
        self.network = NetworkView(server, on_unit_click=self._unit_clicked, on_unit_drag=self._unit_dragged)
        self.network.add_legend()
        # Explaining and experimenting, below the legend: the decision view, breakpoints, faults.
        self.decision = DecisionView(server, gui)
        self.breakpoints = BreakpointControls(gui, runtime)
        self.fault_controls = FaultControls(gui, runtime)
        self.pause_notice = PauseNotice(server)
        self._paused_status: dict | None = None  # the paused_by the status line shows
        self.inspector = Inspector(runtime)
        self.editors = Editors(runtime)
        server.scene.on_click()(self._canvas_click)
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
        return self.inspector.client_state_count() + self.editors.client_state_count()

    # --- browsers (viser's threads) ---------------------------------------------------------

    def _on_connect(self, client: viser.ClientHandle) -> None:
        view = top_view(self.runtime.snapshot().terrain.size)
        client.camera.fov = view.fov
        client.camera.position = view.position
        client.camera.look_at = view.look_at
        client.camera.up_direction = view.up_direction
        self.inspector.connect(client)
        self.editors.connect(client)
        # viser runs connect and leave callbacks on its pool: a browser that left while this ran was already
        # dropped from get_clients(), and its leave may have found nothing to drop yet.
        if client.client_id not in self.server.get_clients():
            self._on_disconnect(client)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.inspector.disconnect(client)
        self.editors.disconnect(client)

    def _unit_id(self, client, index: int | None) -> str | None:
        """The id of the unit at ``index`` of the running network (None: no browser, or no such unit)."""
        ids = self.runtime.snapshot().unit_ids
        if client is None or index is None or index >= len(ids):
            return None
        return ids[index]

    def _unit_clicked(self, client, index: int | None) -> None:
        """A click on a unit: that browser inspects it, and its forms take it (selected, a link's end)."""
        uid = self._unit_id(client, index)
        if uid is None:
            return
        self.inspector.select(client, uid)
        editor = self.editors.of(client.client_id)
        if editor is not None:
            editor.unit_clicked(uid)

    def _unit_dragged(self, client, index: int | None, phase: str, world) -> None:
        """A unit's circles follow the pointer; at release the browser's forms move it (one edit)."""
        uid = self._unit_id(client, index)
        if uid is None or index is None:
            return
        self.network.preview_move(index, (world[0], world[1]))
        editor = self.editors.of(client.client_id)
        if phase == "end" and editor is not None:
            editor.move_unit(uid, world)

    def _canvas_click(self, event) -> None:
        editor = self.editors.of(event.client_id)
        if editor is not None:
            editor.canvas_click(event.ray_origin, event.ray_direction)

    # --- frames (the one writer) ------------------------------------------------------------

    def draw(self, snap: Snapshot, replaying: bool = False, trail: list | None = None) -> None:
        """Draw every part of ``snap`` in one batch of messages. ``replaying``: ``snap`` is a recorded tick (the
        histories are not sampled from it); ``trail``: the vehicle's trail to show from now on."""
        with self._lock, self.server.atomic():
            if trail is not None:
                self.field.set_trail(trail)
            self.field.draw(snap)
            self.network.draw(snap)
            self.behaviors.draw(snap)
            self.edit_controls.draw(snap)
            self.run_controls.draw(snap)
            self.inspector.draw(snap)
            self.timeline.draw(snap)
            self.breakpoints.draw(snap)
            self.fault_controls.draw(snap)
            self.pause_notice.draw(snap)
            self._frame += 1
            self.decision.draw(snap, text=self._frame % SAMPLE_EVERY == 0)
            if replaying and trail is not None:
                self.status.draw(snap)
                self._plot_recorded(snap.tick)
            elif not replaying and self._frame % SAMPLE_EVERY == 0:
                self.inspector.sample(snap)
                if self.plot.sample(snap) or snap.paused_by != self._paused_status:
                    self._paused_status = snap.paused_by
                    self.status.draw(snap)

    def _plot_recorded(self, tick: int) -> None:
        """The plots from the recording, up to the tick shown: turn and speed, each browser's unit (75 s)."""
        rec, first = self.runtime.recorder, self.runtime.recording()["first_tick"]
        series = rec.series(first, tick)
        self.plot.show(series["time_s"], series["chosen_deg"], series["speed_out"])
        start = max(first, tick - HISTORY * SAMPLE_EVERY)
        self.inspector.show_histories(lambda uid: rec.unit_series(uid, start, tick, SAMPLE_EVERY))

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            view = self.timeline.view()  # a recorded tick while scrubbing, else the present
            live = view.snapshot is None
            self.draw(view.snapshot or self.runtime.snapshot(), replaying=not live, trail=view.trail)
            self._stop.wait(max(0.0, self.period - (time.monotonic() - t0)))
