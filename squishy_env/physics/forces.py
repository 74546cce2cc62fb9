"""Force stages. Each adds its force into a buffer `f` (N, shape (P, 2)) for one world.

`accumulate_forces` runs the force stages a scene declared, in order, and nothing else:
the program is built once from the scene (see `world.py`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from squishy_env.physics.model import Model

GRAVITY, SPRINGS, PRESSURE, DRAG, CONTROL, SHAPE_MATCHING = 0, 1, 2, 3, 4, 5
FORCE_STAGES = {
    "gravity": GRAVITY,
    "springs": SPRINGS,
    "pressure": PRESSURE,
    "shape_matching": SHAPE_MATCHING,
    "drag": DRAG,
    "control": CONTROL,
}

MIN_SPRING_LENGTH = 1e-9
"""m: below this a spring has no direction and exerts no force (coincident points)."""


@njit(cache=True)
def add_gravity(f: np.ndarray, m: Model) -> None:
    """Weight m g of every point."""
    for p in range(f.shape[0]):
        f[p, 0] += m.point_masses[p] * m.gravity[0]
        f[p, 1] += m.point_masses[p] * m.gravity[1]


@njit(cache=True)
def add_spring_forces(x: np.ndarray, v: np.ndarray, f: np.ndarray, m: Model) -> None:
    """Hooke's law plus damping along each spring, equal and opposite on its ends.

    F = k (L - L0) + c (v_b - v_a) . n along n = (x_b - x_a) / L, pulling a toward b
    when stretched (positive F) and b toward a.
    """
    for s in range(m.spring_points.shape[0]):
        a = m.spring_points[s, 0]
        b = m.spring_points[s, 1]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        length = np.sqrt(dx * dx + dy * dy)
        if length < MIN_SPRING_LENGTH:
            continue
        nx = dx / length
        ny = dy / length
        closing_speed = (v[b, 0] - v[a, 0]) * nx + (v[b, 1] - v[a, 1]) * ny
        tension = (
            m.spring_stiffness[s] * (length - m.spring_rest_lengths[s])
            + m.spring_damping[s] * closing_speed
        )
        f[a, 0] += tension * nx
        f[a, 1] += tension * ny
        f[b, 0] -= tension * nx
        f[b, 1] -= tension * ny


@njit(cache=True, inline="always")  # see world.py: a call pays for every array of Model
def outline_area(x: np.ndarray, m: Model, body: int) -> float:
    """Signed area of a body's outline, m^2 (positive while counter-clockwise)."""
    start, stop = m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]
    return loop_area(x, m.outline_points[start:stop])


@njit(cache=True, inline="always")
def loop_area(x: np.ndarray, loop: np.ndarray) -> float:
    """Signed area of the closed loop of points `loop` (indices into x), m^2."""
    n = loop.shape[0]
    twice_area = 0.0
    for k in range(n):
        # The next point without an integer modulo (dear in a loop this short).
        i = loop[k]
        j = loop[k + 1] if k + 1 < n else loop[0]
        twice_area += x[i, 0] * x[j, 1] - x[j, 0] * x[i, 1]
    return 0.5 * twice_area


@njit(cache=True)
def outline_areas(positions: np.ndarray, m: Model) -> np.ndarray:
    """Signed outline area of every body in every world, m^2, (worlds, B); a body
    turned inside out has a negative area."""
    areas = np.empty((positions.shape[0], m.body_outline_ranges.shape[0]))
    for w in range(positions.shape[0]):
        for body in range(m.body_outline_ranges.shape[0]):
            areas[w, body] = outline_area(positions[w], m, body)
    return areas


@njit(cache=True)
def add_pressure_forces(x: np.ndarray, f: np.ndarray, m: Model) -> None:
    """Ideal gas inside a closed outline: pressure nRT / A pushes each edge outward.

    In 2D pressure is a force per length (N/m); an edge of length L feels P L along its
    outward normal, shared by its two ends. The area is floored at `body_min_areas`
    so a crushed body's force stays bounded.
    """
    for body in range(m.body_gas_constants.shape[0]):
        if m.body_gas_constants[body] == 0.0:
            continue
        area = max(outline_area(x, m, body), m.body_min_areas[body])
        pressure = m.body_gas_constants[body] / area
        start, stop = m.body_outline_ranges[body, 0], m.body_outline_ranges[body, 1]
        for k in range(start, stop):
            i = m.outline_points[k]
            j = m.outline_points[start + (k + 1 - start) % (stop - start)]
            # Outward normal times length for a counter-clockwise edge i -> j.
            fx = 0.5 * pressure * (x[j, 1] - x[i, 1])
            fy = -0.5 * pressure * (x[j, 0] - x[i, 0])
            f[i, 0] += fx
            f[i, 1] += fy
            f[j, 0] += fx
            f[j, 1] += fy


