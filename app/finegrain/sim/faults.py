"""Faults injected into the vehicle: dead, stuck and noisy VMT rays, lost and delayed VMTs, a biased or weak motor.

``Faults`` is plain data (set live through the runtime, ``PUT /api/sim/faults``,
or for a whole run with ``--faults FILE.json``); ``FaultInjector`` applies it
inside ``VehicleEnv``, with its own generator seeded from the episode's seed,
so a faulty episode replays exactly and switching faults on does not change
the draws of the settings' own ``vmt_noise`` and ``vmt_dropout``.

Rays are named by their index k in the network's fan (``meta.headings_deg``,
the ray of ``length.k``). What each fault does to a VMT, in this order:
dead rays read as blocked at 0 m or as clear (the full range, not blocked);
a stuck ray repeats what it read at the first VMT after it stuck; noise is
added to every other ray's distance (clipped to the range). A lost VMT never
arrives; a delayed one arrives ``vmt_delay_ticks`` control ticks after it was
taken, so the vehicle acts on it from wherever it is by then.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .state import GeneratorState


class Faults(BaseModel):
    """What is wrong with the vehicle. Every field defaults to "nothing wrong"."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)  # as the format

    dead_blocked: list[int] = Field(default=[], description="rays (heading index k) that read blocked at 0 m")
    dead_clear: list[int] = Field(default=[], description="rays that read clear: the full range, not blocked")
    stuck: list[int] = Field(default=[], description="rays that repeat the reading of the first VMT after they stuck")
    range_noise_m: float = Field(default=0.0, ge=0.0, le=20.0,
                                 description="standard deviation of noise added to every ray's distance, m")
    dropout: float = Field(default=0.0, ge=0.0, le=1.0, description="chance that a VMT is lost")
    vmt_delay_ticks: int = Field(default=0, ge=0, le=200,
                                 description="control ticks between taking a VMT and the vehicle receiving it")
    turn_scale: float = Field(default=1.0, ge=0.0, le=2.0,
                              description="the motor's turn rate scaled (below 1: a weak steering motor)")
    turn_bias_deg_s: float = Field(default=0.0, ge=-90.0, le=90.0,
                                   description="a turn the motor adds whatever it is told, deg/s (+: to the left)")
    speed_scale: float = Field(default=1.0, ge=0.0, le=1.0,
                               description="the drive's speed scaled (below 1: a weak drive motor)")

    @model_validator(mode="after")
    def _rays(self) -> "Faults":
        for name in ("dead_blocked", "dead_clear", "stuck"):
            bad = [k for k in getattr(self, name) if k < 0]
            if bad:
                raise ValueError(f"{name}: ray indices are 0 or more, got {bad[0]}")
        both = set(self.dead_blocked) & set(self.dead_clear)
        if both:
            raise ValueError(f"ray {min(both)} is in both dead_blocked and dead_clear")
        return self

    @property
    def any(self) -> bool:
        return self != _NONE

    def check_fan(self, k: int) -> None:
        """Refuse rays that the fan of ``k`` headings does not have (ValueError naming the field)."""
        for name in ("dead_blocked", "dead_clear", "stuck"):
            bad = [r for r in getattr(self, name) if r >= k]
            if bad:
                raise ValueError(f"faults.{name}: ray {bad[0]} is not in the fan of {k} headings (0 to {k - 1})")


_NONE = Faults()  # nothing wrong (frozen: one for every comparison, asked at every VMT)


@dataclass(frozen=True)
class InjectorState:
    """A ``FaultInjector``'s state: the faults, its generator, what each stuck ray read, and the VMTs in transit
    (``(tick due, reading)``; a reading is never changed once sent)."""

    faults: Faults
    rng: GeneratorState
    stuck: tuple[tuple[int, tuple[float, bool]], ...]
    transit: tuple[tuple[int, tuple], ...]


class FaultInjector:
    """Applies ``Faults`` to one episode's VMTs and motor commands. Owned by one ``VehicleEnv``."""

    def __init__(self, faults: Faults | None = None):
        self.faults = faults if faults is not None else Faults()
        self.reset(0)

    def reset(self, seed: int) -> None:
        """A new episode: a generator from its seed, nothing stuck, nothing in transit."""
        self.rng = np.random.default_rng([seed, 15])
        self._stuck: dict[int, tuple[float, bool]] = {}
        self._transit: deque = deque()  # (tick due, reading) of delayed VMTs

    def state(self) -> InjectorState:
        return InjectorState(self.faults, GeneratorState.of(self.rng), tuple(self._stuck.items()),
                             tuple(self._transit))

    def restore(self, state: InjectorState) -> None:
        self.faults, self.rng = state.faults, state.rng.generator()
        self._stuck, self._transit = dict(state.stuck), deque(state.transit)

    def set(self, faults: Faults) -> None:
        """Other faults from now on; rays that are no longer stuck forget what they read."""
        self._stuck = {k: v for k, v in self._stuck.items() if k in faults.stuck}
        self.faults = faults

    def lost(self) -> bool:
        """Whether this VMT is lost (one draw only while dropout is set)."""
        p = self.faults.dropout
        return bool(p) and self.rng.random() < p

    def reading(self, distance: np.ndarray, blocked: np.ndarray, range_m: float) -> tuple[np.ndarray, np.ndarray]:
        """What the rays report for a VMT that measured ``distance`` (m) and ``blocked``."""
        f = self.faults
        d, b = np.array(distance, dtype=np.float64), np.array(blocked, dtype=bool)
        k = d.size
        if f.range_noise_m:
            d = np.clip(d + self.rng.normal(0.0, f.range_noise_m, k), 0.0, range_m)
        for r in f.stuck:
            if r < k:
                d[r], b[r] = self._stuck.setdefault(r, (float(d[r]), bool(b[r])))
        dead_b, dead_c = [r for r in f.dead_blocked if r < k], [r for r in f.dead_clear if r < k]
        d[dead_b], b[dead_b] = 0.0, True
        d[dead_c], b[dead_c] = range_m, False
        return d, b

    def send(self, tick: int, reading) -> None:
        """A VMT taken at ``tick``, on its way to the vehicle."""
        self._transit.append((tick + self.faults.vmt_delay_ticks, reading))

    def arrived(self, tick: int):
        """The newest VMT due by ``tick`` (older ones due too are superseded), or None."""
        out = None
        while self._transit and self._transit[0][0] <= tick:
            out = self._transit.popleft()[1]
        return out

    def motor(self) -> tuple[float, float, float]:
        """(turn rate scale, turn rate added in rad/s, speed scale)."""
        f = self.faults
        return f.turn_scale, math.radians(f.turn_bias_deg_s), f.speed_scale
