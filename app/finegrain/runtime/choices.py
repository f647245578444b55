"""What a run can be set to: the choices the UI offers, read from the simulation and the shared literals."""

from __future__ import annotations

from dataclasses import dataclass

from finegrain.model.constants import ARBITRATIONS, SPEED_FACTOR_RANGE
from finegrain.sim.scenarios import SCENARIOS
from finegrain.sim.terrain import DIFFICULTIES


@dataclass(frozen=True)
class RunChoices:
    """The names ``Runtime.reset`` and ``Runtime.settings`` accept, and the speed factors they allow."""

    scenarios: tuple[str, ...]
    difficulties: tuple[str, ...]
    arbitrations: tuple[str, ...]
    speed_factor_range: tuple[float, float]  # (lowest, highest), both allowed


RUN_CHOICES = RunChoices(scenarios=tuple(SCENARIOS), difficulties=tuple(DIFFICULTIES),
                         arbitrations=tuple(ARBITRATIONS),
                         speed_factor_range=(float(SPEED_FACTOR_RANGE[0]), float(SPEED_FACTOR_RANGE[1])))
