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

import numpy as np
import viser

from app.runtime import Runtime, Snapshot

KNOWN, UNKNOWN, VEHICLE, GOAL = (70, 70, 70), (235, 140, 30), (30, 90, 200), (210, 30, 30)


def _yaw(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


class LiveView:
    """The vehicle scene and run controls of one viser server, fed by one runtime."""

    def __init__(self, server: viser.ViserServer, runtime: Runtime, fps: float = 20.0):
        self.server, self.runtime, self.period = server, runtime, 1.0 / fps
        self._lock = threading.Lock()  # one writer of the scene at a time
        self._terrain_key = None
        self._obstacles: list = []
        server.scene.set_up_direction("+z")
        server.on_client_connect(self._on_connect)
        self._build_gui()
        self._vehicle = server.scene.add_box("/vehicle", color=VEHICLE, dimensions=(2.5, 1.5, 0.6), material="toon3",
                                             cast_shadow=False, receive_shadow=False)
        self._goal = server.scene.add_icosphere("/goal", radius=1.2, color=GOAL, material="toon3",
                                                cast_shadow=False, receive_shadow=False)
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
            play, pause, step, reset = (gui.add_button(label) for label in ("Play", "Pause", "Step", "Reset"))
            play.on_click(lambda _: self.runtime.play())
            pause.on_click(lambda _: self.runtime.pause())
            step.on_click(lambda _: self.runtime.single_step())
            reset.on_click(lambda _: self.runtime.reset())
            speed = gui.add_slider("Speed factor", min=0.1, max=10.0, step=0.1, initial_value=1.0)
            speed.on_update(lambda _: self.runtime.settings(speed_factor=float(speed.value)))
        with gui.add_folder("Edits"):
            undo, redo = gui.add_button("Undo"), gui.add_button("Redo")
            undo.on_click(lambda event: self._command(event, self.runtime.undo))
            redo.on_click(lambda event: self._command(event, self.runtime.redo))
        self._status = gui.add_markdown("")

    def _command(self, event, fn) -> None:
        """Run a command; tell the user who clicked when it is refused (nothing changed)."""
        try:
            fn()
        except LookupError as exc:
            if event.client is not None:
                event.client.add_notification(title="Nothing done", body=str(exc), auto_close_seconds=4.0)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        w, h = self.runtime.snapshot().terrain.size
        client.camera.fov = math.radians(30)
        client.camera.position = (w / 2, h / 2, 1.9 * max(w, h))
        client.camera.look_at = (w / 2, h / 2, 0.0)
        client.camera.up_direction = (0.0, 1.0, 0.0)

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
            m = snap.metrics
            self._status.content = (
                f"**t = {snap.time_s:.1f} s** ({'playing' if snap.playing else 'paused'}, x{snap.speed_factor:g})  \n"
                f"revision {snap.revision}, {snap.arbitration}, seed {snap.seed}, {snap.scenario}  \n"
                f"chosen turn {snap.chosen_deg:+.0f} deg, speed {snap.speed_command:.2f}  \n"
                f"collisions {m['collisions']}, VMTs {m['vmt_count']}, {m['end']}"
                + ("" if snap.drivable else "  \n*not drivable:* " + "; ".join(snap.problems)))

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            self.draw(self.runtime.snapshot())
            self._stop.wait(max(0.0, self.period - (time.monotonic() - t0)))
