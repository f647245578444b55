"""The timeline: the runtime's recording in the shared panel, scrubbing, the network steps of a tick, going back.

A slider over the recorded ticks (it follows the present while live), a strip
of markers under it (edits, undo and redo, collisions, VMT readings, the
episode's end, rewinds), a second slider over the network steps of the tick
shown, buttons (a tick back and on, a step back and on, back to live, resume
from here, export), a slow-motion switch, and keys: left and right one tick,
shift with them one second, space play or pause. An indicator says "live" or
"replaying tick N".

While a tick is shown, every part of the page draws a ``Snapshot`` of it built
from the recording (``Runtime.recorded_snapshot``): the field, the network's
circles and tags, the inspector, the plot. Scrubbing pauses the run (the
indicator says so); "Resume from here" goes back to that tick
(``Runtime.rewind``: later ticks are dropped) and "Live" returns to the
present without changing it. Space while replaying returns to live and plays.

Slow motion runs the loop at 0.1x and shows each tick's network steps one
after the other while the next tick runs (re-derived from the recording, so
they are exactly the engine's): a tick's worth of delay.

The viewer is shared by every browser, as the scene is: one user's scrubbing
is every user's view. State changes come from viser's threads; the frame
thread reads them under one lock.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import viser

from finegrain.runtime import RecordingError, Runtime, Snapshot

from .commands import send

SLOW_SPEED = 0.1  # the speed factor of slow motion
TRAIL_STEP_M = 0.5  # a trail point every 0.5 m, as the live trail
TRAIL_POINTS = 400
STRIP_BINS = 240  # marker strip resolution: marks of one kind in one bin are one marker
MARK_COLORS = {"edit": "#1f6fd0", "undo": "#1f6fd0", "redo": "#1f6fd0", "collision": "#d02020",
               "vmt": "#9a9a9a", "end": "#000000", "rewind": "#8040c0", "fault": "#e07000", "clamp": "#e07000"}
_DRAW_EVERY = 5  # frames between updates of the sliders and the strip while live (4 a second at 20 fps)


@dataclass(frozen=True)
class View:
    """What the frame thread draws: a recorded tick (and step), or the present (``snapshot`` None)."""

    snapshot: Snapshot | None
    trail: list[tuple[float, float]] | None  # a trail to show instead of the one drawn so far; None: keep it


def trail_of(x: np.ndarray, y: np.ndarray) -> list[tuple[float, float]]:
    """A trail from recorded positions as the live field draws one: a point every 0.5 m, the last 400."""
    pts: list[tuple[float, float]] = []
    for px, py in zip(x.tolist(), y.tolist(), strict=True):
        if not pts or math.dist(pts[-1], (px, py)) > TRAIL_STEP_M:
            pts.append((px, py))
    return pts[-TRAIL_POINTS:]


_held_cameras: dict[int, tuple] = {}  # client id -> (camera before a burst of keys, its restore timer)
_held_lock = threading.Lock()


def _hold_camera(client: viser.ClientHandle) -> None:
    """Put ``client``'s camera back where it was before a burst of timeline keys: viser's page also turns the
    camera while an arrow key is held, and a timeline key must not move the view. The camera is taken at the
    burst's first key and put back 0.5 s after its last."""
    cam = client.camera
    with _held_lock:
        held = _held_cameras.get(client.client_id)
        if held is not None:
            held[1].cancel()
        view = held[0] if held is not None else (cam.position, cam.look_at, cam.up_direction)

        def restore() -> None:
            with _held_lock:
                _held_cameras.pop(client.client_id, None)
            position, look_at, up = (np.asarray(v, dtype=np.float64) for v in view)
            try:
                with client.atomic():
                    # viser drops a camera value equal to the one it last knew (the page may not have told it
                    # about the turn yet): a step aside first, so that the real one is sent.
                    client.camera.position = position + 0.05
                    client.camera.position = position
                    client.camera.look_at = look_at
                    client.camera.up_direction = up
            except Exception:  # noqa: BLE001  the browser left meanwhile: nothing to restore
                pass
        timer = threading.Timer(0.5, restore)
        _held_cameras[client.client_id] = (view, timer)
        timer.start()


