"""The live episode: the network driving the vehicle (controller and env), the run settings and the play clock.

Everything here runs in the runtime's thread. A change of network carries
every unit's state over into the new engine, and the clamps with it, and never
restarts the world (``carry_over``); a replay of the recording across that
change runs the same function, so it repeats the run bit for bit.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from finegrain.engine import BACKEND_VARIABLE, CompiledNetwork, Engine, compile_network, resolve_backend
from finegrain.model import Network
from finegrain.sim.controller import NetworkController
from finegrain.sim.env import VehicleEnv
from finegrain.sim.episode import EpisodeSettings

MAX_CATCH_UP = 10  # ticks run at once when the loop falls behind; beyond that, time is dropped


# The live engine is the one `serve --engine` names (default auto: the compiled kernel, which notes what each
# unit's last update used, the tags that arrived and holds clamps as the numpy engine does: test_parity).
def live_backend() -> str:
    return resolve_backend(os.environ.get(BACKEND_VARIABLE) or None)


def carry_over(env: VehicleEnv, ctl: NetworkController, network: Network,
               compiled: CompiledNetwork) -> dict[str, Any]:
    """Drive ``network`` (``compiled``) from now on: a new engine in which every unit that still exists keeps
    its state and its clamp; the env senses with the network's fan and pursues the goal when it has GRADIENT
    FIELD inputs. Returns the observation the next tick acts on."""
    old = ctl.engine
    held = {old.compiled.unit_ids[i]: v for i, v in old.clamps.items()}
    ctl.use(network, compiled, Engine(compiled, state=old.export_state(), backend=ctl.engine_backend))
    for uid, v in held.items():  # a clamped input emits its tag again, as when it was clamped
        if uid in compiled.index:
            ctl.engine.clamp(compiled.index[uid], v)
    env.set_headings(ctl.headings_deg)
    env.set_pursue_goal(ctl.pursues_goal)
    return env.observation()


@dataclass(frozen=True)
class TickOutcome:
    """One control tick as it went: the action, the engine's steps and the world's collisions before it, and
    whether the episode ended; ``fault`` when the network or the world raised (the run paused)."""

    action: np.ndarray | None
    steps_before: int
    collisions_before: int
    ended: bool = False
    fault: str | None = None


class LiveEpisode:
    """The running episode: network, controller, env, the observation the next tick acts on, run settings,
    the play state and its clock, and the counters (overruns, faults)."""

    settings: EpisodeSettings
    seed: int
    controller: NetworkController
    env: VehicleEnv
    obs: dict[str, Any]
    steps_before: int  # network steps of this episode run by engines replaced since (edits)

    def __init__(self, network: Network, settings: EpisodeSettings, seed: int, speed_factor: float, playing: bool):
        self.speed_factor, self.playing = speed_factor, playing
        self.load(network, settings, seed)
        self.overruns = 0  # times the loop fell more than MAX_CATCH_UP ticks behind
        self.faults = 0  # control ticks that raised
        self.last_fault: str | None = None
        self.ticks_run = 0
        self.next_tick = time.monotonic()

    @property
    def network(self) -> Network:
        return self.controller.network

    @property
    def compiled(self) -> CompiledNetwork:
        return self.controller.compiled

    @property
    def step(self) -> int:
        """Network steps since the reset."""
        return self.steps_before + self.controller.engine.steps

    @property
    def clamps(self) -> dict[str, float]:
        """Unit id -> the value it is held at (the engine holds them; kept across recompiles and resets)."""
        ids = self.compiled.unit_ids
        return {ids[i]: v for i, v in self.controller.engine.clamps.items()}

    # --- changes ------------------------------------------------------------------------------

    def run_network(self, network: Network, arbitration: str | None = None) -> None:
        """Run ``network`` from now on, under ``arbitration`` (default: the settings'), the state carried over.
        A network that does not compile changes nothing (``CompileError``)."""
        arbitration = arbitration or self.settings.arbitration
        compiled = compile_network(network, arbitration=arbitration)  # raises: nothing changed
        steps = self.controller.engine.steps
        self.obs = carry_over(self.env, self.controller, network, compiled)
        self.steps_before += steps  # a new engine counts from 0: the episode's count goes on
        if arbitration != self.settings.arbitration:
            self.settings = replace(self.settings, arbitration=arbitration)

    def load(self, network: Network, settings: EpisodeSettings, seed: int) -> None:
        """Episode ``seed`` of ``network`` under ``settings`` (all of them: the time limit, the stuck rule, the map,
        noise, faults), from its start, exactly as a headless run makes it: no clamps, a new world."""
        self.settings, self.seed = settings, seed
        self.controller = NetworkController(network, settings, strict=False, engine_backend=live_backend())
        self.env = VehicleEnv(replace(settings, pursue_goal=self.controller.pursues_goal),
                              headings_deg=self.controller.headings_deg)
        self.obs, _ = self.env.reset(seed=seed)
        self.controller.reset()
        self.steps_before = 0

    def new_episode(self, seed: int, options: dict[str, Any]) -> None:
        """Episode ``seed`` from its start (``options``: a new scenario or difficulty); the clamps are held on."""
        held = self.clamps
        self.seed = seed
        if options:
            self.settings = replace(self.settings, **options)
        self.obs, _ = self.env.reset(seed=seed, options=options)
        self.controller.reset()
        index = self.compiled.index
        for uid, v in held.items():
            self.controller.engine.clamp(index[uid], v)
        self.steps_before = 0

    def restore(self, env: VehicleEnv, controller: NetworkController, obs: dict[str, Any], steps_before: int) -> None:
        """Go on from a replayed state (a rewind)."""
        self.env, self.controller, self.obs, self.steps_before = env, controller, obs, steps_before

    def set_playing(self, on: bool) -> None:
        if on and self.env.ended:  # Play after the end: a new episode of the same seed
            self.new_episode(self.seed, {})
        self.playing = on
        self.next_tick = time.monotonic()

    # --- running ------------------------------------------------------------------------------

    def tick(self) -> TickOutcome | None:
        """Run one control tick (None: the episode is over, the run paused)."""
        env, ctl = self.env, self.controller
        if env.ended:
            self.playing = False  # the episode is over (goal); reset to go again
            return None
        assert env.world is not None, "VehicleEnv: reset() first"
        steps, collisions = ctl.engine.steps, env.world.collisions
        try:
            action = ctl.act(self.obs)
            self.obs, _, terminated, truncated, _ = env.step(action)
        except Exception as exc:  # a fault in the network or the world: report it, pause, keep serving
            self.faults += 1
            self.last_fault = f"tick {env.tick}: {type(exc).__name__}: {exc}"
            self.playing = False
            ctl.ticks = env.tick  # the controller's count of ticks goes on from the env's
            return TickOutcome(None, steps, collisions, fault=self.last_fault)
        self.ticks_run += 1
        if terminated or truncated:
            self.playing = False
        return TickOutcome(action, steps, collisions, ended=terminated or truncated)

    def wait_s(self) -> float:
        """How long the loop may wait for a command before the next tick is due."""
        return max(0.0, self.next_tick - time.monotonic()) if self.playing else 0.25

    def due_ticks(self) -> int:
        """Ticks due now in real time at the speed factor (0: none yet); at most ``MAX_CATCH_UP`` are run and
        the rest of the time is dropped (an overrun)."""
        if not self.playing or time.monotonic() < self.next_tick:
            return 0
        interval = self.settings.dt / self.speed_factor
        due = int((time.monotonic() - self.next_tick) / interval) + 1
        self.next_tick += due * interval
        if due > MAX_CATCH_UP:
            self.overruns += 1
        return min(due, MAX_CATCH_UP)

