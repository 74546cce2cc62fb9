"""Contact stages: detection by point-in-polygon, response by positional correction
and an impulse, both split by inverse mass so that linear momentum is conserved.

A contact is an outline point p found inside a polygon (or, for a static collider,
whose path during the substep entered it), and the edge (i, j) it leaves by, with
parameter t in [0, 1] and outward normal n. That edge is the one the point crossed
during the substep, found from the motion (continuous detection), so a fast point is
neither pushed out of the far side of a body nor lets a thin collider through; a
point that crossed nothing (it started the substep inside) leaves by the closest edge
facing its own body, at a capped speed. The non-penetration
constraint C = (x_p - (1 - t) x_i - t x_j) . n has gradient (n, -(1 - t) n, -t n),
so its effective inverse mass is w = w_p + (1 - t)^2 w_i + t^2 w_j. Static colliders
have infinite mass: their w_i = w_j = 0. Each contact is recorded so that the
friction stage can cap its tangential impulse at mu times the normal one (Coulomb).

Between bodies the point may also be the midpoint of an outline edge (p, q), the point
(1 - s) x_p + s x_q with s = 1/2: it catches an edge passing through an edge with every
vertex outside. All of the above then holds with x_p replaced by that point and w_p by
(1 - s)^2 w_p + s^2 w_q.

A contact that goes on touching is held through the next substep: `hold_contacts`,
called by the integrators in every force evaluation, adds the normal and friction forces
that stop its approach and its slip before the positions move, and rolling resistance
(docs/contacts.md). So the stages above deal only with what is new: an impact, or what
the held forces did not stop. A record holds rows [0, K) for this substep's contacts and,
while the stages run, rows [K, 2K) for the last substep's (`keep_touching_contacts`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from squishy_env.physics.forces import loop_area
from squishy_env.physics.model import Model

BODY_CONTACTS, STATIC_CONTACTS, FRICTION, AREA_FLOOR = 0, 1, 2, 3
CONTACT_STAGES = {
    "area_floor": AREA_FLOOR,
    "body_contacts": BODY_CONTACTS,
    "static_contacts": STATIC_CONTACTS,
    "friction": FRICTION,
}

CONTACT_SKIN = 1e-6
"""m: a corrected point is placed this far outside the surface, so that the next
ray cast sees it outside rather than exactly on the edge."""
MAX_PUSH_OUT_SPEED = 0.5
"""m/s: a point that was already inside at the start of a substep (a deep initial
overlap, or one a crushing load keeps in) is pushed out at most this fast, so that
bodies spawned inside each other separate without being flung apart. Penetration made
by the substep's own motion is undone in full, and so is any up to PUSH_OUT_FREE_DEPTH."""
PUSH_OUT_FREE_DEPTH = 0.02
"""m: a point that started the substep inside, but no deeper than this, is pushed out in
full at once: a shallow penetration that a load keeps in (a corner resting on a corner)
is cleared rather than left to settle where the capped push-out just matches the load."""

# Columns of a contact record.
C_POINT, C_POINT_B, C_EDGE_A, C_EDGE_B = 0, 1, 2, 3
C_T, C_NX, C_NY, C_IMPULSE, C_FRICTION, C_WEIGHT, C_DEPTH, C_S = 0, 1, 2, 3, 4, 5, 6, 7
C_AX, C_AY, C_HOLD_N, C_HOLD_T, C_GAP = 8, 9, 10, 11, 12
RECORD_FLOATS = 13
HOLD_ITERATIONS = 4
"""Projected Gauss-Seidel sweeps over the held contacts per force evaluation."""
RELAX_ROUNDS = 1
"""Rounds of body and static contacts after the first, per substep, in a scene with
both: each round finds what the others' corrections undid (a box pressed into the floor
by a load, corner on corner), as Box2D's relax iterations revisit every contact; a
round that finds nothing ends them. One: more rounds lift a 100 kg blob off a 1 kg one
it crushes by position alone, 24 J at two rounds and 35 J at three of the 9.9 J
tests/stability/test_07 allows (docs/contacts.md)."""
HOLD_GAP = 2e-3
"""m: a contact of the last substep is held while its point is no farther than this
outside the surface."""
HOLD_DEPTH = 1e-3
"""m: ... and no deeper than this inside it: a deep overlap is left to the capped
push-out of the contact stages."""


class ContactBuffers(NamedTuple):
    """Per-world work arrays of the contact stages (K = capacity of contacts)."""

    loops: np.ndarray
    """Gathered outline of the polygon being tested, m, shape (worlds, E_max, 2)."""
    start_loops: np.ndarray
    """The same outline at the substep's start, m, shape (worlds, E_max, 2)."""
    body_boxes: np.ndarray
    """(xmin, ymin, xmax, ymax) of each body, m, shape (worlds, B, 4)."""
    ints: np.ndarray
    """(point p, point q, edge point i, edge point j; -1 for none or static), shape
    (worlds, K, 4), int64."""
    floats: np.ndarray
    """(t, nx, ny, normal impulse N s, friction, inverse mass 1/kg, depth m, s),
    shape (worlds, K, 8)."""
    counts: np.ndarray
    """Contacts recorded this substep, shape (worlds,), int64."""


