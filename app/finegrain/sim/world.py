"""The pymunk world: terrain as static shapes, the vehicle, collisions and VMT sensing.

The vehicle is driven as in pymunk's ``examples/tank.py``: a kinematic
control body pulls the dynamic body through a pivot joint (no bias, a
maximum force) and a gear joint, so it stops at an obstacle instead of
passing through it. Collisions are counted by a collision handler, never
hidden. One thread owns a world: pymunk objects are not thread-safe.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pymunk

from . import pymunk_adapter as fast
from .terrain import Terrain

VEHICLE, OBSTACLE = 1, 2  # collision types and shape-filter categories
# Closer than this to an obstacle, pymunk may still cache a contact (it keeps one a few steps after it ends).
_FAST_COPY_CLEARANCE = 1.0  # m
_CLEARANCE_RANGE = 30.0  # m: the farthest obstacle ``clearance`` looks for (and reports when there is none)
_BOUND_MARGIN = 1e-6  # m: far more than the rounding of the geometry, so that a bound never skips a nearer value


@dataclass(frozen=True)
class VehicleSpec:
    length: float = 2.5
    width: float = 1.5
    mass: float = 800.0
    max_speed: float = 4.0  # m/s
    max_turn_rate: float = math.radians(60)  # rad/s
    max_accel: float = 2.0  # m/s^2
    max_brake: float = 4.0  # m/s^2
    turn_gain: float = 2.5  # turn rate per radian of heading error


class BodyState(NamedTuple):
    """A pymunk body's motion: what ``WorldState`` keeps of the vehicle's body and of its control body."""

    position: tuple[float, float]
    angle: float
    velocity: tuple[float, float]
    angular_velocity: float
    force: tuple[float, float]
    torque: float

    @classmethod
    def of(cls, b: pymunk.Body) -> "BodyState":
        return cls(b.position, b.angle, b.velocity, b.angular_velocity, b.force, b.torque)

    def set(self, b: pymunk.Body) -> None:
        b.position, b.angle, b.velocity, b.angular_velocity, b.force, b.torque = self


class _Collisions:
    """The contacts begun so far: the data of the world's collision handler, so that pymunk's copy of the space
    copies it with the space."""

    __slots__ = ("n",)

    def __init__(self, n: int = 0):
        self.n = n


def _count_collision(arbiter: pymunk.Arbiter, space: pymunk.Space, count: _Collisions) -> None:
    count.n += 1


@dataclass(frozen=True)
class SpaceCopy:
    """pymunk's own copy (``copy.deepcopy``) of a world's space, with the world's handles into it. It keeps the
    contacts pymunk caches, which no public call gives as numbers. Never stepped: a restore runs a copy of it."""

    space: pymunk.Space
    body: pymunk.Body
    shape: pymunk.Poly
    control: pymunk.Body
    obstacles: tuple[pymunk.Shape, ...]
    collisions: _Collisions


@dataclass(frozen=True)
class WorldState:
    """A world's state (the terrain, the vehicle and the time step are the world's static parts): per body (the
    vehicle's, the control body's) its motion, the collision count and the speed command; near a contact also
    ``contacts``, pymunk's copy of the space (see ``World.state``). Away from contact ``restore`` rebuilds the
    space from the terrain (about 0.6 ms) in the same order as every world: it steps exactly as the world this
    state was taken of (there are no cached contacts to keep)."""

    body: BodyState
    control: BodyState
    collisions: int
    speed_cmd: float
    contacts: SpaceCopy | None = None


@dataclass(frozen=True)
class VmtReading:
    """One Vehicle Model Trajectory: per heading, the safe distance and whether it ends at an obstacle."""

    headings_deg: tuple[float, ...]
    distance: np.ndarray  # metres the vehicle's front can travel, up to the range
    blocked: np.ndarray  # bool: the trajectory ends at an obstacle within the range
    range_m: float
    pose: tuple[float, float, float]


class World:
    """A terrain and a vehicle in a pymunk space, stepped at a fixed time step."""

    def __init__(self, terrain: Terrain, vehicle: VehicleSpec = VehicleSpec(), dt: float = 0.05, substeps: int = 4,
                 state: WorldState | None = None):
        """A new world on ``terrain``, or one in ``state`` (a state of a world on the same terrain)."""
        self.terrain = terrain
        self.spec = vehicle
        self.dt = dt
        self.substeps = substeps
        self._obstacle_filter = pymunk.ShapeFilter(categories=OBSTACLE, mask=OBSTACLE)
        self._half_diagonal = math.hypot(vehicle.length / 2, vehicle.width / 2)
        if state is None:
            self._build()
            self.speed_cmd = 0.0
            self._centre_clear: tuple[float, float, float] | None = None  # (x, y, d) of the last clearance query
        else:
            self.restore(state)

    # Not in the state: the terrain, the vehicle and the time step (the world's static parts), and what is made
    # from them (the pymunk objects: rebuilt from the terrain, or a copy of the state's ``contacts``; the obstacles'
    # boxes); the last clearance query (a bound ``clearance_min`` may use; without it, the same numbers).
    STATIC = frozenset({"terrain", "spec", "dt", "substeps"})
    DERIVED = frozenset({"space", "shape", "_obstacles", "_obstacle_bbs", "_obstacle_filter", "_half_diagonal",
                         "_centre_clear"})

    # --- building ---------------------------------------------------------------------------

    def _build(self) -> None:
        """A new space: the terrain, then the vehicle, in the same order in every world."""
        space = pymunk.Space()
        space.gravity = (0, 0)
        space.collision_slop = 0.01  # metres: pymunk's default (0.1) is large at this scale
        space.iterations = 15
        self.space = space
        self._build_terrain()
        self._build_vehicle()
        self._collisions = _Collisions()
        space.on_collision(VEHICLE, OBSTACLE, begin=_count_collision, data=self._collisions)

    def _add_static(self, shape: pymunk.Shape) -> None:
        shape.collision_type = OBSTACLE
        shape.filter = pymunk.ShapeFilter(categories=OBSTACLE)
        shape.friction = 0.8
        self.space.add(shape)
        self._obstacles.append(shape)

    def _build_terrain(self) -> None:
        self._obstacles: list[pymunk.Shape] = []
        body = self.space.static_body
        w, h = self.terrain.size
        for a, b in (((0, 0), (w, 0)), ((w, 0), (w, h)), ((w, h), (0, h)), ((0, h), (0, 0))):
            self._add_static(pymunk.Segment(body, a, b, 0.5))
        for rock in self.terrain.rocks:
            if rock.vertices:
                self._add_static(pymunk.Poly(body, rock.vertices))
            else:
                self._add_static(pymunk.Circle(body, rock.radius, rock.center))
        for wall in self.terrain.walls:
            self._add_static(pymunk.Segment(body, wall.a, wall.b, wall.thickness / 2))
        self._obstacle_bbs = _boxes(self._obstacles)

    def _build_vehicle(self) -> None:
        s = self.spec
        x, y, heading = self.terrain.start
        body = pymunk.Body(s.mass, pymunk.moment_for_box(s.mass, (s.length, s.width)))
        body.position, body.angle = (x, y), heading
        shape = pymunk.Poly.create_box(body, (s.length, s.width), radius=0.02)
        shape.collision_type = VEHICLE
        shape.filter = pymunk.ShapeFilter(categories=VEHICLE, mask=OBSTACLE)
        shape.friction = 0.8
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position, control.angle = body.position, body.angle
        pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
        pivot.max_bias = 0
        pivot.max_force = 20 * s.mass * 9.81
        gear = pymunk.GearJoint(control, body, 0.0, 1.0)
        gear.error_bias = 0
        gear.max_bias = 1.2
        gear.max_force = 20 * s.mass * 9.81 * s.length
        self.space.add(body, shape, control, pivot, gear)
        self.body, self.shape, self.control = body, shape, control

    # --- state ----------------------------------------------------------------------------------

    @property
    def pose(self) -> tuple[float, float, float]:
        return fast.pose(self.body)  # read several times a tick: without the public getters' Vec2d

    @property
    def collisions(self) -> int:
        """Contacts with an obstacle begun so far."""
        return self._collisions.n

    @property
    def speed(self) -> float:
        v = self.body.velocity
        return float(v.x * math.cos(self.body.angle) + v.y * math.sin(self.body.angle))

    def near_contact(self) -> bool:
        """In contact with an obstacle, or close enough that pymunk may still cache one. Away from contact a
        rebuilt world and this one step alike; near one only copies of one pymunk copy do (see ``state``)."""
        touching: list = []
        self.body.each_arbiter(touching.append)
        return bool(touching) or self.clearance() < _FAST_COPY_CLEARANCE

    def state(self) -> WorldState:
        """This world's state. Near a contact it holds pymunk's copy of the space (``contacts``), and this world
        runs on in a copy of that copy: pymunk's copy keeps the cached contacts but not every bit of its solver's
        state (a copy and the world it came from part ways by about 1e-5 m in contact), while copies of one copy
        step alike. So this world and every restore of the state step alike, near a contact or away from it."""
        contacts = None
        if self.near_contact():
            contacts = copy.deepcopy(SpaceCopy(self.space, self.body, self.shape, self.control,
                                               tuple(self._obstacles), self._collisions))
            self._adopt(copy.deepcopy(contacts))
        return WorldState(BodyState.of(self.body), BodyState.of(self.control), self.collisions, self.speed_cmd,
                          contacts)

    def restore(self, state: WorldState) -> None:
        """Into ``state`` (of a world on this terrain): the space rebuilt from the terrain with the bodies' motion,
        or near a contact a copy of the state's pymunk copy."""
        if state.contacts is None:
            self._build()
            state.body.set(self.body)
            state.control.set(self.control)
            self._collisions.n = state.collisions
        else:
            self._adopt(copy.deepcopy(state.contacts))
        self.speed_cmd = state.speed_cmd
        self._centre_clear = None

    def _adopt(self, c: SpaceCopy) -> None:
        self.space, self.body, self.shape, self.control = c.space, c.body, c.shape, c.control
        self._obstacles, self._collisions = list(c.obstacles), c.collisions
        self._obstacle_bbs = _boxes(self._obstacles)

    def copy(self) -> "World":
        """A world that steps exactly as this one does from now on (``World(..., state=self.state())``)."""
        return World(self.terrain, self.spec, self.dt, self.substeps, state=self.state())

    # --- driving --------------------------------------------------------------------------------

    def drive(self, target_heading: float, speed: float, turn_scale: float = 1.0, turn_bias: float = 0.0) -> None:
        """Turn toward ``target_heading`` (rad) at a limited rate and drive at ``speed`` (m/s,
        limited by max speed and acceleration) for one control period. A faulty motor scales the
        turn rate by ``turn_scale`` and adds ``turn_bias`` (rad/s)."""
        s = self.spec
        a = fast.angle(self.body)
        err = math.atan2(math.sin(target_heading - a), math.cos(target_heading - a))
        omega = max(-s.max_turn_rate, min(s.max_turn_rate, s.turn_gain * err)) * turn_scale + turn_bias
        want = max(0.0, min(s.max_speed, speed))
        dv = max(-s.max_brake * self.dt, min(s.max_accel * self.dt, want - self.speed_cmd))
        self.speed_cmd += dv
        # Re-sync the control body to the vehicle so that error from a contact does not build up.
        fast.set_motion(self.control, a, omega, (self.speed_cmd * math.cos(a), self.speed_cmd * math.sin(a)))
        fast.step(self.space, self.dt / self.substeps, self.substeps)

    # --- sensing --------------------------------------------------------------------------------

    def vmt(self, headings_deg, range_m: float = 20.0) -> VmtReading:
        """Safe distance along a straight trajectory at each heading, as a swept circle of the
        vehicle's half-width from its front. pymunk's space-level queries ignore the radius in
        their broadphase, so each obstacle whose box meets the trajectory's swept box is tested on
        its own (the boxes are compared in one array operation for the whole fan, as
        ``space.bb_query`` would per heading, with a hair of margin: a box that is kept and cannot
        be hit changes nothing), by chipmunk's ``cpShapeSegmentQuery`` through pymunk's binding
        (``pymunk_adapter.swept_hits``), which is what ``shape.segment_query`` calls
        (tests/sim/test_world.py checks the fan against ``space.bb_query`` and ``shape.segment_query``, bit
        for bit)."""
        x, y, a = self.pose
        half_w, half_l = self.spec.width / 2, self.spec.length / 2
        k_n = len(headings_deg)
        reach = range_m + half_l
        ends: list[tuple[float, float]] = []
        for hd in headings_deg:
            h = a + math.radians(hd)
            ends.append((x + reach * math.cos(h), y + reach * math.sin(h)))
        # Per heading, the smallest alpha of a hit (1.0: none), over the candidates of the whole fan in one list of
        # (heading, obstacle) pairs, heading by heading in obstacle order, as the boxes are compared.
        best = [1.0] * k_n
        if k_n:
            e = np.array(ends).T
            pad = half_w + 1e-6
            left, bottom, right, top = self._obstacle_bbs
            near = ((left <= np.maximum(x, e[0])[:, None] + pad) & (right >= np.minimum(x, e[0])[:, None] - pad)
                    & (bottom <= np.maximum(y, e[1])[:, None] + pad) & (top >= np.minimum(y, e[1])[:, None] - pad))
            heads, obstacles = near.nonzero()
            # Each candidate's own swept query, as ``shape.segment_query(start, end, half_w)`` makes it (a hit's
            # alpha), through pymunk's C binding: the Python wrapper's result objects cost more than the query.
            fast.swept_hits(self._obstacles, (x, y), ends, half_w, zip(heads.tolist(), obstacles.tolist(), strict=True),
                            best)
        dist = np.array([max(0.0, min(range_m, b * reach - half_l)) for b in best], dtype=np.float64)
        blocked = np.array([b < 1.0 for b in best], dtype=bool)
        return VmtReading(tuple(headings_deg), dist, blocked, range_m, (x, y, a))

    def clearance(self, pose: tuple[float, float, float] | None = None) -> float:
        """Distance from the vehicle's body to the nearest obstacle (0 in contact); ``pose``: the vehicle's
        present ``pose`` when the caller has just read it."""
        x, y, a = self.pose if pose is None else pose
        q = self.space.point_query_nearest((x, y), _CLEARANCE_RANGE, self._obstacle_filter)
        # How far the centre is from every obstacle here (at least; 0 inside one), for ``clearance_min``.
        self._centre_clear = (x, y, _CLEARANCE_RANGE if q is None else max(q.distance, 0.0))
        if q is None:
            return _CLEARANCE_RANGE
        # The nearest obstacle point, in the body frame, against the rectangle.
        dx, dy = q.point.x - x, q.point.y - y
        lx = abs(dx * math.cos(a) + dy * math.sin(a)) - self.spec.length / 2
        ly = abs(-dx * math.sin(a) + dy * math.cos(a)) - self.spec.width / 2
        return float(math.hypot(max(lx, 0.0), max(ly, 0.0))) if (lx > 0 or ly > 0) else 0.0

    def clearance_min(self, low: float, pose: tuple[float, float, float]) -> float:
        """``min(low, self.clearance(pose))``, without asking the space when the vehicle cannot be within ``low``
        here: the last query found no obstacle within d of the centre, the centre has moved m since, and
        ``clearance`` is never below the centre's distance from the nearest obstacle minus the body's
        half-diagonal (the obstacles do not move), so it is at least d - m - half-diagonal."""
        if self._centre_clear is not None:
            qx, qy, d = self._centre_clear
            if d - math.hypot(pose[0] - qx, pose[1] - qy) - self._half_diagonal - _BOUND_MARGIN >= low:
                return low
        return min(low, self.clearance(pose))


def _boxes(obstacles: list[pymunk.Shape]) -> np.ndarray:
    """The obstacles' bounding boxes (left, bottom, right, top) as the space's index holds them: they never move."""
    bbs = [shape.bb for shape in obstacles]
    return np.array([(b.left, b.bottom, b.right, b.top) for b in bbs]).reshape(-1, 4).T.copy()
