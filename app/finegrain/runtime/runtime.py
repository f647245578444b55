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
import os
import queue
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from finegrain.engine import BACKEND_VARIABLE, Engine, compile_network
from finegrain.model import Network, NetworkStore, network_to_data, parse_network, validate_network
from finegrain.model.constants import ARBITRATIONS, DEFAULT_ARBITRATION, SPEED_FACTOR_RANGE
from finegrain.sim.controller import NetworkController
from finegrain.sim.env import VehicleEnv
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.faults import Faults
from finegrain.sim.scenarios import world_problems
from finegrain.sim.terrain import Terrain
from finegrain.studies.explain import explain as explain_decision

from . import experiment
from .choices import RUN_CHOICES, RunChoices
from .edits import BaseEdit, EditError, ReplaceNetwork, apply_edits, describe
from .recorder import DEFAULT_RECORD_MINUTES, Recorder, RecordingError, RunConfig, trace_of
from .undo import Change, Entry, Swap, UndoLog, big_swap, difference

SPEED_FACTORS = SPEED_FACTOR_RANGE
# The live engine is numpy's unless `serve --engine compiled` asks otherwise: clamps, what each unit's last
# update used (explain, the inspector) and tags that arrived (breakpoints) are there and not yet in the compiled
# kernel; a paper-sized network steps in ~45 us, far inside the 50 ms tick. Headless runs and sweeps take the
# compiled kernel.
def live_backend() -> str:
    return "compiled" if os.environ.get(BACKEND_VARIABLE) == "compiled" else "numpy"
_RECENT = 4  # undo entries a snapshot names
_MAX_CATCH_UP = 10  # ticks run at once when the loop falls behind; beyond that, time is dropped


IMPORT_TIMEOUT_S = 600.0


@dataclass(frozen=True)
class Imported:
    """An import as it went: the network's size, the new revision, and how long reading the file (parse and
    validate) and installing it (compile, engine, undo entry) took."""

    revision: int
    units: int
    links: int
    read_s: float
    install_s: float

    @property
    def seconds(self) -> float:
        return self.read_s + self.install_s

    def message(self) -> str:
        """``loaded 100,000 units, 862,000 links in 1.2 s (read 0.9 s, installed 0.3 s)``."""
        return (f"loaded {self.units:,} units, {self.links:,} links in {self.seconds:.1f} s "
                f"(read {self.read_s:.1f} s, installed {self.install_s:.1f} s)")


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
    engine_backend: str = "numpy"  # the engine's backend in use: numpy or compiled
    wall_time: float = field(default_factory=time.time)
    # Explaining and experimenting (experiment.py): what each unit's last update used, clamps, faults, breakpoints.
    updated_at: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # per unit: step, -1 none
    updated_tick: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # per unit: its tick
    last_contributions: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per link: O*W at that update
    clamps: dict[str, float] = field(default_factory=dict)  # unit id -> the value it is held at
    sim_faults: dict[str, Any] = field(default_factory=dict)  # the injected faults (finegrain/sim/faults.py), as set
    breakpoints: tuple[dict[str, Any], ...] = ()
    paused_by: dict[str, Any] | None = None  # the breakpoint that paused the run: id, kind, tick, text

    def as_dict(self) -> dict[str, Any]:
        return {
            "revision": self.revision, "time_s": round(self.time_s, 6), "tick": self.tick, "step": self.step,
            "playing": self.playing, "speed_factor": self.speed_factor, "arbitration": self.arbitration,
            "seed": self.seed, "scenario": self.scenario, "difficulty": self.difficulty,
            "engine_backend": self.engine_backend,
            "units": units_view(self.unit_ids, self.activations, self.outputs, self.tags),
            "vehicle": {"x": self.pose[0], "y": self.pose[1], "heading_rad": self.pose[2],
                        "vx": self.velocity[0], "vy": self.velocity[1]},
            "vmt": self.vmt, "metrics": self.metrics, "chosen_turn_deg": self.chosen_deg,
            "speed_command": self.speed_command, "drivable": self.drivable, "problems": list(self.problems),
            "overruns": self.overruns, "faults": self.faults, "last_fault": self.last_fault,
            "clamps": dict(self.clamps), "sim_faults": self.sim_faults, "paused_by": self.paused_by,
        }


