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


def element_triangles(shape: BodyShape) -> np.ndarray:
    """The body's elements: every three points joined pairwise by its springs, as local
    indices, counter-clockwise at rest, shape (t, 3), int64.

    A body with points off its outline (a ring blob's hub) keeps only the triangles that
    have one: a rim's chord triangles (i, i+1, i+2) are slivers that a dent or a flat
    resting rim squashes without any fold. Collinear triples have no area and are left out.
    An element turned inside out is a fold of the body (its outline crosses itself), which
    the outline's area alone does not see; see `contacts.enforce_area_floors`.
    """
    joined = {(min(a, b), max(a, b)) for a, b in shape.springs.tolist()}
    neighbours: dict[int, set[int]] = {}
    for a, b in joined:
        neighbours.setdefault(a, set()).add(b)
        neighbours.setdefault(b, set()).add(a)
    inner = set(range(len(shape.points))) - set(shape.outline.tolist())
    scale = signed_area(shape.points[shape.outline])
    triangles = []
    for a, b in sorted(joined):
        for c in sorted(neighbours[a] & neighbours[b]):
            if c <= b or (inner and not inner & {a, b, c}):
                continue
            area = signed_area(shape.points[[a, b, c]])
            if abs(area) > 1e-9 * abs(scale):
                triangles.append((a, b, c) if area > 0 else (a, c, b))
    return np.array(triangles, dtype=np.int64).reshape(-1, 3)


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