def contact_buffers(model: Model, num_worlds: int) -> ContactBuffers:
    """Allocate the contact work arrays for `num_worlds` worlds of `model`."""
    loop_sizes = np.diff(model.body_outline_ranges, axis=1).ravel()
    static_sizes = np.diff(model.static_ranges, axis=1).ravel()
    longest = int(max([1, *loop_sizes, *static_sizes]))
    capacity = 6 * len(model.outline_points) + 8
    return ContactBuffers(
        loops=np.zeros((num_worlds, longest, 2)),
        start_loops=np.zeros((num_worlds, longest, 2)),
        body_boxes=np.zeros((num_worlds, model.num_bodies, 4)),
        ints=np.zeros((num_worlds, 2 * capacity, 4), dtype=np.int64),
        floats=np.zeros((num_worlds, 2 * capacity, RECORD_FLOATS)),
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
def nearest_edge(
    px: float, py: float, loop: np.ndarray, n: int, ux: float, uy: float, min_cos: float
):
    """The edge of `loop[:n]` nearest to (px, py) among those whose outward normal n
    has n . u > min_cos |u| (a positive component along u = (ux, uy) at min_cos = 0);
    among all edges when u = (0, 0).

    Returns (k, t, distance, nx, ny): edge k runs from vertex k to k + 1, t in [0, 1]
    is the closest point's parameter along it, n its outward (counter-clockwise) unit
    normal; k = -1 if no edge qualifies. Zero-length edges are skipped.
    """
    any_direction = ux == 0.0 and uy == 0.0
    u2 = ux * ux + uy * uy
    best_k, best_t, best_d2, best_nx, best_ny = -1, 0.0, np.inf, 0.0, 0.0
    for k in range(n):
        ax, ay = loop[k, 0], loop[k, 1]
        kb = (k + 1) % n
        ex, ey = loop[kb, 0] - ax, loop[kb, 1] - ay
        length2 = ex * ex + ey * ey
        if length2 < 1e-24:
            continue
        along = ey * ux - ex * uy  # (n . u) |e|
        if not any_direction and (along <= 0.0 or along * along <= min_cos**2 * length2 * u2):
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
def closest_edge(px: float, py: float, loop: np.ndarray, n: int):
    """The edge of `loop[:n]` nearest to (px, py); see `nearest_edge`."""
    return nearest_edge(px, py, loop, n, 0.0, 0.0, 0.0)


@njit(cache=True)
def relative_normal_velocity(v, p, q, s, i, j, t, nx, ny) -> float:
    """((1 - s) v_p + s v_q - (1 - t) v_i - t v_j) . n, m/s; negative while the point
    approaches. q = -1 for a vertex p (s = 0); p = q = -1 is a static vertex (at rest),
    i = j = -1 a static edge."""
    vrel_x, vrel_y = 0.0, 0.0
    if p >= 0:
        vrel_x += (1.0 - s) * v[p, 0]
        vrel_y += (1.0 - s) * v[p, 1]
    if q >= 0:
        vrel_x += s * v[q, 0]
        vrel_y += s * v[q, 1]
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
    q: int,
    s: float,
    i: int,
    j: int,
    t: float,
    nx: float,
    ny: float,
    depth: float,
    restitution: float,
) -> tuple[float, float]:
    """Push the point (1 - s) x_p + s x_q out along n and edge (i, j) in, then apply
    the normal impulse.

    The point is a vertex p when q = -1 (s = 0), a point of the other body's edge
    (p, q) for an edge-edge contact; p = q = -1 is a static vertex, i = j = -1 a static
    edge. The bounce is restitution times the approach speed
    at the start of the substep (`v_start`), as in Box2D: the speed the substep's own
    forces added is not an impact, so a resting contact carrying a heavy load does not
    bounce; nor is speed the substep's forces took away (the bounce is restitution times
    the slower of the two approach speeds). Returns (normal impulse N s, inverse mass 1/kg).
    """
    wp = m.point_inverse_masses[p] * (1.0 - s) ** 2 if p >= 0 else 0.0
    wq = m.point_inverse_masses[q] * s**2 if q >= 0 else 0.0
    wi = m.point_inverse_masses[i] * (1.0 - t) ** 2 if i >= 0 else 0.0
    wj = m.point_inverse_masses[j] * t**2 if j >= 0 else 0.0
    weight = wp + wq + wi + wj
    if weight == 0.0:
        return 0.0, 0.0
    # Positional correction: the constraint moves by lam * weight = depth.
    lam = (depth + CONTACT_SKIN) / weight
    if p >= 0:
        scale_p = m.point_inverse_masses[p] * (1.0 - s) * lam
        x[p, 0] += scale_p * nx
        x[p, 1] += scale_p * ny
    if q >= 0:
        scale_q = m.point_inverse_masses[q] * s * lam
        x[q, 0] += scale_q * nx
        x[q, 1] += scale_q * ny
    if i >= 0:
        scale_i = m.point_inverse_masses[i] * (1.0 - t) * lam
        scale_j = m.point_inverse_masses[j] * t * lam
        x[i, 0] -= scale_i * nx
        x[i, 1] -= scale_i * ny
        x[j, 0] -= scale_j * nx
        x[j, 1] -= scale_j * ny
    approach = relative_normal_velocity(v, p, q, s, i, j, t, nx, ny)
    if approach >= 0.0:
        return 0.0, weight
    # The impact speed is the approach at the substep's start, or the approach now if
    # that is slower: forces that slowed the point during the substep (a spring pulling
    # it back) must not be bounced back as if they had not, or e = 1 makes energy.
    impact = min(-relative_normal_velocity(v_start, p, q, s, i, j, t, nx, ny), -approach)
    bounce = restitution * impact if impact > m.restitution_threshold else 0.0
    impulse = (bounce - approach) / weight
    apply_impulse(v, m.point_inverse_masses, p, q, s, i, j, t, impulse * nx, impulse * ny)
    return impulse, weight


@njit(cache=True)
def apply_impulse(
    v: np.ndarray,
    inverse_masses: np.ndarray,
    p: int,
    q: int,
    s: float,
    i: int,
    j: int,
    t: float,
    jx: float,
    jy: float,
) -> None:
    """Impulse (jx, jy) on the point (1 - s) x_p + s x_q, and its opposite on the edge
    (i, j) at t (-1: a static vertex or edge, or no second point; none of them moves)."""
    if p >= 0:
        v[p, 0] += inverse_masses[p] * (1.0 - s) * jx
        v[p, 1] += inverse_masses[p] * (1.0 - s) * jy
    if q >= 0:
        v[q, 0] += inverse_masses[q] * s * jx
        v[q, 1] += inverse_masses[q] * s * jy
    if i >= 0:
        v[i, 0] -= inverse_masses[i] * (1.0 - t) * jx
        v[i, 1] -= inverse_masses[i] * (1.0 - t) * jy
        v[j, 0] -= inverse_masses[j] * t * jx
        v[j, 1] -= inverse_masses[j] * t * jy


@njit(cache=True)
def record_contact(
    ints, floats, count, p, q, s, i, j, t, nx, ny, impulse, friction, weight, depth,
    ax=0.0, ay=0.0,
) -> int:  # fmt: skip
    """Append a contact for the friction stage; returns the new count. A full buffer
    drops the record (friction for that contact is skipped, the contact itself is not)."""
    if count >= ints.shape[0] // 2:
        return count
    ints[count, C_POINT], ints[count, C_POINT_B] = p, q
    ints[count, C_EDGE_A], ints[count, C_EDGE_B] = i, j
    floats[count, C_T], floats[count, C_NX], floats[count, C_NY] = t, nx, ny
    floats[count, C_IMPULSE], floats[count, C_FRICTION] = impulse, friction
    floats[count, C_WEIGHT], floats[count, C_DEPTH], floats[count, C_S] = weight, depth, s
    floats[count, C_AX], floats[count, C_AY] = ax, ay
    floats[count, C_HOLD_N], floats[count, C_HOLD_T] = 0.0, 0.0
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
def box_meets(
    xmin: float, ymin: float, xmax: float, ymax: float, boxes: np.ndarray, k: int
) -> bool:
    """Whether the box (xmin, ymin, xmax, ymax) overlaps box k of `boxes` (n, 4)."""
    return (
        xmin <= boxes[k, 2] and boxes[k, 0] <= xmax and ymin <= boxes[k, 3] and boxes[k, 1] <= ymax
    )


