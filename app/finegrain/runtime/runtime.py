"""The runtime: one thread that owns the engine and the pymunk world, composed of a few parts.

Nothing else touches them. The REST API and the UI call the public methods
of ``Runtime``; each becomes a command on one queue, run by the runtime's
thread between control ticks, and its result (or the error it raised) is
handed back. What they read is ``snapshot()``: an immutable ``Snapshot``
published after every tick and every command.

The parts, each one concept with its own public interface:

- the live episode (``episode.LiveEpisode``): network, controller, env, run
  settings, the play clock and the counters;
- the edit log (``editlog.EditLog``): the network by revision, apply, undo,
  redo, the history, and past revisions rebuilt from their changes;
- the recorder (``recorder.Recorder``): every tick, keyframes, switches of
  network, replays;
- the instruments (``instruments.Instruments``): clamps, faults, breakpoints;
- the snapshot builder (``snapshot.SnapshotBuilder``): every ``Snapshot``,
  live or recorded.

Edits (typed data, ``edits.Edit``) recompile the engine with the state of
every unit that still exists and never restart the world; each accepted change
of the network (an edit or a batch of them, an import, an undo or a redo)
increments ``revision``. A failed edit changes nothing.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

import numpy as np

from finegrain.model import Network, NetworkStore, network_to_data, parse_network
from finegrain.model.constants import ARBITRATIONS, DEFAULT_ARBITRATION, SPEED_FACTOR_RANGE
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.faults import Faults
from finegrain.sim.scenarios import world_problems
from finegrain.studies.compare import level_off as without_level
from finegrain.studies.explain import explain as explain_decision
from finegrain.studies.service import StudyService

from .choices import RUN_CHOICES, RunChoices
from .editlog import EditLog, PreconditionFailed
from .edits import BaseEdit, ReplaceNetwork
from .episode import LiveEpisode, carry_over, live_backend
from .instruments import Instruments
from .pair import Branch, Pair, Side, branch_pair, live_pair, settings_b
from .recorder import DEFAULT_RECORD_MINUTES, Recorder, RunConfig, trace_of
from .snapshot import Snapshot, SnapshotBuilder, units_view, vmt_view
from .studies import LiveStudies

__all__ = ["Faults", "Imported", "PreconditionFailed", "Runtime", "SettingsError", "Snapshot", "live_backend",
           "units_view", "vmt_view"]

SPEED_FACTORS = SPEED_FACTOR_RANGE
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


class SettingsError(ValueError):
    """A run setting out of range or unknown (speed factor, scenario, ...)."""


class Runtime:
    """Runs one network on one vehicle in real time, in its own thread. ``with Runtime(...) as rt:`` starts the
    thread and stops it at the end."""

    def __init__(self, network: Network, seed: int = 0, scenario: str = "random", difficulty: str = "default",
                 arbitration: str = DEFAULT_ARBITRATION, speed_factor: float = 1.0, playing: bool = True,
                 store: NetworkStore | None = None, record_minutes: float = DEFAULT_RECORD_MINUTES,
                 vmt_noise: float = 0.0, vmt_dropout: float = 0.0, studies: StudyService | None = None):
        """``record_minutes``: the recorder's horizon in simulated minutes; ``vmt_noise`` (m) and ``vmt_dropout``
        (a chance): the episode's VMT noise and dropout (``EpisodeSettings``); ``studies``: the server's study
        service (``self.studies``, its versions and studies; None: none)."""
        _check_settings(scenario=scenario, difficulty=difficulty, speed_factor=speed_factor)
        if isinstance(record_minutes, bool) or not isinstance(record_minutes, (int, float)) \
                or not math.isfinite(record_minutes) or record_minutes <= 0:
            raise SettingsError(f"record_minutes: expected a positive number of minutes, got {record_minutes!r}")
        self.store = store  # where save() writes; None: saving is off
        self._save_lock = threading.Lock()
        settings = EpisodeSettings(scenario=scenario, difficulty=difficulty, arbitration=arbitration,
                                   max_time=math.inf, vmt_noise=vmt_noise, vmt_dropout=vmt_dropout)
        self.episode = LiveEpisode(network, settings, seed, speed_factor, playing)
        self.edits = EditLog(network)
        self.recorder = Recorder(max(1, round(record_minutes * 60 / settings.dt)))
        self.instruments = Instruments(self.episode)
        self.snapshots = SnapshotBuilder(self.episode, self.edits, self.instruments, self.recorder)
        self._serial = 0  # switches of network so far (the recorder's order of them)
        self._config: RunConfig | None = None  # what runs now, as the recorder keeps it (see _run_config)
        self._config_key: tuple = ()
        self._arrows: tuple[Any, np.ndarray | None] = (None, None)  # the gradient field last drawn, its arrows
        self.pair: Pair | None = None  # the A/B open (pair.py): B in lock-step, or a branch
        self.branches: list[Branch] = []  # the futures rewinds left, this episode's (pair.py)
        self._pairs = 0
        self.edits.running(0, settings.arbitration, self.episode.compiled)
        self._start_recording()
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="finegrain-runtime", daemon=True)
        self._snapshot = self.snapshots.live(self._run_config())
        self.studies = LiveStudies(self, studies) if studies is not None else None

    # --- lifecycle --------------------------------------------------------------------------

    def start(self) -> Runtime:
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._queue.put(None)
        if self._thread.is_alive():
            self._thread.join(timeout)

    def __enter__(self) -> Runtime:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    # --- reading ----------------------------------------------------------------------------

    def snapshot(self) -> Snapshot:
        return self._snapshot

    def network(self) -> tuple[Network, int]:
        """The running network and its revision (read together, in the runtime's thread)."""
        return self._call(lambda: (self.edits.network, self.edits.revision))

    def choices(self) -> RunChoices:
        """The scenarios, difficulties and arbitrations a run can be set to, and its speed factor range."""
        return RUN_CHOICES

    @property
    def overruns(self) -> int:
        return self.episode.overruns

    @property
    def faults(self) -> int:
        return self.episode.faults

    @property
    def last_fault(self) -> str | None:
        return self.episode.last_fault

    @property
    def ticks_run(self) -> int:
        return self.episode.ticks_run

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
            entry = self.edits.apply(batch, self._install, expected_revision)  # raises: nothing changed
            return self._changed("edit", entry.text)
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

    def _install(self, network: Network, revision: int) -> None:
        """Run ``network`` (to be ``revision``) from now on, the state carried over (raises: nothing changed)."""
        ep = self.episode
        ep.run_network(network)
        self.edits.running(revision, ep.settings.arbitration, ep.compiled)

    def _changed(self, kind: str, text: str) -> int:
        """The network changed (an edit, undo or redo): a switch and a mark in the recording; publish."""
        self._switched()
        self.recorder.mark(kind, text)
        self._publish()
        return self.edits.revision

    def _switched(self) -> None:
        """The episode runs a new engine: the breakpoints re-arm, and the recording notes the switch (its
        replays carry the state over there, as the run did)."""
        self._serial += 1
        self.instruments.new_engine(self._live_state)
        self.recorder.switch(self._run_config())

    def undo(self) -> int:
        return self._call(lambda: self._changed("undo", self.edits.undo(self._install).text))

    def redo(self) -> int:
        return self._call(lambda: self._changed("redo", self.edits.redo(self._install).text))

    def history(self, last: int | None = None) -> dict[str, Any]:
        """The undo log, newest first: ``{"undo": [{"text", "ops"}], "redo": [...], "bytes"}``."""
        return self._call(lambda: self.edits.history(last))

    def play(self) -> None:
        self._call(lambda: self._set_playing(True))

    def pause(self) -> None:
        self._call(lambda: self._set_playing(False))

    def _set_playing(self, on: bool) -> None:
        ended = self.episode.env.ended
        self.episode.set_playing(on)
        if on and ended:  # Play after the end started a new episode of the same seed
            self._new_recording()
        if on:
            self.instruments.played()
        self._publish()

    def single_step(self, ticks: int = 1) -> Snapshot:
        """Pause and run ``ticks`` control ticks."""
        def run() -> Snapshot:
            self.episode.playing = False
            for _ in range(ticks):
                if self._tick():
                    break
            self._publish()
            return self._snapshot
        return self._call(run)

    def reset(self, seed: int | None = None, scenario: str | None = None, difficulty: str | None = None) -> None:
        _check_settings(scenario=scenario, difficulty=difficulty)

        def run() -> None:
            changes: dict[str, Any] = {k: v for k, v in (("scenario", scenario), ("difficulty", difficulty))
                                       if v is not None}
            self.episode.new_episode(self.episode.seed if seed is None else seed, changes)
            self._new_recording()
            self._publish()
        self._call(run)

    def load_episode(self, network: Network, settings: EpisodeSettings, seed: int, tick: int = 0,
                     timeout: float = IMPORT_TIMEOUT_S) -> int:
        """Episode ``seed`` of ``network`` under ``settings`` (its arbitration, time limit, stuck rule, map, noise
        and faults), as a headless run or a study's row ran it: ``network`` runs from now on (an undoable change
        when it is not the running one), the clamps are released, and the episode is run to ``tick`` at once,
        every tick recorded, then paused there. Returns the tick reached (the end, if the episode ends before)."""
        def run() -> int:
            if network_to_data(network) != network_to_data(self.edits.network):
                self.edits.apply([ReplaceNetwork(network=network)], self._install, None)  # raises: nothing changed
                self.recorder.mark("edit", "load an episode's network")
            ep = self.episode
            ep.load(self.edits.network, settings, seed)
            self.edits.running(self.edits.revision, settings.arbitration, ep.compiled)
            self._serial += 1
            self._new_recording()
            while ep.env.tick < tick and not ep.env.ended:
                self._tick()  # a breakpoint that fires on the way does not stop it
            ep.playing = False
            self.instruments.played()
            self._publish()
            return ep.env.tick
        return self._call(run, timeout)

    def _new_recording(self) -> None:
        self.pair, self.branches = None, []  # a new episode: the A/B and the branches were of the one before
        self.instruments.new_engine(self._live_state, episode=True)
        self._start_recording()

    def settings(self, speed_factor: float | None = None, arbitration: str | None = None, seed: int | None = None,
                 scenario: str | None = None, difficulty: str | None = None) -> dict[str, Any]:
        """Change run settings; a new seed, scenario or difficulty resets the episode."""
        _check_settings(speed_factor=speed_factor, arbitration=arbitration, scenario=scenario, difficulty=difficulty)

        def run() -> dict[str, Any]:
            if speed_factor is not None:
                self.episode.speed_factor = float(speed_factor)
            if arbitration is not None and arbitration != self.episode.settings.arbitration:
                ep = self.episode
                ep.run_network(self.edits.network, arbitration)
                self.edits.running(self.edits.revision, arbitration, ep.compiled)
                self._switched()
            self._publish()
            return self._settings_dict()
        out = self._call(run)
        if seed is not None or scenario is not None or difficulty is not None:
            self.reset(seed, scenario, difficulty)
            out = self._call(self._settings_dict)
        return out

    def _settings_dict(self) -> dict[str, Any]:
        ep = self.episode
        return {"speed_factor": ep.speed_factor, "arbitration": ep.settings.arbitration, "seed": ep.seed,
                "scenario": ep.settings.scenario, "difficulty": ep.settings.difficulty, "playing": ep.playing}

    # --- the thread -------------------------------------------------------------------------

    def _loop(self) -> None:
        self.episode.next_tick = time.monotonic()
        while not self._stop.is_set():
            try:
                item = self._queue.get(timeout=self.episode.wait_s())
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
            due = self.episode.due_ticks()
            for _ in range(due):
                if self._tick() or not self.episode.playing:  # a breakpoint or the episode's end paused the run
                    break
            if due:
                self._publish()

    def _tick(self) -> bool:
        """One control tick, recorded; True when a breakpoint fired at it (the run paused)."""
        ep = self.episode
        if ep.env.ended:
            ep.tick()  # pauses: the episode is over
            return False
        config = self._run_config()
        self.recorder.before_tick(config, ep.env, ep.controller, ep.obs)  # a keyframe when one is due
        out = ep.tick()
        if out is None:
            return False
        if out.fault is not None:
            self.recorder.mark("fault", out.fault)  # the state moved outside a tick: a keyframe next
            return False
        assert out.action is not None  # a tick without a fault acted
        self.recorder.after_tick(config, ep.env, ep.controller, out.action, ep.obs,
                                 ep.controller.engine.steps - out.steps_before, out.collisions_before)
        if self.pair is not None:
            self.pair.tick(ep.env.tick)
        first = self.recorder.first_revision()
        if first is not None:
            self.edits.keep_from(first)  # what the horizon dropped is not shown again
        if self.instruments.after_tick(out.steps_before, self._live_state):
            ep.playing = False
            return True
        return False

    def _publish(self) -> None:
        self._snapshot = self.snapshots.live(self._run_config())

    def _live_state(self) -> Snapshot:
        return self.snapshots.live(self._run_config())

    def _run_config(self) -> RunConfig:
        """What the next tick runs with: the revision, the arbitration, what the UI draws of the network (shared
        with the last configuration while equal), the gradient field's arrows, the serial of the last switch."""
        ep, last = self.episode, self._config
        arrows = self._arrows_of(ep.env.field)
        compiled = ep.compiled
        key = (self._serial, self.edits.revision, ep.settings.arbitration, id(compiled), id(arrows), ep.steps_before)
        if last is not None and key == self._config_key:
            return last
        ids, problems = compiled.unit_ids, tuple(ep.controller.problems)
        back_links = compiled.back_link
        gated = np.array([u.update_on is not None for u in compiled.network.units], dtype=bool)
        if last is not None:  # share what did not change: a weight edit changes none of these
            ids = last.unit_ids if last.unit_ids == ids else ids
            back_links = last.back_links if np.array_equal(last.back_links, back_links) else back_links.copy()
            gated = last.gated if np.array_equal(last.gated, gated) else gated
            problems = last.problems if last.problems == problems else problems
        else:
            back_links = back_links.copy()
        for a in (back_links, gated):
            a.setflags(write=False)
        c = self._config = RunConfig(
            revision=self.edits.revision, arbitration=ep.settings.arbitration, revisions=self.edits, unit_ids=ids,
            back_links=back_links, gated=gated, problems=problems, field_arrows=arrows,
            steps_before=ep.steps_before, serial=self._serial)
        self._config_key = key
        return c

    def _arrows_of(self, field) -> np.ndarray | None:
        """The field's arrows, computed once per field (a reset or a new PURSUE GOAL makes a new one)."""
        if field is None:
            return None
        if self._arrows[0] is not field:
            arrows = field.arrows()
            arrows.setflags(write=False)
            self._arrows = (field, arrows)
        return self._arrows[1]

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

    def _start_recording(self) -> None:
        """A new recording from the episode's state now (construction and every reset)."""
        ep = self.episode
        self.recorder.start(self._run_config(), ep.env, ep.controller, ep.obs, ep.settings.scenario,
                            ep.settings.difficulty)

    def mark(self, kind: str, text: str) -> None:
        """Mark the recording at the last tick run (an edit, a clamp, ...); see ``Recorder.mark``."""
        self.recorder.mark(kind, text)

    def recording(self) -> dict[str, Any]:
        """``{"first_tick", "last_tick", "dt", "bytes", "marks": [{"tick", "kind", "text"}]}``."""
        return self.recorder.info()

    def recorded_tick(self, tick: int) -> dict[str, Any]:
        """One recorded tick (``RecordingError`` outside the recording): time, revision, pose, the commanded
        turn and speed, and every unit's activation, output and tags after it."""
        r = self.recorder.get(tick)
        return {"tick": r.tick, "time_s": r.num("time_s"), "revision": r.config.revision, "pose": list(r.pose),
                "turn_cmd_deg": r.num("turn_cmd_deg"), "speed_cmd_mps": r.num("speed_cmd_mps"),
                "units": units_view(r.config.unit_ids, r.activations, r.outputs, r.tags or {})}

    def recorded_steps(self, tick: int) -> list[dict[str, Any]]:
        """The network steps of a recorded tick, re-derived from its keyframe: step 0 is the tick's inputs set,
        the last equals the recorded tick."""
        ids = self.recorder.get(tick).config.unit_ids
        return [{"step": k, "units": units_view(ids, a, o, tags)} for k, a, o, tags in self.recorder.steps(tick)]

    def recorded_step_count(self, tick: int) -> int:
        """The network steps recorded tick ``tick`` ran (``RecordingError`` outside the recording)."""
        return self.recorder.get(tick).steps

    def recorded_series(self, first: int, last: int) -> dict[str, np.ndarray]:
        """The float64 numbers of recorded ticks ``first`` to ``last`` by name (``Recorder.series``): plots and
        trails of the recording."""
        return self.recorder.series(first, last)

    def recorded_unit_series(self, uid: str, first: int, last: int, every: int = 5) -> tuple[np.ndarray, ...]:
        """Time, activation and output of unit ``uid`` at every ``every``-th recorded tick, where it existed."""
        return self.recorder.unit_series(uid, first, last, every)

    def recorded_snapshot(self, tick: int, step: int | None = None) -> Snapshot:
        """A ``Snapshot`` of a recorded tick (``SnapshotBuilder.recorded``), or of network step ``step`` in it."""
        return self.snapshots.recorded(tick, step)

    def rewind(self, tick: int) -> int:
        """Go back to the state after recorded ``tick``, paused: the world (pymunk space, vehicle, contacts),
        the VMT generator, the controller's held heading and the units' state exactly as they were, clamps
        included; later ticks are dropped. The network stays the one running now (an edit made before going
        back runs from there; with the same network the run repeats the recording bit for bit). Returns the
        tick."""
        def run() -> int:
            env, ctl, obs, config = self.recorder.replay(tick)  # RecordingError: nothing changed
            rec = self.recorder.recording
            assert rec is not None  # replay() raised otherwise
            last = rec.last_tick
            ep = self.episode
            if last > tick:  # the future dropped here is kept as a branch
                self.branches.append(Branch(f"branch {len(self.branches) + 1}", tick, last, self.recorder.fork()))
            ep.restore(env, ctl, obs, config.steps_before)
            self.recorder.truncate(tick)
            if self.pair is not None:
                self.pair.rewind(tick)
            if (config.revision, config.arbitration) != (self.edits.revision, ep.settings.arbitration):
                ep.steps_before += ctl.engine.steps  # the units' state carried into the network now
                ep.obs = carry_over(env, ctl, self.edits.network,
                                    self.edits.compiled_at(self.edits.revision, ep.settings.arbitration))
                self._switched()
            else:
                self.instruments.new_engine(self._live_state)
            self.recorder.mark("rewind", f"went back from tick {last}", tick)
            ep.playing = False
            self._publish()
            return tick
        return self._call(run)

    def export_recording(self, fmt: str, first: int | None = None, last: int | None = None) -> bytes:
        """Recorded ticks ``first`` to ``last`` (default: all) as ``run --trace`` writes them (``csv``/``npz``)."""
        info = self.recorder.info()
        first = info["first_tick"] if first is None else first
        last = info["last_tick"] if last is None else last
        if first > last:
            raise SettingsError(f"from: tick {first} is after to: tick {last}")
        return trace_of(self.recorder.records(first, last), fmt)

    # --- explaining and experimenting (instruments.py): not part of the network file ---------------------

    def explain(self, tick: int | None = None) -> dict[str, Any]:
        """The decision at ``tick`` (default: now) by its votes (``explain.explain``). A past tick is explained
        from the exact state after it, re-derived from the recording (``Recorder.decision``): the same answer
        as live at that tick. ``RecordingError`` (a ``LookupError``) for a tick that is not recorded."""
        snap = self._snapshot
        if tick is None or tick == snap.tick:
            return explain_decision(snap)
        return explain_decision(self.recorder.decision(tick))

    def clamp(self, unit_id: str, value: float) -> None:
        """Hold ``unit_id`` at ``value`` (in [-1, 1]) until released, across recompiles and resets."""

        def run() -> None:
            self.instruments.clamp(unit_id, value)
            self.recorder.mark("clamp", f"clamp {unit_id} at {float(value):+.3f}")  # a keyframe holds it
            self._publish()
        self._call(run)

    def release(self, unit_id: str) -> None:
        """Let a clamped unit go (an input takes up its stream again)."""
        def run() -> None:
            self.instruments.release(unit_id)
            self.recorder.mark("release", f"release {unit_id}")
            self._publish()
        self._call(run)

    def sim_faults(self) -> Faults:
        return self._call(lambda: self.instruments.faults)

    def set_sim_faults(self, faults: Faults) -> Faults:
        """Inject ``faults`` from the next tick on (ValueError for a ray the fan lacks: nothing changed)."""
        def run() -> Faults:
            self.instruments.set_faults(faults)
            self.recorder.mark("faults", "faults set" if faults.any else "faults cleared")  # a keyframe holds them
            self._publish()
            return faults
        return self._call(run)

    def add_breakpoint(self, bp) -> int:
        """Pause the run at the first tick after which ``bp`` (a ``breakpoints.Breakpoint``) holds; its id."""

        def run() -> int:
            bp_id = self.instruments.add_breakpoint(bp, self._live_state)
            self._publish()
            return bp_id
        return self._call(run)

    def breakpoints(self) -> list[dict[str, Any]]:
        return self._call(self.instruments.breakpoints.listed)

    def remove_breakpoint(self, bp_id: int) -> None:
        def run() -> None:
            self.instruments.remove_breakpoint(bp_id)
            self._publish()
        self._call(run)

    # --- A/B (pair.py) -----------------------------------------------------------------------------

    def open_ab(self, b: Network | None = None, arbitration_b: str | None = None, level_off: int | None = None,
                seed: int | None = None, label: str | None = None) -> dict[str, Any]:
        """Start an A/B: a new episode of ``seed`` (default: this one's) with B beside it in lock-step, B being
        ``b`` (default: the running network) under ``arbitration_b`` (default: A's), with the behaviors of level
        ``level_off`` disabled when given. Returns ``ab()``. ``SettingsError`` / ``ValueError``: nothing
        changed."""
        _check_settings(arbitration=arbitration_b)

        def run() -> dict[str, Any]:
            net_b = self.edits.network if b is None else b
            if level_off is not None:
                net_b = without_level(net_b, level_off)  # ValueError names the levels there are
            kind = "network" if b is not None else "level_off" if level_off is not None else "arbitration"
            self.episode.new_episode(self.episode.seed if seed is None else seed, {})
            self._new_recording()
            settings = settings_b(self.episode.settings, arbitration_b)
            self._pairs += 1
            text = label or (f"level {level_off} off" if level_off is not None else
                             f"{settings.arbitration} arbitration" if b is None else net_b.name or "B")
            self.pair = live_pair(self.recorder, net_b, settings, self.episode.seed, text, kind, level_off,
                                  self._pairs)
            self._publish()
            return self.pair.info(self.episode.settings.dt)
        return self._call(run, IMPORT_TIMEOUT_S)

    def branch_list(self) -> list[dict[str, Any]]:
        """The branches of this episode, oldest first: name, the tick they forked at, their last tick (the
        recording going on now is the trunk: ``live``)."""
        return [{"name": b.name, "fork_tick": b.fork_tick, "last_tick": b.last_tick} for b in self.branches]

    def open_branch_ab(self, name: str) -> dict[str, Any]:
        """An A/B of the run now (A) against branch ``name`` (B) from the tick they forked at."""
        def run() -> dict[str, Any]:
            branch = next((b for b in self.branches if b.name == name), None)
            if branch is None:
                known = ", ".join(b.name for b in self.branches) or "none"
                raise SettingsError(f"branch: no branch {name!r} (branches: {known})")
            self._pairs += 1
            self.pair = branch_pair(self.recorder, branch, self._pairs)
            return self.pair.info(self.episode.settings.dt)
        return self._call(run)

    def close_ab(self) -> None:
        def run() -> None:
            self.pair = None
        self._call(run)

    def ab(self) -> dict[str, Any] | None:
        """The A/B open (None: none): what B is and where A and B part (``pair.Parting.report``)."""
        pair = self.pair
        return None if pair is None else self._call(lambda: pair.info(self.episode.settings.dt))

    def ab_side(self, tick: int) -> Side | None:
        """B at ``tick`` (pose, chosen heading and speed, trail from the A/B's start); None without an A/B."""
        pair = self.pair
        return None if pair is None else pair.side_b(tick)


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
