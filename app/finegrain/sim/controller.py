"""Policies for ``VehicleEnv``: the behavior network as a controller, and a random baseline.

``NetworkController`` owns an ``Engine``. Each ``act(obs)``: on a new VMT it
sets LENGTH (distance over the sensor range), OBSTACLE and PROGRESS (when
the network has it: ESCAPE, level 3); it sets MOVEMENT and GRADIENT FIELD
every tick; the network runs until no tag is in flight
(``settle``, the default) or a fixed number of steps; CHOSEN TURN (latched
between VMTs by TURN CHOICES) gives the heading to turn to, relative to the
vehicle's heading when the VMT was taken, held until the next VMT; SPEED
times the maximum speed is the speed. Nothing else: slowing for a sharp turn
is the network's (TURN SPEED), and the world's only limits are the vehicle's
turn rate, acceleration and braking.

It also watches for a freeze: the longest time the vehicle stood still (within 0.3 m of one place, the
detector of ``watch.py``) while some heading's SAFE PATH was above ``OPEN_SAFE_PATH`` (``open_standstill_s``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from finegrain.engine import CompiledNetwork, CompileError, Engine, compile_network
from finegrain.engine.engine import EngineState
from finegrain.model import Network

from .env import VehicleEnv
from .episode import EpisodeSettings
from .state import frozen
from .watch import STILL_RADIUS_M

REQUIRED_GROUPS = ("length", "obstacle", "chosen_turn")
OPEN_SAFE_PATH = 0.2  # a way is open while some heading's SAFE PATH is above this


class NetworkMismatch(ValueError):
    """The network lacks what the vehicle needs (groups, units, headings)."""


def network_problems(network: Network) -> list[str]:
    """What keeps the vehicle from being driven by ``network`` (empty when nothing does)."""
    missing = [g for g in REQUIRED_GROUPS if not network.group_units(g)]
    if "speed" not in {u.id for u in network.units}:
        missing.append("speed (unit)")
    heads = (network.meta or {}).get("headings_deg")
    k = len(network.group_units("length"))
    problems = [f"lacks what the vehicle needs: {', '.join(missing)}"] if missing else []
    if k and (not isinstance(heads, list) or len(heads) != k):
        problems.append(f"meta.headings_deg must list one heading per LENGTH unit ({k})")
    for gid in ("obstacle", "chosen_turn", "gradient_field"):
        n = len(network.group_units(gid))
        if n and k and n != k:
            problems.append(f"group {gid!r} has {n} units, LENGTH has {k}")
    return problems


def _group_index(net: Network, compiled: CompiledNetwork, gid: str) -> np.ndarray:
    return np.array([compiled.index[u.id] for u in net.group_units(gid)], dtype=np.intp)


@dataclass(frozen=True)
class ControllerState:
    """A ``NetworkController``'s state: what it was made with (settings, strictness, the engines' backend), its
    engine's state, the tick of each unit's last update, the held heading, the last command and readings, and
    the counters. Not the network it drives: ``from_state`` is given it (the recording keeps it per revision)."""

    settings: EpisodeSettings
    strict: bool
    engine_backend: str | None
    engine: EngineState
    updated_tick: np.ndarray
    ticks: int
    target: float | None
    chosen_deg: float
    speed_out: float
    clipped_inputs: int
    last_action: np.ndarray
    still_anchor: tuple[float, float] | None  # where the standstill began (sim/watch.py's rule)
    still_open: int
    open_standstill_ticks: int


class NetworkController:
    """Drives the vehicle with a behavior network. Observes the env's VMT, movement and gradient field;
    acts through CHOSEN TURN and SPEED."""

    def __init__(self, network: Network, settings: EpisodeSettings | None = None, strict: bool = True,
                 engine_backend: str | None = None, compiled: CompiledNetwork | None = None):
        """``strict``: refuse a network the vehicle cannot drive (``NetworkMismatch``). Otherwise (the live
        server, where a network is built while it runs) such a network still steps with the inputs it
        has, and the vehicle stands still until it can be driven. ``engine_backend``: of the engines it
        makes (``Engine``'s ``backend``; None: $FINEGRAIN_ENGINE, else auto). ``compiled``: ``network``
        already compiled with the settings' arbitration (None: compiled here)."""
        settings = settings if settings is not None else EpisodeSettings()
        self.settings, self.strict, self.engine_backend = settings, strict, engine_backend
        # Called in ``act`` with (engine, 0) once the inputs are set, then after every network step with (engine,
        # its number from 1); None: settle at once.
        self.step_hook: Callable[[Engine, int], None] | None = None
        if compiled is None:
            try:
                compiled = compile_network(network, arbitration=settings.arbitration)
            except CompileError as exc:
                raise NetworkMismatch(str(exc)) from None
        self.use(network, compiled)
        self.reset()

    # Not in the state: the network and its compilation (given to ``use``: shared, never changed), what ``use``
    # makes of them (problems, the fan, the input and output units' indices, the input index cache), and the
    # caller's step hook.
    STATIC = frozenset({"network", "compiled", "step_hook"})
    DERIVED = frozenset({"problems", "headings_deg", "_fan_shape", "_length", "_obstacle", "_chosen", "_gradient",
                         "_movement", "_safe_path", "_progress", "_speed", "_input_idx"})

    @classmethod
    def from_state(cls, state: ControllerState, network: Network, compiled: CompiledNetwork) -> "NetworkController":
        """A new controller driving ``network`` (``compiled``, the compilation the state's engine ran) in
        ``state``: it runs on exactly as the controller the state was taken of."""
        ctl = cls(network, state.settings, strict=state.strict, engine_backend=state.engine_backend,
                  compiled=compiled)
        ctl.restore(state)
        return ctl

    def state(self) -> ControllerState:
        return ControllerState(
            self.settings, self.strict, self.engine_backend, self.engine.state(), frozen(self.updated_tick),
            self.ticks, self._target, self.chosen_deg, self.speed_out, self.clipped_inputs, frozen(self.last_action),
            self._still_anchor, self._still_open, self.open_standstill_ticks)

    def restore(self, state: ControllerState) -> None:
        """Into ``state`` (of a controller driving the network this one drives: ``EngineError`` otherwise)."""
        self.engine.restore(state.engine)
        self.settings, self.strict, self.engine_backend = state.settings, state.strict, state.engine_backend
        self.updated_tick, self.ticks, self._target = state.updated_tick.copy(), state.ticks, state.target
        self.chosen_deg, self.speed_out, self.clipped_inputs = state.chosen_deg, state.speed_out, state.clipped_inputs
        self.last_action, self._still_anchor = state.last_action.copy(), state.still_anchor
        self._still_open, self.open_standstill_ticks = state.still_open, state.open_standstill_ticks

    def use(self, network: Network, compiled: CompiledNetwork, engine: Engine | None = None) -> None:
        """Drive with ``compiled`` (compiled from ``network``) from now on, on ``engine`` (a fresh one when
        None). Whoever recompiles carries the units' state over into ``engine``; the held turn stays.
        Raises ``NetworkMismatch`` (strict only) before anything changed."""
        problems = network_problems(network)
        if problems and self.strict:
            raise NetworkMismatch(f"network {network.name or ''!r} " + "; ".join(problems))
        c = compiled
        ids = c.index
        self.network, self.compiled, self.problems = network, c, problems
        self.headings_deg = tuple(float(h) for h in (network.meta or {})["headings_deg"]) if not problems else ()
        self._fan_shape = (len(self.headings_deg),)  # the observation's ``length`` (checked every tick)
        self._length = _group_index(network, c, "length")
        self._obstacle = _group_index(network, c, "obstacle")
        self._chosen = _group_index(network, c, "chosen_turn")
        self._gradient = _group_index(network, c, "gradient_field")
        self._movement = np.array([ids["movement"]], dtype=np.intp) if "movement" in ids else None
        self._safe_path = _group_index(network, c, "safe_path")
        self._progress = np.array([ids["progress"]], dtype=np.intp) if "progress" in ids else None
        self._speed = ids.get("speed")
        # The input units ``act`` sets, by (a new VMT, PROGRESS set): built on first use.
        self._input_idx: dict[tuple[bool, bool], np.ndarray] = {}
        self.engine = engine if engine is not None else Engine(c, backend=self.engine_backend)
        # Per unit, the tick (``ticks``) of its last update on this engine (-1: not since it began). Part of the
        # controller's state, so a keyframe's copy replays it: a recorded tick is explained as it was live.
        self.updated_tick = np.full(c.n_units, -1, dtype=np.int64)

    @property
    def drivable(self) -> bool:
        return not self.problems

    @property
    def pursues_goal(self) -> bool:
        """The network has GRADIENT FIELD inputs: the env should plan and pursue the goal."""
        return self._gradient.size > 0

    def reset(self) -> None:
        """A new episode: a fresh engine, no held turn."""
        self.engine = Engine(self.compiled, backend=self.engine_backend)
        self.updated_tick = np.full(self.compiled.n_units, -1, dtype=np.int64)
        self.ticks = 0  # ticks acted on since the reset (the env's tick after each)
        self._target = None  # held heading to turn to (rad, in the observation's frame)
        self.chosen_deg = 0.0
        self.speed_out = 0.0
        self.clipped_inputs = 0
        self.last_action = np.array([0.0, 0.0])  # the last command: [turn, speed] in the env's action space
        self._still_anchor = None
        self._still_open = 0  # ticks standing still while a way is open, so far
        self.open_standstill_ticks = 0  # the longest such run in this episode

    def act(self, obs: dict) -> np.ndarray:
        """Set the network's inputs from ``obs``, run it, and read ``[turn, speed]`` (the env's action)."""
        s, e = self.settings, self.engine
        if not self.drivable:  # keep the network stepping; the vehicle waits
            self._run()
            self.last_action = np.array([0.0, 0.0])
            return self.last_action.copy()
        if obs["length"].shape != self._fan_shape:
            raise NetworkMismatch(f"the observation has {obs['length'].size} headings, the network "
                                  f"{len(self.headings_deg)}")
        pose = obs["pose"]  # the env's own array is read as it is; anything else as numbers
        x, y, heading = (pose if type(pose) is np.ndarray and pose.dtype == np.float64
                         else np.asarray(pose, dtype=np.float64)).tolist()
        new_vmt = bool(obs["vmt_new"])
        # All of this tick's inputs in one call (the engine's per-call work does not grow with them).
        progress = new_vmt and self._progress is not None and "progress" in obs  # ESCAPE's clock: once per VMT
        idx = self._input_idx.get((new_vmt, progress))
        if idx is None:
            units = [self._length, self._obstacle] if new_vmt else []
            if progress and self._progress is not None:
                units.append(self._progress)
            if self._movement is not None:
                units.append(self._movement)
            idx = self._input_idx[(new_vmt, progress)] = np.concatenate(units + [self._gradient])
        values = ([obs["length"] / s.sensor_range, obs["blocked"]] if new_vmt else []) \
            + ([obs["progress"]] if progress else []) \
            + ([obs["movement"]] if self._movement is not None else []) \
            + ([obs["gradient"]] if self._gradient.size else [])
        if values:
            e.set_input_array(idx, np.concatenate(values, dtype=np.float64))
        self._run()
        outputs = e.outputs
        self.chosen_deg = self.headings_deg[int(outputs[self._chosen].argmax())]
        if new_vmt:  # the choice is relative to the vehicle's heading when the VMT was taken
            self._target = heading + math.radians(self.chosen_deg)
        elif self._target is None:
            self._target = heading
        self.speed_out = max(0.0, float(outputs[self._speed]))
        self._watch_standstill((x, y), outputs)
        err = math.atan2(math.sin(self._target - heading), math.cos(self._target - heading))
        self.last_action = np.array([err / math.pi, self.speed_out])
        return self.last_action.copy()

    def _watch_standstill(self, xy: tuple[float, float], outputs: np.ndarray) -> None:
        # The standstill detector of sim/watch.py: still while within STILL_RADIUS_M of where it began.
        still = self._still_anchor is not None and math.dist(xy, self._still_anchor) <= STILL_RADIUS_M
        if not still:
            self._still_anchor = xy
        # Whether a way is open matters only while standing still (most ticks the vehicle moves).
        open_ = still and bool(self._safe_path.size) and float(outputs[self._safe_path].max()) > OPEN_SAFE_PATH
        self._still_open = self._still_open + 1 if open_ else 0
        self.open_standstill_ticks = max(self.open_standstill_ticks, self._still_open)

    def _run(self) -> None:
        e, n = self.engine, self.settings.steps_per_tick
        before = e.steps
        if self.step_hook is not None:
            # One step at a time, by the same rule as ``settle`` / ``step(n)``, so that a recorder sees each.
            limit = e.settle_limit if n is None else n
            k = 0
            self.step_hook(e, 0)  # the inputs set, before the first step
            while k < limit and (n is not None or e.emitting.size):
                e.step()
                k += 1
                self.step_hook(e, k)
        elif n is None:
            e.settle()
        else:
            e.step(n)
        self.clipped_inputs += e.clipped_inputs
        e.clipped_inputs = 0
        self.ticks += 1
        if e.steps > before:
            self.updated_tick[e.updated_at > before] = self.ticks

    def episode_metrics(self) -> dict:
        """``open_standstill_s``: the longest time the vehicle stood still while a way was open."""
        return {"clipped_inputs": self.clipped_inputs,
                "open_standstill_s": round(self.open_standstill_ticks * self.settings.dt, 4)}


def network_episode(network: Network, settings: EpisodeSettings | None = None, strict: bool = True,
                    engine_backend: str | None = None) -> tuple[VehicleEnv, NetworkController]:
    """An env sensing with the network's fan, pursuing the goal when the network has GRADIENT FIELD
    inputs, and the controller that drives it (on ``engine_backend``: ``NetworkController``'s)."""
    controller = NetworkController(network, settings, strict=strict, engine_backend=engine_backend)
    env = VehicleEnv(replace(controller.settings, pursue_goal=controller.pursues_goal),
                     headings_deg=controller.headings_deg)
    return env, controller


class RandomPolicy:
    """Uniform random actions, from a generator seeded by the env's episode seed at each ``reset``."""

    def __init__(self, env):
        self.env = env.unwrapped
        self._rng = np.random.default_rng(0)

    def reset(self) -> None:
        self._rng = np.random.default_rng([self.env.seed, 1])

    def act(self, obs: dict) -> np.ndarray:
        space = self.env.action_space
        return self._rng.uniform(space.low, space.high)


def random_policy(env) -> RandomPolicy:
    """A policy factory for ``sweep --policy finegrain.sim.controller:random_policy``."""
    return RandomPolicy(env)