@njit(cache=True)
def swept_box(
    x: np.ndarray, x_start: np.ndarray, start: int, stop: int
) -> tuple[float, float, float, float]:
    """Bounding box (xmin, ymin, xmax, ymax) of points start..stop-1 over the substep
    (their start and end positions)."""
    xmin = ymin = np.inf
    xmax = ymax = -np.inf
    for p in range(start, stop):
        xmin = min(xmin, x[p, 0], x_start[p, 0])
        ymin = min(ymin, x[p, 1], x_start[p, 1])
        xmax = max(xmax, x[p, 0], x_start[p, 0])
        ymax = max(ymax, x[p, 1], x_start[p, 1])
    return xmin, ymin, xmax, ymax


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
def cross(ax: float, ay: float, bx: float, by: float) -> float:
    """z component of the 2D cross product a x b."""
    return ax * by - ay * bx


@njit(cache=True, inline="always")  # see world.py: a call pays for every array of Model
def next_outline_point(m: Model, first: int, stop: int, k: int) -> int:
    """The point after outline point k on the outline m.outline_points[first:stop]."""
    return m.outline_points[first + (k + 1 - first) % (stop - first)]


@njit(cache=True)
def entry_edge(sx: float, sy: float, px: float, py: float, loop: np.ndarray, n: int):
    """The edge of the fixed loop `loop[:n]` through which the segment from (sx, sy)
    to (px, py) first enters it (continuous detection against a static polygon).

    Only crossings from the outside to the inside count (the segment runs against the
    edge's outward normal). Returns (k, s): edge k at fraction s in [0, 1] of the
    segment, or (-1, 1.0) if the segment enters through no edge.
    """
    dx, dy = px - sx, py - sy
    best_k, best_s = -1, 1.0
    if dx == 0.0 and dy == 0.0:
        return best_k, best_s
    for k in range(n):
        ax, ay = loop[k, 0], loop[k, 1]
        kb = (k + 1) % n
        ex, ey = loop[kb, 0] - ax, loop[kb, 1] - ay
        # Entering: the motion has a negative component along the outward normal
        # (ey, -ex), d . n = d x e < 0.
        denominator = cross(dx, dy, ex, ey)
        if denominator >= 0.0:
            continue
        s = cross(ax - sx, ay - sy, ex, ey) / denominator
        u = cross(ax - sx, ay - sy, dx, dy) / denominator
        if 0.0 <= s <= 1.0 and 0.0 <= u <= 1.0 and (best_k < 0 or s < best_s):
            best_k, best_s = k, s
    return best_k, best_s


@njit(cache=True)
def earliest_root(c0: float, c1: float, c2: float) -> float:
    """The smallest root in [0, 1] of c0 + c1 s + c2 s^2, or 2.0 if there is none."""
    scale = abs(c0) + abs(c1) + abs(c2)
    if scale == 0.0:
        return 2.0
    if abs(c2) <= 1e-12 * scale:
        if c1 == 0.0:
            return 2.0
        s = -c0 / c1
        return s if 0.0 <= s <= 1.0 else 2.0
    discriminant = c1 * c1 - 4.0 * c2 * c0
    if discriminant < 0.0:
        return 2.0
    root = np.sqrt(discriminant)
    # Numerically stable pair of roots.
    q = -0.5 * (c1 + root) if c1 >= 0.0 else -0.5 * (c1 - root)
    best = 2.0
    for s in (q / c2, c0 / q if q != 0.0 else 2.0):
        if 0.0 <= s <= 1.0 and s < best:
            best = s
    return best


@njit(cache=True)
def crossed_moving_edge(
    sx: float, sy: float, px: float, py: float, start_loop: np.ndarray, loop: np.ndarray, n: int
) -> int:
    """The edge of a moving loop that a moving point crossed first during the substep.

    The point moves from (sx, sy) to (px, py) and each vertex of the loop from
    `start_loop[k]` to `loop[k]`, all linearly in time s in [0, 1]. The point crosses
    edge (a, b) into the (counter-clockwise) loop when cross(b - a, p - a) turns from
    <= 0 to > 0: a quadratic in s whose earliest root in [0, 1] is the crossing time,
    if the point is then within the edge. Returns the edge that was crossed first, or -1.
    """
    best_k, best_s = -1, 2.0
    for k in range(n):
        kb = (k + 1) % n
        e0x, e0y = start_loop[kb, 0] - start_loop[k, 0], start_loop[kb, 1] - start_loop[k, 1]
        r0x, r0y = sx - start_loop[k, 0], sy - start_loop[k, 1]
        e1x, e1y = loop[kb, 0] - loop[k, 0], loop[kb, 1] - loop[k, 1]
        r1x, r1y = px - loop[k, 0], py - loop[k, 1]
        f0 = cross(e0x, e0y, r0x, r0y)
        f1 = cross(e1x, e1y, r1x, r1y)
        if not (f0 <= 0.0 < f1):
            continue
        dex, dey, drx, dry = e1x - e0x, e1y - e0y, r1x - r0x, r1y - r0y
        s = earliest_root(f0, cross(e0x, e0y, drx, dry) + cross(dex, dey, r0x, r0y),
                          cross(dex, dey, drx, dry))  # fmt: skip
        if s > 1.0 or s >= best_s:
            continue
        ex, ey = e0x + s * dex, e0y + s * dey
        rx, ry = r0x + s * drx, r0y + s * dry
        length2 = ex * ex + ey * ey
        if length2 < 1e-24:
            continue
        u = (rx * ex + ry * ey) / length2
        if -1e-9 <= u <= 1.0 + 1e-9:
            best_k, best_s = k, s
    return best_k


@njit(cache=True)
def moving_edge_contact(
    sx: float, sy: float, px: float, py: float, start_loop: np.ndarray, loop: np.ndarray, n: int
) -> tuple[bool, int, float, float, float, float]:
    """Contact, found from the motion, of a point inside a moving outline at the end of
    the substep: (started_inside, edge, t, depth, nx, ny). The edge is the one the
    point crossed on its way from (sx, sy) to (px, py) while the outline moved from
    `start_loop` to `loop`; -1 if the point started inside, crossed none, or is back in
    front of the edge it crossed."""
    started_inside = point_in_polygon(sx, sy, start_loop, n)
    if not started_inside:
        edge = crossed_moving_edge(sx, sy, px, py, start_loop, loop, n)
        if edge >= 0:
            t, depth, nx, ny = edge_contact(px, py, loop, n, edge)
            if not depth < 0.0:  # else it is back in front of that edge
                return started_inside, edge, t, depth, nx, ny
    return started_inside, -1, 0.0, 0.0, 0.0, 0.0


@njit(cache=True)
def edge_contact(px: float, py: float, loop: np.ndarray, n: int, k: int):
    """Contact of point (px, py) with edge k of `loop[:n]`: (t, depth, nx, ny), t the
    clamped projection along the edge, n its outward unit normal and depth how far
    the point lies behind the edge's line along -n (negative if in front)."""
    ax, ay = loop[k, 0], loop[k, 1]
    kb = (k + 1) % n
    ex, ey = loop[kb, 0] - ax, loop[kb, 1] - ay
    length2 = ex * ex + ey * ey
    if length2 < 1e-24:
        return 0.0, -1.0, 0.0, 0.0
    length = np.sqrt(length2)
    nx, ny = ey / length, -ex / length
    t = min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey) / length2))
    depth = -((px - ax) * nx + (py - ay) * ny)
    return t, depth, nx, ny


