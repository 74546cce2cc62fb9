"""Body builders: the topology of one body (points, springs, outline), nothing else.

Each builder returns a `BodyShape` in world coordinates. Materials, stiffness and mass
are applied by `scene.py`; the builders only decide where points are and which pairs
are joined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyShape:
    points: np.ndarray
    """m, shape (n, 2): initial point positions."""
    springs: np.ndarray
    """Local point indices (a, b), shape (s, 2), int64."""
    outline: np.ndarray
    """Local indices of the boundary loop, counter-clockwise, shape (k,), int64."""


def signed_area(loop: np.ndarray) -> float:
    """Shoelace area of a closed loop of shape (k, 2), m^2; positive if counter-clockwise."""
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _loop_edges(n: int, start: int = 0) -> list[tuple[int, int]]:
    return [(start + i, start + (i + 1) % n) for i in range(n)]


def rectangle(center: np.ndarray, size: np.ndarray, angle: float = 0.0) -> BodyShape:
    """The article's box: 4 corners counter-clockwise, 4 edge springs and 2 diagonals."""
    half = 0.5 * np.asarray(size, dtype=np.float64)
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64) * half
    c, s = np.cos(angle), np.sin(angle)
    points = corners @ np.array([[c, s], [-s, c]]) + center
    springs = [*_loop_edges(4), (0, 2), (1, 3)]
    return BodyShape(points, np.array(springs, dtype=np.int64), np.arange(4, dtype=np.int64))


def ring_blob(center: np.ndarray, radius: float, num_rim_points: int) -> BodyShape:
    """A round squishy: `num_rim_points` rim points plus a hub point at the centre.

    Springs: rim edges (i, i+1), rim chords (i, i+2) that resist bending, and spokes
    from the hub to every rim point that keep the ring from collapsing. The hub is
    the last point and is not part of the outline.
    """
    n = num_rim_points
    angles = 2.0 * np.pi * np.arange(n) / n
    rim = np.stack([np.cos(angles), np.sin(angles)], axis=1) * radius + center
    points = np.vstack([rim, np.asarray(center, dtype=np.float64)[None, :]])
    chords = [(i, (i + 2) % n) for i in range(n)] if n > 4 else []
    spokes = [(n, i) for i in range(n)]
    springs = [*_loop_edges(n), *chords, *spokes]
    return BodyShape(points, np.array(springs, dtype=np.int64), np.arange(n, dtype=np.int64))


def pressure_ring(center: np.ndarray, radius: float, num_rim_points: int) -> BodyShape:
    """A balloon: a rim of `num_rim_points` points joined by edge springs only.

    Its shape comes from the gas pressure the scene gives it (see `forces.py`).
    """
    n = num_rim_points
    angles = 2.0 * np.pi * np.arange(n) / n
    rim = np.stack([np.cos(angles), np.sin(angles)], axis=1) * radius + center
    return BodyShape(rim, np.array(_loop_edges(n), dtype=np.int64), np.arange(n, dtype=np.int64))


def polygon(vertices: np.ndarray) -> BodyShape:
    """A body from its outline: every pair of vertices is joined (edges and braces),
    so the shape holds, concave or not. Vertices must be counter-clockwise."""
    n = len(vertices)
    springs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    return BodyShape(
        np.asarray(vertices, dtype=np.float64),
        np.array(springs, dtype=np.int64),
        np.arange(n, dtype=np.int64),
    )
