"""The runtime: one thread that owns the engine and the pymunk world.

Nothing else touches them. The REST API and the UI call the public methods
of ``Runtime``; each becomes a command on one queue, run by the runtime's
thread between control ticks, and its result (or the error it raised) is
handed back. What they read is ``snapshot()``: an immutable ``Snapshot``
published after every tick and every command.

Edits (typed data, ``edits.Edit``) recompile the engine with the state of
every unit that still exists and never restart the world; each accepted change
of the network (an edit or a batch of them, an import, an undo or a redo)
increments ``revision``. A failed edit changes nothing. Undo and redo walk a log
of the changes themselves (``undo.UndoLog``), each with a one-line description.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from app.model import Network, NetworkStore, network_to_data, validate_network
from app.model.constants import ARBITRATIONS, DEFAULT_ARBITRATION, SPEED_FACTOR_RANGE
from app.sim.episode import Episode, EpisodeSettings
from app.sim.scenarios import world_problems
from app.sim.terrain import Terrain

from .edits import BaseEdit, EditError, apply_edits, describe
from .undo import Entry, UndoLog, difference
from .choices import RUN_CHOICES, RunChoices

SPEED_FACTORS = SPEED_FACTOR_RANGE
_RECENT = 4  # undo entries a snapshot names
_MAX_CATCH_UP = 10  # ticks run at once when the loop falls behind; beyond that, time is dropped


class PreconditionFailed(Exception):
    """``If-Match`` named a revision that is not the current one."""


class SettingsError(ValueError):
    """A run setting out of range or unknown (speed factor, scenario, ...)."""


@dataclass(frozen=True)
class Snapshot:
    """What the runtime shows the world, by value. Arrays are read-only copies."""

    revision: int
    time_s: float
    tick: int
    step: int  # network steps since reset
    playing: bool
    speed_factor: float
    arbitration: str
    seed: int
    scenario: str
    difficulty: str
    unit_ids: tuple[str, ...]
    activations: np.ndarray
    outputs: np.ndarray
    tags: dict[str, list[str]]
    pose: tuple[float, float, float]
    velocity: tuple[float, float]
    vmt: dict[str, Any] | None
    metrics: dict[str, Any]
    chosen_deg: float
    speed_command: float
    drivable: bool
    problems: tuple[str, ...]
    overruns: int
    faults: int  # control ticks that raised (the run paused; see last_fault)
    last_fault: str | None
    terrain: Terrain  # immutable: drawn once per episode by the UI
    network: Network  # immutable: the network of this revision
    back_links: np.ndarray  # per link of ``network``, in file order: a back link (tags do not pass)
    gated: np.ndarray  # per unit: has update_on
    field_arrows: np.ndarray | None  # (x, y, dx, dy) samples of the gradient field; None without PURSUE GOAL
    recent_changes: tuple[str, ...] = ()  # the undo log's last few entries, newest first
    next_redo: str | None = None  # what redo would do
    wall_time: float = field(default_factory=time.time)

    def as_dict(self) -> dict[str, Any]:
        return {
            "revision": self.revision, "time_s": round(self.time_s, 6), "tick": self.tick, "step": self.step,
            "playing": self.playing, "speed_factor": self.speed_factor, "arbitration": self.arbitration,
            "seed": self.seed, "scenario": self.scenario, "difficulty": self.difficulty,
            "units": {uid: {"activation": float(a), "output": float(o), "tags": self.tags.get(uid, [])}
                      for uid, a, o in zip(self.unit_ids, self.activations, self.outputs)},
            "vehicle": {"x": self.pose[0], "y": self.pose[1], "heading_rad": self.pose[2],
                        "vx": self.velocity[0], "vy": self.velocity[1]},
            "vmt": self.vmt, "metrics": self.metrics, "chosen_turn_deg": self.chosen_deg,
            "speed_command": self.speed_command, "drivable": self.drivable, "problems": list(self.problems),
            "overruns": self.overruns, "faults": self.faults, "last_fault": self.last_fault,
        }


class Runtime:
    """Runs one network on one vehicle in real time, in its own thread."""

    def __init__(self, network: Network, seed: int = 0, scenario: str = "random", difficulty: str = "default",
                 arbitration: str = DEFAULT_ARBITRATION, speed_factor: float = 1.0, playing: bool = True,
                 store: NetworkStore | None = None):
        _check_settings(scenario=scenario, difficulty=difficulty, speed_factor=speed_factor)
        self._network = network
        self.store = store  # where save() writes; None: saving is off
        self._save_lock = threading.Lock()
        self._settings = EpisodeSettings(scenario=scenario, difficulty=difficulty, arbitration=arbitration,
                                         max_time=math.inf)
        self._seed = seed
        self._speed = speed_factor
        self._playing = playing
        self._revision = 0
        self._log = UndoLog()
        self._episode = Episode(network, self._settings, strict=False)
        self._episode.reset(seed)
        self._steps_before = 0  # network steps of this episode run by engines replaced since (edits)
        self._refresh_structure()
        self._arrows_field, self._arrows = None, None  # the gradient field last sampled as arrows, and its arrows
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="finegrain-runtime", daemon=True)
        self.overruns = 0
        self.faults = 0
        self.last_fault: str | None = None
        self.ticks_run = 0
        self._snapshot = self._make_snapshot()

    # --- lifecycle --------------------------------------------------------------------------

    def start(self) -> "Runtime":
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._queue.put(None)
        if self._thread.is_alive():
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    # --- reading ----------------------------------------------------------------------------

    def snapshot(self) -> Snapshot:
        return self._snapshot

    def network(self) -> tuple[Network, int]:
        """The running network and its revision (read together, in the runtime's thread)."""
        return self._call(lambda: (self._network, self._revision))

    def choices(self) -> RunChoices:
        """The scenarios, difficulties and arbitrations a run can be set to, and its speed factor range."""
        return RUN_CHOICES

    # --- commands ---------------------------------------------------------------------------

    def _call(self, fn: Callable[[], Any], timeout: float = 30.0) -> Any:
        if threading.current_thread() is self._thread or not self._thread.is_alive():
            return fn()  # not started (tests, start-up) or re-entrant: run here
        fut: Future = Future()
        self._queue.put((fn, fut))
        return fut.result(timeout)

    def apply(self, edit: BaseEdit | Sequence[BaseEdit], expected_revision: int | None = None) -> int:
        """Apply one edit, or a batch atomically (all or none, one revision); return the new revision.

        Raises ``EditError`` (names something missing), ``NetworkError`` (the result would be invalid) or
        ``PreconditionFailed`` (``expected_revision`` is stale); then nothing changed."""
        batch = [edit] if isinstance(edit, BaseEdit) else list(edit)
        if not batch:
            raise ValueError("no edits to apply")

        def run() -> int:
            if expected_revision is not None and expected_revision != self._revision:
                raise PreconditionFailed(f"the network is at revision {self._revision}, not {expected_revision}")
            old = network_to_data(self._network)
            new_net, new = apply_edits(self._network, batch, old)  # raises: nothing changed
            self._install(new_net)
            self._log.record(Entry(describe(batch), tuple(e.op_name for e in batch),
                                   difference(old, new)))
            self._publish()
            return self._revision
        return self._call(run)

    def _install(self, new: Network) -> None:
        """Run ``new`` from now on (state carried over)."""
        steps = self._episode.engine.steps
        self._episode.replace_network(new)  # raises before anything changed
        self._steps_before += steps  # a new engine counts from 0: the episode's count goes on
        self._refresh_structure()
        self._network = new
        self._revision += 1

    def undo(self) -> int:
        return self._call(lambda: self._move(self._log.undo, self._log.redo, "undo"))

    def redo(self) -> int:
        return self._call(lambda: self._move(self._log.redo, self._log.undo, "redo"))

    def _move(self, source: list[Entry], dest: list[Entry], what: str) -> int:
        """Undo (or redo) the last entry of ``source``; it goes onto ``dest``."""
        if not source:
            raise EditError(f"nothing to {what}")
        entry = source[-1]
        data = network_to_data(self._network)
        data = entry.change.backward(data) if what == "undo" else entry.change.forward(data)
        self._install(validate_network(data))
        dest.append(source.pop())
        self._publish()
        return self._revision

    def history(self, last: int | None = None) -> dict[str, Any]:
        """The undo log, newest first: ``{"undo": [{"text", "ops"}], "redo": [...], "bytes"}``."""
        return self._call(lambda: {**self._log.history(last), "bytes": self._log.bytes})

    def play(self) -> None:
        self._call(lambda: self._set_playing(True))

    def pause(self) -> None:
        self._call(lambda: self._set_playing(False))

    def _set_playing(self, on: bool) -> None:
        if on and self._episode.metrics.end != "running":  # Play after the end: a new episode of the same seed
            self._episode.reset(self._seed)
            self._steps_before = 0
        self._playing = on
        self._next_tick = time.monotonic()
        self._publish()

    def single_step(self, ticks: int = 1) -> Snapshot:
        """Pause and run ``ticks`` control ticks."""
        def run() -> Snapshot:
            self._playing = False
            for _ in range(ticks):
                self._tick()
            self._publish()
            return self._snapshot
        return self._call(run)

    def reset(self, seed: int | None = None, scenario: str | None = None, difficulty: str | None = None) -> None:
        _check_settings(scenario=scenario, difficulty=difficulty)

        def run() -> None:
            if seed is not None:
                self._seed = seed
            changes = {k: v for k, v in (("scenario", scenario), ("difficulty", difficulty)) if v is not None}
            if changes:
                self._settings = replace(self._settings, **changes)
                self._episode.settings = self._settings
            self._episode.reset(self._seed)
            self._steps_before = 0
            self._publish()
        self._call(run)

    def settings(self, speed_factor: float | None = None, arbitration: str | None = None, seed: int | None = None,
                 scenario: str | None = None, difficulty: str | None = None) -> dict[str, Any]:
        """Change run settings; a new seed, scenario or difficulty resets the episode."""
        _check_settings(speed_factor=speed_factor, arbitration=arbitration, scenario=scenario, difficulty=difficulty)

        def run() -> dict[str, Any]:
            if speed_factor is not None:
                self._speed = float(speed_factor)
            if arbitration is not None and arbitration != self._settings.arbitration:
                steps = self._episode.engine.steps
                self._episode.replace_network(self._network, arbitration=arbitration)
                self._steps_before += steps
                self._settings = self._episode.settings
            self._publish()
            return self._settings_dict()
        out = self._call(run)
        if seed is not None or scenario is not None or difficulty is not None:
            self.reset(seed, scenario, difficulty)
            out = self._call(self._settings_dict)
        return out

    def _settings_dict(self) -> dict[str, Any]:
        return {"speed_factor": self._speed, "arbitration": self._settings.arbitration, "seed": self._seed,
                "scenario": self._settings.scenario, "difficulty": self._settings.difficulty,
                "playing": self._playing}

    # --- the thread -------------------------------------------------------------------------

    def _loop(self) -> None:
        self._next_tick = time.monotonic()
        while not self._stop.is_set():
            interval = self._settings.dt / self._speed
            wait = max(0.0, self._next_tick - time.monotonic()) if self._playing else 0.25
            try:
                item = self._queue.get(timeout=wait)
            except queue.Empty:
                item = False
            while item:
                fn, fut = item
                if fut.set_running_or_notify_cancel():
                    try:
                        fut.set_result(fn())
                    except BaseException as exc:  # handed to the caller; the loop goes on
                        fut.set_exception(exc)
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    item = False
            if item is None or self._stop.is_set():
                break
            if self._playing and time.monotonic() >= self._next_tick:
                due = int((time.monotonic() - self._next_tick) / interval) + 1
                for _ in range(min(due, _MAX_CATCH_UP)):
                    self._tick()
                self._next_tick += due * interval
                if due > _MAX_CATCH_UP:
                    self.overruns += 1
                self._publish()

    def _tick(self) -> None:
        if self._episode.metrics.end != "running":
            self._playing = False  # the episode is over (goal); reset to go again
            return
        try:
            done = self._episode.step()
        except Exception as exc:  # a fault in the network or the world: report it, pause, keep serving
            self.faults += 1
            self.last_fault = f"tick {self._episode.tick}: {type(exc).__name__}: {exc}"
            self._playing = False
            return
        self.ticks_run += 1
        if done:
            self._playing = False

    def _publish(self) -> None:
        self._snapshot = self._make_snapshot()

    def _refresh_structure(self) -> None:
        """Back links and gated units of the compiled network, for the UI (read-only copies)."""
        c = self._episode.compiled
        self._back_links = c.back_link.copy()
        self._gated = np.array([u.update_on is not None for u in c.network.units], dtype=bool)
        self._back_links.setflags(write=False)
        self._gated.setflags(write=False)

    def _make_snapshot(self) -> Snapshot:
        ep = self._episode
        e = ep.engine
        v = ep.world.body.velocity
        vmt = ep.last_vmt
        acts, outs = e.activations, e.outputs
        acts.setflags(write=False)
        outs.setflags(write=False)
        return Snapshot(
            revision=self._revision, time_s=ep.metrics.time_s, tick=ep.tick, step=self._steps_before + e.steps,
            playing=self._playing,
            speed_factor=self._speed, arbitration=self._settings.arbitration, seed=self._seed,
            scenario=self._settings.scenario, difficulty=self._settings.difficulty,
            unit_ids=ep.compiled.unit_ids, activations=acts, outputs=outs, tags=e.tags(), pose=ep.world.pose,
            velocity=(float(v.x), float(v.y)),
            vmt=None if vmt is None else {"headings_deg": list(vmt.headings_deg), "distance_m": vmt.distance.tolist(),
                                          "blocked": vmt.blocked.tolist(), "range_m": vmt.range_m,
                                          "pose": list(vmt.pose)},
            metrics=ep.metrics.as_dict(), chosen_deg=ep.chosen_deg, speed_command=ep.speed_out,
            drivable=ep.drivable, problems=tuple(ep.problems), overruns=self.overruns, faults=self.faults,
            last_fault=self.last_fault, terrain=ep.terrain,
            network=self._network, back_links=self._back_links, gated=self._gated,
            field_arrows=self._arrows_of(ep.field),
            recent_changes=tuple(e.text for e in self._log.undo[:-_RECENT - 1:-1]),
            next_redo=self._log.redo[-1].text if self._log.redo else None,
        )

    def _arrows_of(self, field) -> np.ndarray | None:
        """The field's arrows, computed once per field (a reset or a new PURSUE GOAL makes a new one)."""
        if field is None:
            return None
        if self._arrows_field is not field:
            self._arrows_field, self._arrows = field, field.arrows()
            self._arrows.setflags(write=False)
        return self._arrows

    # --- export -----------------------------------------------------------------------------

    def export(self) -> tuple[dict[str, Any], int]:
        net, rev = self.network()
        return network_to_data(net), rev

    def save(self, name: str) -> dict[str, Any]:
        """Write the running network to ``name`` under the store's folder (atomically, with a backup).

        The file is written by the caller's thread, so a slow disk never holds up the control loop."""
        if self.store is None:
            raise SettingsError("saving is off: this server has no networks folder")
        path = self.store.resolve(name)  # StoreError before anything is read or written
        with self._save_lock:  # read and write together: a slower save cannot put an older network last
            net, rev = self.network()
            self.store.save(name, net)
        return {"path": path.relative_to(self.store.root).as_posix(), "revision": rev}


def _check_settings(speed_factor=None, arbitration=None, scenario=None, difficulty=None) -> None:
    if speed_factor is not None:
        if isinstance(speed_factor, bool) or not isinstance(speed_factor, (int, float)) or not math.isfinite(speed_factor) \
                or not SPEED_FACTORS[0] <= speed_factor <= SPEED_FACTORS[1]:
            raise SettingsError(f"speed_factor: expected a number from {SPEED_FACTORS[0]} to {SPEED_FACTORS[1]}, "
                                f"got {speed_factor!r}")
    if arbitration is not None and arbitration not in ARBITRATIONS:
        raise SettingsError(f"arbitration: expected one of {', '.join(ARBITRATIONS)}, got {arbitration!r}")
    if problems := world_problems(scenario, difficulty):
        raise SettingsError("{}: {}".format(*problems[0]))
