"""Contact stages: detection by point-in-polygon, response by positional correction
and an impulse, both split by inverse mass so that linear momentum is conserved.

A contact is an outline point p found inside a polygon, and the polygon's closest
edge (i, j) with parameter t in [0, 1] and outward normal n. The non-penetration
constraint C = (x_p - (1 - t) x_i - t x_j) . n has gradient (n, -(1 - t) n, -t n),
so its effective inverse mass is w = w_p + (1 - t)^2 w_i + t^2 w_j. Static colliders
have infinite mass: their w_i = w_j = 0. Each contact is recorded so that the
friction stage can cap its tangential impulse at mu times the normal one (Coulomb).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from squishy_env.physics.model import Model

BODY_CONTACTS, STATIC_CONTACTS, FRICTION = 0, 1, 2
CONTACT_STAGES = {
    "body_contacts": BODY_CONTACTS,
    "static_contacts": STATIC_CONTACTS,
    "friction": FRICTION,
}

CONTACT_SKIN = 1e-6
"""m: a corrected point is placed this far outside the surface, so that the next
ray cast sees it outside rather than exactly on the edge."""

# Columns of a contact record.
C_POINT, C_EDGE_A, C_EDGE_B = 0, 1, 2
C_T, C_NX, C_NY, C_IMPULSE, C_FRICTION, C_WEIGHT, C_DEPTH = 0, 1, 2, 3, 4, 5, 6


class ContactBuffers(NamedTuple):
    """Per-world work arrays of the contact stages (K = capacity of contacts)."""

    loops: np.ndarray
    """Gathered outline of the polygon being tested, m, shape (worlds, E_max, 2)."""
    body_boxes: np.ndarray
    """(xmin, ymin, xmax, ymax) of each body, m, shape (worlds, B, 4)."""
    ints: np.ndarray
    """(point, edge point a, edge point b; -1 for static), shape (worlds, K, 3), int64."""
    floats: np.ndarray
    """(t, nx, ny, normal impulse N s, friction, inverse mass 1/kg, depth m),
    shape (worlds, K, 7)."""
    counts: np.ndarray
    """Contacts recorded this substep, shape (worlds,), int64."""


def contact_buffers(model: Model, num_worlds: int) -> ContactBuffers:
    """Allocate the contact work arrays for `num_worlds` worlds of `model`."""
    loop_sizes = np.diff(model.body_outline_ranges, axis=1).ravel()
    static_sizes = np.diff(model.static_ranges, axis=1).ravel()
    longest = int(max([1, *loop_sizes, *static_sizes]))
    capacity = 4 * len(model.outline_points) + 8
    return ContactBuffers(
        loops=np.zeros((num_worlds, longest, 2)),
        body_boxes=np.zeros((num_worlds, model.num_bodies, 4)),
        ints=np.zeros((num_worlds, capacity, 3), dtype=np.int64),
        floats=np.zeros((num_worlds, capacity, 7)),
        counts=np.zeros(num_worlds, dtype=np.int64),
    )


@njit(cache=True)
def point_in_polygon(px: float, py: float, loop: np.ndarray, n: int) -> bool:
    """Even-odd ray cast toward +x against the closed loop `loop[:n]` (n, 2).

    Half-open in y, so a point on an edge shared by two polygons is inside exactly
    one of them; concave loops are handled like convex ones.
    """
    inside = False
    j = n - 1
    for i in range(n):
        xi, yi = loop[i, 0], loop[i, 1]
        xj, yj = loop[j, 0], loop[j, 1]
        if (yi > py) != (yj > py):
            # Interpolate from the lower end, so that an edge shared by two polygons
            # (walked in opposite directions) gives both the same crossing, bit for bit.
            if yi > yj:
                xi, yi, xj, yj = xj, yj, xi, yi
            if px < xi + (py - yi) * (xj - xi) / (yj - yi):
                inside = not inside
        j = i
    return inside


@njit(cache=True)
def closest_edge(px: float, py: float, loop: np.ndarray, n: int):
    """The edge of `loop[:n]` nearest to (px, py).

    Returns (k, t, distance, nx, ny): edge k runs from vertex k to k + 1, t in [0, 1]
    is the closest point's parameter along it, n its outward (counter-clockwise) unit
    normal. Zero-length edges are skipped.
    """
    best_k, best_t, best_d2, best_nx, best_ny = -1, 0.0, np.inf, 0.0, 0.0
    for k in range(n):
        ax, ay = loop[k, 0], loop[k, 1]
        kb = (k + 1) % n
        ex, ey = loop[kb, 0] - ax, loop[kb, 1] - ay
        length2 = ex * ex + ey * ey
        if length2 < 1e-24:
            continue
        t = min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey) / length2))
        dx, dy = ax + t * ex - px, ay + t * ey - py
        d2 = dx * dx + dy * dy
        if d2 < best_d2:
            length = np.sqrt(length2)
            best_k, best_t, best_d2 = k, t, d2
            best_nx, best_ny = ey / length, -ex / length
    return best_k, best_t, np.sqrt(best_d2), best_nx, best_ny


@njit(cache=True)
def relative_normal_velocity(v, p, i, j, t, nx, ny) -> float:
    """(v_p - (1 - t) v_i - t v_j) . n, m/s; negative while the point approaches."""
    vrel_x, vrel_y = v[p, 0], v[p, 1]
    if i >= 0:
        vrel_x -= (1.0 - t) * v[i, 0] + t * v[j, 0]
        vrel_y -= (1.0 - t) * v[i, 1] + t * v[j, 1]
    return vrel_x * nx + vrel_y * ny


@njit(cache=True)
def resolve_contact(
    x: np.ndarray,
    v: np.ndarray,
    v_start: np.ndarray,
    m: Model,
    p: int,
    i: int,
    j: int,
    t: float,
    nx: float,
    ny: float,
    depth: float,
    restitution: float,
) -> tuple[float, float]:
    """Push point p out along n and edge (i, j) in, then apply the normal impulse.

    i = j = -1 means a static edge. The bounce is restitution times the approach speed
    at the start of the substep (`v_start`), as in Box2D: the speed the substep's own
    forces added is not an impact, so a resting contact carrying a heavy load does not
    bounce. Returns (normal impulse N s, inverse mass 1/kg).
    """
    wp = m.point_inverse_masses[p]
    wi = m.point_inverse_masses[i] * (1.0 - t) ** 2 if i >= 0 else 0.0
    wj = m.point_inverse_masses[j] * t**2 if j >= 0 else 0.0
    weight = wp + wi + wj
    if weight == 0.0:
        return 0.0, 0.0
    # Positional correction: the constraint moves by lam * weight = depth.
    lam = (depth + CONTACT_SKIN) / weight
    x[p, 0] += wp * lam * nx
    x[p, 1] += wp * lam * ny
    if i >= 0:
        scale_i = m.point_inverse_masses[i] * (1.0 - t) * lam
        scale_j = m.point_inverse_masses[j] * t * lam
        x[i, 0] -= scale_i * nx
        x[i, 1] -= scale_i * ny
        x[j, 0] -= scale_j * nx
        x[j, 1] -= scale_j * ny
    approach = relative_normal_velocity(v, p, i, j, t, nx, ny)
    if approach >= 0.0:
        return 0.0, weight
    impact = -relative_normal_velocity(v_start, p, i, j, t, nx, ny)
    bounce = restitution * impact if impact > m.restitution_threshold else 0.0
    impulse = (bounce - approach) / weight
    apply_impulse(v, m, p, i, j, t, impulse * nx, impulse * ny)
    return impulse, weight


@njit(cache=True)
def apply_impulse(
    v: np.ndarray, m: Model, p: int, i: int, j: int, t: float, jx: float, jy: float
) -> None:
    """Impulse (jx, jy) on point p, and its opposite on the edge (i, j) at t."""
    v[p, 0] += m.point_inverse_masses[p] * jx
    v[p, 1] += m.point_inverse_masses[p] * jy
    if i >= 0:
        v[i, 0] -= m.point_inverse_masses[i] * (1.0 - t) * jx
        v[i, 1] -= m.point_inverse_masses[i] * (1.0 - t) * jy
        v[j, 0] -= m.point_inverse_masses[j] * t * jx
        v[j, 1] -= m.point_inverse_masses[j] * t * jy


@njit(cache=True)
def record_contact(
    ints, floats, count, p, i, j, t, nx, ny, impulse, friction, weight, depth
) -> int:
    """Append a contact for the friction stage; returns the new count. A full buffer
    drops the record (friction for that contact is skipped, the contact itself is not)."""
    if count >= ints.shape[0]:
        return count
    ints[count, C_POINT], ints[count, C_EDGE_A], ints[count, C_EDGE_B] = p, i, j
    floats[count, C_T], floats[count, C_NX], floats[count, C_NY] = t, nx, ny
    floats[count, C_IMPULSE], floats[count, C_FRICTION] = impulse, friction
    floats[count, C_WEIGHT], floats[count, C_DEPTH] = weight, depth
    return count + 1


@njit(cache=True)
def gather_outline(x: np.ndarray, m: Model, body: int, loop: np.ndarray) -> int:
    """Copy body's outline positions into `loop`; returns its length."""
    start, stop = m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]
    for k in range(start, stop):
        loop[k - start, 0] = x[m.outline_points[k], 0]
        loop[k - start, 1] = x[m.outline_points[k], 1]
    return stop - start