@njit(cache=True)
def escape_edge(px: float, py: float, loop: np.ndarray, n: int, ux: float, uy: float):
    """The edge a point with no crossing to go by leaves a polygon through: the closest
    one whose outward normal is within 60 degrees of (ux, uy), the direction from the
    polygon toward the point's own body (a rectangle or a round outline always has one;
    a thin triangle may not); else the closest with a positive component along it; else
    the closest of all. Same returns as `closest_edge`.

    Not merely the closest facing edge: an edge nearly along (ux, uy), such as a box's
    bottom edge for a box beside it on the floor, passes right by a corner sliding
    along its line, and pushing the corner off it does not part the boxes."""
    found = nearest_edge(px, py, loop, n, ux, uy, 0.5)
    if found[0] < 0:
        found = nearest_edge(px, py, loop, n, ux, uy, 0.0)
    if found[0] < 0:
        return closest_edge(px, py, loop, n)
    return found


@njit(cache=True)
def segment_box_overlaps(sx, sy, px, py, boxes, c) -> bool:
    """Whether the bounding box of the segment (sx, sy)-(px, py) meets box c."""
    return (
        min(sx, px) <= boxes[c, 2]
        and boxes[c, 0] <= max(sx, px)
        and min(sy, py) <= boxes[c, 3]
        and boxes[c, 1] <= max(sy, py)
    )


@njit(cache=True, inline="always")  # a stage: see world.py
def collide_static(
    x, x_start, v, v_start, m: Model, vertices, boxes, loop, start_loop, body_boxes, ints,
    floats, count: int, h: float, first_round: bool,
) -> int:  # fmt: skip
    """Every point against every static collider its substep's path meets (interior
    points too, such as a ring blob's hub: a violent impact can drive them through).

    Continuous detection: if the segment from the point's substep-start position to its
    new one enters the collider, the contact is with the edge it entered through (even
    if the point has already come out of the far side of a thin collider), and the
    point goes back onto that edge's line. A point inside with no entry (it started the
    substep inside) leaves by the closest edge, at most MAX_PUSH_OUT_SPEED * h per
    substep: in the `first_round` of the substep's contacts, not again in the relax
    rounds (`resolve_contacts`). vertices (V, 2) and boxes (C, 4) are this world's
    placement of the colliders.
    """
    push_cap = MAX_PUSH_OUT_SPEED * h
    for body in range(m.body_point_ranges.shape[0]):
        first, stop = m.body_point_ranges[body, 0], m.body_point_ranges[body, 1]
        xmin, ymin, xmax, ymax = swept_box(x, x_start, first, stop)
        for c in range(m.static_ranges.shape[0]):
            if not box_meets(xmin, ymin, xmax, ymax, boxes, c):
                continue  # broadphase: no point of this body comes near collider c
            polygon = vertices[m.static_ranges[c, 0] : m.static_ranges[c, 1]]
            n = polygon.shape[0]
            for p in range(first, stop):
                sx, sy = x_start[p, 0], x_start[p, 1]
                px, py = x[p, 0], x[p, 1]
                if not segment_box_overlaps(sx, sy, px, py, boxes, c):
                    continue
                edge, _ = entry_edge(sx, sy, px, py, polygon, n)
                if edge >= 0:
                    t, depth, nx, ny = edge_contact(px, py, polygon, n, edge)
                    if depth < 0.0:
                        edge = -1  # entered and left again in front of that edge
                if edge < 0:
                    if not in_box(px, py, boxes, c) or not point_in_polygon(px, py, polygon, n):
                        continue
                    edge, t, depth, nx, ny = closest_edge(px, py, polygon, n)
                    if edge < 0:
                        continue
                    if depth > PUSH_OUT_FREE_DEPTH and point_in_polygon(sx, sy, polygon, n):
                        if not first_round:
                            continue  # it had its capped push this substep
                        depth = push_cap
                restitution = max(m.body_restitution[body], m.static_restitution[c])
                friction = np.sqrt(m.body_friction[body] * m.static_friction[c])
                anchor_x, anchor_y = px + depth * nx, py + depth * ny
                impulse, weight = resolve_contact(
                    x, v, v_start, m, p, -1, 0.0, -1, -1, t, nx, ny, depth, restitution
                )
                count = record_contact(
                    ints, floats, count, p, -1, 0.0, -1, -1, t, nx, ny, impulse, friction,
                    weight, depth, anchor_x, anchor_y,
                )  # fmt: skip
    count = collide_static_vertices(
        x, x_start, v, v_start, m, vertices, boxes, loop, start_loop, body_boxes, ints, floats,
        count,
    )  # fmt: skip
    return count


@njit(cache=True, inline="always")  # a stage: see world.py
def collide_static_vertices(
    x, x_start, v, v_start, m: Model, vertices, boxes, loop, start_loop, body_boxes, ints,
    floats, count: int,
) -> int:  # fmt: skip
    """Every static collider's vertices against every body's outline: a thin collider's
    corner that slips between two outline points is caught here (points against
    polygons alone would let a body be impaled on it). The body's edge leaves the
    vertex by the edge that swept over it during the substep (`crossed_moving_edge`
    with the vertex at rest), else by the closest one. A vertex an edge swept over is
    held by that edge even if it is outside the body at the end: the body's corner at
    that edge's end, pushed back out of the collider's side, can leave the vertex just
    outside the next edge while the swept edge runs through the collider with no
    vertex of either inside the other (traced in `boxes`: a box tipping off a pad's end
    then sank 11 mm into it, the deepest random agents reached there)."""
    compute_body_boxes(x, m, body_boxes)
    for body in range(m.body_outline_ranges.shape[0]):
        t_start = m.body_outline_ranges[body, 0]
        n = 0
        for c in range(m.static_ranges.shape[0]):
            if not box_meets(body_boxes[body, 0], body_boxes[body, 1], body_boxes[body, 2],
                             body_boxes[body, 3], boxes, c):  # fmt: skip
                continue  # broadphase: collider c is nowhere near this body
            for q in range(m.static_ranges[c, 0], m.static_ranges[c, 1]):
                vx, vy = vertices[q, 0], vertices[q, 1]
                if not in_box(vx, vy, body_boxes, body):
                    continue
                if n == 0:
                    n = gather_outline(x, m, body, loop)
                    gather_outline(x_start, m, body, start_loop)
                _, edge, t, depth, nx, ny = moving_edge_contact(vx, vy, vx, vy, start_loop, loop, n)
                if edge < 0:
                    if not point_in_polygon(vx, vy, loop, n):
                        continue
                    edge, t, depth, nx, ny = closest_edge(vx, vy, loop, n)
                    if edge < 0:
                        continue
                i = m.outline_points[t_start + edge]
                j = m.outline_points[t_start + (edge + 1) % n]
                restitution = max(m.body_restitution[body], m.static_restitution[c])
                friction = np.sqrt(m.body_friction[body] * m.static_friction[c])
                impulse, weight = resolve_contact(
                    x, v, v_start, m, -1, -1, 0.0, i, j, t, nx, ny, depth, restitution
                )
                count = record_contact(
                    ints, floats, count, -1, -1, 0.0, i, j, t, nx, ny, impulse, friction,
                    weight, depth, vx, vy,
                )  # fmt: skip
                for r, kr in ((i, edge), (j, (edge + 1) % n)):
                    loop[kr, 0] = x[r, 0]
                    loop[kr, 1] = x[r, 1]
    return count


