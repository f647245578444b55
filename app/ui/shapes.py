"""Flat meshes for a top view: discs and rings of radius 1 on the ground plane."""

from __future__ import annotations

import math

import numpy as np


def disc(segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """A flat disc of radius 1 on z = 0: (vertices, faces)."""
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    v = np.vstack([[0, 0, 0], np.c_[np.cos(a), np.sin(a), np.zeros(segments)]]).astype(np.float32)
    f = np.array([[0, 1 + i, 1 + (i + 1) % segments] for i in range(segments)], dtype=np.uint32)
    return v, f


def ring(inner: float = 0.78, segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """A flat annulus from ``inner`` to 1 on z = 0: (vertices, faces)."""
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    outer = np.c_[np.cos(a), np.sin(a), np.zeros(segments)]
    v = np.vstack([outer, inner * outer]).astype(np.float32)
    f = []
    for i in range(segments):
        j = (i + 1) % segments
        f += [[i, j, segments + i], [j, segments + j, segments + i]]
    return v, np.array(f, dtype=np.uint32)
