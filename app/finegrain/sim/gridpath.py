"""The planner's shortest paths on its grid, compiled (numba, ``cache=True``).

Dijkstra from the goal over the 8-connected grid of free cells, with buckets
instead of a heap and the grid's neighbours computed in place, so that no
graph is built or copied. It gives the same distances, to the last bit, as scipy's Dijkstra
over the grid's graph (``planner.Grid.cost_to_go_scipy``, the fallback when
numba does not import): both compute, for every cell, the smallest of the
sums ``((0 + w1) + w2) + ...`` along the paths to it, and that smallest sum
does not depend on the order in which cells are settled, because rounding is
monotone and every step adds a positive length.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# The 8 neighbours (di, dj), orthogonal first; each has its own step length (``lengths``).
_DI = np.array([0, 0, 1, -1, 1, 1, -1, -1], dtype=np.int64)
_DJ = np.array([1, -1, 0, 0, 1, -1, 1, -1], dtype=np.int64)


# Cells are settled by buckets of half the shortest step: a step from a cell of bucket k lands in a later bucket
# (k + 2, or k + 1 after rounding), so every cell of the lowest open bucket has its final distance, in whatever
# order the bucket is read (Dial's algorithm). A step spans at most 4 buckets (a diagonal is 2.83): 8 are open.
_RING = 8


@njit(cache=True)
def grid_dijkstra(free, source, lengths, di, dj, width):
    """Path length from ``source`` (a flat index) to every cell of the (ny, nx) bool grid ``free`` through
    free cells, a step to neighbour k costing ``lengths[k]``; inf where no path is. ``source`` counts as free.
    ``width``: the buckets' width, at most half the shortest step, more than a quarter of the longest."""
    ny, nx = free.shape
    # The grid inside a border of closed cells, so that no step needs a bounds check; ``closed``: blocked,
    # border or settled (one test a step).
    w = nx + 2
    n = (ny + 2) * w
    closed = np.ones(n, dtype=np.bool_)
    for i in range(ny):
        for j in range(nx):
            closed[(i + 1) * w + j + 1] = not free[i, j]
    step = np.empty(8, dtype=np.int64)
    for m in range(8):
        step[m] = di[m] * w + dj[m]
    dist = np.full(n, np.inf)
    # Each bucket is a linked list of entries (cells) in one pool: a cell is entered each time its distance
    # falls, at most once per neighbour.
    cell = np.empty(8 * ny * nx + 1, dtype=np.int32)
    nxt = np.empty(8 * ny * nx + 1, dtype=np.int32)
    head = np.full(_RING, -1, dtype=np.int32)
    s = (source // nx + 1) * w + source % nx + 1
    closed[s] = False
    dist[s] = 0.0
    cell[0], nxt[0], head[0] = s, -1, 0
    used, waiting = 1, 1
    inv = 1.0 / width
    k = 0
    while waiting:
        slot = k % _RING
        while head[slot] != -1:
            e = head[slot]
            head[slot] = nxt[e]
            waiting -= 1
            u = cell[e]
            if closed[u]:
                continue
            closed[u] = True
            d = dist[u]
            for m in range(8):
                v = u + step[m]
                if closed[v]:
                    continue
                nd = d + lengths[m]
                if nd < dist[v]:
                    dist[v] = nd
                    b = int(nd * inv) % _RING
                    cell[used], nxt[used], head[b] = v, head[b], used
                    used += 1
                    waiting += 1
        k += 1
    out = np.empty((ny, nx))
    for i in range(ny):
        for j in range(nx):
            out[i, j] = dist[(i + 1) * w + j + 1]
    return out


def cost_to_go(free: np.ndarray, source: int, resolution: float) -> np.ndarray:
    """``grid_dijkstra`` with the planner's step lengths: ``resolution`` times the step's length in cells."""
    lengths = np.array([resolution * math.hypot(a, b) for a, b in zip(_DI.tolist(), _DJ.tolist(), strict=True)])
    return grid_dijkstra(free, source, lengths, _DI, _DJ, resolution / 2)


@njit(cache=True)
def field_slope(cost, spacing):
    """The gradient field's arrays from a cost-to-go grid, in one pass and without temporaries: the cost with
    unreachable cells raised to a wall 20 m above the highest reachable cost (``padded``), and the unit
    vector down its slope (``dx``, ``dy``; 0 where flat). The same numbers, to the last bit, as
    ``planner.field_slope_numpy`` (``np.gradient``'s differences: central inside, one-sided at the edges,
    each divided by the same spacing; ``hypot`` and the divisions of the same values)."""
    ny, nx = cost.shape
    top = -np.inf
    for i in range(ny):
        for j in range(nx):
            c = cost[i, j]
            if math.isfinite(c) and c > top:
                top = c
    wall = (0.0 if top == -np.inf else top) + 20.0
    padded = np.empty((ny, nx))
    for i in range(ny):
        for j in range(nx):
            c = cost[i, j]
            padded[i, j] = c if math.isfinite(c) else wall
    dx = np.empty((ny, nx))
    dy = np.empty((ny, nx))
    two = 2.0 * spacing
    for i in range(ny):
        for j in range(nx):
            if ny < 2:
                gy = 0.0
            elif i == 0:
                gy = (padded[1, j] - padded[0, j]) / spacing
            elif i == ny - 1:
                gy = (padded[i, j] - padded[i - 1, j]) / spacing
            else:
                gy = (padded[i + 1, j] - padded[i - 1, j]) / two
            if nx < 2:
                gx = 0.0
            elif j == 0:
                gx = (padded[i, 1] - padded[i, 0]) / spacing
            elif j == nx - 1:
                gx = (padded[i, j] - padded[i, j - 1]) / spacing
            else:
                gx = (padded[i, j + 1] - padded[i, j - 1]) / two
            norm = math.hypot(gx, gy)
            if norm == 0.0:
                norm = 1.0
            dx[i, j] = -gx / norm
            dy[i, j] = -gy / norm
    return padded, dx, dy