@njit(cache=True)
def compute_body_boxes(x: np.ndarray, m: Model, boxes: np.ndarray) -> None:
    """Broadphase: the bounding box of each body's outline, (B, 4)."""
    for body in range(m.body_outline_ranges.shape[0]):
        start, stop = m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]
        boxes[body, 0] = boxes[body, 1] = np.inf
        boxes[body, 2] = boxes[body, 3] = -np.inf
        for k in range(start, stop):
            p = m.outline_points[k]
            boxes[body, 0] = min(boxes[body, 0], x[p, 0])
            boxes[body, 1] = min(boxes[body, 1], x[p, 1])
            boxes[body, 2] = max(boxes[body, 2], x[p, 0])
            boxes[body, 3] = max(boxes[body, 3], x[p, 1])


@njit(cache=True)
def in_box(px: float, py: float, boxes: np.ndarray, k: int) -> bool:
    """Whether (px, py) lies in box k of `boxes` (n, 4)."""
    return boxes[k, 0] <= px <= boxes[k, 2] and boxes[k, 1] <= py <= boxes[k, 3]


@njit(cache=True)
def boxes_overlap(boxes: np.ndarray, a: int, b: int) -> bool:
    """Whether boxes a and b of `boxes` (n, 4) overlap."""
    return (
        boxes[a, 0] <= boxes[b, 2]
        and boxes[b, 0] <= boxes[a, 2]
        and boxes[a, 1] <= boxes[b, 3]
        and boxes[b, 1] <= boxes[a, 3]
    )


