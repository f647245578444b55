"""The global planner: cost-to-go on a grid of the known obstacles, and the gradient field.

The paper's gradient field (Figure 14) "indicates the globally optimal route
to a goal from any location". Here: obstacles are rasterized onto a grid and
inflated by the vehicle's radius, Dijkstra gives the path length to the goal
from every free cell (8-connected; compiled in ``gridpath.py``, scipy's over
the grid's graph where numba does not import: the same numbers), and the
field's direction at a point is the negative gradient of that cost,
interpolated between cells.
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import label
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from .state import frozen
from .terrain import VEHICLE_RADIUS, Terrain

try:  # the compiled Dijkstra; scipy's (the same numbers, slower) where numba does not import
    from . import gridpath as _gridpath
except ImportError:  # pragma: no cover - numba is a dependency
    _gridpath = None  # type: ignore[assignment]  # the fallback

_STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))  # half of the 8 neighbors; edges are undirected


@dataclass
class Grid:
    """Blocked cells (``True``) of a ``size`` field at ``resolution`` metres per cell."""

    blocked: np.ndarray  # (ny, nx)
    resolution: float

    @classmethod
    def of(cls, terrain: Terrain, known_only: bool = True, resolution: float = 0.5,
           inflate: float = VEHICLE_RADIUS + 0.25) -> "Grid":
        w, h = terrain.size
        nx, ny = int(round(w / resolution)), int(round(h / resolution))
        xs = (np.arange(nx) + 0.5) * resolution
        ys = (np.arange(ny) + 0.5) * resolution
        X, Y = np.meshgrid(xs, ys)
        blocked = (X < inflate) | (Y < inflate) | (X > w - inflate) | (Y > h - inflate)
        # Each obstacle is tested on the cells of its bounding box (plus a cell): the same arithmetic on the
        # same cell centres as over the whole grid, and no cell outside the box can be within reach.
        for rock in terrain.rocks:
            if known_only and not rock.known:
                continue
            cx, cy = rock.center
            reach = rock.radius + inflate
            sub = _box(ny, nx, resolution, cx - reach, cx + reach, cy - reach, cy + reach)
            blocked[sub] |= np.hypot(X[sub] - cx, Y[sub] - cy) <= reach
        for wall in terrain.walls:
            if known_only and not wall.known:
                continue
            a, b = np.array(wall.a), np.array(wall.b)
            ab = b - a
            reach = wall.thickness / 2 + inflate
            sub = _box(ny, nx, resolution, min(a[0], b[0]) - reach, max(a[0], b[0]) + reach,
                       min(a[1], b[1]) - reach, max(a[1], b[1]) + reach)
            Xs, Ys = X[sub], Y[sub]
            t = np.clip(((Xs - a[0]) * ab[0] + (Ys - a[1]) * ab[1]) / float(ab @ ab), 0.0, 1.0)
            blocked[sub] |= np.hypot(Xs - (a[0] + t * ab[0]), Ys - (a[1] + t * ab[1])) <= reach
        return cls(blocked, resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape

    def cell(self, point) -> tuple[int, int]:
        ny, nx = self.shape
        j = min(max(int(point[0] / self.resolution), 0), nx - 1)
        i = min(max(int(point[1] / self.resolution), 0), ny - 1)
        return i, j

    def _free(self, goal) -> tuple[np.ndarray, int]:
        """The free cells, the goal's among them even where inflation covers it, and the goal's flat index."""
        free = ~self.blocked
        gi, gj = self.cell(goal)
        free[gi, gj] = True
        return free, int(gi * self.shape[1] + gj)

    def cost_to_go(self, goal) -> np.ndarray:
        """Path length (m) from every cell to the goal through free cells (8-connected); inf where none.
        Compiled (``gridpath.py``) when numba imports, else ``cost_to_go_scipy``: the same numbers."""
        if _gridpath is None:
            return self.cost_to_go_scipy(goal)
        free, source = self._free(goal)
        return _gridpath.cost_to_go(free, source, self.resolution)

    def cost_to_go_scipy(self, goal) -> np.ndarray:
        """``cost_to_go`` by scipy's Dijkstra over the grid's graph (the planner's first algorithm)."""
        ny, nx = self.shape
        free, source = self._free(goal)
        graph, a, b = _grid_graph(ny, nx, self.resolution)
        # Every edge of the 8-connected grid is in the graph both ways; an edge that touches a blocked
        # cell gets an infinite length (the graph's structure is built once per grid shape).
        ok = free.ravel()
        graph = graph.copy()
        graph.data = np.where(ok[a] & ok[b], graph.data, np.inf)
        dist = dijkstra(graph, directed=True, indices=source)
        return dist.reshape(ny, nx)

    def connected(self, a, b) -> bool:
        """Whether a path of free cells (8-connected) joins point ``a`` to point ``b`` (``b``'s cell counts as
        free, as the goal's does in ``cost_to_go``): where ``cost_to_go(b)`` is finite at ``a``."""
        free, _ = self._free(b)
        labels, _ = label(free, structure=np.ones((3, 3), dtype=bool))
        return bool(labels[self.cell(a)] == labels[self.cell(b)])


@dataclass(frozen=True, eq=False)
class PackedGrid:
    """A grid's blocked cells as bits (an eighth of the bytes), read-only: the learning map's grid in its state."""

    bits: np.ndarray
    shape: tuple[int, int]
    resolution: float

    @classmethod
    def of(cls, grid: Grid) -> "PackedGrid":
        bits = np.packbits(grid.blocked)
        bits.flags.writeable = False
        return cls(bits, grid.shape, grid.resolution)

    @property
    def nbytes(self) -> int:
        return self.bits.nbytes

    def unpack(self) -> Grid:
        """A new grid (its own array) with these cells blocked."""
        n = self.shape[0] * self.shape[1]
        return Grid(np.unpackbits(self.bits, count=n).reshape(self.shape).astype(bool), self.resolution)


def _box(ny: int, nx: int, resolution: float, x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice]:
    """The cells whose centres may lie in [x0, x1] x [y0, y1], one cell more on each side."""
    j0 = max(int(math.floor(x0 / resolution - 0.5)) - 1, 0)
    j1 = min(int(math.ceil(x1 / resolution - 0.5)) + 2, nx)
    i0 = max(int(math.floor(y0 / resolution - 0.5)) - 1, 0)
    i1 = min(int(math.ceil(y1 / resolution - 0.5)) + 2, ny)
    return slice(i0, max(i0, i1)), slice(j0, max(j0, j1))


_GRAPHS: dict[tuple[int, int, float], tuple[csr_matrix, np.ndarray, np.ndarray]] = {}


def _grid_graph(ny: int, nx: int, resolution: float) -> tuple[csr_matrix, np.ndarray, np.ndarray]:
    """The 8-connected grid as a directed CSR graph (each edge both ways), with each stored edge's two
    cells (flat indices, in the CSR's data order)."""
    key = (ny, nx, resolution)
    if key not in _GRAPHS:
        idx = np.arange(ny * nx).reshape(ny, nx)
        rows, cols, weights = [], [], []
        for di, dj in _STEPS:
            i0, i1 = max(0, -di), ny - max(0, di)
            j0, j1 = max(0, -dj), nx - max(0, dj)
            a = idx[i0:i1, j0:j1].ravel()
            b = idx[i0 + di:i1 + di, j0 + dj:j1 + dj].ravel()
            w = np.full(a.size, resolution * math.hypot(di, dj))
            rows += [a, b]
            cols += [b, a]
            weights += [w, w]
        graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(ny * nx, ny * nx)).tocsr()
        src = np.repeat(np.arange(ny * nx), np.diff(graph.indptr))
        _GRAPHS[key] = (graph, src, graph.indices.copy())
    return _GRAPHS[key]


