"""The runtime's experiment settings: clamps, faults and breakpoints, and what explaining reads of the state.

None of this is part of the network file. ``Lab`` lives in the runtime's
thread beside the engine and the world (``Runtime`` calls it at the few
points named below) and keeps:

- clamps by unit id: held on every engine the runtime makes (a recompile, a
  reset), dropped when their unit is gone;
- the breakpoints, checked after each tick; the first that fires pauses the
  run at that tick and is reported as ``paused_by``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from finegrain.studies.explain import explain

from .breakpoints import BehaviorFlips, Breakpoints, TagArrives, TickFacts, UnitAbove, UnitBelow
from .edits import EditError

if TYPE_CHECKING:
    from .runtime import Runtime


class Lab:
    """Clamps and breakpoints, for one runtime."""

    def __init__(self) -> None:
        self.clamps: dict[str, float] = {}
        self.breakpoints = Breakpoints()
        self.paused_by: dict[str, Any] | None = None
        self.broke = False  # a breakpoint fired in the last tick

    # --- the runtime's hooks ---------------------------------------------------------------------

    def new_engine(self, rt: Runtime, episode: bool = False) -> None:
        """The controller runs a new engine (a recompile, or a reset: a new ``episode``): hold the clamps on
        it, and re-arm the breakpoints from the state now."""
        if episode:
            self.paused_by = None
        e, index = rt._controller.engine, rt._controller.compiled.index
        self.clamps = {uid: v for uid, v in self.clamps.items() if uid in index}
        for uid, v in self.clamps.items():
            e.clamp(index[uid], v)
        if self.breakpoints:
            self.breakpoints.rearm(self._facts(rt, -1))

    def after_tick(self, rt: Runtime, before: int) -> None:
        """After a control tick that began at engine step ``before``: check the breakpoints (pausing at the
        first that fires)."""
        e = rt._controller.engine
        self.broke = False
        if self.breakpoints:
            hit = self.breakpoints.check(self._facts(rt, before))
            if hit is not None:
                self.paused_by, self.broke = hit, True
                rt._playing = False
        e.clear_arrivals()

    def snapshot_fields(self, rt: Runtime) -> dict[str, Any]:
        e = rt._controller.engine
        at = e.updated_at
        tick = rt._controller.updated_tick.copy()
        contrib = e.last_contributions()
        for a in (at, tick, contrib):
            a.setflags(write=False)
        return {"updated_at": at, "updated_tick": tick, "last_contributions": contrib, "clamps": dict(self.clamps),
                "sim_faults": rt._env.faults.model_dump(), "breakpoints": tuple(self.breakpoints.listed()),
                "paused_by": self.paused_by}

    # --- commands (run in the runtime's thread) --------------------------------------------------------

    def clamp(self, rt: Runtime, uid: str, value: float) -> None:
        c = rt._controller.compiled
        if uid not in c.index:
            raise EditError(f"no unit has the id {uid!r}", path=f"units.{uid}")
        rt._controller.engine.clamp(c.index[uid], value)  # EngineError (a ValueError): nothing changed
        self.clamps[uid] = float(value)

    def clamps_of(self, ctl) -> None:
        """Take the clamps from ``ctl``'s engine (a rewind: the state, clamps included, as it was then)."""
        ids = ctl.compiled.unit_ids
        self.clamps = {ids[i]: v for i, v in ctl.engine.clamps.items()}

    def release(self, rt: Runtime, uid: str) -> None:
        c = rt._controller.compiled
        if uid not in self.clamps:
            raise EditError(f"unit {uid!r} is not clamped", path=f"units.{uid}")
        del self.clamps[uid]
        rt._controller.engine.release(c.index[uid])

    def add_breakpoint(self, rt: Runtime, bp) -> int:
        net = rt._network
        ids = {u.id for u in net.units}
        if isinstance(bp, (UnitAbove, UnitBelow, TagArrives)) and bp.unit not in ids:
            raise EditError(f"breakpoint {bp.kind}: no unit has the id {bp.unit!r}", path="unit")
        if isinstance(bp, TagArrives) and bp.tag not in net.input_tags():
            raise EditError(f"breakpoint tag_arrives: no input emits the tag {bp.tag!r}", path="tag")
        if isinstance(bp, BehaviorFlips) and bp.behavior not in {b.id for b in net.behaviors}:
            raise EditError(f"breakpoint behavior_flips: no behavior has the id {bp.behavior!r}", path="behavior")
        return self.breakpoints.add(bp, self._facts(rt, -1))

    def remove_breakpoint(self, i: int) -> None:
        if not self.breakpoints.remove(i):
            raise EditError(f"no breakpoint has the id {i}", path=f"breakpoints.{i}")

    # --- what the breakpoints read ----------------------------------------------------------------------

    def _facts(self, rt: Runtime, steps_before: int) -> TickFacts:
        """The state after the tick that began at engine step ``steps_before`` (-1: not a tick, nothing new)."""
        ctl, env = rt._controller, rt._env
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
            out = explain(rt._make_snapshot())
            return (None if out["winner"] is None else out["winner"]["heading_deg"]), out["without"]

        return TickFacts(tick=env.tick, time_s=env.metrics.time_s, chosen_deg=ctl.chosen_deg,
                         collisions=env.metrics.collisions, speed=env.speed, value=value, arrived=arrived,
                         decided=decided, without=without)


def _fusion_group(net) -> str:
    return ((net.meta or {}).get("arbitration") or {}).get("fusion_group") or "turn_choices"