@njit(cache=True)
def point_on_edge(x: np.ndarray, p: int, q: int, s: float) -> tuple[float, float]:
    """(1 - s) x_p + s x_q, m; x_p alone when q = -1."""
    if q < 0:
        return x[p, 0], x[p, 1]
    return (1.0 - s) * x[p, 0] + s * x[q, 0], (1.0 - s) * x[p, 1] + s * x[q, 1]


@njit(cache=True)
def previous_contact_edge(m: Model, ints, p: int, q: int, t_start: int, n: int, previous: int):
    """The edge (index into the target's outline of n points, from t_start) that point
    (p, q) was in contact with at the end of the last substep (its `previous` records,
    from row K on; the latest if several), or -1 if none was on this target."""
    capacity = ints.shape[0] // 2
    for c in range(capacity + previous - 1, capacity - 1, -1):
        if ints[c, C_POINT] != p or ints[c, C_POINT_B] != q:
            continue
        i, j = ints[c, C_EDGE_A], ints[c, C_EDGE_B]
        for k in range(n):
            if m.outline_points[t_start + k] == i and m.outline_points[t_start + (k + 1) % n] == j:
                return k
    return -1


@njit(cache=True)
def collide_bodies(
    x, x_start, v, v_start, m: Model, loop, start_loop, boxes, ints, floats, count: int, h: float,
    previous: int, first_round: bool,
) -> int:  # fmt: skip
    """Every outline point of one body against the outline of every other body
    whose box holds it, both ways round for each pair; then every outline edge's
    midpoint the same way.

    A point found inside leaves by the edge it crossed during the substep, found from
    the motion of the point and of the edge (`crossed_moving_edge`), not by the closest
    edge: a point that has passed the other body's midline is pushed back, not out of
    the far side. Unless that edge faces away from the point's own body (its normal
    against the direction from the other body's centre to its own): a corner of a box
    on a box, sliding over the other's corner, enters by the side edge next to it while
    the other's corner enters it the same way, and the two pushes, along one normal,
    undo each other (traced: 16 mm deep over 8 substeps); such a point leaves as one
    that crossed nothing. A point that crossed no edge (it started the substep inside) leaves by
    the edge it was in contact with at the end of the last substep, if it is at most
    PUSH_OUT_FREE_DEPTH behind it (its push-out was undone by another contact: a corner
    on a corner, whose way out is not the one `escape_edge` would pick), else by
    `escape_edge`; by MAX_PUSH_OUT_SPEED * h per substep if it is deeper than
    PUSH_OUT_FREE_DEPTH (in the `first_round`; the relax rounds leave it alone).

    Edge midpoints catch an edge passing through an edge with all four ends outside
    (two equal boxes pushed together, whose corners slide past each other a fraction
    of a millimetre apart): a midpoint that crossed an edge of the other body is pushed
    back with its edge's two ends (the contact point (x_p + x_q) / 2). They run after
    every vertex, which are the better contacts where both see the same overlap. A
    midpoint that crossed nothing is pushed out like such a vertex only if it started
    the substep inside and both ends of its edge are outside, so that nothing else
    pushes that edge out (two boxes resting side to side, corner on corner); an edge
    with an end inside is left to that end's vertex contact.
    """
    num_bodies = m.body_outline_ranges.shape[0]
    push_cap = MAX_PUSH_OUT_SPEED * h
    for midpoints in range(2):
        compute_body_boxes(x, m, boxes)
        s = 0.5 if midpoints else 0.0
        for target in range(num_bodies):
            t_start = m.body_outline_ranges[target, 0]
            for body in range(num_bodies):
                if body == target or not boxes_overlap(boxes, body, target):
                    continue
                n = gather_outline(x, m, target, loop)
                gather_outline(x_start, m, target, start_loop)
                # From the target's centre toward the body's: the sensible way out for a
                # point with no crossing to go by.
                ux = (boxes[body, 0] + boxes[body, 2]) - (boxes[target, 0] + boxes[target, 2])
                uy = (boxes[body, 1] + boxes[body, 3]) - (boxes[target, 1] + boxes[target, 3])
                first, stop = m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]
                for k in range(first, stop):
                    p = m.outline_points[k]
                    q = next_outline_point(m, first, stop, k) if midpoints else -1
                    px, py = point_on_edge(x, p, q, s)
                    if not in_box(px, py, boxes, target):
                        continue
                    if not point_in_polygon(px, py, loop, n):
                        continue
                    sx, sy = point_on_edge(x_start, p, q, s)
                    started_inside, edge, t, depth, nx, ny = moving_edge_contact(
                        sx, sy, px, py, start_loop, loop, n
                    )
                    if edge >= 0 and nx * ux + ny * uy < 0.0:
                        edge = -1  # crossed an edge facing away from its own body
                    if edge < 0:
                        if midpoints and (
                            not started_inside
                            or point_in_polygon(x[p, 0], x[p, 1], loop, n)
                            or point_in_polygon(x[q, 0], x[q, 1], loop, n)
                        ):
                            continue
                        edge = -1
                        if started_inside:
                            edge = previous_contact_edge(m, ints, p, q, t_start, n, previous)
                            if edge >= 0:
                                t, depth, nx, ny = edge_contact(px, py, loop, n, edge)
                                # Not in front of it (inside by another edge) nor deep
                                # (a deep overlap leaves by the way escape_edge picks).
                                if not 0.0 <= depth <= PUSH_OUT_FREE_DEPTH:
                                    edge = -1
                        if edge < 0:
                            edge, t, depth, nx, ny = escape_edge(px, py, loop, n, ux, uy)
                        if edge < 0:
                            continue
                        if started_inside and depth > PUSH_OUT_FREE_DEPTH:
                            if not first_round:
                                continue  # it had its capped push this substep
                            depth = push_cap
                    i = m.outline_points[t_start + edge]
                    j = m.outline_points[t_start + (edge + 1) % n]
                    restitution = max(m.body_restitution[body], m.body_restitution[target])
                    friction = np.sqrt(m.body_friction[body] * m.body_friction[target])
                    impulse, weight = resolve_contact(
                        x, v, v_start, m, p, q, s, i, j, t, nx, ny, depth, restitution
                    )
                    count = record_contact(
                        ints, floats, count, p, q, s, i, j, t, nx, ny, impulse, friction,
                        weight, depth,
                    )  # fmt: skip
                    # The edge moved: refresh its two entries of the gathered outline.
                    for r, kr in ((i, edge), (j, (edge + 1) % n)):
                        loop[kr, 0] = x[r, 0]
                        loop[kr, 1] = x[r, 1]
    return count


