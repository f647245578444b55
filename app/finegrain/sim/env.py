"""The vehicle simulation as a gymnasium environment, ``finegrain/Vehicle-v0``.

One control tick per ``step`` (20 Hz by default). What the vehicle senses
(``observation_space``, a ``Dict``; K headings, the network's fan):

- ``length`` (K, m): the latest VMT's safe distance per heading, 0 to the
  sensor range. A VMT is taken every ``vmt_every`` ticks (2 Hz) unless it is
  lost (``vmt_dropout``); with ``vmt_noise`` the distances are noisy.
- ``blocked`` (K, 0/1): that VMT's trajectory ends at an obstacle.
- ``vmt_new`` (0/1): ``length`` and ``blocked`` were measured this tick
  (otherwise they are held from the last VMT; zeros before the first).
- ``movement`` (1): distance moved since that VMT over the sensor range,
  capped at 1 (the paper's MOVEMENT).
- ``progress`` (1, -1 to 1): how far the planner's cost-to-go fell between the
  last two VMTs, over what full speed straight down the route makes (0 before
  the second VMT and when the goal is not pursued).
- ``gradient`` (K, -1 to 1): the gradient field per heading (the cosine of
  its divergence from the planned route, or with ``gradient="per_heading"``
  how far the cost-to-go falls along it); zeros when the goal is not pursued.
- ``pose`` (x m, y m, heading rad in [-pi, pi]) and ``goal`` (x m, y m): the
  planner knows both, so a policy may too.

What it commands (``action_space``, a ``Box`` normalized as gymnasium
recommends): ``[turn, speed]``, the heading to turn to relative to the
vehicle's heading as a fraction of 180 degrees (positive: counter-clockwise)
and the speed as a fraction of the vehicle's maximum speed. The vehicle turns
at a limited rate and accelerates and brakes at limited rates (``World.drive``).

Reward: metres of progress toward the goal this tick (metres travelled when
the goal is not pursued), minus ``collision_penalty`` per new contact, plus
``goal_reward`` on reaching it. Terminated at the goal; truncated at
``max_time`` and when the goal is pursued but 1 m of progress (along the shortest path around every obstacle
of the true terrain, ``stuck_rule="geodesic"``, or the straight line) took longer than
``stuck_time``. ``info``: ``metrics`` (``Metrics.as_dict``), ``seed``, ``tick``.

The planner learns (``map="learn"``, the default): the obstacles each VMT sees
enter its map and the gradient field is recomputed when they lie on the way
(``LearningMap``, finegrain/sim/planner.py); ``map="static"`` plans once on the known
obstacles; ``map="full"`` (a diagnostic, not the default) learns on a map that holds every obstacle, known or
not, from the start: where an episode fails with it too, what the planner did not know is not the cause.

Randomness (terrain, VMT noise and dropout) comes only from the seed:
``reset(seed=s)`` builds terrain ``s`` and the generator ``np_random`` from
``s``; ``reset()`` draws the next episode's seed from that generator, so a
sequence of resets after one seeded reset is reproducible and each episode can
be replayed alone from ``info["seed"]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from . import ENV_ID  # noqa: F401  (registered in finegrain/sim/__init__.py)
from .episode import EpisodeSettings, Metrics
from .faults import FaultInjector, Faults, InjectorState
from .planner import GradientField, Grid, LearningMap, MapState
from .scenarios import make_terrain
from .state import GeneratorState, frozen
from .terrain import FIELD, Terrain
from .watch import STANDSTILL_S, EpisodeWatch, WatchState
from .world import VehicleSpec, VmtReading, World, WorldState

PAPER_HEADINGS_DEG = tuple(float(h) for h in range(-70, 71, 10))  # networks/paper.json's fan
RESET_OPTIONS = ("scenario", "difficulty")  # what ``reset(options=...)`` may change, for this and later episodes
_SEED_BOUND = 2**31
MAPS = ("learn", "static", "full")  # the planner's maps (``EpisodeSettings.map``)


@dataclass(frozen=True)
class EnvState:
    """A ``VehicleEnv``'s state after a reset: the settings, the vehicle and the fan it senses with, the episode's
    terrain and seed (immutable, shared), the world's, the faults' and the planner map's states, the generator,
    the planned field, the metrics (``Metrics``' fields in order), what the vehicle senses and the bookkeeping of
    progress and of the episode's end."""

    settings: EpisodeSettings
    vehicle: VehicleSpec
    headings: tuple[float, ...]
    terrain: Terrain
    seed: int
    world: WorldState
    injector: InjectorState
    map: MapState | None
    field: GradientField | None  # None with a learning map: its field (its state gives it)
    np_random: GeneratorState
    np_random_seed: int | None
    tick: int
    metrics: tuple
    length: np.ndarray
    blocked: np.ndarray
    vmt_new: bool
    last_vmt: VmtReading | None
    since_vmt: float
    progress: float
    progress_from: tuple[float, float] | None
    goal_dist: float
    best_goal: float
    best_at: float
    geodesic: np.ndarray | None  # the true terrain's cost-to-go (read-only, shared); None: the straight rule
    watch: WatchState


class VehicleEnv(gymnasium.Env):
    """One vehicle on one terrain in a pymunk world, with a VMT sensor and the planner's gradient field."""

    metadata = {"render_modes": []}

    def __init__(self, settings: EpisodeSettings | None = None, headings_deg: Sequence[float] = PAPER_HEADINGS_DEG,
                 vehicle: VehicleSpec | None = None, render_mode: str | None = None):
        if render_mode is not None:
            raise ValueError(f"VehicleEnv.render_mode: no render modes, got {render_mode!r}")
        self.settings = settings if settings is not None else EpisodeSettings()
        self.vehicle = vehicle if vehicle is not None else VehicleSpec()
        self.render_mode = render_mode
        self.action_space = spaces.Box(np.array([-1.0, 0.0]), np.array([1.0, 1.0]), dtype=np.float64)
        self._set_fan(headings_deg)
        self.world: World | None = None
        self._injector = FaultInjector()
        self.set_faults(self.settings.faults or Faults())
        self._map: LearningMap | None = None

    # Not in the state: what never changes (the action space, the render mode, gymnasium's registration spec)
    # and what the state's fan and terrain give (the observation space, the goal's array).
    STATIC = frozenset({"action_space", "render_mode", "spec"})
    DERIVED = frozenset({"observation_space", "_goal_xy", "_geodesic_grid"})

    @classmethod
    def from_state(cls, state: EnvState) -> "VehicleEnv":
        """A new env in ``state``: it runs on exactly as the env the state was taken of."""
        env = cls(state.settings, state.headings, state.vehicle)
        env.restore(state)
        return env

    def state(self) -> EnvState:
        """This env's state (after a reset). Near a contact the world runs on in a copy of what its state keeps
        (``World.state``)."""
        if self.world is None:
            raise RuntimeError("VehicleEnv.state: reset() first")
        return EnvState(
            self.settings, self.vehicle, self._headings, self._terrain, self._seed, self.world.state(),
            self._injector.state(), None if self._map is None else self._map.state(),
            None if self._map is not None and self._field is self._map.field else self._field,
            GeneratorState.of(self.np_random), self._np_random_seed, self._tick, tuple(vars(self._metrics).values()),
            frozen(self._length), frozen(self._blocked), self._vmt_new, self._last_vmt, self._since_vmt,
            self._progress, self._progress_from, self._goal_dist, self._best_goal, self._best_at, self._geodesic,
            self._watch.state())

    def restore(self, state: EnvState) -> None:
        """Into ``state``: the world, the faults, the planner's map (not planned again), the generator, what the
        vehicle senses and the episode's bookkeeping as they were."""
        sensor_range = self.settings.sensor_range
        self.settings, self.vehicle = state.settings, state.vehicle
        if state.headings != self._headings or state.settings.sensor_range != sensor_range:
            self._set_fan(state.headings)
        s = state.settings
        self._terrain, self._seed, self._field = state.terrain, state.seed, state.field
        self.world = World(state.terrain, state.vehicle, dt=s.dt, substeps=s.substeps, state=state.world)
        self._injector.restore(state.injector)
        self._map = None if state.map is None else LearningMap(state.terrain, state=state.map)
        if self._map is not None and state.field is None:
            self._field = self._map.field
        self._np_random, self._np_random_seed = state.np_random.generator(), state.np_random_seed
        self._goal_xy = np.array(state.terrain.goal, dtype=np.float64)
        self._tick, self._metrics = state.tick, Metrics(*state.metrics)
        self._length, self._blocked = state.length, state.blocked  # read-only: replaced, never written
        self._vmt_new, self._last_vmt, self._since_vmt = state.vmt_new, state.last_vmt, state.since_vmt
        self._progress, self._progress_from = state.progress, state.progress_from
        self._goal_dist, self._best_goal, self._best_at = state.goal_dist, state.best_goal, state.best_at
        self._geodesic, self._geodesic_grid = state.geodesic, self._true_grid(state.terrain, state.geodesic)
        self._watch = EpisodeWatch(s.dt, state.watch)

    def _set_fan(self, headings_deg: Sequence[float]) -> None:
        self._headings = tuple(float(h) for h in headings_deg)
        k, r = len(self._headings), self.settings.sensor_range
        w, h = FIELD
        self.observation_space = spaces.Dict({
            "length": spaces.Box(0.0, r, (k,), np.float64),
            "blocked": spaces.Box(0, 1, (k,), np.int8),  # not MultiBinary: a fan may be empty (the live server)
            "vmt_new": spaces.Discrete(2),
            "movement": spaces.Box(0.0, 1.0, (1,), np.float64),
            "progress": spaces.Box(-1.0, 1.0, (1,), np.float64),
            "gradient": spaces.Box(-1.0, 1.0, (k,), np.float64),
            "pose": spaces.Box(np.array([0.0, 0.0, -math.pi]), np.array([w, h, math.pi]), dtype=np.float64),
            "goal": spaces.Box(np.zeros(2), np.array([w, h]), dtype=np.float64),
        })
        self._length, self._blocked = np.zeros(k), np.zeros(k, dtype=np.int8)

    # --- what the world shows (read-only) -----------------------------------------------------------

    @property
    def headings_deg(self) -> tuple[float, ...]:
        return self._headings

    @property
    def terrain(self) -> Terrain:
        return self._terrain

    @property
    def field(self) -> GradientField | None:
        """The planner's gradient field; None while the goal is not pursued (or was never)."""
        return self._field

    @property
    def pose(self) -> tuple[float, float, float]:
        """x (m), y (m), heading (rad, not wrapped)."""
        assert self.world is not None, "VehicleEnv: reset() first"
        return self.world.pose

    @property
    def velocity(self) -> tuple[float, float]:
        assert self.world is not None, "VehicleEnv: reset() first"
        v = self.world.body.velocity
        return float(v.x), float(v.y)

    @property
    def speed(self) -> float:
        """Forward speed, m/s."""
        assert self.world is not None, "VehicleEnv: reset() first"
        return self.world.speed

    @property
    def last_vmt(self) -> VmtReading | None:
        return self._last_vmt

    @property
    def metrics(self) -> Metrics:
        return replace(self._metrics)

    @property
    def tick(self) -> int:
        return self._tick

    @property
    def seed(self) -> int:
        return self._seed

    @property
    def ended(self) -> bool:
        return self._metrics.end != "running"

    # --- gymnasium ----------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode on terrain ``seed`` (or the next seed of the sequence); ``options`` may change
        ``scenario`` and ``difficulty`` for this and later episodes."""
        if options:
            unknown = sorted(set(options) - set(RESET_OPTIONS))
            if unknown:
                raise ValueError(f"VehicleEnv.reset options: unknown {', '.join(map(repr, unknown))} "
                                 f"(expected {', '.join(RESET_OPTIONS)})")
            self.settings = replace(self.settings, **options)
        if seed is None:  # continue the sequence: the next episode's seed comes from the generator
            seed = int(self.np_random.integers(_SEED_BOUND))
        elif isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"VehicleEnv.reset seed: expected a non-negative integer, got {seed!r}")
        seed = int(seed)
        s = self.settings
        self._terrain = make_terrain(s.scenario, seed, s.difficulty)
        # The generator of every random draw of this episode (VMT dropout and noise), seeded as it always was.
        self._np_random, self._np_random_seed = np.random.default_rng([seed, 7]), seed
        self._injector.reset(seed)
        self._seed = seed
        self.world = World(self._terrain, self.vehicle, dt=s.dt, substeps=s.substeps)
        self._map, self._field = self._plan() if s.pursue_goal else (None, None)
        self._goal_xy = np.array(self._terrain.goal, dtype=np.float64)  # the observation's ``goal`` (copied)
        self._tick = 0
        self._metrics = Metrics()
        self._since_vmt = 0.0
        self._progress = 0.0
        self._progress_from = None
        pos = self.world.pose[:2]
        self._goal_dist = math.dist(pos, self._terrain.goal)
        self._geodesic, self._geodesic_grid = self._plan_geodesic()
        self._best_goal = self._progress_dist(pos)
        self._best_at = 0.0
        self._watch = EpisodeWatch(s.dt)
        self._watch.start(pos)
        self._last_vmt = None
        k = len(self._headings)
        self._length, self._blocked = np.zeros(k), np.zeros(k, dtype=np.int8)
        self._sense()
        return self.observation(), self._info()

    def step(self, action):
        """One control tick: drive by ``action`` for one control period, then sense."""
        if self.world is None or self.ended:
            raise RuntimeError("VehicleEnv.step: the episode has ended (or not begun); call reset()")
        if type(action) is np.ndarray and action.shape == (2,) and action.dtype == np.float64:
            t, v = action.tolist()  # the usual action (a policy's array), read without numpy's per-call costs
        else:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
            t, v = a.tolist() if a.shape == (2,) else (math.nan, math.nan)
        if not (math.isfinite(t) and math.isfinite(v)):
            raise ValueError(f"VehicleEnv.step action: expected [turn, speed], two finite numbers, got {action!r}")
        turn = min(1.0, max(-1.0, t))
        speed = min(1.0, max(0.0, v))
        s, w, m = self.settings, self.world, self._metrics
        x0, y0, a0 = w.pose
        collisions = w.collisions
        turn_scale, turn_bias, speed_scale = self._injector.motor()
        w.drive(a0 + turn * math.pi, speed * speed_scale * self.vehicle.max_speed, turn_scale, turn_bias)
        pose = w.pose  # read once: nothing moves the vehicle again until the next drive
        x1, y1, _ = pose
        moved = math.hypot(x1 - x0, y1 - y0)
        self._tick += 1
        m.path_length_m += moved
        self._since_vmt += moved
        m.time_s = self._tick * s.dt
        m.collisions = w.collisions
        m.min_clearance_m = w.clearance_min(m.min_clearance_m, pose)
        m.mean_speed_mps = m.path_length_m / m.time_s
        self._watch.tick(self._tick, (x1, y1), moved, turn, collisions, w.collisions)
        goal_dist = math.dist((x1, y1), self._terrain.goal)
        terminated, truncated = self._check_end(goal_dist, (x1, y1))
        reward = (self._goal_dist - goal_dist) if self._pursuing else moved
        self._goal_dist = goal_dist
        reward -= s.collision_penalty * (w.collisions - collisions)
        if terminated:
            reward += s.goal_reward
        if terminated or truncated:
            self._vmt_new = False  # the last observation takes no VMT
        else:
            self._sense()
        return self._observation(pose), float(reward), terminated, truncated, self._info()

    def observation(self) -> dict[str, Any]:
        """What the vehicle senses now (what ``reset`` or the last ``step`` returned), as new arrays."""
        assert self.world is not None
        return self._observation(self.world.pose)

    def _observation(self, pose: tuple[float, float, float]) -> dict[str, Any]:
        s = self.settings
        x, y, a = pose
        g = self._gradient_inputs(x, y, a)
        return {
            "length": self._length.copy(),
            "blocked": self._blocked.copy(),
            "vmt_new": int(self._vmt_new),
            "movement": np.array([min(1.0, self._since_vmt / s.sensor_range)]),
            "progress": np.array([self._progress]),
            "gradient": np.asarray(g, dtype=np.float64),
            "pose": np.array([x, y, math.remainder(a, math.tau)]),  # exact while |a| <= pi
            "goal": self._goal_xy.copy(),
        }

    def _gradient_inputs(self, x: float, y: float, a: float) -> np.ndarray:
        """The gradient field per heading at the pose (x, y, a); zeros when the goal is not pursued."""
        if self._pursuing and self._headings:
            assert self._field is not None  # pursuing: the field is planned
            if self.settings.gradient == "per_heading":
                return self._field.desirability((x, y), a, self._headings)
            return self._field.agreement((x, y), a, self._headings)
        return np.zeros(len(self._headings))

    def _info(self) -> dict[str, Any]:
        return {"metrics": self._metrics.as_dict(), "seed": self._seed, "tick": self._tick}

    # --- live changes (the runtime, where the network is edited while the world runs) ----------------

    def set_headings(self, headings_deg: Sequence[float]) -> None:
        """Sense with another fan from now on (an empty one: no VMT); the pending observation is
        sensed again at the same pose, and a VMT due this tick is taken with the new fan."""
        new = tuple(float(h) for h in headings_deg)
        if new == self._headings:
            return
        had, was_new = bool(self._headings), getattr(self, "_vmt_new", False)
        self._set_fan(new)
        if self.world is None or self.ended:
            return
        if was_new and new:
            self._take_vmt(count=False)
        elif not had:
            self._sense()
        else:
            self._vmt_new = False

    def set_pursue_goal(self, on: bool) -> None:
        """Start or stop pursuing the goal without restarting the world; the gradient field is planned
        the first time it is needed and kept."""
        self.settings = replace(self.settings, pursue_goal=bool(on))
        if on and self.world is not None and self._field is None:
            self._map, self._field = self._plan()

    # --- the planner that learns (issue 17): what the VMT sees enters the map ------------------------

    @property
    def planner_map(self) -> LearningMap | None:
        """The learning map (``map="learn"`` while the goal is pursued), else None."""
        return self._map

    def _plan(self) -> tuple[LearningMap | None, GradientField]:
        if self.settings.map not in MAPS:
            raise ValueError(f"EpisodeSettings.map: expected 'learn', 'static' or 'full', got {self.settings.map!r}")
        if self.settings.map != "static":  # "full", a diagnostic: it knows every obstacle from the start, and learns
            m = LearningMap(self._terrain, known_only=self.settings.map == "learn")
            return m, m.field
        return None, GradientField(self._terrain)

    def _learn(self, vmt: VmtReading) -> None:
        if self._map is None:
            return
        points = self._map.obstacle_points(vmt, self.vehicle.length / 2, self.vehicle.width / 2)
        if self._map.observe(points, vmt.pose[:2]):
            self._field = self._map.field

    def _measure_progress(self, vmt: VmtReading) -> None:
        """PROGRESS: how far the cost-to-go fell since the last VMT (both points on the present field, so a
        learned obstacle is no progress), over what full speed straight down the route would make."""
        here = vmt.pose[:2]
        if self._pursuing and self._progress_from is not None:
            assert self._field is not None  # pursuing: there is a field
            s = self.settings
            full = self.vehicle.max_speed * s.dt * s.vmt_every
            fall = self._field.cost(self._progress_from) - self._field.cost(here)
            v = fall / full
            self._progress = -1.0 if v < -1.0 else 1.0 if v > 1.0 else v  # np.clip's numbers, NaN too
        self._progress_from = here

    # --- sensing and ending -------------------------------------------------------------------------

    @property
    def _pursuing(self) -> bool:
        return self.settings.pursue_goal and self._field is not None

    def _sense(self) -> None:
        s = self.settings
        self._vmt_new = False
        if self._headings and self._tick % s.vmt_every == 0 \
                and not (s.vmt_dropout and self.np_random.random() < s.vmt_dropout) and not self._injector.lost():
            self._take_vmt()
        if self._injector.faults.vmt_delay_ticks:
            self._receive(self._injector.arrived(self._tick))

    def _take_vmt(self, count: bool = True) -> None:
        s = self.settings
        assert self.world is not None
        r = self.world.vmt(self._headings, s.sensor_range)
        dist = r.distance
        if s.vmt_noise:
            dist = np.clip(dist + self.np_random.normal(0.0, s.vmt_noise, dist.size), 0.0, s.sensor_range)
        blocked = r.blocked
        if self._injector.faults.any:  # what the vehicle senses is what is shown
            dist, blocked = self._injector.reading(dist, r.blocked, s.sensor_range)
            r = replace(r, distance=dist, blocked=blocked)
        sent = (r, np.asarray(dist, dtype=np.float64), blocked.astype(np.int8), count)
        if self._injector.faults.vmt_delay_ticks:
            self._injector.send(self._tick, sent)
        else:
            self._receive(sent)

    def _receive(self, sent) -> None:
        """A VMT reaches the vehicle: what it senses from now on (one sent before the fan changed is lost)."""
        if sent is None or len(sent[0].headings_deg) != len(self._headings):
            return
        self._last_vmt, self._length, self._blocked, count = sent
        self._learn(self._last_vmt)  # what the vehicle senses enters the planner's map
        if count:
            self._measure_progress(self._last_vmt)
        self._vmt_new = True
        if count:
            self._metrics.vmt_count += 1
            self._since_vmt = 0.0

    # --- faults (finegrain/sim/faults.py): dead, stuck and noisy rays, lost and late VMTs, a faulty motor ----------

    @property
    def faults(self) -> Faults:
        return self._injector.faults

    def set_faults(self, faults: Faults) -> None:
        """Inject ``faults`` from now on (the next VMT and the next drive); ValueError for rays the fan lacks."""
        faults.check_fan(len(self._headings))
        self._injector.set(faults)

    def _check_end(self, goal_dist: float, xy: tuple[float, float]) -> tuple[bool, bool]:
        """(terminated, truncated) with the vehicle ``goal_dist`` from the goal, with the end recorded in the
        metrics. Stuck: the goal is pursued and progress (``_progress_dist``) has not been 1 m for
        ``stuck_time``; a standstill at that moment (``STANDSTILL_S`` or more) is its reason, else no progress."""
        s, m, watch = self.settings, self._metrics, self._watch
        m.longest_standstill_s = watch.longest_standstill_s()
        m.longest_alternation_s = watch.longest_alternation_s()
        if self._pursuing and goal_dist <= s.goal_radius:
            m.reached_goal, m.end = True, "goal"
            self._finish(watch.first_collision)
            return True, False
        if m.time_s >= s.max_time:
            m.end = "time"
            self._finish(self._last_progress_tick() if self._pursuing else watch.first_collision)
            return False, True
        if not self._pursuing:  # wandering runs to the time limit
            return False, False
        progress_dist = self._progress_dist(xy)
        if self._best_goal - progress_dist >= 1.0:
            self._best_goal = progress_dist
            self._best_at = m.time_s
        elif m.time_s - self._best_at >= s.stuck_time:
            m.end = "stuck"
            if watch.still_s(self._tick) >= STANDSTILL_S:
                m.stuck_reason = "standstill"
                self._finish(watch.still_since())
            else:
                m.stuck_reason = "no_progress"
                self._finish(self._last_progress_tick())
            return False, True
        return False, False

    def _finish(self, failure_tick: int | None) -> None:
        m = self._metrics
        m.failure_tick = failure_tick
        m.revisit_share = self._watch.revisit_share(m.path_length_m)

    def _last_progress_tick(self) -> int:
        return int(round(self._best_at / self.settings.dt))

    # --- the stuck rule's distance: geodesic on the true terrain (or the straight line) ------------------------

    def _plan_geodesic(self) -> tuple[np.ndarray | None, Grid | None]:
        if not self.settings.pursue_goal or self.settings.stuck_rule == "straight":
            return None, None
        if self.settings.stuck_rule != "geodesic":
            raise ValueError(f"EpisodeSettings.stuck_rule: expected 'geodesic' or 'straight', got "
                             f"{self.settings.stuck_rule!r}")
        grid = Grid.of(self._terrain, known_only=False)
        cost = grid.cost_to_go(self._terrain.goal)
        cost.flags.writeable = False
        return cost, grid

    @staticmethod
    def _true_grid(terrain: Terrain, geodesic: np.ndarray | None) -> Grid | None:
        return None if geodesic is None else Grid.of(terrain, known_only=False)

    def _progress_dist(self, xy) -> float:
        """How far the goal is for the stuck rule: the path around every obstacle (``stuck_rule`` geodesic), or
        the straight line. In a cell the inflated obstacles cover (the vehicle against one), the nearest free
        cell's cost plus the way to it."""
        if self._geodesic is None or self._geodesic_grid is None:
            return math.dist(xy, self._terrain.goal)
        grid, cost = self._geodesic_grid, self._geodesic
        i, j = grid.cell(xy)
        here = float(cost[i, j])
        if math.isfinite(here):
            return here
        r = grid.resolution
        ny, nx = cost.shape
        best = math.inf
        for di in range(-4, 5):
            for dj in range(-4, 5):
                a, b = i + di, j + dj
                if 0 <= a < ny and 0 <= b < nx and math.isfinite(cost[a, b]):
                    best = min(best, float(cost[a, b]) + r * math.hypot(di, dj))
        return best if math.isfinite(best) else self._best_goal