def _raised(done) -> None:
    """Print what a key's command raised on the executor, as viser prints its own callbacks' errors."""
    exc = done.exception()
    if exc is not None:
        traceback.print_exception(exc)


def strip_html(marks: list[dict], first: int, last: int, current: int | None) -> str:
    """The marker strip: one thin line per kind and bin, placed by tick; the tick shown as a dark caret."""
    span = max(1, last - first)
    seen: set[tuple[str, int]] = set()
    lines = []
    for m in marks:
        b = min(STRIP_BINS - 1, int((m["tick"] - first) / span * STRIP_BINS))
        if (m["kind"], b) in seen or not first <= m["tick"] <= last:
            continue
        seen.add((m["kind"], b))
        left = (m["tick"] - first) / span * 100
        tall = m["kind"] != "vmt"
        lines.append(f"<div title='{m['kind']}' style='position:absolute;left:{left:.2f}%;"
                     f"top:{0 if tall else 8}px;width:2px;height:{14 if tall else 6}px;"
                     f"background:{MARK_COLORS.get(m['kind'], '#e07000')}'></div>")
    if current is not None:
        left = (current - first) / span * 100
        lines.append(f"<div style='position:absolute;left:calc({left:.2f}% - 4px);top:14px;width:0;height:0;"
                     "border-left:5px solid transparent;border-right:5px solid transparent;"
                     "border-bottom:6px solid #202020'></div>")
    legend = " ".join(f"<span style='color:{MARK_COLORS[k]}'>&#9646;</span>{k}" for k in
                      ("edit", "collision", "vmt", "end", "rewind"))
    return (f"<div style='position:relative;height:20px;margin:0 8px;background:#f1f1ee'>{''.join(lines)}</div>"
            f"<div style='font-size:11px;margin:2px 8px;color:#555'>{legend}</div>")