@njit(cache=True)
def collide_static(x, v, v_start, m: Model, vertices, boxes, ints, floats, count: int) -> int:
    """Every outline point against every static collider whose box holds it.

    vertices (V, 2) and boxes (C, 4) are this world's placement of the colliders.
    """
    for body in range(m.body_outline_ranges.shape[0]):
        for k in range(m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]):
            p = m.outline_points[k]
            for c in range(m.static_ranges.shape[0]):
                if not in_box(x[p, 0], x[p, 1], boxes, c):
                    continue
                loop = vertices[m.static_ranges[c, 0] : m.static_ranges[c, 1]]
                n = loop.shape[0]
                if not point_in_polygon(x[p, 0], x[p, 1], loop, n):
                    continue
                edge, t, depth, nx, ny = closest_edge(x[p, 0], x[p, 1], loop, n)
                if edge < 0:
                    continue
                restitution = max(m.body_restitution[body], m.static_restitution[c])
                friction = np.sqrt(m.body_friction[body] * m.static_friction[c])
                impulse, weight = resolve_contact(
                    x, v, v_start, m, p, -1, -1, t, nx, ny, depth, restitution
                )
                count = record_contact(
                    ints, floats, count, p, -1, -1, t, nx, ny, impulse, friction, weight, depth
                )
    return count


