"""Flat meshes for a top view: discs, rings, segments as quads and arrows, on the ground plane.

Software WebGL (SwiftShader, no GPU) pays about 50 microseconds for each
instance of an instanced draw, however small: viser's line segments and
batched meshes are instanced (a segment or a mesh an instance), so many
small things are cheapest merged into one plain mesh (one draw). Circles
have 16 sides: at 7 to 10 px radius they are round to a third of a pixel.
"""

from __future__ import annotations

import math

import numpy as np

SIDES = 16  # a circle's sides


def plain_color(rgb) -> tuple[int, int, int]:
    """The color to give a plain mesh so that it shows as ``rgb`` does on viser's batched meshes, lines and points
    (the UI's colors were chosen on those): viser reads their colors as linear values, a plain mesh's as sRGB."""
    c = np.asarray(rgb, dtype=np.float64) / 255.0
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return tuple(int(round(v)) for v in np.clip(srgb * 255.0, 0, 255))  # type: ignore[return-value]


def disc(segments: int = SIDES) -> tuple[np.ndarray, np.ndarray]:
    """A flat disc of radius 1 on z = 0: (vertices, faces)."""
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    v = np.vstack([[0, 0, 0], np.c_[np.cos(a), np.sin(a), np.zeros(segments)]]).astype(np.float32)
    f = np.array([[0, 1 + i, 1 + (i + 1) % segments] for i in range(segments)], dtype=np.uint32)
    return v, f


def discs_mesh(centers: np.ndarray, radius, z: float, segments: int = SIDES) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of flat discs of ``radius`` (one, or one a disc) at ``centers`` (N x 2) and height ``z``:
    (vertices, faces). The faces depend only on N, so moving the discs changes only the vertices."""
    v1, f1 = disc(segments)
    n = len(centers)
    r = np.asarray(radius, dtype=np.float64).reshape(-1, 1, 1)
    v = (v1[None, :, :2] * r + np.asarray(centers, dtype=np.float64).reshape(-1, 1, 2)).reshape(-1, 2)
    v = np.c_[v, np.full(len(v), z)].astype(np.float32)
    f = (f1[None, :, :] + len(v1) * np.arange(n)[:, None, None]).reshape(-1, 3).astype(np.uint32)
    return v, f


def ring(inner: float = 0.78, segments: int = SIDES) -> tuple[np.ndarray, np.ndarray]:
    """A flat annulus from ``inner`` to 1 on z = 0: (vertices, faces)."""
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    outer = np.c_[np.cos(a), np.sin(a), np.zeros(segments)]
    v = np.vstack([outer, inner * outer]).astype(np.float32)
    f = []
    for i in range(segments):
        j = (i + 1) % segments
        f += [[i, j, segments + i], [j, segments + j, segments + i]]
    return v, np.array(f, dtype=np.uint32)


def segments_mesh(a: np.ndarray, b: np.ndarray, width: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of flat quads ``width`` wide from ``a`` to ``b`` (N x 2 each) at height ``z``, two triangles a
    segment: (vertices, faces)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    d = b - a
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    w = np.c_[-d[:, 1], d[:, 0]] / length * (width / 2)  # left of the direction
    corners = np.stack([a - w, b - w, b + w, a + w], axis=1)  # N x 4 x 2
    n = len(a)
    v = np.concatenate([corners, np.full((n, 4, 1), z)], axis=2).reshape(-1, 3).astype(np.float32)
    one = np.array([[0, 1, 2], [0, 2, 3]])  # counter-clockwise seen from above
    f = (one[None, :, :] + 4 * np.arange(n)[:, None, None]).reshape(-1, 3).astype(np.uint32)
    return v, f


def arrows_mesh(arrows: np.ndarray, length: float, width: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of arrows (rows x, y, dx, dy with unit directions) centred on their points: a shaft ``width``
    wide and a filled head, three triangles an arrow. (vertices, faces)."""
    p, d = arrows[:, :2], arrows[:, 2:]
    s = np.c_[-d[:, 1], d[:, 0]]  # left of the direction
    tail, tip = p - d * length / 2, p + d * length / 2
    back = tip - d * length * 0.35
    head = s * length * 0.22
    w = s * width / 2
    corners = np.stack([tail - w, back - w, back + w, tail + w, back - head, tip, back + head], axis=1)  # N x 7 x 2
    n = len(arrows)
    v = np.concatenate([corners, np.full((n, 7, 1), z)], axis=2).reshape(-1, 3).astype(np.float32)
    one = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])  # counter-clockwise seen from above
    f = (one[None, :, :] + 7 * np.arange(n)[:, None, None]).reshape(-1, 3).astype(np.uint32)
    return v, f
