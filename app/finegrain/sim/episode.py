"""An episode's settings and metrics, and the loop that runs a policy on the environment.

``VehicleEnv`` (finegrain/sim/env.py) is the world as a gymnasium environment;
``NetworkController`` (finegrain/sim/controller.py) is the behavior network as a
policy. ``run_episode`` runs any policy, an object with ``act(obs) ->
action`` (and optionally ``reset()`` and ``episode_metrics()``), through the
same API, so a user's policy and the network are compared on the same seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from finegrain.model.constants import DEFAULT_ARBITRATION

from .faults import Faults


@dataclass(frozen=True)
class EpisodeSettings:
    scenario: str = "random"
    difficulty: str = "default"
    arbitration: str = DEFAULT_ARBITRATION  # the network controller's; ignored by other policies
    max_time: float = 300.0  # s: truncated after this
    dt: float = 0.05  # control period, s
    substeps: int = 4  # physics steps per control period
    vmt_every: int = 10  # control ticks per VMT (2 Hz at 20 Hz)
    sensor_range: float = 20.0  # m
    steps_per_tick: int | None = None  # network controller: None settles the network every tick
    gradient: str = "direction"  # or "per_heading": the paper's planned improvement
    # the planner's map: "learn" (what the VMT sees enters it), "static" (known obstacles) or "full" (a diagnostic:
    # every obstacle, known or not, from the start; it learns too)
    map: str = "learn"
    vmt_noise: float = 0.0  # standard deviation of range noise, m
    vmt_dropout: float = 0.0  # chance that a VMT is lost
    goal_radius: float = 2.5  # m: terminated within this of the goal
    stuck_time: float = 40.0  # s without 1 m of progress toward the goal: truncated (when the goal is pursued)
    # what progress is: "geodesic" (the shortest path to the goal around every obstacle of the true terrain, known
    # to the simulator, not to the vehicle: leaving a dead end is progress) or "straight" (the straight line, the
    # rule before issue 27, kept to reproduce the figures measured under it)
    stuck_rule: str = "geodesic"
    pursue_goal: bool = True  # the gradient field is observed and the goal ends the episode; else wander
    collision_penalty: float = 10.0  # reward lost per new contact with an obstacle
    goal_reward: float = 10.0  # reward on reaching the goal
    faults: Faults | None = None  # injected faults (finegrain/sim/faults.py); None: none


@dataclass
class Metrics:
    reached_goal: bool = False
    collisions: int = 0
    time_s: float = 0.0
    path_length_m: float = 0.0
    min_clearance_m: float = math.inf
    mean_speed_mps: float = 0.0
    vmt_count: int = 0
    clipped_inputs: int = 0  # sensor values the network controller's engine clipped to [-1, 1] (the policy's count)
    end: str = "running"
    stuck_reason: str | None = None  # an episode that ended "stuck": "standstill" or "no_progress"
    longest_standstill_s: float = 0.0  # the longest time within 0.3 m of one place (sim/watch.py)
    longest_alternation_s: float = 0.0  # the longest run of turn commands that change side every tick
    revisit_share: float = 0.0  # of the path, the share driven again over cells left more than 5 s before
    failure_tick: int | None = None  # where the failure began: the last progress, the standstill's start, or the
    # first collision of an episode that reached the goal; None for a clean success

    def as_dict(self) -> dict:
        """Rounded for reports; written out rather than ``dataclasses.asdict``, as the env gives it every tick."""
        return {"reached_goal": self.reached_goal, "collisions": self.collisions, "time_s": round(self.time_s, 4),
                "path_length_m": round(self.path_length_m, 4),
                "min_clearance_m": None if math.isinf(self.min_clearance_m) else round(self.min_clearance_m, 4),
                "mean_speed_mps": round(self.mean_speed_mps, 4), "vmt_count": self.vmt_count,
                "clipped_inputs": self.clipped_inputs, "end": self.end, "stuck_reason": self.stuck_reason,
                "longest_standstill_s": round(self.longest_standstill_s, 4),
                "longest_alternation_s": round(self.longest_alternation_s, 4),
                "revisit_share": round(self.revisit_share, 4), "failure_tick": self.failure_tick}


class Policy(Protocol):
    """What drives the vehicle: ``act(obs) -> action`` in the env's spaces. Optional: ``reset()`` at the
    start of each episode, ``episode_metrics() -> dict`` merged into the episode's metrics."""

    def act(self, obs: dict[str, Any]) -> Any: ...


def run_episode(env, policy: Policy, seed: int | None = None, options: dict[str, Any] | None = None,
                on_step: Callable[[], None] | None = None) -> dict[str, Any]:
    """Reset ``env`` with ``seed``, let ``policy`` act until the episode is terminated or truncated, and
    return its metrics (``Metrics.as_dict`` with what the policy adds). ``on_step`` is called after each step."""
    obs, info = env.reset(seed=seed, options=options)
    reset = getattr(policy, "reset", None)  # optional, so not in the Protocol
    if callable(reset):
        reset()
    while True:
        obs, _reward, terminated, truncated, info = env.step(policy.act(obs))
        if on_step is not None:
            on_step()
        if terminated or truncated:
            break
    metrics = dict(info["metrics"])
    episode_metrics = getattr(policy, "episode_metrics", None)
    if callable(episode_metrics):
        metrics.update(episode_metrics())
    return metrics