def field_slope_numpy(cost: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gradient field's arrays from the cost-to-go ``cost``: the cost with unreachable cells raised to a
    wall 20 m above the highest reachable cost (so the field slopes away from free space), and the unit vector
    down its slope (x, y; 0 where flat). ``gridpath.field_slope`` (compiled, one pass) gives the same numbers."""
    finite = np.isfinite(cost)
    top = float(cost[finite].max()) if finite.any() else 0.0
    padded = np.where(finite, cost, top + 20.0)
    gy, gx = np.gradient(padded, spacing)
    norm = np.hypot(gx, gy)
    norm[norm == 0] = 1.0
    return padded, -gx / norm, -gy / norm


class GradientField:
    """The direction of the optimal route to the goal at any point (Figure 14).

    Observes the known obstacles only. ``direction(p)`` is a unit vector (or
    None where the goal cannot be reached); ``cost(p)`` the path length to the
    goal, interpolated.
    """

    def __init__(self, terrain: Terrain, resolution: float = 0.5, grid: Grid | None = None):
        """On ``grid`` (the known obstacles of ``terrain`` when None; it becomes the field's, read-only)."""
        self.grid = grid if grid is not None else Grid.of(terrain, known_only=True, resolution=resolution)
        self.goal = terrain.goal
        cost = self.grid.cost_to_go(terrain.goal)
        self.cost_field = cost
        # Inside obstacles the cost is a wall that slopes away from free space.
        slope = field_slope_numpy if _gridpath is None else _gridpath.field_slope
        self._padded, self._dx, self._dy = slope(cost, float(self.grid.resolution))
        # An immutable value, shared by the states that hold it (the env's, the learning map's): never changed.
        for a in (self.grid.blocked, self.cost_field, self._padded, self._dx, self._dy):
            a.flags.writeable = False

    def _bilinear(self, fields: tuple[np.ndarray, ...], p) -> list[float]:
        """Each of ``fields`` at ``p``, interpolated between the four nearest cell centres."""
        r = self.grid.resolution
        ny, nx = fields[0].shape
        x = min(max(p[0] / r - 0.5, 0.0), nx - 1.0)
        y = min(max(p[1] / r - 0.5, 0.0), ny - 1.0)
        j, i = min(int(x), nx - 2), min(int(y), ny - 2)
        fx, fy = x - j, y - i
        gx, gy = 1 - fx, 1 - fy
        out = []
        for field in fields:
            f00, f01, f10, f11 = field.item(i, j), field.item(i, j + 1), field.item(i + 1, j), field.item(i + 1, j + 1)
            out.append(gy * (gx * f00 + fx * f01) + fy * (gx * f10 + fx * f11))
        return out

    def direction(self, p) -> tuple[float, float] | None:
        if math.dist(p, self.goal) < self.grid.resolution:
            dx, dy = self.goal[0] - p[0], self.goal[1] - p[1]
        else:
            dx, dy = self._bilinear((self._dx, self._dy), p)
        n = math.hypot(dx, dy)
        return None if n < 1e-9 else (dx / n, dy / n)

    def cost(self, p) -> float:
        return self._bilinear((self._padded,), p)[0]

    def arrows(self, spacing: float = 5.0) -> np.ndarray:
        """A sparse sample of the field for drawing: rows of (x, y, dx, dy) at reachable cells."""
        r = self.grid.resolution
        step = max(1, round(spacing / r))
        ny, nx = self.cost_field.shape
        rows, cols = np.meshgrid(np.arange(step // 2, ny, step), np.arange(step // 2, nx, step), indexing="ij")
        i, j = rows.ravel(), cols.ravel()
        ok = np.isfinite(self.cost_field[i, j])
        i, j = i[ok], j[ok]
        return np.c_[(j + 0.5) * r, (i + 0.5) * r, self._dx[i, j], self._dy[i, j]]

    def agreement(self, p, vehicle_heading: float, headings_deg) -> np.ndarray:
        """GRADIENT FIELD inputs: cos of each heading's divergence from the field's direction."""
        d = self.direction(p)
        if d is None:
            return np.zeros(len(headings_deg))
        desired = math.atan2(d[1], d[0])
        h = vehicle_heading + _radians(tuple(headings_deg))
        return np.cos(h - desired)

    def desirability(self, p, vehicle_heading: float, headings_deg, lookahead: float = 3.0) -> np.ndarray:
        """The paper's planned improvement: each heading judged on its own, by how much the
        cost-to-go falls over ``lookahead`` metres along it (1: straight down the route)."""
        here = self.cost(p)
        h = vehicle_heading + _radians(tuple(headings_deg))
        out = [(here - self.cost((p[0] + lookahead * math.cos(a), p[1] + lookahead * math.sin(a)))) / lookahead
               for a in h]
        return np.clip(np.array(out), -1.0, 1.0)


@functools.lru_cache(maxsize=16)
def _radians(headings_deg: tuple[float, ...]) -> np.ndarray:
    """A fan's headings in radians, converted once per fan (read-only: it is shared)."""
    h = np.radians(np.asarray(headings_deg, dtype=float))
    h.flags.writeable = False
    return h


@dataclass(frozen=True)
class MapState:
    """A ``LearningMap``'s state: its grid and the grid its field was planned on (both packed), the recompute
    counters, whether a recompute is pending and the VMTs since the last one. The field itself (1.3 MB of
    float64 on the default grid, a new one per recompute) is not kept: ``gradient_field`` gives it while
    anyone still holds it (``field`` is a weak reference), else plans it again on ``planned``, the same
    numbers (about 2 ms)."""

    grid: PackedGrid
    planned: PackedGrid
    field: weakref.ref
    recomputes: int
    recompute_s: float
    learned_cells: int
    pending: bool
    since: int

    def gradient_field(self, terrain: Terrain) -> GradientField:
        """The field (of the map on ``terrain``): as it is while held, else planned again (the last few kept)."""
        f = self.field()
        if f is not None:
            return f
        hit = _REPLANNED.pop(id(self.planned), None)
        if hit is None or hit[0] is not self.planned:
            hit = (self.planned, GradientField(terrain, grid=self.planned.unpack()))
        _REPLANNED[id(self.planned)] = hit  # newest last
        while len(_REPLANNED) > _REPLANNED_KEPT:
            _REPLANNED.pop(next(iter(_REPLANNED)))
        return hit[1]


# Fields planned again for states whose field nobody held (going back and forth near one tick restores the same
# few): by the packed grid they were planned on, which the entry holds (so its id is not reused while kept).
_REPLANNED: dict[int, tuple[PackedGrid, GradientField]] = {}
_REPLANNED_KEPT = 4


@functools.lru_cache(maxsize=8)
def _disc(inflate: float, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The cell offsets within ``inflate`` of a cell (read-only: shared by the maps of that inflation)."""
    r = inflate / resolution
    d = np.arange(-int(math.ceil(r)), int(math.ceil(r)) + 1)
    di, dj = np.meshgrid(d, d, indexing="ij")
    keep = np.hypot(di, dj) * resolution <= inflate
    return frozen(di[keep]), frozen(dj[keep])


class LearningMap:
    """The planner's map, learning from the VMT: obstacles it sees enter the grid, and the gradient field
    is recomputed (``--map learn``, the default).

    ``observe(vmt)`` marks the point where each blocked trajectory ends, inflated as the known obstacles
    are, on a copy of the known grid. A full recompute (Dijkstra over the grid, then the field's gradient)
    costs about 2 ms, many control ticks' worth, so it is lazy: it runs only when a newly blocked cell lies
    on the way from the vehicle to the goal (the cell's distance from the vehicle plus its cost-to-go is
    within ``ON_THE_WAY_M`` of the vehicle's cost-to-go), and at most once per ``EVERY_VMTS`` VMTs; cells
    off the way wait for the next recompute.
    ``field`` is a new ``GradientField`` after each recompute (the old one is never changed).
    """

    ON_THE_WAY_M = 1.0
    EVERY_VMTS = 2  # at most one recompute per second at 2 Hz: the route round a rock is redrawn once as it is seen

    def __init__(self, terrain: Terrain, resolution: float = 0.5, inflate: float = VEHICLE_RADIUS + 0.25,
                 known_only: bool = True, state: MapState | None = None):
        """``known_only=False``: the map holds every obstacle, known or not, from the start (``--map full``, a
        diagnostic). ``state``: a map in that state (of a map on ``terrain`` with this ``inflate``), planned
        as it was then, without planning again."""
        self.terrain, self.inflate = terrain, inflate
        self._packed: tuple[int, PackedGrid] | None = None  # the grid as the last state packed it, by cells learned
        self._planned: tuple[GradientField, PackedGrid] | None = None  # the field's grid, packed, by field
        if state is not None:
            self.restore(state)
            return
        self.grid = Grid.of(terrain, known_only=known_only, resolution=resolution)
        self.field = GradientField(terrain, grid=Grid(self.grid.blocked.copy(), resolution))
        self.recomputes = 0
        self.recompute_s = 0.0  # wall time spent recomputing
        self.learned_cells = 0
        self._pending = False
        self._since = self.EVERY_VMTS  # VMTs since the last recompute
        self._disc = _disc(inflate, resolution)

    # Not in the state: the terrain and the inflation (given), the disc of cells a point blocks (made from the
    # inflation and the grid's resolution) and the last packed grids (shared by states while nothing changes).
    STATIC = frozenset({"terrain", "inflate"})
    DERIVED = frozenset({"_disc", "_packed", "_planned"})

    def state(self) -> MapState:
        """The map's state. Its grid is packed into bits, and the same packed grid is shared by every state
        taken while the map learned nothing new (each cell learned changes ``learned_cells``)."""
        if self._packed is None or self._packed[0] != self.learned_cells:
            self._packed = (self.learned_cells, PackedGrid.of(self.grid))
        if self._planned is None or self._planned[0] is not self.field:
            self._planned = (self.field, PackedGrid.of(self.field.grid))
        return MapState(self._packed[1], self._planned[1], weakref.ref(self.field), self.recomputes,
                        self.recompute_s, self.learned_cells, self._pending, self._since)

    def restore(self, state: MapState) -> None:
        self.grid, self.field = state.grid.unpack(), state.gradient_field(self.terrain)
        self._planned = (self.field, state.planned)
        self.recomputes, self.recompute_s, self.learned_cells = state.recomputes, state.recompute_s, state.learned_cells
        self._pending, self._since = state.pending, state.since
        self._packed = (state.learned_cells, state.grid)
        self._disc = _disc(self.inflate, state.grid.resolution)

    def obstacle_points(self, vmt, half_length: float, half_width: float) -> np.ndarray:
        """Where each blocked trajectory of ``vmt`` ends at an obstacle: (n, 2) points in metres."""
        x, y, a = vmt.pose
        k = np.flatnonzero(vmt.blocked)
        h = a + _radians(tuple(vmt.headings_deg))[k]
        reach = np.asarray(vmt.distance, dtype=float)[k] + half_length + half_width
        return np.column_stack((x + reach * np.cos(h), y + reach * np.sin(h)))

    def observe(self, points: np.ndarray, vehicle_xy) -> bool:
        """Enter the obstacle ``points`` into the map; recompute the field when a new cell is on the way.
        True when the field was recomputed."""
        ny, nx = self.grid.shape
        self._since += 1
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        r = self.grid.resolution
        # Each point's cell as ``Grid.cell`` finds it (truncated, then clamped to the grid), and the disc round it.
        # (np.minimum and np.maximum: np.clip's own numbers, without its wrapper's cost on a few points)
        cj = np.minimum(np.maximum(np.minimum(np.maximum(p[:, 0] / r, -1.0), nx).astype(np.intp), 0), nx - 1)
        ci = np.minimum(np.maximum(np.minimum(np.maximum(p[:, 1] / r, -1.0), ny).astype(np.intp), 0), ny - 1)
        i, j = (ci[:, None] + self._disc[0]).ravel(), (cj[:, None] + self._disc[1]).ravel()
        ok = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        cells = i[ok] * nx + j[ok]
        # The cells newly blocked, each once (discs overlap): what entering the points one by one would block.
        cells = np.unique(cells[~self.grid.blocked.take(cells)])
        if cells.size:
            i, j = np.divmod(cells, nx)
            self.grid.blocked[i, j] = True
            self.learned_cells += cells.size
            cost = self.field.cost_field[i, j]
            here = self.field.cost(vehicle_xy)
            dist = np.hypot((j + 0.5) * r - vehicle_xy[0], (i + 0.5) * r - vehicle_xy[1])
            self._pending |= bool(np.any(np.isfinite(cost) & (dist + cost <= here + self.ON_THE_WAY_M)))
        if not self._pending or self._since < self.EVERY_VMTS:
            return False
        self._recompute()
        return True

    def _recompute(self) -> None:
        import time

        t0 = time.perf_counter()
        self.field = GradientField(self.terrain, grid=Grid(self.grid.blocked.copy(), self.grid.resolution))
        self.recompute_s += time.perf_counter() - t0
        self.recomputes += 1
        self._pending, self._since = False, 0
