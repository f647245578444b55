"""What an episode's trajectory says about how it went: standstills, alternating turns, revisited path.

One detector for every place that asks whether the vehicle stands still (the episode's stuck reason and its
``longest_standstill_s``, the network controller's open standstill, the runtime's ``stopped`` breakpoint): the
vehicle stands still while it stays within ``STILL_RADIUS_M`` of where the standstill began, whatever it is told
to do, so an oscillation in place (speed near 0 while the choice flips) counts. A standstill of
``STANDSTILL_S`` or more is what the studies call a standstill.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STILL_RADIUS_M = 0.3  # within this of where it began, the vehicle stands still
STANDSTILL_S = 10.0  # a standstill this long is reported as one (an episode's stuck reason)
ALTERNATING_TURN = 0.05  # a turn command at least this large (a fraction of the widest turn) has a side
REVISIT_CELL_M = 1.0  # the path's cells
REVISIT_GAP_S = 5.0  # a cell entered again after this long is revisited path (not the same pass)


@dataclass(frozen=True)
class WatchState:
    anchor: tuple[float, float] | None
    still_since: int
    longest_still: int
    longest_still_from: int
    turn_side: int
    alternating: int
    longest_alternating: int
    cells: tuple[tuple[tuple[int, int], int], ...]
    revisited_m: float
    first_collision: int | None


class EpisodeWatch:
    """Fed each control tick's position, turn command and collision count; counts in ticks."""

    STATIC = frozenset({"dt"})
    DERIVED: frozenset[str] = frozenset()

    def __init__(self, dt: float, state: WatchState | None = None):
        self.dt = dt
        self.restore(state if state is not None else WatchState(None, 0, 0, 0, 0, 0, 0, (), 0.0, None))

    def state(self) -> WatchState:
        return WatchState(self._anchor, self._still_since, self._longest_still, self._longest_still_from,
                          self._turn_side, self._alternating, self._longest_alternating, tuple(self._cells.items()),
                          self._revisited_m, self._first_collision)

    def restore(self, state: WatchState) -> None:
        self._anchor, self._still_since = state.anchor, state.still_since
        self._longest_still, self._longest_still_from = state.longest_still, state.longest_still_from
        self._turn_side, self._alternating = state.turn_side, state.alternating
        self._longest_alternating = state.longest_alternating
        self._cells = dict(state.cells)
        self._revisited_m, self._first_collision = state.revisited_m, state.first_collision

    def start(self, xy: tuple[float, float]) -> None:
        self.restore(WatchState(xy, 0, 0, 0, 0, 0, 0, ((self._cell(xy), 0),), 0.0, None))

    @staticmethod
    def _cell(xy: tuple[float, float]) -> tuple[int, int]:
        return int(xy[0] // REVISIT_CELL_M), int(xy[1] // REVISIT_CELL_M)

    def tick(self, tick: int, xy: tuple[float, float], moved: float, turn: float, collisions_before: int,
             collisions: int) -> None:
        if self._anchor is None or math.dist(xy, self._anchor) > STILL_RADIUS_M:
            self._anchor, self._still_since = xy, tick
        elif tick - self._still_since > self._longest_still:
            self._longest_still, self._longest_still_from = tick - self._still_since, self._still_since
        side = 0 if abs(turn) < ALTERNATING_TURN else (1 if turn > 0 else -1)
        self._alternating = self._alternating + 1 if side and side == -self._turn_side else 0
        self._longest_alternating = max(self._longest_alternating, self._alternating)
        self._turn_side = side
        cell = self._cell(xy)
        last = self._cells.get(cell)
        if last is not None and (tick - last) * self.dt > REVISIT_GAP_S:
            self._revisited_m += moved
        self._cells[cell] = tick
        if collisions > collisions_before and self._first_collision is None:
            self._first_collision = tick

    def still_s(self, tick: int) -> float:
        """How long the vehicle has stood still now (0 while it moves)."""
        return (tick - self._still_since) * self.dt

    def still_since(self) -> int:
        return self._still_since

    def longest_standstill_s(self) -> float:
        return self._longest_still * self.dt

    def longest_alternation_s(self) -> float:
        return self._longest_alternating * self.dt

    def revisit_share(self, path_m: float) -> float:
        return self._revisited_m / path_m if path_m > 0 else 0.0

    @property
    def first_collision(self) -> int | None:
        return self._first_collision
