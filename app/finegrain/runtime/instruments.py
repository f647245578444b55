"""The instruments of an experiment: clamps, faults and breakpoints on the live episode.

None of this is part of the network file. The clamps are held by the engine
(by unit id the episode carries them across recompiles and resets, dropping a
clamp whose unit is gone); the faults live in the env (``VehicleEnv.set_faults``,
kept across resets); the breakpoints are checked after each tick, and the first
that fires pauses the run at that tick and is reported as ``paused_by``.
Everything here runs in the runtime's thread and reads the episode through its
public interface.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from finegrain.sim.faults import Faults
from finegrain.studies.explain import DecisionState, explain

from .breakpoints import BehaviorFlips, Breakpoints, TagArrives, TickFacts, UnitAbove, UnitBelow
from .edits import EditError
from .episode import LiveEpisode


class Instruments:
    """Clamps, faults and breakpoints of one live episode."""

    def __init__(self, episode: LiveEpisode) -> None:
        self.episode = episode
        self.breakpoints = Breakpoints()
        self.paused_by: dict[str, Any] | None = None

    # --- the episode's hooks ---------------------------------------------------------------------

    def new_engine(self, state: Callable[[], DecisionState], episode: bool = False) -> None:
        """The controller runs a new engine (a recompile, a rewind, or a reset: a new ``episode``): re-arm the
        breakpoints from the state now (``state``: the live snapshot, for the decision's votes)."""
        if episode:
            self.paused_by = None
        if self.breakpoints:
            self.breakpoints.rearm(self._facts(state, -1))

    def after_tick(self, steps_before: int, state: Callable[[], DecisionState]) -> bool:
        """After a control tick that began at engine step ``steps_before``: check the breakpoints; True when one
        fired (it is ``paused_by``; the caller pauses the run)."""
        hit = self.breakpoints.check(self._facts(state, steps_before)) if self.breakpoints else None
        self.episode.controller.engine.clear_arrivals()
        if hit is not None:
            self.paused_by = hit
        return hit is not None

    def played(self) -> None:
        """Play clears ``paused_by``."""
        self.paused_by = None

    # --- commands ----------------------------------------------------------------------------------

    def clamp(self, uid: str, value: float) -> None:
        c = self.episode.compiled
        if uid not in c.index:
            raise EditError(f"no unit has the id {uid!r}", path=f"units.{uid}")
        self.episode.controller.engine.clamp(c.index[uid], value)  # EngineError (a ValueError): nothing changed

    def release(self, uid: str) -> None:
        if uid not in self.episode.clamps:
            raise EditError(f"unit {uid!r} is not clamped", path=f"units.{uid}")
        self.episode.controller.engine.release(self.episode.compiled.index[uid])

    @property
    def faults(self) -> Faults:
        return self.episode.env.faults

    def set_faults(self, faults: Faults) -> None:
        """From the next VMT and drive on (ValueError for a ray the fan lacks: nothing changed)."""
        self.episode.env.set_faults(faults)  # the env keeps them across resets

    def add_breakpoint(self, bp, state: Callable[[], DecisionState]) -> int:
        net = self.episode.network
        ids = {u.id for u in net.units}
        if isinstance(bp, (UnitAbove, UnitBelow, TagArrives)) and bp.unit not in ids:
            raise EditError(f"breakpoint {bp.kind}: no unit has the id {bp.unit!r}", path="unit")
        if isinstance(bp, TagArrives) and bp.tag not in net.input_tags():
            raise EditError(f"breakpoint tag_arrives: no input emits the tag {bp.tag!r}", path="tag")
        if isinstance(bp, BehaviorFlips) and bp.behavior not in {b.id for b in net.behaviors}:
            raise EditError(f"breakpoint behavior_flips: no behavior has the id {bp.behavior!r}", path="behavior")
        return self.breakpoints.add(bp, self._facts(state, -1))

    def remove_breakpoint(self, i: int) -> None:
        if not self.breakpoints.remove(i):
            raise EditError(f"no breakpoint has the id {i}", path=f"breakpoints.{i}")

    def fields(self) -> dict[str, Any]:
        """The snapshot's fields of the experiment: faults as set, breakpoints, ``paused_by``."""
        return {"sim_faults": self.faults.model_dump(), "breakpoints": tuple(self.breakpoints.listed()),
                "paused_by": self.paused_by}

    # --- what the breakpoints read ----------------------------------------------------------------------

    def _facts(self, state: Callable[[], DecisionState], steps_before: int) -> TickFacts:
        """The state after the tick that began at engine step ``steps_before`` (-1: not a tick, nothing new)."""
        ctl, env = self.episode.controller, self.episode.env
        e, index = ctl.engine, ctl.compiled.index

        def value(uid: str, of: str) -> float:
            i = index.get(uid)
            if i is None:
                return float("nan")  # the unit is gone: never crosses
            return float(e.activations[i] if of == "activation" else e.outputs[i])

        def arrived(uid: str) -> frozenset[str]:
            i = index.get(uid)
            return frozenset() if i is None or steps_before < 0 else e.arrived_tags(i)

        fusion = [index[u.id] for u in ctl.network.group_units(_fusion_group(ctl.network))]
        decided = steps_before >= 0 and bool(fusion) and bool((e.updated_at[fusion] > steps_before).any())

        def without() -> tuple[float | None, dict[str, float | None]]:
            out = explain(state())
            return (None if out["winner"] is None else out["winner"]["heading_deg"]), out["without"]

        return TickFacts(tick=env.tick, time_s=env.metrics.time_s, chosen_deg=ctl.chosen_deg,
                         collisions=env.metrics.collisions, speed=env.speed, value=value, arrived=arrived,
                         decided=decided, without=without)


def _fusion_group(net) -> str:
    return ((net.meta or {}).get("arbitration") or {}).get("fusion_group") or "turn_choices"
