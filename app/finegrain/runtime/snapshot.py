"""The snapshot: what the runtime shows the world, by value, and the one place it is built.

A ``Snapshot`` is made from a run configuration (``RunConfig``: the revision,
its network and structure) and four views: the units, the vehicle, what each
unit's last update used (the decision) and the session (run settings, counters,
the edit log's last entries, the experiment). The live state and a recorded
tick fill the same views (``SnapshotBuilder.live`` and ``.recorded``), so both
go through ``_compose``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from finegrain.model import Network
from finegrain.sim.terrain import Terrain

from .editlog import EditLog
from .episode import LiveEpisode
from .instruments import Instruments
from .recorder import Recorder, RecordingError, RunConfig

RECENT_CHANGES = 4  # undo entries a snapshot names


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
    # Explaining and experimenting (instruments.py): what each unit's last update used, clamps, faults, breakpoints.
    updated_at: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # per unit: step, -1 none
    updated_tick: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # per unit: its tick
    last_contributions: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per link: O*W at that update
    clamps: dict[str, float] = field(default_factory=dict)  # unit id -> the value it is held at
    sim_faults: dict[str, Any] = field(default_factory=dict)  # the injected faults (finegrain/sim/faults.py), as set
    breakpoints: tuple[dict[str, Any], ...] = ()
    paused_by: dict[str, Any] | None = None  # the breakpoint that paused the run: id, kind, tick, text

    def as_dict(self) -> dict[str, Any]:
        """What ``GET /api/state`` serves (``api.routes.models.State`` describes it)."""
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


class DecisionView(Protocol):
    """What each unit's last update used (a ``RecordedDecision`` has it too)."""

    @property
    def updated_at(self) -> np.ndarray: ...
    @property
    def updated_tick(self) -> np.ndarray: ...
    @property
    def last_contributions(self) -> np.ndarray: ...
    @property
    def clamps(self) -> dict[str, float]: ...


@dataclass(frozen=True)
class LiveDecision:
    updated_at: np.ndarray
    updated_tick: np.ndarray
    last_contributions: np.ndarray
    clamps: dict[str, float]


def _read_only(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)


class SnapshotBuilder:
    """Builds every ``Snapshot``: of the live episode, or of a recorded tick (or a network step inside it)."""

    def __init__(self, episode: LiveEpisode, edits: EditLog, instruments: Instruments, recorder: Recorder):
        self.episode, self.edits, self.instruments, self.recorder = episode, edits, instruments, recorder

    def live(self, config: RunConfig) -> Snapshot:
        """The state now (``config``: what runs now)."""
        ep = self.episode
        env, ctl = ep.env, ep.controller
        e, m = ctl.engine, env.metrics
        acts, outs = e.activations, e.outputs
        decision = LiveDecision(e.updated_at, ctl.updated_tick.copy(), e.last_contributions(), ep.clamps)
        _read_only(acts, outs, decision.updated_at, decision.updated_tick, decision.last_contributions)
        return self._compose(config, tick=env.tick, time_s=m.time_s, step=ep.step, units=(acts, outs, e.tags()),
                             decision=decision, terrain=env.terrain,
                             episode=(ep.seed, ep.settings.scenario, ep.settings.difficulty),
                             experiment=self.instruments.fields(),
                             vehicle={"pose": env.pose, "velocity": env.velocity, "vmt": vmt_view(env.last_vmt),
                                      "metrics": {**m.as_dict(), **ctl.episode_metrics()},
                                      "chosen_deg": ctl.chosen_deg, "speed_command": ctl.speed_out})

    def recorded(self, tick: int, step: int | None = None) -> Snapshot:
        """A recorded tick, as the UI draws one (``playing`` and the counters are the runtime's now). With
        ``step``, that network step of the tick: the units after it, the world as it was when the tick's network
        ran (after the tick before). The units' values are the recording's (float32); what each unit's last
        update used, its tick and the clamps are re-derived exactly (``Recorder.decision``, ``step_decisions``)."""
        rec_ = self.recorder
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
        _read_only(acts, outs)
        return self._compose(r.config, tick=tick, time_s=world.num("time_s"), step=why.step,
                             units=(acts, outs, dict(tags)), decision=why, terrain=rec.terrain,
                             episode=(rec.seed, rec.scenario, rec.difficulty), experiment={},
                             vehicle={"pose": world.pose, "velocity": (world.num("vx"), world.num("vy")),
                                      "vmt": vmt_view(world.vmt), "metrics": world.metrics(),
                                      "chosen_deg": world.num("chosen_deg"), "speed_command": world.num("speed_out")})

    def _compose(self, config: RunConfig, *, tick: int, time_s: float, step: int,
                 units: tuple[np.ndarray, np.ndarray, dict[str, list[str]]], decision: DecisionView,
                 terrain: Terrain, episode: tuple[int, str, str], experiment: dict[str, Any],
                 vehicle: dict[str, Any]) -> Snapshot:
        """The one ``Snapshot(...)``. ``vehicle``: pose, velocity, vmt, metrics, chosen_deg, speed_command;
        ``experiment``: sim_faults, breakpoints, paused_by (none for a recorded tick)."""
        ep, log = self.episode, self.edits
        (acts, outs, tags), (seed, scenario, difficulty) = units, episode
        return Snapshot(
            revision=config.revision, time_s=time_s, tick=tick, step=step, playing=ep.playing,
            speed_factor=ep.speed_factor, arbitration=config.arbitration, seed=seed, scenario=scenario,
            difficulty=difficulty, unit_ids=config.unit_ids, activations=acts, outputs=outs, tags=tags,
            drivable=not config.problems,
            problems=config.problems, overruns=ep.overruns, faults=ep.faults, last_fault=ep.last_fault,
            terrain=terrain, network=config.network, back_links=config.back_links, gated=config.gated,
            field_arrows=config.field_arrows, recent_changes=log.recent(RECENT_CHANGES), next_redo=log.next_redo,
            engine_backend=ep.controller.engine.backend, updated_at=decision.updated_at,
            updated_tick=decision.updated_tick, last_contributions=decision.last_contributions,
            clamps=dict(decision.clamps), **vehicle, **experiment)