@njit(cache=True, inline="always")  # a stage: see world.py
def enforce_area_floors(x: np.ndarray, v: np.ndarray, m: Model) -> None:
    """Keep each body's outline area, and then each of its elements' areas, at or above
    its floor (`body_area_floors`, `element_area_floors`); see `lift_to_area_floor`.

    The outline floor keeps a crushed body from turning inside out; the element floors
    keep it from folding: in a folded body (its outline crossing itself, a bow-tie) the
    outline's area can stay above its floor while an element is inside out, and contacts
    on a folded outline push points deeper, since its edges' normals then face inward.
    """
    for body in range(m.body_area_floors.shape[0]):
        floor = m.body_area_floors[body]
        if floor > 0.0:
            start, stop = m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]
            outline = m.outline_points[start:stop]
            if loop_area(x, outline) < floor:
                lift_to_area_floor(x, v, m.point_inverse_masses, outline, floor)
    for element in range(m.element_area_floors.shape[0]):
        # Most elements are far above their floor: a cross product, not the general loop,
        # tells (the default squishy's 48 elements are tested every substep). The lift
        # is called, not inlined, as it is rare: a cold start compiles each inlined copy.
        a, b, c = (
            m.element_points[element, 0],
            m.element_points[element, 1],
            m.element_points[element, 2],
        )
        area = 0.5 * cross(
            x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[c, 0] - x[a, 0], x[c, 1] - x[a, 1]
        )
        floor = m.element_area_floors[element]
        if area < floor:
            lift_to_area_floor(x, v, m.point_inverse_masses, m.element_points[element], floor)


@njit(cache=True)
def lift_to_area_floor(
    x: np.ndarray, v: np.ndarray, inverse_masses: np.ndarray, loop: np.ndarray, floor: float
) -> None:
    """Keep the area A of the closed loop of points `loop` at or above `floor` (m^2): a
    one-sided constraint C = A - floor >= 0 on its points, like a contact.

    With the area gradient g_i = dA/dx_i = (y_{i+1} - y_{i-1}, x_{i-1} - x_{i+1}) / 2,
    a loop below its floor is moved by dx_i = lam w_i g_i, lam = -C / sum w |g|^2 (one
    linearised projection), and, if its area is still shrinking (dA/dt = sum g . v < 0),
    receives the inelastic impulse that stops the shrinking, dv_i = mu w_i g_i. Both
    sum to zero over the loop and have no torque (the area does not change when the
    loop translates or rotates), so momentum and angular momentum are kept. A body
    crushed flat so fast that its outline would fold onto itself stops at its floor
    instead, and cannot turn inside out. The projection is linearised, and a loop
    collapsed nearly to a point has tiny gradients that would fling its points far: no
    point moves farther than sqrt(floor) (the side of a square of the floor's area)
    in one substep, and the floor is reached over a few substeps instead.
    """
    area = loop_area(x, loop)
    if not area < floor:  # at or above its floor, or not finite (reported, not fixed)
        return
    n = loop.shape[0]
    denominator, rate, farthest = 0.0, 0.0, 0.0
    for k in range(n):
        i = loop[k]
        after = loop[(k + 1) % n]
        before = loop[(k + n - 1) % n]
        gx = 0.5 * (x[after, 1] - x[before, 1])
        gy = 0.5 * (x[before, 0] - x[after, 0])
        g2 = gx * gx + gy * gy
        denominator += inverse_masses[i] * g2
        rate += gx * v[i, 0] + gy * v[i, 1]
        farthest = max(farthest, inverse_masses[i] * np.sqrt(g2))
    if denominator < 1e-300:
        return
    lam = min((floor - area) / denominator, np.sqrt(floor) / farthest)
    mu = -rate / denominator if rate < 0.0 else 0.0
    # Gradients from the positions before the move, so the update is one projection.
    first_x, first_y = x[loop[0], 0], x[loop[0], 1]
    prev_x, prev_y = x[loop[n - 1], 0], x[loop[n - 1], 1]
    for k in range(n):
        i = loop[k]
        next_x = first_x if k == n - 1 else x[loop[k + 1], 0]
        next_y = first_y if k == n - 1 else x[loop[k + 1], 1]
        gx = 0.5 * (next_y - prev_y)
        gy = 0.5 * (prev_x - next_x)
        prev_x, prev_y = x[i, 0], x[i, 1]
        w = inverse_masses[i]
        x[i, 0] += lam * w * gx
        x[i, 1] += lam * w * gy
        v[i, 0] += mu * w * gx
        v[i, 1] += mu * w * gy


@njit(cache=True)
def apply_friction(
    v: np.ndarray, inverse_masses: np.ndarray, ints: np.ndarray, floats: np.ndarray, count: int
) -> None:
    """Coulomb friction for each recorded contact: the tangential impulse that would
    stop the sliding, capped at mu times the contact's normal impulse. (A contact that
    goes on touching is held through the next substep by `hold_contacts`, whose
    friction force is what keeps it from creeping.)

    It takes the inverse masses (1/kg, (P,)), not the `Model`: a call numba does not
    inline pays for every array it is passed, and with all 24 this stage cost about
    twenty times its arithmetic (a sixth of a resting blob's substep)."""
    for c in range(count):
        p, q, i, j = ints[c, C_POINT], ints[c, C_POINT_B], ints[c, C_EDGE_A], ints[c, C_EDGE_B]
        s, t, nx, ny = floats[c, C_S], floats[c, C_T], floats[c, C_NX], floats[c, C_NY]
        weight = floats[c, C_WEIGHT]
        cap = floats[c, C_FRICTION] * floats[c, C_IMPULSE]
        if weight == 0.0 or cap == 0.0:
            continue
        slide = relative_normal_velocity(v, p, q, s, i, j, t, -ny, nx)  # along the tangent
        tangent_impulse = min(cap, max(-cap, -slide / weight))
        apply_impulse(
            v, inverse_masses, p, q, s, i, j, t, -tangent_impulse * ny, tangent_impulse * nx
        )


@njit(cache=True)
def side_point(x, p, q, s, ax, ay):
    """`point_on_edge(x, p, q, s)`, or the anchor (ax, ay) for a static side (p = -1)."""
    if p < 0:
        return ax, ay
    return point_on_edge(x, p, q, s)


@njit(cache=True)
def record_separation(x, ints, floats, c) -> float:
    """m: how far contact c's point lies outside its surface now (negative: inside)."""
    p, q, i, j = ints[c, C_POINT], ints[c, C_POINT_B], ints[c, C_EDGE_A], ints[c, C_EDGE_B]
    ax, ay = floats[c, C_AX], floats[c, C_AY]
    px, py = side_point(x, p, q, floats[c, C_S], ax, ay)
    ex, ey = side_point(x, i, j, floats[c, C_T], ax, ay)
    return (px - ex) * floats[c, C_NX] + (py - ey) * floats[c, C_NY]


