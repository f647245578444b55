"""pymunk's private members, for speed: the only module of ours that names them.

The world reads a pose and sets the control body several times a tick, steps the space four times a tick and
queries a few hundred shapes per VMT. pymunk's public calls for these (``Body.position``, ``Body.angle`` and the
body setters, ``Space.step``, ``Shape.segment_query``) are thin Python wrappers around chipmunk's C functions; the
wrappers' result objects and checks cost more than the C calls. Here the same C functions are called through
pymunk's own binding (``pymunk._chipmunk_cffi``) on the C handles pymunk keeps (``body._body``, ``shape._shape``,
``space._space``), so the numbers are the public calls' numbers, bit for bit.

Checked on pymunk ``CHECKED_ON`` (pyproject pins ``pymunk>=7.3,<7.4``). ``missing()`` lists the private names this
pymunk lacks; when any is missing at import, this module warns once and takes the public calls instead (the same
numbers, slower): a pymunk that moved them slows the simulation down but never changes it.
``tests/sim/test_pymunk_adapter.py`` fails, naming what moved, when pymunk changes them, and checks the fast
calls against the public ones.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence

import pymunk

CHECKED_ON = ("7.3.1",)  # pymunk versions whose private members were read and checked against this module

# What ``Space.step`` works through around chipmunk's step: bodies to check, adds and removals asked for during a
# step, post-step callbacks, shapes removed. With all of them empty its only work is the C step, locked.
_STEP_QUEUES = ("_bodies_to_check", "_add_later", "_remove_later", "_post_step_callbacks", "_removed_shapes")
_C_FUNCTIONS = ("cpBodyGetPosition", "cpBodyGetAngle", "cpBodySetAngle", "cpBodySetAngularVelocity",
                "cpBodySetVelocity", "cpSpaceStep", "cpShapeSegmentQuery")


def missing() -> list[str]:
    """The private members of pymunk that this module uses and the installed pymunk lacks (empty: all there)."""
    try:
        from pymunk import _chipmunk_cffi as binding  # pymunk's C binding (private)
    except ImportError:
        return ["pymunk._chipmunk_cffi"]
    out = [f"pymunk._chipmunk_cffi.{name}" for name in ("ffi", "lib") if not hasattr(binding, name)]
    lib = getattr(binding, "lib", None)
    out += [f"pymunk._chipmunk_cffi.lib.{name}" for name in _C_FUNCTIONS if lib is not None and not hasattr(lib, name)]
    space, body = pymunk.Space(), pymunk.Body(1.0, 1.0)
    shape = pymunk.Circle(body, 1.0)
    out += [f"Space.{name}" for name in ("_space", "_locked", *_STEP_QUEUES) if not hasattr(space, name)]
    out += [f"{type(o).__name__}.{name}" for o, name in ((body, "_body"), (shape, "_shape")) if not hasattr(o, name)]
    return out


_MISSING = missing()
FAST = not _MISSING  # the private calls run (else the public ones)
if FAST:
    from pymunk._chipmunk_cffi import ffi as _ffi  # noqa: SLF001  (pymunk's C binding: the calls below)
    from pymunk._chipmunk_cffi import lib as _cp  # noqa: SLF001  (pymunk's C binding: the calls below)
else:  # pragma: no cover - only with a pymunk that moved them
    warnings.warn(f"pymunk {pymunk.version} lacks {', '.join(_MISSING)} (finegrain/sim/pymunk_adapter.py was checked "
                  f"on pymunk {', '.join(CHECKED_ON)}): the simulation takes pymunk's public calls, the same numbers "
                  "but slower", RuntimeWarning, stacklevel=2)


def pose(body: pymunk.Body) -> tuple[float, float, float]:
    """``(*body.position, body.angle)`` as floats."""
    if not FAST:
        p = body.position
        return float(p.x), float(p.y), float(body.angle)
    b = body._body  # noqa: SLF001  (the body's C handle: what Body.position and Body.angle read)
    p = _cp.cpBodyGetPosition(b)
    return float(p.x), float(p.y), float(_cp.cpBodyGetAngle(b))


def angle(body: pymunk.Body) -> float:
    """``body.angle``."""
    if not FAST:
        return float(body.angle)
    return float(_cp.cpBodyGetAngle(body._body))  # noqa: SLF001  (the body's C handle: what Body.angle reads)


def set_motion(body: pymunk.Body, angle: float, angular_velocity: float, velocity: tuple[float, float]) -> None:
    """``body.angle``, ``body.angular_velocity`` and ``body.velocity`` set, in that order."""
    if not FAST:
        body.angle, body.angular_velocity, body.velocity = angle, angular_velocity, velocity
        return
    b = body._body  # noqa: SLF001  (the body's C handle: what the Body setters write)
    _cp.cpBodySetAngle(b, angle)
    _cp.cpBodySetAngularVelocity(b, angular_velocity)
    _cp.cpBodySetVelocity(b, velocity)


def step(space: pymunk.Space, dt: float, substeps: int) -> None:
    """``space.step(dt)`` ``substeps`` times: chipmunk's step itself, locked as ``Space.step`` locks it, when
    nothing is queued for ``Space.step`` to do around it (else ``Space.step``)."""
    if not FAST or space.threaded or any(getattr(space, name) for name in _STEP_QUEUES):
        for _ in range(substeps):
            space.step(dt)
        return
    raw = space._space  # noqa: SLF001  (the space's C handle: what Space.step steps)
    space._locked = True  # noqa: SLF001  (as Space.step locks it: adds and removals in callbacks wait)
    try:
        for _ in range(substeps):
            _cp.cpSpaceStep(raw, dt)
    finally:
        space._locked = False  # noqa: SLF001  (as Space.step unlocks it)


def swept_hits(shapes: Sequence[pymunk.Shape], start: tuple[float, float], ends: Sequence[tuple[float, float]],
               radius: float, pairs: Iterable[tuple[int, int]], best: list[float]) -> None:
    """For each ``(k, i)`` of ``pairs``: ``best[k]`` lowered to the alpha of ``shapes[i]``'s hit by the circle of
    ``radius`` swept from ``start`` to ``ends[k]`` (``shape.segment_query(start, ends[k], radius).alpha``)."""
    if not FAST:
        for k, i in pairs:
            hit = shapes[i].segment_query(start, ends[k], radius)
            if hit is not None and hit.shape is not None and hit.alpha < best[k]:
                best[k] = hit.alpha
        return
    info = _ffi.new("cpSegmentQueryInfo *")
    for k, i in pairs:
        c_shape = shapes[i]._shape  # noqa: SLF001  (the shape's C handle: what Shape.segment_query queries)
        if _cp.cpShapeSegmentQuery(c_shape, start, ends[k], radius, info) and info.alpha < best[k]:
            best[k] = info.alpha

