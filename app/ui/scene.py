"""The viser UI's vehicle scene and run controls. Draws snapshots, sends commands; nothing else.

Top-down view (viser has no orthographic camera: a narrow field of view from
above). The terrain is drawn once per episode; each frame only moves the
vehicle and rewrites the status line, in one short ``server.atomic()`` block,
from one publishing thread, so scene writes never race.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np
import viser

from app.model import NetworkError, Problem, dump_network, parse_json, parse_network
from app.model.constants import ARBITRATIONS, SPEED_FACTOR_RANGE
from app.runtime import Runtime, Snapshot, edits
from app.sim.scenarios import SCENARIOS
from app.sim.terrain import DIFFICULTIES

from .editor import ClientEditor, notify_refused
from .network_view import NetworkView, to_layout

KNOWN, UNKNOWN, VEHICLE, GOAL = (70, 70, 70), (235, 140, 30), (30, 90, 200), (210, 30, 30)
TRAIL, VMT_CLEAR, VMT_BLOCKED, FIELD, HEADING = (90, 140, 230), (60, 170, 90), (220, 50, 40), (110, 110, 170), (20, 20, 20)
_TRAIL_POINTS = 400
_HISTORY = 300  # samples of every unit kept for the selected-unit plot: 75 s at 4 Hz
_HIDDEN = np.full((1, 2, 3), -1000.0, dtype=np.float32)  # a line-segments node with nothing to show


def _segments(a: np.ndarray, b: np.ndarray, z: float) -> np.ndarray:
    """(N, 2, 3) float32 segments from 2D start and end points, at height z."""
    n = len(a)
    if n == 0:
        return _HIDDEN
    return np.stack([np.c_[a, np.full(n, z)], np.c_[b, np.full(n, z)]], axis=1).astype(np.float32)


def _arrows(arrows: np.ndarray, length: float = 2.5) -> np.ndarray:
    """Gradient samples (x, y, dx, dy) as arrows centred on their points."""
    p, d = arrows[:, :2] - arrows[:, 2:] * length / 2, arrows[:, 2:] * length
    return _segments(p, p + d, 0.02)


def _yaw(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


class LiveView:
    """The vehicle scene and run controls of one viser server, fed by one runtime."""

    def __init__(self, server: viser.ViserServer, runtime: Runtime, fps: float = 20.0,
                 max_upload_bytes: int = 5 * 1024 * 1024):
        self.server, self.runtime, self.period = server, runtime, 1.0 / fps
        self.max_upload_bytes = max_upload_bytes
        self._lock = threading.Lock()  # one writer of the scene at a time
        self._terrain_key = None
        self._obstacles: list = []
        server.scene.set_up_direction("+z")
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        self._build_gui()
        self._vehicle = server.scene.add_box("/vehicle", color=VEHICLE, dimensions=(2.5, 1.5, 0.6), material="toon3",
                                             cast_shadow=False, receive_shadow=False)
        self._goal = server.scene.add_icosphere("/goal", radius=1.2, color=GOAL, material="toon3",
                                                cast_shadow=False, receive_shadow=False)
        lines = dict(thickness_units="screen")
        self._trail = server.scene.add_line_segments("/trail", _HIDDEN, TRAIL, thickness=2.0, **lines)
        self._vmt = server.scene.add_line_segments("/vmt/fan", _HIDDEN, VMT_CLEAR, thickness=1.5, **lines)
        self._vmt_hits = server.scene.add_point_cloud("/vmt/hits", points=_HIDDEN[0, :1], colors=VMT_BLOCKED,
                                                      point_size=0.8, point_shape="diamond")
        self._field = server.scene.add_arrows("/field", _HIDDEN, FIELD, shaft_radius=0.08, head_radius=0.3,
                                              head_length=0.7)
        self._heading = server.scene.add_arrows("/heading", _HIDDEN, HEADING, shaft_radius=0.2, head_radius=0.6,
                                                head_length=1.2)
        self._trail_xy: list[tuple[float, float]] = []
        self._vmt_key = None
        self._field_key = None
        self.network = NetworkView(server, on_unit_click=self._select, on_unit_drag=self._drag)
        self._samples: deque = deque(maxlen=_HISTORY)  # (time, unit ids, activations, outputs) at 4 Hz
        self._unit_plots: dict[int, viser.GuiUplotHandle] = {}
        self._selected: dict[int, str] = {}  # client id -> selected unit id (per-user state)
        self._inspectors: dict[int, viser.GuiMarkdownHandle] = {}
        self._editors: dict[int, ClientEditor] = {}
        server.scene.on_click()(self._canvas_click)
        self._behavior_boxes: dict[str, viser.GuiCheckboxHandle] = {}
        self._behaviors_key: tuple | None = None
        self._history: list[tuple[float, float, float]] = []  # (time, chosen turn, speed) for the plot
        self._frame = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="finegrain-ui", daemon=True)

    def start(self) -> "LiveView":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)

    # --- controls -------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Run"):
            play, pause, step = (gui.add_button(label) for label in ("Play", "Pause", "Step"))
            play.on_click(lambda _: self.runtime.play())
            pause.on_click(lambda _: self.runtime.pause())
            step.on_click(lambda _: self.runtime.single_step())
            snap = self.runtime.snapshot()
            seed = gui.add_number("Seed", initial_value=snap.seed, min=0, step=1)
            scenario = gui.add_dropdown("Scenario", tuple(SCENARIOS), initial_value=snap.scenario)
            difficulty = gui.add_dropdown("Difficulty", tuple(DIFFICULTIES), initial_value=snap.difficulty)
            gui.add_button("Reset").on_click(lambda event: self._command(event.client, lambda: self.runtime.reset(
                seed=int(seed.value), scenario=scenario.value, difficulty=difficulty.value)))
            speed = gui.add_slider("Speed factor", min=SPEED_FACTOR_RANGE[0], max=SPEED_FACTOR_RANGE[1], step=0.1, initial_value=snap.speed_factor)
            speed.on_update(lambda event: self._command(
                event.client, lambda: self.runtime.settings(speed_factor=float(speed.value))))
            arb = gui.add_dropdown("Arbitration", ARBITRATIONS, initial_value=snap.arbitration)
            arb.on_update(lambda event: self._command(
                event.client, lambda: self.runtime.settings(arbitration=arb.value)))
        # Shown values follow the runtime (a REST call may change them too).
        self._run_fields = {"seed": seed, "scenario": scenario, "difficulty": difficulty, "speed_factor": speed,
                            "arbitration": arb}
        self._run_values: dict = {}
        self._behaviors_folder = gui.add_folder("Behaviors (levels of competence)")
        with gui.add_folder("Edits"):
            undo, redo = gui.add_button("Undo"), gui.add_button("Redo")
            undo.on_click(lambda event: self._command(event.client, self.runtime.undo))
            redo.on_click(lambda event: self._command(event.client, self.runtime.redo))
            add_goal = gui.add_button("Add PURSUE GOAL")
            add_goal.on_click(lambda event: self._command(
                event.client, lambda: self.runtime.apply(edits.AddBehavior(template="pursue_goal"))))
            export = gui.add_button("Export network JSON")
            export.on_click(self._export)
            save_name = gui.add_text("Save as", initial_value=f"{self.runtime.snapshot().network.name or 'mine'}.json",
                                     hint="a .json file name under the server's networks folder")
            gui.add_button("Save").on_click(lambda event: self._save(event.client, save_name.value.strip()))
            upload = gui.add_upload_button("Import network JSON", mime_type="application/json")
            upload.on_upload(self._import)
            fragment = gui.add_upload_button("Add behavior from JSON", mime_type="application/json",
                                             hint="a finegrain.fragment file, e.g. networks/behaviors/pursue_goal.json")
            fragment.on_upload(self._add_fragment)
        self._status = gui.add_markdown("")
        with gui.add_folder("Plot: chosen turn and speed"):
            self._plot = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1)),
                series=({"label": "time (s)"}, {"label": "chosen turn (deg)", "stroke": "#1f6fd0", "scale": "deg"},
                        {"label": "speed", "stroke": "#d04020", "scale": "speed"}),
                scales={"x": {"time": False, "auto": True}, "deg": {"range": [-90, 90]}, "speed": {"range": [0, 1]}},
                aspect=1.6)
        self._legend = gui.add_markdown("")

    def _export(self, event) -> None:
        net, _ = self.runtime.network()
        if event.client is not None:
            event.client.send_file_download("network.json", dump_network(net).encode(), save_immediately=True)

    def _save(self, client, name: str) -> None:
        try:
            saved = self.runtime.save(name)
        except (ValueError, OSError) as exc:  # a bad name, saving off, a full disk: the old file is intact
            notify_refused(client, f"save to {name!r}", exc)
            return
        if client is not None:
            client.add_notification(title=f"saved {saved['path']}", body=f"revision {saved['revision']}",
                                    color="green", auto_close_seconds=4.0)

    def _too_big(self, event) -> bool:
        upload = event.target.value
        if len(upload.content) <= self.max_upload_bytes:
            return False
        notify_refused(event.client, f"{upload.name} was not read",
                       ValueError(f"it has {len(upload.content)} bytes; the limit is {self.max_upload_bytes}"))
        return True

    def _import(self, event) -> None:
        upload = event.target.value
        if self._too_big(event):
            return
        try:
            net = parse_network(upload.content)
            self.runtime.apply(edits.ReplaceNetwork(network=net))
        except NetworkError as exc:
            notify_refused(event.client, f"{upload.name} was not imported", exc)

    def _add_fragment(self, event) -> None:
        upload = event.target.value
        if self._too_big(event):
            return
        try:
            data = parse_json(upload.content, what="fragment")
            if not isinstance(data, dict):
                raise NetworkError([Problem("", "a fragment must be a JSON object")])
            data = {k: v for k, v in data.items() if k not in ("format", "version")}
            self.runtime.apply(edits.AddBehavior(fragment=edits.FragmentObjects.model_validate(data)))
        except ValueError as exc:  # NetworkError, or the fragment's objects refused (pydantic)
            notify_refused(event.client, f"{upload.name} was not added", exc)

    def _sync_behaviors(self, snap: Snapshot) -> None:
        """One checkbox per behavior; rebuilt when the set of behaviors changes."""
        key = tuple((b.id, b.enabled) for b in snap.network.behaviors)
        if key == self._behaviors_key:
            return
        self._behaviors_key = key
        for box in self._behavior_boxes.values():
            box.remove()
        self._behavior_boxes = {}
        with self._behaviors_folder:
            for b in snap.network.behaviors:
                box = self.server.gui.add_checkbox(f"{b.label or b.id} (level {b.level})", initial_value=b.enabled)
                box.on_update(lambda event, bid=b.id, box=box: self._command(event.client, lambda: self.runtime.apply(
                    edits.SetEnabled(behavior=bid, enabled=bool(box.value)))))
                self._behavior_boxes[b.id] = box

    def _sync_run_fields(self, snap: Snapshot) -> None:
        """Show the runtime's run settings when they change (from any browser or the REST API)."""
        for name, field in self._run_fields.items():
            value = getattr(snap, name)
            if self._run_values.get(name) != value:
                self._run_values[name] = value
                field.value = value

    def _select(self, client, index: int | None) -> None:
        snap = self.runtime.snapshot()
        if client is None or index is None or index >= len(snap.unit_ids):
            return
        self._selected[client.client_id] = snap.unit_ids[index]
        editor = self._editors.get(client.client_id)
        if editor is not None:
            editor.unit_clicked(snap.unit_ids[index])

    def _unit_history(self, uid: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Time, activation and output of one unit over the kept samples (across edits, by id)."""
        rows, index_of = [], {}
        for t, ids, acts, outs in self._samples:
            if ids not in index_of:
                index_of[ids] = dict(zip(ids, range(len(ids)))).get(uid)
            i = index_of[ids]
            if i is not None:
                rows.append((t, acts[i], outs[i]))
        h = np.array(rows if len(rows) >= 2 else [(0.0, 0.0, 0.0)] * 2)
        return h[:, 0], h[:, 1], h[:, 2]

    def _drag(self, client, index: int | None, phase: str, world) -> None:
        """Drag a unit: its circles follow; at release its ``position`` is edited (one undoable edit)."""
        snap = self.runtime.snapshot()
        if client is None or index is None or index >= len(snap.unit_ids):
            return
        self.network.preview_move(index, (world[0], world[1]))
        if phase == "end":
            uid, pos = snap.unit_ids[index], to_layout(world)
            self._command(client, lambda: self.runtime.apply(
                edits.PatchUnit(unit=uid, position=list(pos))))

    def _inspect(self, snap: Snapshot, uid: str) -> str:
        net = snap.network
        units = {u.id: (i, u) for i, u in enumerate(net.units)}
        if uid not in units:
            return f"*unit {uid!r} is gone*"
        i, u = units[uid]
        groups = {g.id: g for g in net.groups}
        behavior = groups[u.group].behavior if u.group in groups else None
        o = np.asarray(snap.outputs)
        lines = [f"**{uid}** ({u.kind})", f"group {u.group or '-'}, behavior {behavior or '-'}"]
        if u.is_input:
            lines.append(f"emits tag `{u.emitted_tag}`")
        else:
            out = u.output_fn.model_dump(exclude_unset=True)
            lines.append(f"activation `{u.activation_fn}`, output `{out}`")
            lines.append(f"update_on {u.update_on or 'always'}")
        lines.append(f"A = {snap.activations[i]:+.3f}, O = {o[i]:+.3f}, tags {snap.tags.get(uid, [])}")
        incoming = [(l.source, l.weight) for l in net.links if l.target == uid]
        if incoming:
            lines.append("| from | weight | O*W now |\n| --- | --- | --- |")
            lines[-1] += "".join(f"\n| {s} | {w:+.3f} | {o[units[s][0]] * w:+.3f} |" for s, w in incoming[:20])
        return "  \n".join(lines)

    def _command(self, client, fn) -> None:
        """Run a command; tell the browser that asked when it is refused (nothing changed).

        No client: the event is this view's own update of a field (``_sync_run_fields``)."""
        if client is None:
            return
        try:
            fn()
        except (LookupError, ValueError) as exc:  # includes NetworkError: nothing changed
            notify_refused(client, "command", exc)

    def client_state_count(self) -> int:
        """Per-browser state held (selections, inspectors, plots, forms): 0 once every browser left."""
        return len(self._selected) + len(self._inspectors) + len(self._unit_plots) + len(self._editors)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self._inspectors.pop(client.client_id, None)
        self._unit_plots.pop(client.client_id, None)
        self._selected.pop(client.client_id, None)
        self._editors.pop(client.client_id, None)

    def _canvas_click(self, event) -> None:
        editor = self._editors.get(event.client_id)
        if editor is not None:
            editor.canvas_click(event.ray_origin, event.ray_direction)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        w, h = self.runtime.snapshot().terrain.size
        # The field on the left, the network on its right: frame both from above.
        cx, cy = 127.0, h / 2  # the field (0-100 m) and the network (108-195 m), left of the panel
        client.camera.fov = math.radians(30)
        client.camera.position = (cx, cy, 2.8 * max(w, h))
        client.camera.look_at = (cx, cy, 0.0)
        client.camera.up_direction = (0.0, 1.0, 0.0)
        with client.gui.add_folder("Selected unit"):
            self._inspectors[client.client_id] = client.gui.add_markdown("*click a unit to inspect it*")
            self._unit_plots[client.client_id] = client.gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1)),
                series=({"label": "time (s)"}, {"label": "activation", "stroke": "#7040c0"},
                        {"label": "output", "stroke": "#1f6fd0"}),
                scales={"x": {"time": False, "auto": True}, "y": {"range": [-1, 1]}}, aspect=1.6)
        self._editors[client.client_id] = ClientEditor(client, self.runtime)


    # --- drawing --------------------------------------------------------------------------------

    def _draw_terrain(self, terrain) -> None:
        scene = self.server.scene
        for handle in self._obstacles:
            handle.remove()
        self._obstacles = []
        w, h = terrain.size
        self._obstacles.append(scene.add_box("/terrain/ground", color=(235, 235, 225), dimensions=(w, h, 0.05),
                                             position=(w / 2, h / 2, -0.05), material="toon3",
                                             cast_shadow=False, receive_shadow=False))
        for i, rock in enumerate(terrain.rocks):
            self._obstacles.append(scene.add_cylinder(
                f"/terrain/rock_{i}", radius=rock.radius, height=1.0, color=KNOWN if rock.known else UNKNOWN,
                position=(rock.center[0], rock.center[1], 0.5),
                material="toon3", cast_shadow=False, receive_shadow=False))
        for i, wall in enumerate(terrain.walls):
            a, b = np.array(wall.a), np.array(wall.b)
            length = float(np.linalg.norm(b - a))
            mid = (a + b) / 2
            self._obstacles.append(scene.add_box(
                f"/terrain/wall_{i}", color=KNOWN if wall.known else UNKNOWN,
                dimensions=(length, wall.thickness, 1.0), position=(mid[0], mid[1], 0.5),
                wxyz=_yaw(math.atan2(b[1] - a[1], b[0] - a[0])), material="toon3",
                cast_shadow=False, receive_shadow=False))
        self._goal.position = (terrain.goal[0], terrain.goal[1], 0.6)

    def draw(self, snap: Snapshot) -> None:
        with self._lock, self.server.atomic():
            if snap.terrain is not self._terrain_key:
                self._draw_terrain(snap.terrain)
                self._terrain_key = snap.terrain
            x, y, a = snap.pose
            self._vehicle.position = (x, y, 0.3)
            self._vehicle.wxyz = _yaw(a)
            self._draw_overlays(snap)
            rebuilt = snap.network is not self.network._network
            self.network.update(snap)
            if rebuilt:
                self._legend.content = self.network.legend()
            self._sync_behaviors(snap)
            self._sync_run_fields(snap)
            for cid, uid in list(self._selected.items()):
                md = self._inspectors.get(cid)
                if md is not None:
                    md.content = self._inspect(snap, uid)
            self._frame += 1
            if self._frame % 5 == 0:  # the plot at 4 Hz: enough to read, light on the wire
                self._plot_sample(snap)

    def _draw_overlays(self, snap: Snapshot) -> None:
        """The trail, the VMT fan, the gradient field and the chosen heading (length by speed)."""
        x, y, a = snap.pose
        if snap.time_s == 0.0 or (self._trail_xy and math.dist(self._trail_xy[-1], (x, y)) > 20.0):
            self._trail_xy = []  # a reset
        if not self._trail_xy or math.dist(self._trail_xy[-1], (x, y)) > 0.5:
            self._trail_xy = (self._trail_xy + [(x, y)])[-_TRAIL_POINTS:]
            if len(self._trail_xy) >= 2:
                t = np.array(self._trail_xy)
                self._trail.points = _segments(t[:-1], t[1:], 0.01)
            else:
                self._trail.points = _HIDDEN
        if snap.vmt is not None and snap.vmt["pose"] != self._vmt_key:
            self._vmt_key = snap.vmt["pose"]
            vx, vy, va = snap.vmt["pose"]
            h = va + np.radians(snap.vmt["headings_deg"])
            d = np.asarray(snap.vmt["distance_m"]) + 1.25  # from the vehicle's centre to its front's safe end
            ends = np.c_[vx + d * np.cos(h), vy + d * np.sin(h)]
            blocked = np.asarray(snap.vmt["blocked"], dtype=bool)
            self._vmt.points = _segments(np.tile([vx, vy], (len(h), 1)), ends, 0.03)
            self._vmt.colors = np.repeat(np.where(blocked[:, None], VMT_BLOCKED, VMT_CLEAR)[:, None, :], 2,
                                         axis=1).astype(np.uint8)
            hits = ends[blocked]
            self._vmt_hits.points = (np.c_[hits, np.full(len(hits), 0.1)].astype(np.float32) if len(hits)
                                     else _HIDDEN[0, :1])
        elif snap.vmt is None and self._vmt_key is not None:
            self._vmt_key = None
            self._vmt.points, self._vmt_hits.points = _HIDDEN, _HIDDEN[0, :1]
        if snap.field_arrows is not self._field_key:
            self._field_key = snap.field_arrows
            self._field.points = _HIDDEN if snap.field_arrows is None else _arrows(snap.field_arrows)
        h = a + math.radians(snap.chosen_deg)
        length = 1.5 + 8.0 * max(0.0, snap.speed_command)
        self._heading.points = _segments(np.array([[x, y]]), np.array([[x + length * math.cos(h),
                                                                         y + length * math.sin(h)]]), 0.7)

    def _plot_sample(self, snap: Snapshot) -> None:
        if self._history and snap.time_s < self._history[-1][0]:  # a reset: start over
            self._history = []
            self._samples.clear()
        if self._history and snap.time_s == self._history[-1][0]:  # paused: nothing new
            return
        self._samples.append((snap.time_s, snap.unit_ids, np.asarray(snap.activations, dtype=np.float32),
                              np.asarray(snap.outputs, dtype=np.float32)))
        for cid, uid in list(self._selected.items()):
            plot = self._unit_plots.get(cid)
            if plot is not None:
                plot.data = self._unit_history(uid)
        self._history = (self._history + [(snap.time_s, snap.chosen_deg, snap.speed_command)])[-600:]
        if len(self._history) >= 2:
            h = np.array(self._history)
            self._plot.data = (h[:, 0], h[:, 1], h[:, 2])
            m = snap.metrics
            self._status.content = (
                f"**t = {snap.time_s:.1f} s** ({'playing' if snap.playing else 'paused'}, x{snap.speed_factor:g})  \n"
                f"step {snap.step}, revision {snap.revision}, {snap.arbitration}, seed {snap.seed}, {snap.scenario}  \n"
                f"chosen turn {snap.chosen_deg:+.0f} deg, speed {snap.speed_command:.2f}  \n"
                f"collisions {m['collisions']}, VMTs {m['vmt_count']}, {m['end']}"
                + ("" if snap.drivable else "  \n*not drivable:* " + "; ".join(snap.problems))
                + (f"  \n*{snap.faults} fault(s), the run paused:* {snap.last_fault}" if snap.faults else ""))

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            self.draw(self.runtime.snapshot())
            self._stop.wait(max(0.0, self.period - (time.monotonic() - t0)))