@njit(cache=True)
def relative_acceleration(f, w, p, q, s, i, j, t, nx, ny) -> float:
    """Relative acceleration of the contact point over the edge point along n, m/s^2."""
    ax, ay = 0.0, 0.0
    if p >= 0:
        ax += (1.0 - s) * f[p, 0] * w[p]
        ay += (1.0 - s) * f[p, 1] * w[p]
    if q >= 0:
        ax += s * f[q, 0] * w[q]
        ay += s * f[q, 1] * w[q]
    if i >= 0:
        ax -= (1.0 - t) * f[i, 0] * w[i] + t * f[j, 0] * w[j]
        ay -= (1.0 - t) * f[i, 1] * w[i] + t * f[j, 1] * w[j]
    return ax * nx + ay * ny


@njit(cache=True)
def add_contact_force(f, p, q, s, i, j, t, fx, fy) -> None:
    if p >= 0:
        f[p, 0] += (1.0 - s) * fx
        f[p, 1] += (1.0 - s) * fy
    if q >= 0:
        f[q, 0] += s * fx
        f[q, 1] += s * fy
    if i >= 0:
        f[i, 0] -= (1.0 - t) * fx
        f[i, 1] -= (1.0 - t) * fy
        f[j, 0] -= t * fx
        f[j, 1] -= t * fy


def no_held_contacts(h: float) -> tuple:
    """What an integrator takes as its held contacts (`hold_contacts`) when there are
    none: for running one outside a world (the stable-step check, tests)."""
    return (np.zeros((0, 4), dtype=np.int64), np.zeros((0, RECORD_FLOATS)), 0, h)


@njit(cache=True, inline="always")
def touching(separation: float) -> bool:
    """Whether a contact `separation` m outside its surface is held (see HOLD_DEPTH)."""
    return -HOLD_DEPTH <= separation <= HOLD_GAP


@njit(cache=True, inline="always")  # called by every force evaluation: see world.py
def hold_contacts(held, kick: float, x, v, f, m: Model) -> None:
    """Contact forces of the last substep's contacts that still touch: the normal force
    that stops the relative approach within the `kick` (s: how long the force acts on
    the velocity before the positions next move; the substep h for semi-implicit Euler,
    h / 2 for velocity Verlet's half kicks and RK4's stages) so that the substep's
    drift closes no more than the gap g (speculative), and the Coulomb friction force
    that stops the slip within it, capped at mu times the normal force; then each
    body's rolling resistance, the torque that stops its turning within it, capped at
    its coefficient times the sum of normal force x lever arm over its contacts with
    static colliders. Projected Gauss-Seidel over the contacts and bodies, the contacts
    warm-started from the last evaluation."""
    ints, floats, count, h = held
    if count == 0:
        return
    w = m.point_inverse_masses
    for c in range(count):
        gap = record_separation(x, ints, floats, c)
        floats[c, C_GAP] = gap
        if floats[c, C_WEIGHT] == 0.0 or not touching(gap):
            floats[c, C_HOLD_N] = floats[c, C_HOLD_T] = 0.0
            continue
        p, q, i, j = ints[c, C_POINT], ints[c, C_POINT_B], ints[c, C_EDGE_A], ints[c, C_EDGE_B]
        s, t, nx, ny = floats[c, C_S], floats[c, C_T], floats[c, C_NX], floats[c, C_NY]
        normal, tangent = floats[c, C_HOLD_N], floats[c, C_HOLD_T]
        add_contact_force(f, p, q, s, i, j, t, normal * nx - tangent * ny,
                          normal * ny + tangent * nx)  # fmt: skip
    for sweep in range(HOLD_ITERATIONS):
        if sweep == HOLD_ITERATIONS - 1:
            # The bodies' rolling resistance once, before the last sweep over the
            # contacts (which then answer its forces): a pass over every point of a
            # resting body, too dear for every sweep.
            for body in range(m.body_rolling_resistance.shape[0]):
                if m.body_rolling_resistance[body] > 0.0:
                    resist_rolling(body, held, kick, x, v, f, m)
        for c in range(count):
            weight, gap = floats[c, C_WEIGHT], floats[c, C_GAP]
            if weight == 0.0 or not touching(gap):
                continue
            # A held point comes to rest CONTACT_SKIN outside, where the contact
            # stages leave a point they push out: one resting height either way.
            gap = max(gap - CONTACT_SKIN, 0.0)
            p, q, i, j = ints[c, C_POINT], ints[c, C_POINT_B], ints[c, C_EDGE_A], ints[c, C_EDGE_B]
            s, t, nx, ny = floats[c, C_S], floats[c, C_T], floats[c, C_NX], floats[c, C_NY]
            vn = relative_normal_velocity(v, p, q, s, i, j, t, nx, ny)
            an = relative_acceleration(f, w, p, q, s, i, j, t, nx, ny)
            old_n = floats[c, C_HOLD_N]
            # Speculative: the point may close the gap within the substep, no faster.
            normal = max(0.0, old_n - ((vn + gap / h) / kick + an) / weight)
            vt = relative_normal_velocity(v, p, q, s, i, j, t, -ny, nx)
            at = relative_acceleration(f, w, p, q, s, i, j, t, -ny, nx)
            old_t = floats[c, C_HOLD_T]
            cap = floats[c, C_FRICTION] * normal
            tangent = min(cap, max(-cap, old_t - (vt / kick + at) / weight))
            dn, dt = normal - old_n, tangent - old_t
            floats[c, C_HOLD_N], floats[c, C_HOLD_T] = normal, tangent
            add_contact_force(f, p, q, s, i, j, t, dn * nx - dt * ny, dn * ny + dt * nx)


@njit(cache=True, inline="always")
def on_a_static(ints, floats, c, first, stop) -> bool:
    """Whether held contact c presses a point or edge of points first..stop-1 against a
    static collider."""
    p, i = ints[c, C_POINT], ints[c, C_EDGE_A]
    mine = (first <= p < stop and i < 0) or (first <= i < stop and p < 0)
    return mine and floats[c, C_HOLD_N] > 0.0


