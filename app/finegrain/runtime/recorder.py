"""The recorder: every control tick of the running episode, in a ring buffer, and the keyframes to go back to.

Per tick (``TickRecord``) it keeps, compactly:

- float64: simulated time, pose (x, y, heading), velocity, the network's chosen
  turn and SPEED output, the commanded turn and speed (the env's action), path
  length, clearance. Poses are what a replay is checked against, bit for bit,
  and what the export writes, so they keep every bit (13 numbers a tick).
- float32: every unit's activation and output after the tick (2 x 4 bytes a
  unit). They are what is shown, served and exported; no replay starts from
  them, so float64 would only double the largest part of the recording.
- the tags in flight after the tick (usually none: the network settles), the
  network steps run, counters (collisions, VMTs), the VMT reading (shared with
  the env: it is immutable), and the run configuration: the revision of the
  network and the arbitration (``RunConfig``: the network itself is not kept
  but looked up by revision in the edit log, which rebuilds a past one from its
  changes; so a revision costs what its edit changed).

Exact state lives in **keyframes**: the env's and the network controller's
states (``VehicleEnv.state()``, ``NetworkController.state()``: immutable
values; finegrain/sim/state.py says what they are made of) and the observation
the next tick acts on. Away from obstacles the world's state is a few numbers
and a replay rebuilds the world, which steps exactly as the original. Near a
contact it holds pymunk's own copy of the space and the run goes on in a copy
of it (there pymunk's copy does not keep all of its solver's state, but copies
of one copy step alike: ``World.state``); those copies are dear, so near a
contact only every ``near_contact_every``-th tick's keyframe is taken. One is
taken before the first tick of a recording, every ``interval(units)`` ticks
(``keyframe_every``, more for large networks), and after a mark that changed
state (a clamp, a release, faults). A change of network between two ticks (an
edit, an undo, a new arbitration) takes no keyframe: it is recorded as a
**switch** (``switch``), and a replay carries the state over into the new
network there as the run did (``episode.carry_over``). The schedule is fixed
by tick number, so a run gone back to copies its world at the same ticks as the
run it repeats. The state after tick N is the latest keyframe at or before N,
replayed to N (``replay``: a new env and controller built from its states, the
network from its run configuration); each replayed tick's pose is checked
against the recording. A past tick is explained from that state (``decision``),
so exactly as it was live.

The network steps inside a tick are re-derived the same way: replay to the
tick before, then run the tick's ``act`` one step at a time (the controller's
``step_hook``); its last step equals the recorded tick (checked).
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np

from finegrain.engine import CompiledNetwork
from finegrain.model import Network
from finegrain.sim.controller import ControllerState, NetworkController
from finegrain.sim.env import EnvState, VehicleEnv
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.faults import Faults
from finegrain.sim.planner import GradientField
from finegrain.sim.state import frozen
from finegrain.sim.terrain import Terrain
from finegrain.sim.trace import trace_bytes
from finegrain.sim.world import SpaceCopy, VehicleSpec, VmtReading
from finegrain.studies.explain import Decision

from .episode import carry_over

DEFAULT_RECORD_MINUTES = 10.0
KEYFRAME_EVERY = 10  # ticks (0.5 s): a replay of at most 9 to go back
# Near a contact a keyframe copies the pymunk world twice (about 10 ms), so there only every 50th tick's is taken.
NEAR_CONTACT_EVERY = 50
# A keyframe holds about a dozen arrays of the network's size: larger networks take them less often (another
# KEYFRAME_EVERY ticks apart per this many units, up to NEAR_CONTACT_EVERY), so they stay a small part of the
# recording.
KEYFRAME_UNITS = 1000
# Marks that tell what happened and change no state (every other kind forces a keyframe before the next tick). An
# edit, an undo or a redo changes the network: that is a switch (``Recorder.switch``), replayed without a keyframe.
_EVENT_MARKS = frozenset({"collision", "vmt", "end", "rewind", "edit", "undo", "redo"})
# Where each float64 of a tick is kept (TickRecord.nums).
_NUMS = ("time_s", "x", "y", "heading", "vx", "vy", "chosen_deg", "speed_out", "turn_cmd_deg", "speed_cmd_mps",
         "path_length_m", "min_clearance_m", "mean_speed_mps", "longest_standstill_s", "longest_alternation_s",
         "revisit_share", "failure_tick", "stuck_reason")  # failure_tick NaN for none; stuck_reason by _STUCK
_N = {name: k for k, name in enumerate(_NUMS)}
_ENDS = ("running", "goal", "time", "stuck")
_STUCK = (None, "standstill", "no_progress")


class RecordingError(LookupError):
    """A tick that is not in the recording, or a recording that does not replay."""


class Revisions(Protocol):
    """Where a run configuration finds its network by revision (the runtime's edit log, ``EditLog``)."""

    def network_at(self, revision: int) -> Network: ...
    def compiled_at(self, revision: int, arbitration: str) -> CompiledNetwork: ...


@dataclass(frozen=True, eq=False)
class RunConfig:
    """What a run of ticks depends on besides the state: the network (by revision) and how it is run. The network
    and its compiled form are not held here but looked up in ``revisions`` (rebuilt there when past); what the UI
    draws of a revision (ids, back links, gated units) is shared with the previous configuration while equal, so
    a configuration costs a few hundred bytes."""

    revision: int
    arbitration: str
    revisions: Revisions
    unit_ids: tuple[str, ...]
    back_links: np.ndarray
    gated: np.ndarray
    problems: tuple[str, ...]
    field_arrows: np.ndarray | None
    steps_before: int = 0  # network steps of the episode run by engines before this one (the snapshot's step)
    serial: int = 0  # the switch that installed it (``Recorder.switch``): increasing, so replays know their order

    @property
    def network(self) -> Network:
        return self.revisions.network_at(self.revision)

    @property
    def compiled(self) -> CompiledNetwork:
        return self.revisions.compiled_at(self.revision, self.arbitration)

    @property
    def n_units(self) -> int:
        return len(self.unit_ids)

    @property
    def key(self) -> tuple:
        return (self.serial, self.revision, self.arbitration)


@dataclass(frozen=True)
class Switch:
    """After tick ``tick`` the run went on with ``config`` (a new network or arbitration, the state carried
    over)."""

    tick: int
    config: RunConfig


# What ``explain`` reads of the exact state after a recorded tick, or after a network step inside it: re-derived
# from a keyframe, so equal to what the live snapshot held then.
RecordedDecision = Decision


def _decision_of(tick: int, config: RunConfig, ctl: NetworkController,
                 updated_tick: np.ndarray | None = None) -> RecordedDecision:
    e, ids = ctl.engine, config.unit_ids
    d = RecordedDecision(tick, config.steps_before + e.steps, config.arbitration, config.network, ids,
                         e.activations, e.outputs, e.updated_at,
                         ctl.updated_tick.copy() if updated_tick is None else updated_tick,
                         e.last_contributions(), {ids[i]: v for i, v in e.clamps.items()})
    for a in (d.activations, d.outputs, d.updated_at, d.updated_tick, d.last_contributions):
        a.setflags(write=False)
    return d


_DECISIONS_KEPT = 16  # recorded ticks whose re-derived decision state is kept (scrubbing back and forth)


class TickRecord:
    """One recorded control tick (see the module's docstring for what is float32 and what float64)."""

    __slots__ = ("tick", "config", "nums", "units", "tags", "steps", "step_total", "collisions", "vmt_count",
                 "clipped", "end", "vmt", "vmt_new", "standstill")

    def __init__(self, tick: int, config: RunConfig, nums: np.ndarray, units: np.ndarray,
                 tags: dict[str, list[str]] | None, steps: int, step_total: int, collisions: int, vmt_count: int,
                 clipped: int, end: int, vmt: VmtReading | None, vmt_new: bool, standstill: float = 0.0):
        self.tick, self.config, self.nums, self.units, self.tags = tick, config, nums, units, tags
        self.steps, self.step_total, self.collisions, self.vmt_count = steps, step_total, collisions, vmt_count
        self.clipped, self.end, self.vmt, self.vmt_new = clipped, end, vmt, vmt_new
        self.standstill = standstill  # the longest stand-still while a way was open, s (the controller's)

    def num(self, name: str) -> float:
        return float(self.nums[_N[name]])

    @property
    def pose(self) -> tuple[float, float, float]:
        n = self.nums
        return float(n[1]), float(n[2]), float(n[3])

    @property
    def activations(self) -> np.ndarray:
        return self.units[0]

    @property
    def outputs(self) -> np.ndarray:
        return self.units[1]

    @property
    def nbytes(self) -> int:
        tags = sum(sys.getsizeof(k) + 8 * len(v) for k, v in self.tags.items()) if self.tags else 0
        return self.nums.nbytes + self.units.nbytes + tags + _RECORD_OVERHEAD

    def metrics(self) -> dict[str, Any]:
        """The episode's metrics after this tick (``Metrics.as_dict`` and the controller's ``clipped_inputs``)."""
        clear = self.num("min_clearance_m")
        failure = self.num("failure_tick")
        return {"reached_goal": _ENDS[self.end] == "goal", "collisions": self.collisions,
                "time_s": round(self.num("time_s"), 4), "path_length_m": round(self.num("path_length_m"), 4),
                "min_clearance_m": None if np.isinf(clear) else round(clear, 4),
                "mean_speed_mps": round(self.num("mean_speed_mps"), 4), "vmt_count": self.vmt_count,
                "clipped_inputs": self.clipped, "open_standstill_s": self.standstill, "end": _ENDS[self.end],
                "stuck_reason": _STUCK[int(self.num("stuck_reason"))],
                "longest_standstill_s": round(self.num("longest_standstill_s"), 4),
                "longest_alternation_s": round(self.num("longest_alternation_s"), 4),
                "revisit_share": round(self.num("revisit_share"), 4),
                "failure_tick": None if np.isnan(failure) else int(failure)}


_RECORD_OVERHEAD = 2 * 112 + len(_NUMS) * 8 + 72  # the record's slots and its two arrays' headers, in bytes
_SWITCH_BYTES = 56 + 136  # a switch and its run configuration (what they share with the others not counted)


@dataclass(frozen=True, eq=False)
class Keyframe:
    """The exact state after ``tick``: the env's and the controller's states (``VehicleEnv.state``,
    ``NetworkController.state``; the world's is a few numbers away from contact, pymunk's copy of its space near
    one) and the observation the next tick acts on (read-only copies). Never run: a replay builds an env and a
    controller from it (``Recorder.replay``)."""

    tick: int
    config: RunConfig
    env: EnvState
    controller: ControllerState
    obs: Mapping[str, Any]
    nbytes: int


@dataclass(frozen=True)
class Mark:
    tick: int
    kind: str
    text: str


@dataclass
class Recording:
    """One episode's ticks: ``first_tick`` .. ``last_tick`` (tick 0 is the state after the reset)."""

    seed: int
    scenario: str
    difficulty: str
    terrain: Terrain
    dt: float
    capacity: int
    ring: list = field(default_factory=list)
    start: int = 0  # ring position of first_tick
    first_tick: int = 0
    count: int = 0
    keyframes: list[Keyframe] = field(default_factory=list)
    marks: list[Mark] = field(default_factory=list)
    switches: list[Switch] = field(default_factory=list)  # in order of serial (and so of ticks)
    world_bytes: int = 0  # a keyframe's env, estimated once per recording (its shapes do not change)

    @property
    def last_tick(self) -> int:
        return self.first_tick + self.count - 1

    def slot(self, tick: int) -> int:
        """Where ``tick`` is (or goes) in the ring."""
        return (self.start + tick - self.first_tick) % self.capacity


# What a keyframe's states share with the run: immutable (replaced, never changed in place), so not its bytes. (The
# pymunk copy of a world near a contact is measured once per recording: ``Recording.world_bytes``.)
_SHARED = (Network, CompiledNetwork, Terrain, EpisodeSettings, VehicleSpec, VmtReading, GradientField, Faults, type,
           SpaceCopy)


def _frozen_obs(obs: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType({k: frozen(v) if isinstance(v, np.ndarray) else v for k, v in obs.items()})


def _copy_obs(obs: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in obs.items()}


def _deep_size(obj: Any, seen: set[int] | None = None) -> int:
    """Bytes held by ``obj`` and what it refers to (numpy arrays by their data), each object once, without what
    is shared with the run (``_SHARED``)."""
    seen = set() if seen is None else seen
    if id(obj) in seen or isinstance(obj, _SHARED):
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes + 112
    size = sys.getsizeof(obj)
    if isinstance(obj, Mapping):
        size += sum(_deep_size(k, seen) + _deep_size(v, seen) for k, v in obj.items())
    elif isinstance(obj, (list, tuple, set, frozenset)):
        size += sum(_deep_size(v, seen) for v in obj)
    elif hasattr(obj, "__dict__"):
        size += _deep_size(vars(obj), seen)
    return size


def _world_size(env: VehicleEnv) -> int:
    """The bytes of pymunk's copy of the world's space (a keyframe near a contact keeps one), as its copy holds
    it (its state)."""
    assert env.world is not None, "VehicleEnv: reset() first"
    return _deep_size(env.world.space.__getstate__())


class Recorder:
    """Records every tick of the running episode (written by the runtime's thread; read from any thread)."""

    def __init__(self, horizon_ticks: int, keyframe_every: int = KEYFRAME_EVERY,
                 near_contact_every: int = NEAR_CONTACT_EVERY, recording: Recording | None = None,
                 derive_lock: threading.RLock | None = None):
        """``recording`` and ``derive_lock``: a fork's (``fork``): the recording it starts with, and the lock
        its replays share with the recorder it was forked from."""
        if horizon_ticks < 1:
            raise ValueError(f"Recorder.horizon_ticks: expected at least 1, got {horizon_ticks}")
        # At least two keyframes within the horizon: the oldest ticks go a keyframe's interval at a time.
        self.horizon_ticks, self.keyframe_every = int(horizon_ticks), max(1, min(int(keyframe_every),
                                                                                 int(horizon_ticks) // 2))
        self.near_contact_every = max(self.keyframe_every, min(int(near_contact_every), int(horizon_ticks) // 2))
        self._lock = threading.Lock()  # short: appends and reads of the ring, the keyframes and the marks
        # One replay at a time (a rewind, a re-derivation of steps): copying a keyframe queries its pymunk space,
        # and pymunk objects are not thread-safe.
        self._derive_lock = derive_lock if derive_lock is not None else threading.RLock()
        self._rec: Recording | None = recording
        self._force_keyframe = False
        self._steps_cache: tuple[int, int, list, list] | None = None  # (recording id, tick, steps, decisions)
        self._decisions: dict[int, tuple[TickRecord, RecordedDecision]] = {}  # by tick, with the record it is of

    def interval(self, n_units: int) -> int:
        """Ticks between scheduled keyframes for a network of ``n_units``: ``keyframe_every`` up to
        ``KEYFRAME_UNITS`` units, ``keyframe_every`` more per ``KEYFRAME_UNITS`` more, at most
        ``near_contact_every`` (paper: 10; 5,000 units: 50)."""
        k = self.keyframe_every
        return min(self.near_contact_every, k * max(1, -(-int(n_units) // KEYFRAME_UNITS)))

    # --- writing (the runtime's thread) -------------------------------------------------------

    def start(self, config: RunConfig, env: VehicleEnv, controller: NetworkController, obs: dict[str, Any],
              scenario: str, difficulty: str) -> None:
        """A new recording (a reset): tick ``env.tick`` (0) with its keyframe."""
        rec = Recording(seed=env.seed, scenario=scenario, difficulty=difficulty, terrain=env.terrain,
                        dt=env.settings.dt, capacity=self.horizon_ticks + 1, ring=[None] * (self.horizon_ticks + 1),
                        first_tick=env.tick, world_bytes=_world_size(env))
        with self._lock:
            self._rec, self._steps_cache, self._force_keyframe = rec, None, False
            self._decisions = {}
        self._keyframe(rec, config, env, controller, obs)
        r = self._record(config, env, controller, None, 0, bool(obs["vmt_new"]))
        self._append(rec, r)
        self._mark_events(r, r.collisions)

    def before_tick(self, config: RunConfig, env: VehicleEnv, controller: NetworkController,
                    obs: dict[str, Any]) -> None:
        """Take a keyframe of the state the next tick starts from when one is due (``env`` then runs on in a
        copy of the keyframe's world; see ``_keyframe``)."""
        rec = self._rec
        if rec is None:
            return
        last = rec.keyframes[-1] if rec.keyframes else None
        # On a fixed schedule (every tick divisible by the interval, which depends only on the network), so that a
        # run gone back to takes its keyframes, and so its copies, at the same ticks as the run it repeats.
        due = env.tick % self.interval(config.n_units) == 0 and (last is None or last.tick != env.tick)
        if not (last is None or due or self._force_keyframe):
            return
        assert env.world is not None, "VehicleEnv: reset() first"
        near = env.world.near_contact()
        if near and due and env.tick % self.near_contact_every and not self._force_keyframe and last is not None:
            return  # near a contact only the coarser schedule's ticks: their copies are dear
        self._keyframe(rec, config, env, controller, obs)

    def after_tick(self, config: RunConfig, env: VehicleEnv, controller: NetworkController, action: np.ndarray,
                   obs: dict[str, Any], steps: int, collisions_before: int) -> None:
        """Record the tick just run (``obs``: what it observed at its end); mark a new collision, a VMT and
        the episode's end."""
        rec = self._rec
        if rec is None:
            return
        r = self._record(config, env, controller, action, steps, bool(obs["vmt_new"]))
        self._append(rec, r)
        self._mark_events(r, collisions_before)

    def _mark_events(self, r: TickRecord, collisions_before: int) -> None:
        if r.collisions > collisions_before:
            self.mark("collision", f"collision {r.collisions}", r.tick)
        if r.vmt_new:
            assert r.vmt is not None  # a new reading is the env's last one
            self.mark("vmt", f"VMT {r.vmt_count}: {int(r.vmt.blocked.sum())} of {r.vmt.blocked.size} blocked",
                      r.tick)
        if r.end:
            self.mark("end", f"episode ended: {_ENDS[r.end]}", r.tick)

    def switch(self, config: RunConfig) -> None:
        """After the last recorded tick the run goes on with ``config`` (an edit, an undo, a redo, a new
        arbitration, a rewind onto the network now): a replay carries the state over into it there, as the run
        did, so a change of network costs no keyframe."""
        with self._lock:
            rec = self._rec
            if rec is None or rec.count == 0:
                return
            rec.switches.append(Switch(rec.last_tick, config))

    def first_revision(self) -> int | None:
        """The oldest revision the recording shows (None: nothing recorded)."""
        with self._lock:
            rec = self._rec
            return None if rec is None or rec.count == 0 else self._get(rec.first_tick).config.revision

    def mark(self, kind: str, text: str, tick: int | None = None) -> None:
        """Mark the recording at ``tick`` (default: the last recorded tick, the state the mark applies to).
        Kinds: ``edit``, ``undo``, ``redo``, ``clamp`` and others that change state (the next tick starts a
        keyframe), and ``collision``, ``vmt``, ``end``, ``rewind``, which tell what happened."""
        with self._lock:
            rec = self._rec
            if rec is None or rec.count == 0:
                return
            rec.marks.append(Mark(rec.last_tick if tick is None else int(tick), str(kind), str(text)))
            if kind not in _EVENT_MARKS:
                self._force_keyframe = True

    def fork(self) -> Recorder:
        """A recorder holding a copy of the recording as it is (a branch's future, kept when a rewind drops it
        here): its records and keyframes are shared (immutable), its replays go one at a time with ours."""
        with self._lock:
            rec = self._rec
            copy = None if rec is None else replace(rec, ring=list(rec.ring), keyframes=list(rec.keyframes),
                                                    marks=list(rec.marks), switches=list(rec.switches))
        # One replay at a time across both (pymunk objects are not thread-safe).
        return Recorder(self.horizon_ticks, self.keyframe_every, self.near_contact_every, recording=copy,
                        derive_lock=self._derive_lock)

    def truncate(self, tick: int) -> None:
        """Drop every tick, keyframe and mark after ``tick`` (a rewind)."""
        with self._lock:
            rec = self._rec
            if rec is None:
                return
            self._check(rec, tick)
            for t in range(tick + 1, rec.last_tick + 1):
                rec.ring[rec.slot(t)] = None
            rec.count = tick - rec.first_tick + 1
            rec.keyframes = [k for k in rec.keyframes if k.tick <= tick]
            rec.marks = [m for m in rec.marks if m.tick <= tick]
            rec.switches = [s for s in rec.switches if s.tick <= tick]
            self._steps_cache = None
            self._decisions = {}

    def _record(self, config: RunConfig, env: VehicleEnv, ctl: NetworkController, action: np.ndarray | None,
                steps: int, vmt_new: bool) -> TickRecord:
        e, m = ctl.engine, env.metrics
        (x, y, a), (vx, vy) = env.pose, env.velocity
        turn, speed = (0.0, 0.0) if action is None else (float(action[0]), float(action[1]))
        nums = np.array([m.time_s, x, y, a, vx, vy, ctl.chosen_deg, ctl.speed_out, turn * 180.0,
                         speed * env.vehicle.max_speed, m.path_length_m, m.min_clearance_m, m.mean_speed_mps,
                         m.longest_standstill_s, m.longest_alternation_s, m.revisit_share,
                         np.nan if m.failure_tick is None else m.failure_tick, _STUCK.index(m.stuck_reason)])
        units = np.empty((2, config.n_units), dtype=np.float32)
        units[0], units[1] = e.activations, e.outputs
        units.setflags(write=False)
        nums.setflags(write=False)
        tags = e.tags() or None
        return TickRecord(env.tick, config, nums, units, tags, steps, e.steps, m.collisions, m.vmt_count,
                          ctl.clipped_inputs, _ENDS.index(m.end), env.last_vmt, vmt_new,
                          ctl.episode_metrics()["open_standstill_s"])

    def _append(self, rec: Recording, r: TickRecord) -> None:
        with self._lock:
            if rec is not self._rec:
                return
            if rec.count and r.tick != rec.last_tick + 1:  # a fault broke a tick half-way: go on from here
                rec.ring = [None] * rec.capacity
                rec.start, rec.first_tick, rec.count = 0, r.tick, 0
                rec.keyframes = [k for k in rec.keyframes if k.tick == r.tick - 1]
                rec.marks = []
                rec.switches = [s for s in rec.switches if s.tick >= r.tick - 1]
            if rec.count == rec.capacity:
                # The horizon: the oldest ticks go, up to the next keyframe, so that the first tick kept is
                # always a keyframe's and every tick kept can be gone back to.
                until = rec.keyframes[1].tick if len(rec.keyframes) > 1 else rec.first_tick + 1
                for t in range(rec.first_tick, until):
                    rec.ring[rec.slot(t)] = None
                rec.start = rec.slot(until)
                rec.count -= until - rec.first_tick
                rec.first_tick = until
                rec.keyframes = [k for k in rec.keyframes if k.tick >= until]
                rec.marks = [mk for mk in rec.marks if mk.tick >= until]
                rec.switches = [s for s in rec.switches if s.tick >= until]
            rec.ring[rec.slot(rec.first_tick + rec.count)] = r
            rec.count += 1

    def _keyframe(self, rec: Recording, config: RunConfig, env: VehicleEnv, ctl: NetworkController,
                  obs: dict[str, Any]) -> None:
        """Keep the state now: the env's (near a contact its world then runs on in a copy of what the keyframe
        keeps, so that a replay runs what the run ran: ``World.state``) and the controller's."""
        env_state, ctl_state = env.state(), ctl.state()
        last = rec.keyframes[-1] if rec.keyframes else None
        # The planner map's packed grids are shared by the states taken while it learned (or planned) nothing new:
        # counted once.
        kept = last.env.map if last is not None else None
        seen = {id(kept.grid), id(kept.planned)} if kept is not None else set()
        obs_kept = _frozen_obs(obs)
        size = _deep_size((env_state, ctl_state, obs_kept), seen) \
            + (rec.world_bytes if env_state.world.contacts is not None else 0)
        kf = Keyframe(env.tick, config, env_state, ctl_state, obs_kept, size)
        with self._lock:
            if rec is not self._rec:
                return
            if rec.keyframes and rec.keyframes[-1].tick == kf.tick:
                rec.keyframes.pop()  # never ran a tick: the newer state at the same tick replaces it
            rec.keyframes.append(kf)
            self._force_keyframe = False

    # --- reading (any thread) -------------------------------------------------------------------

    @property
    def recording(self) -> Recording | None:
        return self._rec

    def _check(self, rec: Recording, tick: int) -> None:
        if isinstance(tick, bool) or not isinstance(tick, (int, np.integer)) or rec.count == 0 \
                or not rec.first_tick <= tick <= rec.last_tick:
            raise RecordingError(f"tick {tick!r} is not recorded (the recording holds ticks "
                                 f"{rec.first_tick} to {rec.last_tick})")

    def get(self, tick: int) -> TickRecord:
        """The record of ``tick``; ``RecordingError`` outside the recording."""
        with self._lock:
            return self._get(tick)

    def _get(self, tick: int) -> TickRecord:
        rec = self._rec
        if rec is None:
            raise RecordingError("nothing is recorded")
        self._check(rec, tick)
        return rec.ring[rec.slot(tick)]

    def _get_or_none(self, tick: int) -> TickRecord | None:
        try:
            return self._get(tick)
        except RecordingError:
            return None

    def records(self, first: int, last: int) -> list[TickRecord]:
        """The records of ticks ``first`` to ``last`` (both recorded)."""
        with self._lock:
            rec = self._rec
            if rec is None:
                raise RecordingError("nothing is recorded")
            self._check(rec, first)
            self._check(rec, last)
            return [rec.ring[rec.slot(t)] for t in range(first, last + 1)]

    def series(self, first: int, last: int) -> dict[str, np.ndarray]:
        """The float64 numbers of ticks ``first`` to ``last`` by name (time_s, x, y, heading, chosen_deg,
        speed_out, turn_cmd_deg, speed_cmd_mps, ...), one value a tick: plots and trails of the recording."""
        nums = np.array([r.nums for r in self.records(first, last)]).reshape(-1, len(_NUMS))
        return {name: nums[:, k] for k, name in enumerate(_NUMS)}

    def unit_series(self, uid: str, first: int, last: int, every: int = 5) -> tuple[np.ndarray, ...]:
        """Time, activation and output of unit ``uid`` at every ``every``-th tick from ``first`` to ``last``
        (the ticks where it existed): a recorded stretch of the inspector's history plot."""
        rows, col_of = [], {}
        for r in self.records(first, last)[::-1][::every][::-1]:
            key = id(r.config.unit_ids)
            if key not in col_of:
                col_of[key] = r.config.unit_ids.index(uid) if uid in r.config.unit_ids else None
            k = col_of[key]
            if k is not None:
                rows.append((r.nums[0], r.units[0, k], r.units[1, k]))
        h = np.array(rows if len(rows) >= 2 else [(0.0, 0.0, 0.0)] * 2, dtype=np.float64)
        return h[:, 0], h[:, 1], h[:, 2]

    @property
    def bytes(self) -> int:
        """What the recording holds: its ticks, keyframes and marks, in bytes."""
        with self._lock:
            rec = self._rec
            if rec is None:
                return 0
            ring = [rec.ring[rec.slot(t)] for t in range(rec.first_tick, rec.last_tick + 1)]
            keyframes, marks, switches = list(rec.keyframes), list(rec.marks), len(rec.switches)
        return (sum(r.nbytes for r in ring) + sum(k.nbytes for k in keyframes)
                + sum(sys.getsizeof(m.text) + 64 for m in marks) + _SWITCH_BYTES * switches + 8 * rec.capacity)

    def info(self) -> dict[str, Any]:
        """``{"first_tick", "last_tick", "dt", "bytes", "marks": [{"tick", "kind", "text"}]}``."""
        rec = self._rec
        if rec is None or rec.count == 0:
            return {"first_tick": 0, "last_tick": -1, "dt": 0.0, "bytes": 0, "marks": []}
        with self._lock:
            first, last, marks = rec.first_tick, rec.last_tick, list(rec.marks)
        return {"first_tick": first, "last_tick": last, "dt": rec.dt, "bytes": self.bytes,
                "marks": [{"tick": m.tick, "kind": m.kind, "text": m.text} for m in marks]}

    def keyframe_for(self, tick: int) -> Keyframe:
        """The latest keyframe at or before ``tick``."""
        with self._lock:
            rec = self._rec
            if rec is None:
                raise RecordingError("nothing is recorded")
            self._check(rec, tick)
            best = None
            for kf in rec.keyframes:
                if kf.tick <= tick:
                    best = kf
            if best is None:
                raise RecordingError(f"tick {tick}: no keyframe at or before it (the horizon dropped it)")
            return best

    def replay(self, tick: int) -> tuple[VehicleEnv, NetworkController, dict[str, Any], RunConfig]:
        """New env and controller in the exact state after ``tick``, and the observation the next tick acts on
        (copies: the caller owns them). Every replayed tick's pose is checked against the recording."""
        kf = self.keyframe_for(tick)
        with self._derive_lock:
            env = VehicleEnv.from_state(kf.env)
            ctl = NetworkController.from_state(kf.controller, kf.config.network, kf.config.compiled)
            obs = _copy_obs(kf.obs)
        obs, config = self._run_on(kf.tick, kf.config, env, ctl, obs, tick)
        return env, ctl, obs, config

    def _run_on(self, start: int, config: RunConfig, env: VehicleEnv, ctl: NetworkController,
                obs: dict[str, Any], tick: int) -> tuple[dict[str, Any], RunConfig]:
        """Replay the recorded ticks after ``start`` (whose state ``env`` and ``ctl`` hold, run with ``config``)
        to ``tick``, switching networks where the run did (each switch after its tick, ``tick``'s own too).
        Returns the observation the next tick acts on and the configuration that runs then."""
        with self._lock:
            rec = self._rec
            pending = [s for s in rec.switches if s.config.serial > config.serial] if rec is not None else []
        k = 0
        for t in range(start, tick + 1):
            while k < len(pending) and pending[k].tick <= t:  # after tick t, before tick t + 1
                config = pending[k].config
                obs = carry_over(env, ctl, config.network, config.compiled)
                k += 1
            if t < tick:
                obs = self._replay_tick(env, ctl, obs, self.get(t + 1))
        return obs, config

    @staticmethod
    def _replay_tick(env: VehicleEnv, ctl: NetworkController, obs: dict[str, Any], want: TickRecord,
                     on_step: Callable | None = None) -> dict[str, Any]:
        ctl.step_hook = on_step
        try:
            obs = env.step(ctl.act(obs))[0]
        finally:
            ctl.step_hook = None
        if env.tick != want.tick or env.pose != want.pose:
            raise RecordingError(f"tick {want.tick} does not replay: pose {env.pose} where {want.pose} was recorded")
        return obs

    def steps(self, tick: int) -> list[tuple[int, np.ndarray, np.ndarray, dict[str, list[str]]]]:
        """The network steps of ``tick``, re-derived: ``(step, activations, outputs, tags)`` per step (float32),
        from step 0 (the tick's inputs set, before its first step) to its last, which equals the recorded tick.
        Tick 0 (the reset) has only step 0."""
        return self._derive_steps(tick)[0]

    def step_decisions(self, tick: int) -> list[RecordedDecision]:
        """Per network step of ``tick`` (as ``steps``), the exact state ``explain`` and the inspector read: what
        each unit's last update used, the tick of it, the clamps."""
        return self._derive_steps(tick)[1]

    def _derive_steps(self, tick: int) -> tuple[list, list[RecordedDecision]]:
        rec = self._rec
        want = self.get(tick)
        assert rec is not None  # get() raised otherwise
        with self._derive_lock:
            cache = self._steps_cache
            if cache is not None and cache[0] == id(rec) and cache[1] == tick:
                return cache[2], cache[3]
            if tick == rec.first_tick and tick == 0:
                out = [(0, want.activations, want.outputs, want.tags or {})]
                decisions = [self.decision(tick)]
            else:
                env, ctl, obs, _ = self.replay(tick - 1)
                out, decisions = [], []  # float32, as the ticks are kept: the last step equals its tick's record
                before, held = ctl.engine.steps, ctl.updated_tick.copy()

                def on_step(e, k: int) -> None:
                    out.append((k, e.activations.astype(np.float32), e.outputs.astype(np.float32), e.tags()))
                    # The controller notes this tick's updates after its last step: note them here as they come.
                    decisions.append(_decision_of(tick, want.config, ctl, np.where(e.updated_at > before, tick,
                                                                                   held)))
                self._replay_tick(env, ctl, obs, want, on_step=on_step)
                last = out[-1]
                if not (np.array_equal(last[2], want.outputs) and np.array_equal(last[1], want.activations)):
                    raise RecordingError(f"tick {tick}: the re-derived steps do not end in the recorded state")
            with self._lock:
                if rec is self._rec:
                    self._steps_cache = (id(rec), tick, out, decisions)
            return out, decisions

    def decision(self, tick: int) -> RecordedDecision:
        """The exact state after recorded ``tick`` as ``explain`` reads it, re-derived from its keyframe (the
        last few are kept); ``RecordingError`` outside the recording."""
        want = self.get(tick)
        with self._lock:
            hit = self._decisions.get(tick)
        if hit is not None and hit[0] is want:
            return hit[1]
        _, ctl, _, config = self.replay(tick)
        d = _decision_of(tick, config, ctl)  # the keyframe's run: a change made after the tick is in it
        with self._lock:
            if self._get_or_none(tick) is want:
                while len(self._decisions) >= _DECISIONS_KEPT:
                    self._decisions.pop(next(iter(self._decisions)))
                self._decisions[tick] = (want, d)
        return d


def trace_of(records: list[TickRecord], fmt: str) -> bytes:
    """Tick records in the layout of ``run --trace`` (finegrain/sim/trace.py): one column per unit that ran in any of
    them, in order of first appearance (NaN where a unit did not exist)."""
    ids: dict[str, int] = {}
    cols_of: dict[int, np.ndarray] = {}  # per unit-id tuple (one per revision): its columns
    for r in records:
        key = id(r.config.unit_ids)
        if key not in cols_of:
            for uid in r.config.unit_ids:
                ids.setdefault(uid, len(ids))
            cols_of[key] = np.array([ids[u] for u in r.config.unit_ids], dtype=np.intp)
    outputs = np.full((len(records), len(ids)), np.nan, dtype=np.float32)
    for k, r in enumerate(records):
        outputs[k, cols_of[id(r.config.unit_ids)]] = r.outputs
    nums = np.array([r.nums for r in records]).reshape(len(records), len(_NUMS))
    columns = {"tick": np.array([r.tick for r in records], dtype=np.int64),
               "time_s": nums[:, _N["time_s"]], "x": nums[:, _N["x"]], "y": nums[:, _N["y"]],
               "heading_rad": nums[:, _N["heading"]], "turn_cmd_deg": nums[:, _N["turn_cmd_deg"]],
               "speed_cmd_mps": nums[:, _N["speed_cmd_mps"]],
               "vmt_new": np.array([r.vmt_new for r in records], dtype=np.int8)}
    return trace_bytes(fmt, columns, list(ids), outputs)
