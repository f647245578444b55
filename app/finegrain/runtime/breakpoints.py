"""Breakpoints: conditions checked after every control tick; the first that holds pauses the run at that tick.

Each kind is one model of a discriminated union on ``kind`` with the fields
it needs. Conditions fire on a change, never on a level: a unit *crosses*
a value (it was not above it after the previous tick, or when the breakpoint
was set, and is now); the chosen turn *changes*; a collision *begins*; the
vehicle *has stood* still for so long (once per stop); a tag *arrives* at a
unit in this tick; a behavior's votes *flip* the winner at a new decision
(without them another heading would have won).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field


class _Kind(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TurnChanges(_Kind):
    """The chosen turn differs from the previous tick's."""

    kind: Literal["turn_changes"]


class UnitAbove(_Kind):
    """``unit``'s output (or activation) rises above ``value``."""

    kind: Literal["unit_above"]
    unit: str = Field(min_length=1)
    value: float = Field(ge=-1.0, le=1.0)
    of: Literal["output", "activation"] = "output"


class UnitBelow(_Kind):
    """``unit``'s output (or activation) falls below ``value``."""

    kind: Literal["unit_below"]
    unit: str = Field(min_length=1)
    value: float = Field(ge=-1.0, le=1.0)
    of: Literal["output", "activation"] = "output"


class TagArrives(_Kind):
    """``tag`` reaches ``unit`` along a forward link."""

    kind: Literal["tag_arrives"]
    unit: str = Field(min_length=1)
    tag: str = Field(min_length=1)


class Collision(_Kind):
    """A new contact with an obstacle."""

    kind: Literal["collision"]


class Stopped(_Kind):
    """The vehicle has stood still for ``seconds``: within 0.3 m of where it began (``VehicleEnv.standstill_s``,
    the detector of the episode's stuck reason), however it turns or creeps there."""

    kind: Literal["stopped"]
    seconds: float = Field(gt=0.0, le=3600.0)


class BehaviorFlips(_Kind):
    """At a new decision, ``behavior``'s votes make the winner: without them another heading would win."""

    kind: Literal["behavior_flips"]
    behavior: str = Field(min_length=1)


Breakpoint = Annotated[Union[TurnChanges, UnitAbove, UnitBelow, TagArrives, Collision, Stopped, BehaviorFlips],
                       Field(discriminator="kind")]
KINDS = ("turn_changes", "unit_above", "unit_below", "tag_arrives", "collision", "stopped", "behavior_flips")


@dataclass
class TickFacts:
    """What the checks read after a tick (lazy where it costs)."""

    tick: int
    time_s: float
    chosen_deg: float
    collisions: int
    standstill_s: float  # how long the vehicle has stood still now (0 while it moves)
    value: Callable[[str, str], float]  # (unit id, "output" | "activation") -> value now
    arrived: Callable[[str], frozenset[str]]  # unit id -> tags that reached it in this tick
    decided: bool  # the fusion group updated in this tick
    without: Callable[[], tuple[float | None, dict[str, float | None]]]  # (winner's heading, heading without b)


class Breakpoints:
    """The breakpoints of one runtime and what each last saw. Used in the runtime's thread only."""

    def __init__(self) -> None:
        self._ids = itertools.count(1)
        self._all: dict[int, Breakpoint] = {}
        self._seen: dict[int, object] = {}  # per breakpoint: the value, turn or count after the last tick

    def add(self, bp: Breakpoint, facts: TickFacts) -> int:
        """Set ``bp``, armed from the state ``facts`` describes (a value already above does not fire)."""
        i = next(self._ids)
        self._all[i] = bp
        self._seen[i] = self._observe(bp, facts, None)
        return i

    def remove(self, i: int) -> bool:
        self._seen.pop(i, None)
        return self._all.pop(i, None) is not None

    def listed(self) -> list[dict]:
        return [{"id": i, **bp.model_dump()} for i, bp in self._all.items()]

    def __bool__(self) -> bool:
        return bool(self._all)

    def rearm(self, facts: TickFacts) -> None:
        """A new episode (or a recompile): what each breakpoint compares against starts from now."""
        for i, bp in self._all.items():
            self._seen[i] = self._observe(bp, facts, None)

    def check(self, facts: TickFacts) -> dict | None:
        """After a tick: the first breakpoint whose condition holds, as ``{"id", "kind", "tick", "text"}``."""
        hit = None
        for i, bp in self._all.items():
            before = self._seen.get(i)
            now = self._observe(bp, facts, before)
            self._seen[i] = now
            text = None if hit else _fires(bp, before, now, facts)
            if text:
                hit = {"id": i, "kind": bp.kind, "tick": facts.tick, "text": text}
        return hit

    @staticmethod
    def _observe(bp: BaseModel, f: TickFacts, before: object) -> object:
        if isinstance(bp, TurnChanges):
            return f.chosen_deg
        if isinstance(bp, (UnitAbove, UnitBelow)):
            return f.value(bp.unit, bp.of)
        if isinstance(bp, Collision):
            return f.collisions
        if isinstance(bp, Stopped):  # (time the standstill began or None, fired for this standstill)
            if f.standstill_s <= 0.0:
                return (None, False)
            since = round(f.time_s - f.standstill_s, 6)
            fired = isinstance(before, tuple) and before[0] == since and before[1]
            return (since, fired or f.standstill_s >= bp.seconds - 1e-9)
        return None


def _fires(bp: BaseModel, before: object, now: object, f: TickFacts) -> str | None:
    """Why ``bp`` fires after this tick, or None."""
    if isinstance(bp, TurnChanges) and before is not None and now != before:
        return f"the chosen turn changed from {before:+g} to {now:+g} deg at tick {f.tick}"
    if isinstance(bp, UnitAbove) and isinstance(before, float) and isinstance(now, float) and before <= bp.value < now:
        return f"{bp.unit}'s {bp.of} rose above {bp.value:g} ({before:+.3f} to {now:+.3f}) at tick {f.tick}"
    if isinstance(bp, UnitBelow) and isinstance(before, float) and isinstance(now, float) and before >= bp.value > now:
        return f"{bp.unit}'s {bp.of} fell below {bp.value:g} ({before:+.3f} to {now:+.3f}) at tick {f.tick}"
    if isinstance(bp, Collision) and isinstance(before, int) and isinstance(now, int) and now > before:
        return f"collision {now} began at tick {f.tick}"
    if isinstance(bp, Stopped) and isinstance(now, tuple) and now[1] and not (isinstance(before, tuple) and before[1]):
        return (f"the vehicle has stood still (within 0.3 m) for {f.standstill_s:.2f} s (since t = {now[0]:.2f} s) "
                f"at tick {f.tick}")
    if isinstance(bp, TagArrives) and bp.tag in f.arrived(bp.unit):
        return f"tag {bp.tag!r} arrived at {bp.unit} at tick {f.tick}"
    if isinstance(bp, BehaviorFlips) and f.decided:
        winner, without = f.without()
        alt = without.get(bp.behavior, winner)
        if winner is not None and alt != winner:
            return (f"{bp.behavior}'s votes chose {winner:+g} deg at tick {f.tick}; without them "
                    f"{alt:+g} deg would have won")
    return None