@njit(cache=True, inline="always")
def resist_rolling(body, held, kick: float, x, v, f, m: Model) -> None:
    """Body `body`'s rolling resistance (see `hold_contacts`): the torque that stops its
    turning within the `kick`, at most its coefficient times the sum over its held
    contacts with static colliders (which take the reaction; between two bodies it would
    have to resist their relative turning, both ways) of normal force x lever arm."""
    ints, floats, count, _ = held
    first, stop = m.body_point_ranges[body, 0], m.body_point_ranges[body, 1]
    resting = False
    for c in range(count):
        if on_a_static(ints, floats, c, first, stop):
            resting = True
            break
    if not resting:
        return
    mass = cx = cy = 0.0
    for k in range(first, stop):
        mass += m.point_masses[k]
        cx += m.point_masses[k] * x[k, 0]
        cy += m.point_masses[k] * x[k, 1]
    cx /= mass
    cy /= mass
    lever = 0.0
    for c in range(count):
        if on_a_static(ints, floats, c, first, stop):
            px, py = side_point(x, ints[c, C_POINT], ints[c, C_POINT_B], floats[c, C_S],
                                floats[c, C_AX], floats[c, C_AY])  # fmt: skip
            lever += floats[c, C_HOLD_N] * np.sqrt((px - cx) ** 2 + (py - cy) ** 2)
    inertia = spin = torque = 0.0
    for k in range(first, stop):
        rx, ry = x[k, 0] - cx, x[k, 1] - cy
        inertia += m.point_masses[k] * (rx * rx + ry * ry)
        spin += m.point_masses[k] * (rx * v[k, 1] - ry * v[k, 0])
        torque += rx * f[k, 1] - ry * f[k, 0]
    if inertia == 0.0:
        return
    cap = m.body_rolling_resistance[body] * lever
    alpha = min(cap, max(-cap, -spin / kick - torque)) / inertia
    for k in range(first, stop):
        f[k, 0] -= m.point_masses[k] * alpha * (x[k, 1] - cy)
        f[k, 1] += m.point_masses[k] * alpha * (x[k, 0] - cx)


@njit(cache=True)
def same_contact(ints, floats, a, b) -> bool:
    for k in range(4):
        if ints[a, k] != ints[b, k]:
            return False
    if ints[a, C_POINT] < 0 or ints[a, C_EDGE_A] < 0:  # a static side: same place, same normal
        if floats[a, C_NX] * floats[b, C_NX] + floats[a, C_NY] * floats[b, C_NY] < 0.99:
            return False
        if ints[a, C_POINT] < 0:
            return floats[a, C_AX] == floats[b, C_AX] and floats[a, C_AY] == floats[b, C_AY]
    return True


@njit(cache=True, inline="always")
def copy_record(ints, floats, source: int, destination: int) -> None:
    """Copy contact record row `source` to row `destination`."""
    for k in range(4):
        ints[destination, k] = ints[source, k]
    for k in range(RECORD_FLOATS):
        floats[destination, k] = floats[source, k]


@njit(cache=True)
def keep_touching_contacts(x, w, ints, floats, count, previous) -> int:
    """Append the previous substep's contacts (rows from K on) that still touch and were
    not found again, with no impulse; returns the new count."""
    capacity = ints.shape[0] // 2
    for c in range(capacity, capacity + previous):
        sep = record_separation(x, ints, floats, c)
        if sep > HOLD_GAP or count >= capacity:
            continue
        found = False
        for d in range(count):
            if same_contact(ints, floats, c, d):
                found = True
                break
        if found:
            continue
        copy_record(ints, floats, c, count)
        floats[count, C_IMPULSE] = 0.0
        refresh_record(x, w, ints, floats, count)
        floats[count, C_DEPTH] = -record_separation(x, ints, floats, count)
        count += 1
    return count


@njit(cache=True)
def refresh_record(x, w, ints, floats, c) -> None:
    """Contact c's place on a body's edge (t, normal, weight) from the positions now: a
    held contact slides and turns with the bodies."""
    p, q, i, j = ints[c, C_POINT], ints[c, C_POINT_B], ints[c, C_EDGE_A], ints[c, C_EDGE_B]
    if i < 0:
        return
    s = floats[c, C_S]
    px, py = side_point(x, p, q, s, floats[c, C_AX], floats[c, C_AY])
    ex, ey = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1]
    length2 = ex * ex + ey * ey
    if length2 < 1e-24:
        return
    length = np.sqrt(length2)
    t = min(1.0, max(0.0, ((px - x[i, 0]) * ex + (py - x[i, 1]) * ey) / length2))
    floats[c, C_T], floats[c, C_NX], floats[c, C_NY] = t, ey / length, -ex / length
    weight = w[i] * (1.0 - t) ** 2 + w[j] * t**2
    if p >= 0:
        weight += w[p] * (1.0 - s) ** 2
    if q >= 0:
        weight += w[q] * s**2
    floats[c, C_WEIGHT] = weight


@njit(cache=True, inline="always")  # see world.py: a call pays for every array of Model
def resolve_contacts(
    program, x, x_start, v, v_start, m: Model, static_vertices, static_boxes, loop, start_loop,
    body_boxes, ints, floats, h, previous,
) -> int:  # fmt: skip
    """Run the contact stages listed in `program` for one world; returns the number
    of contacts recorded. `x_start` and `v_start` (P, 2) hold the positions and
    velocities at the substep's start, `h` (s) is the substep."""
    capacity = ints.shape[0] // 2
    for c in range(previous):
        copy_record(ints, floats, c, capacity + c)
    count = 0
    with_bodies = False
    for stage in program:
        if stage == BODY_CONTACTS:
            with_bodies = True
    for stage in program:
        if stage == BODY_CONTACTS:
            count = collide_bodies(
                x, x_start, v, v_start, m, loop, start_loop, body_boxes, ints, floats, count, h,
                previous, True,
            )  # fmt: skip
        elif stage == STATIC_CONTACTS:
            # After a body stage (CONTACT_STAGES' order), up to RELAX_ROUNDS more rounds
            # of the body and then the static contacts, on the positions the first
            # round leaves. A contact found again adds its impulse to its first record
            # (`merge_repeated_contacts`), so friction caps it at mu times the total.
            # One loop, so the static stage is inlined once: a cold start compiles
            # every inlined copy.
            for round_ in range(1 + RELAX_ROUNDS if with_bodies else 1):
                first_new = count
                if round_ > 0:
                    count = collide_bodies(
                        x, x_start, v, v_start, m, loop, start_loop, body_boxes, ints, floats,
                        count, h, previous, False,
                    )  # fmt: skip
                count = collide_static(
                    x, x_start, v, v_start, m, static_vertices, static_boxes, loop,
                    start_loop, body_boxes, ints, floats, count, h, round_ == 0,
                )  # fmt: skip
                if round_ > 0:
                    if count == first_new:
                        break
                    count = merge_repeated_contacts(ints, floats, first_new, count)
        elif stage == AREA_FLOOR:
            enforce_area_floors(x, v, m)
        elif stage == FRICTION:
            apply_friction(v, m.point_inverse_masses, ints, floats, count)
    return keep_touching_contacts(x, m.point_inverse_masses, ints, floats, count, previous)


@njit(cache=True)
def merge_repeated_contacts(ints, floats, first_new: int, count: int) -> int:
    """Fold each record from `first_new` on that repeats an earlier one (`same_contact`)
    into it: its impulse is added, its place and normal are the latest. Returns the new
    count; the records that remain keep their order."""
    kept = first_new
    for c in range(first_new, count):
        repeated = -1
        for d in range(first_new):
            if same_contact(ints, floats, c, d):
                repeated = d
                break
        if repeated >= 0:
            impulse = floats[repeated, C_IMPULSE] + floats[c, C_IMPULSE]
            for k in range(RECORD_FLOATS):
                floats[repeated, k] = floats[c, k]
            floats[repeated, C_IMPULSE] = impulse
            continue
        copy_record(ints, floats, c, kept)
        kept += 1
    return kept