@njit(cache=True, inline="always")  # per force evaluation: see world.py
def best_fit_frame(x: np.ndarray, m: Model, body: int):
    """The rigid placement of a body's rest shape that best fits its points.

    Returns (mass, cx, cy, cos, sin): the body's mass M (kg), its centre of mass c, and
    the proper rotation R that maximises trace(R^T A) for A = sum_i m_i (x_i - c) q_i^T,
    q_i the rest offsets (Mueller et al. 2005; in 2D the polar decomposition is the
    direction of (A00 + A11, A10 - A01)). R is a rotation (det +1) even when the body is
    turned inside out, so its goal shape is never a mirror image. A degenerate A (every
    point at the centre) gives R = I.
    """
    start, stop = m.body_point_ranges[body, 0], m.body_point_ranges[body, 1]
    # One pass: the q_i are offsets from the rest centre of mass, so sum_i m_i q_i = 0
    # and any reference point may stand in for c in A; the body's first point keeps
    # the products small far from the origin.
    ox, oy = x[start, 0], x[start, 1]
    total, cx, cy = 0.0, 0.0, 0.0
    a00, a01, a10, a11 = 0.0, 0.0, 0.0, 0.0
    for p in range(start, stop):
        mass = m.point_masses[p]
        dx, dy = x[p, 0] - ox, x[p, 1] - oy
        qx, qy = m.point_rest_offsets[p, 0], m.point_rest_offsets[p, 1]
        total += mass
        cx += mass * dx
        cy += mass * dy
        a00 += mass * dx * qx
        a01 += mass * dx * qy
        a10 += mass * dy * qx
        a11 += mass * dy * qy
    cx = ox + cx / total
    cy = oy + cy / total
    cos_part, sin_part = a00 + a11, a10 - a01
    norm = np.hypot(cos_part, sin_part)
    if norm == 0.0:
        return total, cx, cy, 1.0, 0.0
    return total, cx, cy, cos_part / norm, sin_part / norm


@njit(cache=True, inline="always")  # per point: a call would pay for every array of Model
def goal_offset(x: np.ndarray, m: Model, p: int, cx: float, cy: float, c: float, s: float):
    """(g_p - x_p), m: from point p to its goal, its rest offset placed by the frame
    (cx, cy, cos c, sin s) of `best_fit_frame`."""
    qx, qy = m.point_rest_offsets[p, 0], m.point_rest_offsets[p, 1]
    return cx + c * qx - s * qy - x[p, 0], cy + s * qx + c * qy - x[p, 1]


@njit(cache=True, inline="always")  # a stage: see world.py
def add_shape_matching(x: np.ndarray, f: np.ndarray, m: Model) -> None:
    """Pull each point toward its goal g_i = c + R q_i, the best-fit placement of the
    body's rest shape (`best_fit_frame`): F_i = k (m_i / M) (g_i - x_i), k the body's
    `body_shape_stiffness` (N/m) and M its mass.

    This is the gradient of E = k / (2 M) sum_i m_i |g_i - x_i|^2 (c and R minimise E,
    so their change does not count), so the force is conservative; it sums to zero and
    has no torque about c, so momentum and angular momentum are kept. Because R is a
    proper rotation, a folded or inverted body is pulled back to its rest shape.
    """
    for body in range(m.body_shape_stiffness.shape[0]):
        stiffness = m.body_shape_stiffness[body]
        if stiffness == 0.0:
            continue
        start, stop = m.body_point_ranges[body, 0], m.body_point_ranges[body, 1]
        total, cx, cy, c, s = best_fit_frame(x, m, body)
        for p in range(start, stop):
            gx, gy = goal_offset(x, m, p, cx, cy, c, s)
            gain = stiffness * m.point_masses[p] / total
            f[p, 0] += gain * gx
            f[p, 1] += gain * gy


@njit(cache=True)
def add_drag(v: np.ndarray, f: np.ndarray, m: Model) -> None:
    """Linear air drag, -drag * v on every point."""
    for p in range(f.shape[0]):
        f[p, 0] -= m.drag * v[p, 0]
        f[p, 1] -= m.drag * v[p, 1]


@njit(cache=True)
def add_control(control: np.ndarray, f: np.ndarray) -> None:
    """The external forces `control` (P, 2), N, e.g. an agent's actions."""
    # A loop, not `f += control`: an array expression here kept numba from inlining
    # the force program and made every substep several times slower.
    for p in range(f.shape[0]):
        f[p, 0] += control[p, 0]
        f[p, 1] += control[p, 1]


@njit(cache=True, inline="always")  # see world.py: a call pays for every array of Model
def accumulate_forces(
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    f: np.ndarray,
    m: Model,
) -> None:
    """Overwrite `f` with the sum of the force stages listed in `program`."""
    for p in range(f.shape[0]):
        f[p, 0] = 0.0
        f[p, 1] = 0.0
    for stage in program:
        if stage == GRAVITY:
            add_gravity(f, m)
        elif stage == SPRINGS:
            add_spring_forces(x, v, f, m)
        elif stage == PRESSURE:
            add_pressure_forces(x, f, m)
        elif stage == DRAG:
            add_drag(v, f, m)
        elif stage == SHAPE_MATCHING:
            add_shape_matching(x, f, m)
        elif stage == CONTROL:
            add_control(control, f)
