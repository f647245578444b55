"""The live A/B pair: a second network (B) driven in lock-step with the running one (A), from the same seed and
the same start, in the runtime's thread; and the comparison of two recordings from their common tick.

B is an episode of its own (``LiveEpisode``) with a recorder of its own (``Recorder``), so the timeline's time
travel works on it as on A: every tick of A runs one tick of B, going back (``Runtime.rewind``) goes back in
both, and B's decision at any recorded tick is re-derived exactly from its keyframes. B is one fixed network
(another version, the running one under the other arbitration, or with a level of competence off); an edit
changes A only, so the pair then shows what the edit did.

``Parting`` compares two recordings tick by tick from their common tick (the pair's start, or a branch's fork)
with ``studies.compare``'s conventions: the first command difference is named by the tick whose state the two
networks decided differently on (the commands are recorded at the tick after it), the first pose difference by
the tick after which the poses are apart by more than ``POSE_TOLERANCE_M`` (or ``HEADING_TOLERANCE``). At the
first command difference it explains both decisions, names the behavior whose change of votes flipped the
winner, and says which of the structural differences carried a signal until then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from finegrain.engine import CompiledNetwork, compile_network
from finegrain.model import Network
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.scenarios import world_problems
from finegrain.studies.compare import HEADING_TOLERANCE, POSE_TOLERANCE_M, compare, flipped_by
from finegrain.studies.explain import explain
from finegrain.studies.versions import NetworkDiff, diff

from .episode import LiveEpisode
from .recorder import Recorder, RecordingError, RunConfig


class FixedRevisions:
    """``Revisions`` of a recording whose network never changes (B's): revision 0, compiled per arbitration."""

    def __init__(self, network: Network, compiled: CompiledNetwork | None = None):
        self.network = network
        self._compiled: dict[str, CompiledNetwork] = {} if compiled is None else {compiled.arbitration: compiled}

    def network_at(self, revision: int) -> Network:
        return self.network

    def compiled_at(self, revision: int, arbitration: str) -> CompiledNetwork:
        if arbitration not in self._compiled:
            self._compiled[arbitration] = compile_network(self.network, arbitration=arbitration)
        return self._compiled[arbitration]


def _config_of(episode: LiveEpisode, revisions: FixedRevisions) -> RunConfig:
    compiled = episode.compiled
    back, gated = compiled.back_link.copy(), np.array([u.update_on is not None for u in compiled.network.units])
    for a in (back, gated):
        a.setflags(write=False)
    return RunConfig(revision=0, arbitration=episode.settings.arbitration, revisions=revisions,
                     unit_ids=tuple(compiled.unit_ids), back_links=back, gated=gated,
                     problems=tuple(episode.controller.problems), field_arrows=None)


class LiveB:
    """B of a live A/B: its episode from ``seed`` and its recording, one tick per tick of A."""

    def __init__(self, network: Network, settings: EpisodeSettings, seed: int, horizon_ticks: int):
        self.episode = LiveEpisode(network, settings, seed, speed_factor=1.0, playing=True)
        self.revisions = FixedRevisions(network, self.episode.compiled)
        self.config = _config_of(self.episode, self.revisions)
        self.recorder = Recorder(horizon_ticks)
        ep = self.episode
        self.recorder.start(self.config, ep.env, ep.controller, ep.obs, settings.scenario, settings.difficulty)

    @property
    def network(self) -> Network:
        return self.revisions.network

    def tick(self, upto: int) -> None:
        """Run B's ticks up to A's tick ``upto`` (one, usually; none once B's episode ended)."""
        ep = self.episode
        while ep.env.tick < upto and not ep.env.ended:
            self.recorder.before_tick(self.config, ep.env, ep.controller, ep.obs)
            out = ep.tick()
            if out is None or out.action is None:  # ended, or a fault (B stops there; A runs on)
                return
            self.recorder.after_tick(self.config, ep.env, ep.controller, out.action, ep.obs,
                                     ep.controller.engine.steps - out.steps_before, out.collisions_before)

    def rewind(self, tick: int) -> None:
        """B back to the state after its ``tick`` (or its last tick, when it ended before)."""
        rec = self.recorder.recording
        if rec is None or rec.count == 0:
            return
        tick = min(tick, rec.last_tick)
        env, ctl, obs, config = self.recorder.replay(tick)
        self.episode.restore(env, ctl, obs, config.steps_before)
        self.recorder.truncate(tick)


@dataclass(frozen=True)
class Side:
    """What the A/B view draws of one side at a tick: the pose, the chosen heading and speed, the trail."""

    tick: int
    pose: tuple[float, float, float]
    chosen_deg: float
    speed_command: float
    trail_x: np.ndarray
    trail_y: np.ndarray


def side_at(recorder: Recorder, tick: int, first: int) -> Side | None:
    """``recorder``'s tick ``tick`` (its last, when it ended before) and its trail from ``first``."""
    rec = recorder.recording
    if rec is None or rec.count == 0:
        return None
    tick = min(max(tick, rec.first_tick), rec.last_tick)
    r = recorder.get(tick)
    s = recorder.series(max(first, rec.first_tick), tick)
    return Side(tick, r.pose, r.num("chosen_deg"), r.num("speed_out"), s["x"], s["y"])


def _commands(recorder: Recorder, tick: int) -> tuple[float, float]:
    r = recorder.get(tick)
    return r.num("turn_cmd_deg"), r.num("speed_cmd_mps")


def _apart(pa: tuple[float, float, float], pb: tuple[float, float, float]) -> bool:
    return math.dist(pa[:2], pb[:2]) > POSE_TOLERANCE_M or abs(pa[2] - pb[2]) > HEADING_TOLERANCE


def _last(recorder: Recorder) -> int:
    rec = recorder.recording
    return -1 if rec is None else rec.last_tick


class Parting:
    """Where two recordings part, from their common tick ``start``: scanned incrementally as they grow
    (``scan``), forgotten after a tick either side went back to (``back_to``)."""

    def __init__(self, a: Recorder, b: Recorder, start: int):
        self.a, self.b, self.start = a, b, start
        self._scanned = start  # ticks after this one are not scanned yet
        self.command_tick: int | None = None  # the recorded tick whose commands differ first
        self.pose_tick: int | None = None
        self._report: dict[str, Any] | None = None
        self._carried: tuple[str, int, dict[str, float]] = ("", start - 1, {})  # (diff, upto, max signal) so far

    def scan(self) -> None:
        upto = min(_last(self.a), _last(self.b))
        for t in range(self._scanned + 1, upto + 1):
            if self.command_tick is None and _commands(self.a, t) != _commands(self.b, t):
                self.command_tick = t
            if self.pose_tick is None and _apart(self.a.get(t).pose, self.b.get(t).pose):
                self.pose_tick = t
            if self.command_tick is not None and self.pose_tick is not None:
                upto = t
                break
        self._scanned = max(self._scanned, upto)

    def back_to(self, tick: int) -> None:
        """A side went back to ``tick``: what was found after it is found again as the run goes on."""
        self._scanned = min(self._scanned, max(tick, self.start))
        if self.command_tick is not None and self.command_tick > tick:
            self.command_tick, self._report = None, None
        if self.pose_tick is not None and self.pose_tick > tick:
            self.pose_tick = None
        if self._carried[1] > tick:
            self._carried = ("", self.start - 1, {})

    def report(self, dt: float) -> dict[str, Any]:
        """The comparison so far (``studies.compare.compare``'s fields): the first differences, both decisions
        there, the behavior that flipped the winner, the structural diff and which differences carried a
        signal before the networks parted."""
        self.scan()
        t = self.command_tick
        out: dict[str, Any] = {
            "from_tick": self.start,
            "first_command_difference": None if t is None else {"tick": t - 1, "time_s": (t - 1) * dt,
                                                               "recorded_tick": t},
            "first_pose_difference": None if self.pose_tick is None else {"tick": self.pose_tick,
                                                                          "time_s": self.pose_tick * dt},
        }
        if t is None:
            net_a = self.a.get(min(_last(self.a), self._scanned)).config.network
            net_b = self.b.get(min(_last(self.b), self._scanned)).config.network
            d = diff(net_a, net_b)
            return {**out, "flipped_by": None, "flipped_share": None, "decision_a": None, "decision_b": None,
                    "diff": d.as_dict(), **self._signals(d, net_a, net_b, self._scanned)}
        if self._report is None:
            da, db = self.a.decision(t), self.b.decision(t)
            ea, eb = explain(da), explain(db)
            who, share = flipped_by(ea, eb)
            d = diff(da.network, db.network)
            self._report = {"flipped_by": who, "flipped_share": share, "decision_a": ea, "decision_b": eb,
                            "diff": d.as_dict(), **self._signals(d, da.network, db.network, t)}
        return {**out, **self._report}

    def _signals(self, d: NetworkDiff, net_a: Network, net_b: Network, upto: int) -> dict[str, list[str]]:
        """Per difference (links ``source -> target``, units), whether it carried a nonzero signal at any tick
        from the start to ``upto``: ``|O_source * W|`` of a link, ``|O|`` of a unit, in the side that has it.
        Kept between calls while the diff is the same: each tick is read once."""
        key = repr(d)
        done, carried = (self._carried[1], dict(self._carried[2])) if self._carried[0] == key \
            else (self.start - 1, {})
        wanted = [(self.b, net_b, set(d.links.added) | {c.id for c in d.links.changed},
                   set(d.units.added) | {c.id for c in d.units.changed}),
                  (self.a, net_a, set(d.links.removed) | {c.id for c in d.links.changed}, set(d.units.removed))]
        for recorder, net, links, units in wanted:
            terms = [(f"{lk.source} -> {lk.target}", lk.source, lk.weight) for lk in net.links
                     if f"{lk.source} -> {lk.target}" in links] + [(u, u, 1.0) for u in units]
            for name, _, _ in terms:
                carried.setdefault(name, 0.0)
            for t in range(done + 1, min(upto, _last(recorder)) + 1):
                r = recorder.get(t)
                index = {uid: i for i, uid in enumerate(r.config.unit_ids)} if terms else {}
                for name, src, w in terms:
                    v = abs(float(r.outputs[index[src]]) * w) if src in index else 0.0
                    carried[name] = max(carried[name], v)
        self._carried = (key, max(done, upto), carried)
        return {"carried_signal": sorted(k for k, v in carried.items() if v > 0.0),
                "silent": sorted(k for k, v in carried.items() if v == 0.0)}


@dataclass
class Pair:
    """An A/B in the runtime: what B is (``label``, ``kind``), B's recorder (a live B's, or a branch's frozen
    one), where the two part; ``live`` is set when B runs in lock-step."""

    label: str
    kind: str  # "network", "arbitration", "level_off", "branch"
    b_recorder: Recorder
    parting: Parting
    live: LiveB | None = None
    level_off: int | None = None
    serial: int = 0  # increasing per A/B opened: the UI redraws on a new one

    def tick(self, upto: int) -> None:
        if self.live is not None:
            self.live.tick(upto)

    def rewind(self, tick: int) -> None:
        if self.live is not None:
            self.live.rewind(tick)
        self.parting.back_to(tick)

    def side_b(self, tick: int) -> Side | None:
        return side_at(self.b_recorder, tick, self.parting.start)

    def info(self, dt: float) -> dict[str, Any]:
        b_net = self.b_recorder.get(self.parting.start).config.network if _last(self.b_recorder) >= 0 else None
        return {"label": self.label, "kind": self.kind, "level_off": self.level_off, "serial": self.serial,
                "b_network": None if b_net is None else b_net.name, "b_last_tick": _last(self.b_recorder),
                **self.parting.report(dt)}


def live_pair(a: Recorder, network_b: Network, settings: EpisodeSettings, seed: int, label: str, kind: str,
              level_off: int | None, serial: int) -> Pair:
    """A live B from the start of the recording ``a`` has just begun (the same seed, the same state)."""
    rec = a.recording
    if rec is None or rec.count != 1:
        raise RecordingError("an A/B starts on a new episode: its recording must hold only its first tick")
    b = LiveB(network_b, settings, seed, a.horizon_ticks)
    return Pair(label, kind, b.recorder, Parting(a, b.recorder, rec.first_tick), live=b, level_off=level_off,
                serial=serial)


@dataclass(frozen=True)
class Branch:
    """A future a rewind left: the recording as it was, forked after ``fork_tick`` (ticks to ``last_tick``)."""

    name: str
    fork_tick: int
    last_tick: int
    recorder: Recorder


def branch_pair(a: Recorder, branch: Branch, serial: int) -> Pair:
    """The run now (A) against ``branch`` (B), from the tick they forked at (their common past before it)."""
    return Pair(branch.name, "branch", branch.recorder, Parting(a, branch.recorder, branch.fork_tick),
                serial=serial)


def settings_b(settings: EpisodeSettings, arbitration: str | None) -> EpisodeSettings:
    return replace(settings, arbitration=arbitration or settings.arbitration)


class WorldError(ValueError):
    """A scenario or difficulty there is none of (``path`` names the field)."""

    def __init__(self, message: str, path: str):
        super().__init__(message)
        self.path = path


def compare_on(a: Network, b: Network, seed: int, scenario: str, difficulty: str, arbitration: str,
               b_arbitration: str | None, max_time: float) -> dict[str, Any]:
    """``studies.compare.compare`` on a world named by its scenario and difficulty (``WorldError`` for one there
    is none of): what ``POST /api/compare`` answers."""
    if problems := world_problems(scenario, difficulty):
        field, message = problems[0]
        raise WorldError(message, field)
    settings = replace(EpisodeSettings(), scenario=scenario, difficulty=difficulty, arbitration=arbitration,
                       max_time=max_time)
    return compare(a, b, seed, settings, arbitration_b=b_arbitration)
