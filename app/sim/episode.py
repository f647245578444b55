"""The control loop of one episode: sense, set inputs, run the network, drive.

Each control tick (20 Hz by default): a new VMT every ``vmt_every`` ticks
(2 Hz) sets LENGTH and OBSTACLE; MOVEMENT (distance since that VMT over the
sensor range) and GRADIENT FIELD are set every tick; the network runs until
no tag is in flight (``settle``, the default) or a fixed number of steps;
CHOSEN TURN (latched between VMTs by TURN CHOICES) gives the heading to turn
to, relative to the vehicle's heading when the VMT was taken, and SPEED times
the maximum speed the speed, slowed while the heading error is large. Then
the physics runs one control period in fixed substeps.

gymnasium's shape: ``reset(seed)`` then ``step()`` until it returns True;
``metrics()`` at any time. Randomness (VMT noise and dropout) comes only from
a generator seeded by the episode's seed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from app.engine import CompileError, Engine, compile_network
from app.model import Network
from app.model.constants import DEFAULT_ARBITRATION

from .planner import GradientField
from .scenarios import make_terrain
from .world import VehicleSpec, World

REQUIRED_GROUPS = ("length", "obstacle", "chosen_turn")


class NetworkMismatch(ValueError):
    """The network lacks what the vehicle needs (groups, units, headings)."""


@dataclass(frozen=True)
class EpisodeSettings:
    scenario: str = "random"
    difficulty: str = "default"
    arbitration: str = DEFAULT_ARBITRATION
    max_time: float = 300.0  # s
    dt: float = 0.05  # control period, s
    substeps: int = 4  # physics steps per control period
    vmt_every: int = 10  # control ticks per VMT (2 Hz at 20 Hz)
    sensor_range: float = 20.0  # m
    steps_per_tick: int | None = None  # None: settle the network every tick
    gradient: str = "direction"  # or "per_heading": the paper's planned improvement
    vmt_noise: float = 0.0  # standard deviation of range noise, m
    vmt_dropout: float = 0.0  # chance that a VMT is lost
    goal_radius: float = 2.5  # m
    stuck_time: float = 40.0  # s without 1 m of progress toward the goal ends an episode that has one
    slow_turn_deg: float = 45.0  # speed falls to 0 at this heading error


@dataclass
class Metrics:
    reached_goal: bool = False
    collisions: int = 0
    time_s: float = 0.0
    path_length_m: float = 0.0
    min_clearance_m: float = math.inf
    mean_speed_mps: float = 0.0
    vmt_count: int = 0
    clipped_inputs: int = 0  # sensor values outside [-1, 1] clipped by the engine
    end: str = "running"

    def as_dict(self) -> dict:
        d = asdict(self)
        d["min_clearance_m"] = None if math.isinf(self.min_clearance_m) else round(self.min_clearance_m, 4)
        for k in ("time_s", "path_length_m", "mean_speed_mps"):
            d[k] = round(d[k], 4)
        return d


def _group_index(net: Network, compiled, gid: str) -> np.ndarray:
    return np.array([compiled.index[u.id] for u in net.group_units(gid)], dtype=np.intp)


class Episode:
    """One vehicle, one network, one terrain. Observes the VMT, the travelled distance and the
    gradient field; acts through the chosen turn and the speed."""

    def __init__(self, network: Network, settings: EpisodeSettings = EpisodeSettings(),
                 vehicle: VehicleSpec = VehicleSpec(), strict: bool = True):
        """``strict``: refuse a network the vehicle cannot drive (``NetworkMismatch``). Otherwise
        (the live server, where a network is built while it runs) such a network still steps
        with the inputs it has, and the vehicle stands still until it can be driven."""
        self.settings, self.vehicle, self.strict = settings, vehicle, strict
        self.engine: Engine | None = None
        self._bind(network)

    def _bind(self, network: Network) -> None:
        missing = [g for g in REQUIRED_GROUPS if not network.group_units(g)]
        ids = {u.id for u in network.units}
        if "speed" not in ids:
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
        if problems and self.strict:
            raise NetworkMismatch(f"network {network.name or ''!r} " + "; ".join(problems))
        try:
            compiled = compile_network(network, arbitration=self.settings.arbitration)
        except CompileError as exc:
            raise NetworkMismatch(str(exc)) from None
        self.network, self.compiled, self.problems = network, compiled, problems
        self.headings_deg = [float(h) for h in heads] if not problems else []
        c = compiled
        self._length = _group_index(network, c, "length")
        self._obstacle = _group_index(network, c, "obstacle")
        self._chosen = _group_index(network, c, "chosen_turn")
        self._gradient = _group_index(network, c, "gradient_field")
        self._movement = np.array([c.index["movement"]], dtype=np.intp) if "movement" in ids else None
        self._speed = c.index.get("speed")

    @property
    def drivable(self) -> bool:
        return not self.problems

    def replace_network(self, network: Network, arbitration: str | None = None) -> None:
        """Recompile for an edited network (or another arbitration) without restarting the world:
        every unit that still exists keeps its state."""
        old_settings, old_engine = self.settings, self.engine
        if arbitration is not None:
            self.settings = replace(self.settings, arbitration=arbitration)
        try:
            self._bind(network)
        except NetworkMismatch:
            self.settings = old_settings
            raise
        if old_engine is not None:
            self.engine = Engine(self.compiled, state=old_engine.export_state())
            if self._gradient.size and self.field is None:
                self.field = GradientField(self.terrain)

    # --- gymnasium-style ----------------------------------------------------------------------

    def reset(self, seed: int) -> None:
        s = self.settings
        self.seed = seed
        self.terrain = make_terrain(s.scenario, seed, s.difficulty)
        self.world = World(self.terrain, self.vehicle, dt=s.dt, substeps=s.substeps)
        self.field = GradientField(self.terrain) if self._gradient.size else None
        self.engine = Engine(self.compiled)
        self.rng = np.random.default_rng([seed, 7])
        self.tick = 0
        self.metrics = Metrics()
        self._vmt_pose = self.world.pose
        self._target = self.world.pose[2]
        self._since_vmt = 0.0
        self._best_goal = math.dist(self.world.pose[:2], self.terrain.goal)
        self._best_at = 0.0
        self.last_vmt = None
        self.chosen_deg = 0.0
        self.speed_out = 0.0

    def step(self, command: tuple[float, float] | None = None) -> bool:
        """One control tick; True when the episode has ended. ``command`` (turn in degrees
        relative to the vehicle, speed in m/s) bypasses the network."""
        s, w, e = self.settings, self.world, self.engine
        x0, y0, a0 = w.pose
        if command is not None:
            target, speed = a0 + math.radians(command[0]), command[1]
        else:
            target, speed = self._think()
        w.drive(target, speed)
        self.metrics.clipped_inputs += e.clipped_inputs
        e.clipped_inputs = 0
        x1, y1, _ = w.pose
        moved = math.hypot(x1 - x0, y1 - y0)
        self.tick += 1
        m = self.metrics
        m.path_length_m += moved
        self._since_vmt += moved
        m.time_s = self.tick * s.dt
        m.collisions = w.collisions
        m.min_clearance_m = min(m.min_clearance_m, w.clearance())
        m.mean_speed_mps = m.path_length_m / m.time_s
        return self._check_end()

    def _think(self) -> tuple[float, float]:
        s, w, e = self.settings, self.world, self.engine
        x, y, a = w.pose
        if not self.drivable:  # keep the network stepping; the vehicle waits
            e.settle() if s.steps_per_tick is None else e.step(s.steps_per_tick)
            return a, 0.0
        new_vmt = self.tick % s.vmt_every == 0 and not (s.vmt_dropout and self.rng.random() < s.vmt_dropout)
        if new_vmt:
            r = w.vmt(self.headings_deg, s.sensor_range)
            dist = r.distance
            if s.vmt_noise:
                dist = np.clip(dist + self.rng.normal(0.0, s.vmt_noise, dist.size), 0.0, s.sensor_range)
            e.set_input_array(self._length, dist / s.sensor_range)
            e.set_input_array(self._obstacle, r.blocked.astype(float))
            self.last_vmt = r
            self.metrics.vmt_count += 1
            self._vmt_pose = (x, y, a)
            self._since_vmt = 0.0
        if self._movement is not None:
            e.set_input_array(self._movement, np.array([min(1.0, self._since_vmt / s.sensor_range)]))
        if self.field is not None and self._gradient.size:
            g = (self.field.desirability((x, y), a, self.headings_deg) if s.gradient == "per_heading"
                 else self.field.agreement((x, y), a, self.headings_deg))
            e.set_input_array(self._gradient, g)
        if s.steps_per_tick is None:
            e.settle()
        else:
            e.step(s.steps_per_tick)
        outputs = e.outputs
        k = int(outputs[self._chosen].argmax())
        self.chosen_deg = self.headings_deg[k]
        if new_vmt:
            # The choice is relative to the vehicle's heading when the VMT was taken.
            self._target = self._vmt_pose[2] + math.radians(self.chosen_deg)
        self.speed_out = max(0.0, float(outputs[self._speed]))
        err = abs(math.atan2(math.sin(self._target - a), math.cos(self._target - a)))
        slow = max(0.0, 1.0 - math.degrees(err) / s.slow_turn_deg)
        return self._target, self.speed_out * self.vehicle.max_speed * slow

    def _check_end(self) -> bool:
        s, m = self.settings, self.metrics
        pos = self.world.pose[:2]
        has_goal = self.field is not None and self._gradient.size > 0
        if has_goal and math.dist(pos, self.terrain.goal) <= s.goal_radius:
            m.reached_goal, m.end = True, "goal"
            return True
        if m.time_s >= s.max_time:
            m.end = "time"
            return True
        if not has_goal:  # wandering (level 1 alone) runs to the time limit
            return False
        if self._best_goal - math.dist(pos, self.terrain.goal) >= 1.0:
            self._best_goal = math.dist(pos, self.terrain.goal)
            self._best_at = m.time_s
        elif m.time_s - self._best_at >= s.stuck_time:
            m.end = "stuck"
            return True
        return False

    def run(self, seed: int, trace: list | None = None) -> Metrics:
        """A whole episode; with ``trace``, one (time, x, y, heading, outputs) row per tick."""
        self.reset(seed)
        while True:
            done = self.step()
            if trace is not None:
                x, y, a = self.world.pose
                trace.append((self.metrics.time_s, x, y, a, self.engine.outputs))
            if done:
                return self.metrics