@njit(cache=True)
def collide_bodies(x, v, v_start, m: Model, loop, boxes, ints, floats, count: int) -> int:
    """Every outline point of one body against the outline of every other body
    whose box holds it, both ways round for each pair."""
    num_bodies = m.body_outline_ranges.shape[0]
    compute_body_boxes(x, m, boxes)
    for target in range(num_bodies):
        t_start = m.body_outline_ranges[target, 0]
        for body in range(num_bodies):
            if body == target or not boxes_overlap(boxes, body, target):
                continue
            n = gather_outline(x, m, target, loop)
            for k in range(m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]):
                p = m.outline_points[k]
                if not in_box(x[p, 0], x[p, 1], boxes, target):
                    continue
                if not point_in_polygon(x[p, 0], x[p, 1], loop, n):
                    continue
                edge, t, depth, nx, ny = closest_edge(x[p, 0], x[p, 1], loop, n)
                if edge < 0:
                    continue
                i = m.outline_points[t_start + edge]
                j = m.outline_points[t_start + (edge + 1) % n]
                restitution = max(m.body_restitution[body], m.body_restitution[target])
                friction = np.sqrt(m.body_friction[body] * m.body_friction[target])
                impulse, weight = resolve_contact(
                    x, v, v_start, m, p, i, j, t, nx, ny, depth, restitution
                )
                count = record_contact(
                    ints, floats, count, p, i, j, t, nx, ny, impulse, friction, weight, depth
                )
                # The edge moved: refresh its two entries of the gathered outline.
                for q, kq in ((i, edge), (j, (edge + 1) % n)):
                    loop[kq, 0] = x[q, 0]
                    loop[kq, 1] = x[q, 1]
    return count


@njit(cache=True)
def apply_friction(v, m: Model, ints, floats, count: int) -> None:
    """Coulomb friction for each recorded contact: the tangential impulse that would
    stop the sliding, capped at mu times the contact's normal impulse."""
    for c in range(count):
        p, i, j = ints[c, C_POINT], ints[c, C_EDGE_A], ints[c, C_EDGE_B]
        t, nx, ny = floats[c, C_T], floats[c, C_NX], floats[c, C_NY]
        weight = floats[c, C_WEIGHT]
        cap = floats[c, C_FRICTION] * floats[c, C_IMPULSE]
        if weight == 0.0 or cap == 0.0:
            continue
        slide = relative_normal_velocity(v, p, i, j, t, -ny, nx)  # along the tangent
        tangent_impulse = min(cap, max(-cap, -slide / weight))
        apply_impulse(v, m, p, i, j, t, -tangent_impulse * ny, tangent_impulse * nx)


@njit(cache=True)
def resolve_contacts(
    program, x, v, v_start, m: Model, static_vertices, static_boxes, loop, body_boxes, ints, floats
) -> int:
    """Run the contact stages listed in `program` for one world; returns the number
    of contacts recorded. `v_start` (P, 2) holds the velocities at the substep's start."""
    count = 0
    for stage in program:
        if stage == BODY_CONTACTS:
            count = collide_bodies(x, v, v_start, m, loop, body_boxes, ints, floats, count)
        elif stage == STATIC_CONTACTS:
            count = collide_static(
                x, v, v_start, m, static_vertices, static_boxes, ints, floats, count
            )
        elif stage == FRICTION:
            apply_friction(v, m, ints, floats, count)
    return count