class Timeline:
    """The "Timeline" folder of the shared panel and its keys; ``view()`` says what the page shows now."""

    def __init__(self, server: viser.ViserServer, runtime: Runtime):
        self.server, self.runtime = server, runtime
        gui = server.gui
        self._lock = threading.Lock()
        self._tick: int | None = None  # the recorded tick shown; None: live
        self._step: int | None = None  # its network step shown; None: the tick's end
        self._trail_due = False  # the trail must be replaced (a new tick shown, back to live, a rewind)
        self._slow = False
        self._slow_tick: tuple[int, float] | None = None  # the tick whose steps slow motion shows, and since when
        self._speed_before = 1.0
        self._frame = 0
        self._shown: tuple | None = None  # what the sliders and the strip show
        with gui.add_folder("Timeline"):
            self.indicator = gui.add_markdown("**live**")
            self.tick_slider = gui.add_slider("Tick", min=0, max=1, step=1, initial_value=0)
            self.strip = gui.add_html(strip_html([], 0, 1, None))
            self.step_slider = gui.add_slider("Network step", min=0, max=1, step=1, initial_value=0)
            self.buttons = gui.add_button_group("Go", ("-1 tick", "+1 tick", "-1 step", "+1 step"))
            self.live_button = gui.add_button("Live")
            self.resume_button = gui.add_button("Resume from here")
            self.slow_box = gui.add_checkbox("Slow motion (network steps)", initial_value=False)
            self.csv_button = gui.add_button("Export recording CSV")
            self.npz_button = gui.add_button("Export recording .npz")
        self.tick_slider.on_update(lambda e: send(e.client, lambda: self.show(int(self.tick_slider.value))))
        self.step_slider.on_update(lambda e: send(e.client, lambda: self.show_step(int(self.step_slider.value))))
        moves = {"-1 tick": lambda: self.move(-1), "+1 tick": lambda: self.move(1),
                 "-1 step": lambda: self.move_step(-1), "+1 step": lambda: self.move_step(1)}
        self.buttons.on_click(lambda e: send(e.client, moves[self.buttons.value]))
        self.live_button.on_click(lambda e: send(e.client, self.go_live))
        self.resume_button.on_click(lambda e: send(e.client, self.resume, "resume from here"))
        self.slow_box.on_update(lambda e: send(e.client, lambda: self.set_slow(bool(self.slow_box.value))))
        self.csv_button.on_click(lambda e: send(e.client, lambda: self.export(e.client, "csv"), "export"))
        self.npz_button.on_click(lambda e: send(e.client, lambda: self.export(e.client, "npz"), "export"))
        second = max(1, round(1.0 / (runtime.recording()["dt"] or 0.05)))
        keys: tuple[tuple[str, Literal["arrowleft", "arrowright", "space"], Literal["shift"] | None,
                          Callable[[], object]], ...] = (("Back one tick", "arrowleft", None, lambda: self.move(-1)),
                ("Forward one tick", "arrowright", None, lambda: self.move(1)),
                ("Back one second", "arrowleft", "shift", lambda: self.move(-second)),
                ("Forward one second", "arrowright", "shift", lambda: self.move(second)))
        # Space is the page's play/pause (finegrain/ui/keys.py), which asks ``play_pause`` here.
        self.commands = []
        for label, key, modifier, fn in keys:
            command = gui.add_command(label, hotkey=key, modifier=modifier)
            command.on_trigger(self._on_key(fn))
            self.commands.append(command)

    @staticmethod
    def _on_key(fn):
        async def on_key(event) -> None:  # viser gives a key's event its browser
            # A coroutine runs on viser's event loop as the key's message arrives, before the camera the page
            # turned for that key (which it sends after): the camera held is the one before the key. A plain
            # callback ran on viser's thread pool, and under load read the turned camera (the view stayed turned).
            if event.client is not None:
                _hold_camera(event.client)
            asyncio.get_running_loop().run_in_executor(None, send, event.client, fn).add_done_callback(_raised)
        return on_key

    # --- commands (viser's threads, tests) ------------------------------------------------------

    def _range(self) -> tuple[int, int]:
        info = self.runtime.recording()
        return info["first_tick"], info["last_tick"]

    @property
    def shown_tick(self) -> int | None:
        with self._lock:
            return self._tick

    @property
    def shown_step(self) -> int | None:
        with self._lock:
            return self._step

    def show(self, tick: int) -> None:
        """Show recorded ``tick`` (clamped to the recording); the run pauses."""
        first, last = self._range()
        tick = min(max(int(tick), first), last)
        if self.runtime.snapshot().playing:
            self.runtime.pause()
        with self._lock:
            changed = tick != self._tick
            self._tick, self._step = tick, None
            self._trail_due |= changed

    def move(self, ticks: int) -> None:
        """``ticks`` on (or back) from the tick shown; from live, from the last tick recorded."""
        shown = self.shown_tick
        self.show((self._range()[1] if shown is None else shown) + ticks)

    def show_step(self, step: int) -> None:
        """Show network step ``step`` (clamped) of the tick shown (from live: of the last tick)."""
        if self.shown_tick is None:
            self.show(self._range()[1])
        tick = self.shown_tick
        assert tick is not None  # show() set it
        n = self.runtime.recorded_step_count(tick)
        with self._lock:
            self._step = min(max(int(step), 0), n)

    def move_step(self, steps: int) -> None:
        """A step on or back; past a tick's last step into the next tick's first, and back."""
        tick, step = self.shown_tick, self.shown_step
        if tick is None:
            self.show_step(0)
            return
        n = self.runtime.recorded_step_count(tick)
        k = (n if step is None else step) + steps
        first, last = self._range()
        if k < 0 and tick > first:
            self.show(tick - 1)
            self.show_step(self.runtime.recorded_step_count(tick - 1))
        elif k > n and tick < last:
            self.show(tick + 1)
            self.show_step(0)
        else:
            self.show_step(k)

    def go_live(self) -> None:
        with self._lock:
            if self._tick is not None:
                self._trail_due = True
            self._tick, self._step = None, None

    def resume(self) -> None:
        """Go back to the tick shown (paused; later ticks dropped) and show the present from there."""
        tick = self.shown_tick
        if tick is None:
            return
        self.runtime.rewind(tick)
        self.go_live()

    def play_pause(self) -> None:
        if self.shown_tick is not None:
            self.go_live()
            self.runtime.play()
        elif self.runtime.snapshot().playing:
            self.runtime.pause()
        else:
            self.runtime.play()

    def set_slow(self, on: bool) -> None:
        """Slow motion: the loop at 0.1x, each tick's network steps shown as the next one runs."""
        if on == self._slow:
            return
        if on:
            self._speed_before = self.runtime.snapshot().speed_factor
        self.runtime.settings(speed_factor=SLOW_SPEED if on else self._speed_before)
        with self._lock:
            self._slow, self._slow_tick = on, None

    def export(self, client: viser.ClientHandle | None, fmt: str) -> None:
        """The recording (all of it) as a download, in the layout of ``run --trace``."""
        data = self.runtime.export_recording(fmt)
        if client is not None:
            client.send_file_download(f"recording.{fmt}", data, save_immediately=True)

    # --- frames (the UI's one writer thread) ----------------------------------------------------

    def view(self) -> View:
        """What to draw now: the recorded tick (or step) shown, slow motion's step, or the present."""
        with self._lock:
            tick, step, trail_due, slow = self._tick, self._step, self._trail_due, self._slow
            self._trail_due = False
        try:
            if tick is None and slow and self.runtime.snapshot().playing:
                return View(self._slow_view(), None)
            snap = None if tick is None else self.runtime.recorded_snapshot(tick, step)
        except RecordingError:  # the tick went (a reset, the horizon): back to live
            self.go_live()
            snap, trail_due = None, True
        trail = None
        if trail_due:
            first, last = self._range()
            upto = last if tick is None else min(max(tick, first), last)
            s = self.runtime.recorded_series(first, upto)
            trail = trail_of(s["x"], s["y"])
        return View(snap, trail)

    def _slow_view(self) -> Snapshot:
        """The network steps of the last tick, one after the other over a tick's period at the slow speed."""
        last = self._range()[1]
        now = time.monotonic()
        if self._slow_tick is None or self._slow_tick[0] != last:
            self._slow_tick = (last, now)
        n = self.runtime.recorded_step_count(last)
        period = self.runtime.recording()["dt"] / SLOW_SPEED
        k = min(n, int((now - self._slow_tick[1]) / period * (n + 1)))
        return self.runtime.recorded_snapshot(last, k)

    def draw(self, snap: Snapshot) -> None:
        """The indicator every frame; the sliders and the strip when what they show changed (live: 4 a second)."""
        with self._lock:
            tick, step, slow = self._tick, self._step, self._slow
        self._frame += 1
        replaying = tick is not None
        if tick is not None:
            n = self.runtime.recorded_step_count(tick)
            at = "end" if step is None else f"{step} of {n}"
            self.indicator.content = (f"**replaying tick {tick}** (t = {snap.time_s:.2f} s, network step {at})  \n"
                                      "the run is paused: scrubbing paused it. *Resume from here* goes on from "
                                      "this tick (later ticks are dropped); *Live* returns to the present.")
        else:
            state = "playing" if snap.playing else "paused"
            extra = f", slow motion: network step {snap.step}" if slow and snap.playing else ""
            self.indicator.content = f"**live**, tick {snap.tick} ({state}{extra})"
        if not replaying and self._frame % _DRAW_EVERY:
            return
        info = self.runtime.recording()
        first, last = info["first_tick"], info["last_tick"]
        current = snap.tick if replaying else last
        n = self.runtime.recorded_step_count(current) if first <= current <= last else 0
        key = (first, last, len(info["marks"]), current, step, n)
        if key == self._shown:
            return
        self._shown = key
        self.tick_slider.max = max(last, first + 1)
        self.tick_slider.min = first
        self.tick_slider.value = current  # type: ignore[misc]  # viser: setter hidden from mypy
        self.step_slider.max = max(n, 1)
        self.step_slider.value = n if step is None else step  # type: ignore[misc]  # viser: setter hidden from mypy
        self.strip.content = strip_html(info["marks"], first, last, current if replaying else None)