class Runtime:
    """Runs one network on one vehicle in real time, in its own thread."""

    def __init__(self, network: Network, seed: int = 0, scenario: str = "random", difficulty: str = "default",
                 arbitration: str = DEFAULT_ARBITRATION, speed_factor: float = 1.0, playing: bool = True,
                 store: NetworkStore | None = None, record_minutes: float = DEFAULT_RECORD_MINUTES,
                 vmt_noise: float = 0.0, vmt_dropout: float = 0.0):
        """``record_minutes``: the recorder's horizon in simulated minutes; ``vmt_noise`` (m) and ``vmt_dropout``
        (a chance): the episode's VMT noise and dropout (``EpisodeSettings``)."""
        _check_settings(scenario=scenario, difficulty=difficulty, speed_factor=speed_factor)
        if not (isinstance(record_minutes, (int, float)) and math.isfinite(record_minutes) and record_minutes > 0):
            raise SettingsError(f"record_minutes: expected a positive number of minutes, got {record_minutes!r}")
        self._network = network
        self.store = store  # where save() writes; None: saving is off
        self._save_lock = threading.Lock()
        self._settings = EpisodeSettings(scenario=scenario, difficulty=difficulty, arbitration=arbitration,
                                         max_time=math.inf, vmt_noise=vmt_noise, vmt_dropout=vmt_dropout)
        self._seed = seed
        self._speed = speed_factor
        self._playing = playing
        self._revision = 0
        self._log = UndoLog()
        # The world as a gymnasium env, driven by the network as a controller; the runtime owns the recompile.
        self._controller = NetworkController(network, self._settings, strict=False,
                                             engine_backend=live_backend())
        self._env = VehicleEnv(replace(self._settings, pursue_goal=self._controller.pursues_goal),
                               headings_deg=self._controller.headings_deg)
        self._obs, _ = self._env.reset(seed=seed)
        self._controller.reset()
        self._steps_before = 0  # network steps of this episode run by engines replaced since (edits)
        self._refresh_structure()
        self._arrows_field = None  # the gradient field last sampled as arrows, and its arrows
        self._arrows: np.ndarray | None = None
        self._config: RunConfig | None = None  # the recorder's view of what runs now (see _run_config)
        self._recorder = Recorder(max(1, round(record_minutes * 60 / self._settings.dt)))
        self._start_recording()
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="finegrain-runtime", daemon=True)
        self.overruns = 0
        self.faults = 0
        self.last_fault: str | None = None
        self.ticks_run = 0
        self._lab = experiment.Lab()
        self._snapshot = self._make_snapshot()

    # --- lifecycle --------------------------------------------------------------------------

    def start(self) -> "Runtime":
        self._thread.start()
        return self

    def __enter__(self) -> "Runtime":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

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

    def apply(self, edit: BaseEdit | Sequence[BaseEdit], expected_revision: int | None = None,
              timeout: float = 30.0) -> int:
        """Apply one edit, or a batch atomically (all or none, one revision); return the new revision.

        Raises ``EditError`` (names something missing), ``NetworkError`` (the result would be invalid) or
        ``PreconditionFailed`` (``expected_revision`` is stale); then nothing changed."""
        batch = [edit] if isinstance(edit, BaseEdit) else list(edit)
        if not batch:
            raise ValueError("no edits to apply")

        def run() -> int:
            if expected_revision is not None and expected_revision != self._revision:
                raise PreconditionFailed(f"the network is at revision {self._revision}, not {expected_revision}")
            change: Change | Swap
            if len(batch) == 1 and isinstance(batch[0], ReplaceNetwork) and big_swap(self._network, batch[0].network):
                old_net, new_net = self._network, batch[0].network  # validated when it was made
                self._install(new_net)  # raises: nothing changed
                change = Swap(old_net, new_net)
            else:
                old = network_to_data(self._network)
                new_net, new = apply_edits(self._network, batch, old)  # raises: nothing changed
                self._install(new_net)
                change = difference(old, new)
            self._log.record(Entry(describe(batch), tuple(e.op_name for e in batch), change))
            self._recorder.mark("edit", self._log.undo[-1].text)
            self._publish()
            return self._revision
        return self._call(run, timeout)

    def import_network(self, raw: str | bytes, expected_revision: int | None = None) -> Imported:
        """Read a network file's text (``NetworkError`` names each problem) and run it from now on, as one
        undoable change (``apply``'s errors); timed, for the import's message."""
        t0 = time.perf_counter()
        net = parse_network(raw)  # on the caller's thread: the loop keeps running meanwhile
        t1 = time.perf_counter()
        # A big network's install (compile, engine, the undo entry's difference) takes seconds on a busy machine.
        revision = self.apply(ReplaceNetwork(network=net), expected_revision, timeout=IMPORT_TIMEOUT_S)
        return Imported(revision, len(net.units), len(net.links), t1 - t0, time.perf_counter() - t1)

    def _install(self, new: Network) -> None:
        """Run ``new`` from now on (state carried over)."""
        steps = self._controller.engine.steps
        self._recompile(new, self._settings.arbitration)  # raises before anything changed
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
        entry, change = source[-1], source[-1].change
        if isinstance(change, Swap):
            self._install(change.old if what == "undo" else change.new)
        else:
            data = network_to_data(self._network)
            self._install(validate_network(change.backward(data) if what == "undo" else change.forward(data)))
        dest.append(source.pop())
        self._recorder.mark(what, entry.text)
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
        if on and self._env.ended:  # Play after the end: a new episode of the same seed
            self._new_episode({})
        self._playing = on
        if on:
            self._lab.paused_by = None
        self._next_tick = time.monotonic()
        self._publish()

    def single_step(self, ticks: int = 1) -> Snapshot:
        """Pause and run ``ticks`` control ticks."""
        def run() -> Snapshot:
            self._playing = False
            for _ in range(ticks):
                self._tick()
                if self._lab.broke:
                    break
            self._publish()
            return self._snapshot
        return self._call(run)

    def reset(self, seed: int | None = None, scenario: str | None = None, difficulty: str | None = None) -> None:
        _check_settings(scenario=scenario, difficulty=difficulty)

        def run() -> None:
            if seed is not None:
                self._seed = seed
            changes: dict[str, Any] = {k: v for k, v in (("scenario", scenario), ("difficulty", difficulty))
                                       if v is not None}
            if changes:
                self._settings = replace(self._settings, **changes)
            self._new_episode(changes)
            self._publish()
        self._call(run)

    def _new_episode(self, options: dict[str, Any]) -> None:
        """Episode ``self._seed`` from its start (``options``: a new scenario or difficulty), and its recording."""
        self._obs, _ = self._env.reset(seed=self._seed, options=options)
        self._controller.reset()
        self._lab.new_engine(self, episode=True)
        self._start_recording()
        self._steps_before = 0

    def settings(self, speed_factor: float | None = None, arbitration: str | None = None, seed: int | None = None,
                 scenario: str | None = None, difficulty: str | None = None) -> dict[str, Any]:
        """Change run settings; a new seed, scenario or difficulty resets the episode."""
        _check_settings(speed_factor=speed_factor, arbitration=arbitration, scenario=scenario, difficulty=difficulty)

        def run() -> dict[str, Any]:
            if speed_factor is not None:
                self._speed = float(speed_factor)
            if arbitration is not None and arbitration != self._settings.arbitration:
                steps = self._controller.engine.steps
                self._recompile(self._network, arbitration)
                self._settings = replace(self._settings, arbitration=arbitration)
                self._steps_before += steps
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
                    if not self._playing:  # a breakpoint (or the episode's end) paused the run at this tick
                        break
                self._next_tick += due * interval
                if due > _MAX_CATCH_UP:
                    self.overruns += 1
                self._publish()

    def _tick(self) -> None:
        if self._env.ended:
            self._playing = False  # the episode is over (goal); reset to go again
            return
        env, ctl = self._env, self._controller
        config = self._run_config()
        self._recorder.before_tick(config, env, ctl, self._obs)  # a keyframe when one is due
        assert env.world is not None, "VehicleEnv: reset() first"
        steps, collisions = ctl.engine.steps, env.world.collisions
        try:
            action = ctl.act(self._obs)
            self._obs, _, terminated, truncated, _ = env.step(action)
        except Exception as exc:  # a fault in the network or the world: report it, pause, keep serving
            self.faults += 1
            self.last_fault = f"tick {self._env.tick}: {type(exc).__name__}: {exc}"
            self._playing = False
            ctl.ticks = env.tick  # the controller's count of ticks goes on from the env's
            self._recorder.mark("fault", self.last_fault)  # the state moved outside a tick: a keyframe next
            return
        self._recorder.after_tick(config, env, ctl, action, self._obs, ctl.engine.steps - steps, collisions)
        self.ticks_run += 1
        if terminated or truncated:
            self._playing = False
        self._lab.after_tick(self, steps)

    def _publish(self) -> None:
        self._snapshot = self._make_snapshot()

    def _recompile(self, network: Network, arbitration: str) -> None:
        """Compile ``network`` and hand the controller an engine in which every unit that still exists
        keeps its state; the world goes on (the env senses with the network's fan and pursues the goal
        when it has GRADIENT FIELD inputs). A network that does not compile changes nothing."""
        compiled = compile_network(network, arbitration=arbitration)  # CompileError: nothing changed
        self._controller.use(network, compiled, Engine(compiled, state=self._controller.engine.export_state(),
                                                               backend=self._controller.engine_backend))
        self._lab.new_engine(self)
        self._env.set_headings(self._controller.headings_deg)
        self._env.set_pursue_goal(self._controller.pursues_goal)
        self._obs = self._env.observation()

    def _refresh_structure(self) -> None:
        """Back links and gated units of the compiled network, for the UI (read-only copies)."""
        c = self._controller.compiled
        self._back_links = c.back_link.copy()
        self._gated = np.array([u.update_on is not None for u in c.network.units], dtype=bool)
        self._back_links.setflags(write=False)
        self._gated.setflags(write=False)

    def _make_snapshot(self) -> Snapshot:
        env, ctl = self._env, self._controller
        e = ctl.engine
        m = env.metrics
        vmt = env.last_vmt
        acts, outs = e.activations, e.outputs
        acts.setflags(write=False)
        outs.setflags(write=False)
        return Snapshot(
            revision=self._revision, time_s=m.time_s, tick=env.tick, step=self._steps_before + e.steps,
            playing=self._playing,
            speed_factor=self._speed, arbitration=self._settings.arbitration, seed=self._seed,
            scenario=self._settings.scenario, difficulty=self._settings.difficulty,
            unit_ids=ctl.compiled.unit_ids, activations=acts, outputs=outs, tags=e.tags(), pose=env.pose,
            velocity=env.velocity,
            vmt=vmt_view(vmt),
            metrics={**m.as_dict(), **ctl.episode_metrics()}, chosen_deg=ctl.chosen_deg,
            speed_command=ctl.speed_out, drivable=ctl.drivable, problems=tuple(ctl.problems),
            overruns=self.overruns, faults=self.faults, last_fault=self.last_fault, terrain=env.terrain,
            network=self._network, back_links=self._back_links, gated=self._gated,
            field_arrows=self._arrows_of(env.field),
            recent_changes=tuple(e.text for e in self._log.undo[:-_RECENT - 1:-1]),
            engine_backend=e.backend,
            next_redo=self._log.redo[-1].text if self._log.redo else None,
            **self._lab.snapshot_fields(self),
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

    # --- the recording: every tick, scrubbing, the steps of a tick, going back ----------------------

    def _run_config(self) -> RunConfig:
        """What the next tick runs with (the recorder's key: revision, arbitration, compiled network)."""
        c, ctl = self._config, self._controller
        arrows = self._arrows_of(self._env.field)
        if c is None or c.key != (self._revision, self._settings.arbitration, id(ctl.compiled)) \
                or c.field_arrows is not arrows or c.steps_before != self._steps_before:
            c = self._config = RunConfig(
                revision=self._revision, arbitration=self._settings.arbitration, network=self._network,
                compiled=ctl.compiled, unit_ids=ctl.compiled.unit_ids, back_links=self._back_links, gated=self._gated,
                problems=tuple(ctl.problems), field_arrows=arrows, steps_before=self._steps_before)
        return c

    def _start_recording(self) -> None:
        """A new recording from the episode's state now (construction and every reset)."""
        self._recorder.start(self._run_config(), self._env, self._controller, self._obs,
                             self._settings.scenario, self._settings.difficulty)

    @property
    def recorder(self) -> Recorder:
        return self._recorder

    def mark(self, kind: str, text: str) -> None:
        """Mark the recording at the last tick run (an edit, a clamp, ...); see ``Recorder.mark``."""
        self._recorder.mark(kind, text)

    def recording(self) -> dict[str, Any]:
        """``{"first_tick", "last_tick", "dt", "bytes", "marks": [{"tick", "kind", "text"}]}``."""
        return self._recorder.info()

    def recorded_tick(self, tick: int) -> dict[str, Any]:
        """One recorded tick (``RecordingError`` outside the recording): time, revision, pose, the commanded
        turn and speed, and every unit's activation, output and tags after it."""
        r = self._recorder.get(tick)
        return {"tick": r.tick, "time_s": r.num("time_s"), "revision": r.config.revision, "pose": list(r.pose),
                "turn_cmd_deg": r.num("turn_cmd_deg"), "speed_cmd_mps": r.num("speed_cmd_mps"),
                "units": units_view(r.config.unit_ids, r.activations, r.outputs, r.tags or {})}

    def recorded_steps(self, tick: int) -> list[dict[str, Any]]:
        """The network steps of a recorded tick, re-derived from its keyframe: step 0 is the tick's inputs set,
        the last equals the recorded tick."""
        ids = self._recorder.get(tick).config.unit_ids
        return [{"step": k, "units": units_view(ids, a, o, tags)} for k, a, o, tags in self._recorder.steps(tick)]

    def recorded_snapshot(self, tick: int, step: int | None = None) -> Snapshot:
        """A ``Snapshot`` of a recorded tick, as the UI draws one (``playing`` and the counters are the
        runtime's now). With ``step``, that network step of the tick: the units after it, the world as it
        was when the tick's network ran (after the tick before). The units' values are the recording's
        (float32); what each unit's last update used, its tick and the clamps (the decision view, the
        inspector) are re-derived exactly (``Recorder.decision``, ``step_decisions``)."""
        rec_ = self._recorder
        r = world = rec_.get(tick)
        rec = rec_.recording
        assert rec is not None  # get() raised otherwise
        acts, outs, tags = r.activations.astype(np.float64), r.outputs.astype(np.float64), r.tags or {}
        if step is None:
            why = rec_.decision(tick)
        else:
            steps = rec_.steps(tick)
            if isinstance(step, bool) or not isinstance(step, int) or not 0 <= step < len(steps):
                raise RecordingError(f"tick {tick} has steps 0 to {len(steps) - 1}, not {step!r}")
            _, acts, outs, tags = steps[step]
            acts, outs = acts.astype(np.float64), outs.astype(np.float64)
            why = rec_.step_decisions(tick)[step]
            if tick > rec.first_tick:
                world = rec_.get(tick - 1)
        for a in (acts, outs):
            a.setflags(write=False)
        c, now = r.config, self._snapshot
        return Snapshot(
            revision=c.revision, time_s=world.num("time_s"), tick=tick, step=why.step, playing=self._playing,
            speed_factor=self._speed, arbitration=c.arbitration, seed=rec.seed, scenario=rec.scenario,
            difficulty=rec.difficulty, unit_ids=c.unit_ids, activations=acts, outputs=outs, tags=dict(tags),
            pose=world.pose, velocity=(world.num("vx"), world.num("vy")), vmt=vmt_view(world.vmt),
            metrics=world.metrics(), chosen_deg=world.num("chosen_deg"), speed_command=world.num("speed_out"),
            drivable=not c.problems, problems=c.problems, overruns=self.overruns, faults=self.faults,
            last_fault=self.last_fault, terrain=rec.terrain, network=c.network, back_links=c.back_links,
            gated=c.gated, field_arrows=c.field_arrows, recent_changes=now.recent_changes, next_redo=now.next_redo,
            updated_at=why.updated_at, updated_tick=why.updated_tick, last_contributions=why.last_contributions,
            clamps=why.clamps)

    def rewind(self, tick: int) -> int:
        """Go back to the state after recorded ``tick``, paused: the world (pymunk space, vehicle, contacts),
        the VMT generator, the controller's held heading and the units' state exactly as they were; later
        ticks are dropped. The network stays the one running now (an edit made before going back runs from
        there; with the same network the run repeats the recording bit for bit). Returns the tick."""
        def run() -> int:
            env, ctl, obs, config = self._recorder.replay(tick)  # RecordingError: nothing changed
            rec = self._recorder.recording
            assert rec is not None  # replay() raised otherwise
            last = rec.last_tick
            self._env, self._controller, self._obs = env, ctl, obs
            self._steps_before = config.steps_before
            self._lab.clamps_of(ctl)  # the clamps as they were at that tick (the engine holds them)
            if (config.revision, config.arbitration) != (self._revision, self._settings.arbitration):
                self._steps_before += ctl.engine.steps
                self._recompile(self._network, self._settings.arbitration)  # the units' state carried over
                self._refresh_structure()
            self._recorder.truncate(tick)
            self._recorder.mark("rewind", f"went back from tick {last}", tick)
            self._playing = False
            self._publish()
            return tick
        return self._call(run)

    def export_recording(self, fmt: str, first: int | None = None, last: int | None = None) -> bytes:
        """Recorded ticks ``first`` to ``last`` (default: all) as ``run --trace`` writes them (``csv``/``npz``)."""
        info = self._recorder.info()
        first = info["first_tick"] if first is None else first
        last = info["last_tick"] if last is None else last
        if first > last:
            raise SettingsError(f"from: tick {first} is after to: tick {last}")
        return trace_of(self._recorder.records(first, last), fmt)

    # --- explaining and experimenting (experiment.py): not part of the network file ---------------------

    def explain(self, tick: int | None = None) -> dict[str, Any]:
        """The decision at ``tick`` (default: now) by its votes (``explain.explain``). A past tick is explained
        from the exact state after it, re-derived from the recording (``Recorder.decision``): the same answer
        as live at that tick. ``RecordingError`` (a ``LookupError``) for a tick that is not recorded."""
        self._needs_numpy("explaining a decision")
        snap = self._snapshot
        if tick is None or tick == snap.tick:
            return explain_decision(snap)
        return explain_decision(self._recorder.decision(tick))

    def clamp(self, unit_id: str, value: float) -> None:
        """Hold ``unit_id`` at ``value`` (in [-1, 1]) until released, across recompiles and resets."""
        self._needs_numpy("a clamp")
        def run() -> None:
            self._lab.clamp(self, unit_id, value)
            self._recorder.mark("clamp", f"clamp {unit_id} at {float(value):+.3f}")  # a keyframe holds it
            self._publish()
        self._call(run)

    def release(self, unit_id: str) -> None:
        """Let a clamped unit go (an input takes up its stream again)."""
        def run() -> None:
            self._lab.release(self, unit_id)
            self._recorder.mark("release", f"release {unit_id}")
            self._publish()
        self._call(run)

    def sim_faults(self) -> Faults:
        return self._call(lambda: self._env.faults)

    def set_sim_faults(self, faults: Faults) -> Faults:
        """Inject ``faults`` from the next tick on (ValueError for a ray the fan lacks: nothing changed)."""
        def run() -> Faults:
            self._env.set_faults(faults)  # the env keeps them across resets
            self._recorder.mark("faults", "faults set" if faults.any else "faults cleared")  # a keyframe holds them
            self._publish()
            return faults
        return self._call(run)

    def add_breakpoint(self, bp) -> int:
        """Pause the run at the first tick after which ``bp`` (a ``breakpoints.Breakpoint``) holds; its id."""
        if getattr(bp, "kind", None) == "tag_arrives":
            self._needs_numpy("a tag_arrives breakpoint")
        return self._call(lambda: self._publish_after(self._lab.add_breakpoint(self, bp)))

    def breakpoints(self) -> list[dict[str, Any]]:
        return self._call(self._lab.breakpoints.listed)

    def remove_breakpoint(self, bp_id: int) -> None:
        def run() -> None:
            self._lab.remove_breakpoint(bp_id)
            self._publish()
        self._call(run)

    def _needs_numpy(self, what: str) -> None:
        if self._controller.engine.backend != "numpy":
            raise SettingsError(f"{what} needs the numpy engine (serve --engine numpy); this server runs "
                                f"{self._controller.engine.backend}")

    def _publish_after(self, result: Any) -> Any:
        self._publish()
        return result



def units_view(ids: Sequence[str], acts: np.ndarray, outs: np.ndarray,
               tags: dict[str, list[str]]) -> dict[str, dict[str, Any]]:
    """``{id: {"activation", "output", "tags"}}`` of every unit, as the API shows a state."""
    return {uid: {"activation": float(a), "output": float(o), "tags": tags.get(uid, [])}
            for uid, a, o in zip(ids, acts.tolist(), outs.tolist(), strict=True)}


def vmt_view(vmt) -> dict[str, Any] | None:
    """A VMT reading as the snapshot shows it (None: no VMT yet)."""
    if vmt is None:
        return None
    return {"headings_deg": list(vmt.headings_deg), "distance_m": vmt.distance.tolist(),
            "blocked": vmt.blocked.tolist(), "range_m": vmt.range_m, "pose": list(vmt.pose)}



def _check_settings(speed_factor=None, arbitration=None, scenario=None, difficulty=None) -> None:
    if speed_factor is not None:
        number = not isinstance(speed_factor, bool) and isinstance(speed_factor, (int, float))
        if not number or not math.isfinite(speed_factor) or not SPEED_FACTORS[0] <= speed_factor <= SPEED_FACTORS[1]:
            raise SettingsError(f"speed_factor: expected a number from {SPEED_FACTORS[0]} to {SPEED_FACTORS[1]}, "
                                f"got {speed_factor!r}")
    if arbitration is not None and arbitration not in ARBITRATIONS:
        raise SettingsError(f"arbitration: expected one of {', '.join(ARBITRATIONS)}, got {arbitration!r}")
    if problems := world_problems(scenario, difficulty):
        raise SettingsError("{}: {}".format(*problems[0]))
