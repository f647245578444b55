"""The global planner: cost-to-go on a grid of the known obstacles, and the gradient field.

The paper's gradient field (Figure 14) "indicates the globally optimal route
to a goal from any location". Here: obstacles are rasterized onto a grid and
inflated by the vehicle's radius, scipy's Dijkstra gives the path length to
the goal from every free cell (8-connected), and the field's direction at a
point is the negative gradient of that cost, interpolated between cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .terrain import VEHICLE_RADIUS, Terrain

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
        for rock in terrain.rocks:
            if known_only and not rock.known:
                continue
            blocked |= np.hypot(X - rock.center[0], Y - rock.center[1]) <= rock.radius + inflate
        for wall in terrain.walls:
            if known_only and not wall.known:
                continue
            a, b = np.array(wall.a), np.array(wall.b)
            ab = b - a
            t = np.clip(((X - a[0]) * ab[0] + (Y - a[1]) * ab[1]) / float(ab @ ab), 0.0, 1.0)
            blocked |= np.hypot(X - (a[0] + t * ab[0]), Y - (a[1] + t * ab[1])) <= wall.thickness / 2 + inflate
        return cls(blocked, resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape

    def cell(self, point) -> tuple[int, int]:
        ny, nx = self.shape
        j = min(max(int(point[0] / self.resolution), 0), nx - 1)
        i = min(max(int(point[1] / self.resolution), 0), ny - 1)
        return i, j

    def cost_to_go(self, goal) -> np.ndarray:
        """Path length (m) from every cell to the goal through free cells; inf where none."""
        ny, nx = self.shape
        free = ~self.blocked
        gi, gj = self.cell(goal)
        free[gi, gj] = True  # the goal is reachable even where inflation covers it
        idx = np.arange(ny * nx).reshape(ny, nx)
        rows, cols, weights = [], [], []
        for di, dj in _STEPS:
            i0, i1 = max(0, -di), ny - max(0, di)
            j0, j1 = max(0, -dj), nx - max(0, dj)
            a = idx[i0:i1, j0:j1]
            b = idx[i0 + di:i1 + di, j0 + dj:j1 + dj]
            ok = free[i0:i1, j0:j1] & free[i0 + di:i1 + di, j0 + dj:j1 + dj]
            rows.append(a[ok])
            cols.append(b[ok])
            weights.append(np.full(int(ok.sum()), self.resolution * math.hypot(di, dj)))
        r, c, wt = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
        graph = coo_matrix((wt, (r, c)), shape=(ny * nx, ny * nx)).tocsr()
        dist = dijkstra(graph, directed=False, indices=int(idx[gi, gj]))
        return dist.reshape(ny, nx)


class GradientField:
    """The direction of the optimal route to the goal at any point (Figure 14).

    Observes the known obstacles only. ``direction(p)`` is a unit vector (or
    None where the goal cannot be reached); ``cost(p)`` the path length to the
    goal, interpolated.
    """

    def __init__(self, terrain: Terrain, resolution: float = 0.5):
        self.grid = Grid.of(terrain, known_only=True, resolution=resolution)
        self.goal = terrain.goal
        cost = self.grid.cost_to_go(terrain.goal)
        self.cost_field = cost
        # Inside obstacles the cost is a wall that slopes away from free space.
        finite = np.isfinite(cost)
        top = float(cost[finite].max()) if finite.any() else 0.0
        padded = np.where(finite, cost, top + 20.0)
        gy, gx = np.gradient(padded, resolution)
        norm = np.hypot(gx, gy)
        norm[norm == 0] = 1.0
        self._dx, self._dy = -gx / norm, -gy / norm
        self._padded = padded

    def _bilinear(self, field: np.ndarray, p) -> float:
        r = self.grid.resolution
        ny, nx = field.shape
        x = min(max(p[0] / r - 0.5, 0.0), nx - 1.0)
        y = min(max(p[1] / r - 0.5, 0.0), ny - 1.0)
        j, i = min(int(x), nx - 2), min(int(y), ny - 2)
        fx, fy = x - j, y - i
        f = field[i:i + 2, j:j + 2]
        return float((1 - fy) * ((1 - fx) * f[0, 0] + fx * f[0, 1]) + fy * ((1 - fx) * f[1, 0] + fx * f[1, 1]))

    def direction(self, p) -> tuple[float, float] | None:
        if math.dist(p, self.goal) < self.grid.resolution:
            d = (self.goal[0] - p[0], self.goal[1] - p[1])
        else:
            d = (self._bilinear(self._dx, p), self._bilinear(self._dy, p))
        n = math.hypot(*d)
        return None if n < 1e-9 else (d[0] / n, d[1] / n)

    def cost(self, p) -> float:
        return self._bilinear(self._padded, p)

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
        h = vehicle_heading + np.radians(np.asarray(headings_deg, dtype=float))
        return np.cos(h - desired)

    def desirability(self, p, vehicle_heading: float, headings_deg, lookahead: float = 3.0) -> np.ndarray:
        """The paper's planned improvement: each heading judged on its own, by how much the
        cost-to-go falls over ``lookahead`` metres along it (1: straight down the route)."""
        here = self.cost(p)
        h = vehicle_heading + np.radians(np.asarray(headings_deg, dtype=float))
        out = [(here - self.cost((p[0] + lookahead * math.cos(a), p[1] + lookahead * math.sin(a)))) / lookahead
               for a in h]
        return np.clip(np.array(out), -1.0, 1.0)
