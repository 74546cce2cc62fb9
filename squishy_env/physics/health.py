"""Numerical health: the stable substep of a scene before it runs, and per-world health
figures and energies while it runs. Nothing here prints; everything is returned.

Stable substep. An explicit integrator is stable only while h times the frequency of
the stiffest mode stays inside its stability region (symplectic Euler: omega h < 2
undamped, (omega h)^2 + 2 gamma h < 4 with damping rate gamma). `stable_substeps`
estimates each body's stiffest mode at build time and checks the scene's integrator on
that mode, by running the integrator itself on a one-degree-of-freedom oscillator of
that frequency and damping (so the check is right for every integrator in
`INTEGRATORS`, whatever its stability region). The stiffest mode of a body is the
largest eigenvalue of M^-1/2 K M^-1/2 for the springs' stiffness matrix K at rest,
plus bounds for the pressure (P = nRT / A_min at the most crushed) and shape-matching
terms; its damping rate is that of the springs' damping matrix (and drag) for the
same mode, and at worst its largest eigenvalue. The check asks for stability at the
frequency omega / SAFETY. A body with no damping at all gets the bound that holds in
every configuration instead (Gershgorin), since nothing would stop a mode that large
deformation pushes past the limit; so does every body under forward Euler (for its
damping bound as well), whose stability needs every mode damped enough.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from squishy_env.physics.contacts import (
    box_meets,
    boxes_overlap,
    closest_edge,
    compute_body_boxes,
    gather_outline,
    in_box,
    next_outline_point,
    no_held_contacts,
    point_in_polygon,
    point_on_edge,
)
from squishy_env.physics.forces import SPRINGS, best_fit_frame, goal_offset, outline_area
from squishy_env.physics.integrators import INTEGRATORS, SCRATCH_SLOTS, integrate
from squishy_env.physics.model import Layout, Model, point_mass_model

SAFETY = 0.75
"""The stiffest mode must stay stable with its frequency raised to omega / SAFETY
(omega h <= 1.5 for symplectic Euler without damping): a margin for the stiffening
that large deformation brings, and for contacts, which are resolved after the
integrator and add energy to a stiff body resolved near its stability limit."""
MAX_AUTO_SUBSTEPS = 4096
"""Past this many substeps per step a scene is refused rather than sub-stepped."""
CONTACT_OMEGA_H = 1.0
"""An explicit integrator also keeps omega h at most this, whatever its own stability
limit (symplectic Euler's is 2, RK4's 2.83): contacts are resolved after the integrator,
and the elastic energy a contact's correction stores in the springs next to it is about
(omega h)^2 times the point's kinetic energy, while the impact removes 1 - e^2 of it
(a 6-point blob under RK4 at omega h = 2.1 gained 15 J in a 10 m/s impact). The bundled
scenes are below it (the default blob: 0.92)."""
GROWTH_TOLERANCE = 1e-9
"""A mode counts as stable while its amplification per substep is at most 1 + this."""
EXPLICIT_ONLY = "explicit only"
"""Marks the mode entry of the forces every integrator treats explicitly."""


# --- the stable substep --------------------------------------------------------------


def body_modes(
    model: Model, layout: Layout, effects: tuple[str, ...], integrator: str = ""
) -> list[tuple]:
    """Modes to check, (omega, gamma_top, gamma_max, body) in rad/s, 1/s and the body's
    index: one per body, and one more for a body with pressure or shape matching.

    omega bounds the angular frequency of the body's stiffest mode, gamma_top is the
    damping rate of that mode and gamma_max the largest damping rate of any mode. The
    extra entry is (omega of the pressure and shape-matching terms alone, 0, 0, body,
    EXPLICIT_ONLY): those forces are not damped, and implicit Euler treats them
    explicitly.
    """
    x = layout.initial_positions
    modes = []
    for body in range(model.num_bodies):
        start, stop = (int(v) for v in model.body_point_ranges[body])
        free = np.flatnonzero(model.point_inverse_masses[start:stop] > 0.0) + start
        if not len(free):
            modes.append((0.0, 0.0, 0.0, body))
            continue
        first = model.spring_points[:, 0]
        springs = np.flatnonzero((first >= start) & (first < stop) & ("springs" in effects))
        stiffness, damping = _spring_matrices(model, x, free, springs)
        scale = np.repeat(np.sqrt(model.point_inverse_masses[free]), 2)
        stiffness = scale[:, None] * stiffness * scale[None, :]
        damping = scale[:, None] * damping * scale[None, :]
        if "drag" in effects:
            damping += np.diag(model.drag * scale**2)
        values, vectors = np.linalg.eigh(stiffness)
        omega2 = max(float(values[-1]), 0.0)
        if not damping.any() or integrator == "forward_euler":
            # Nothing damps this body: a mode pushed past the limit by large deformation
            # (springs turned parallel, stretched) would grow without bound. Take the
            # bound that holds in every configuration: Gershgorin on the rows of
            # M^-1/2 K M^-1/2 with |n n^T| <= 1, sum_s k_s (w_i + sqrt(w_i w_j)).
            a, b = model.spring_points[springs, 0], model.spring_points[springs, 1]
            w = model.point_inverse_masses
            cross_term = np.sqrt(w[a] * w[b])
            k = model.spring_stiffness[springs]
            rows = np.stack([k * (w[a] + cross_term), k * (w[b] + cross_term)], axis=1)
            bound = np.zeros(model.num_points)
            np.add.at(bound, np.stack([a, b], axis=1).ravel(), rows.ravel())
            omega2 = max(omega2, float(bound.max()))
        top = vectors[:, -1]
        gamma_top = float(top @ damping @ top)
        gamma_max = float(np.linalg.eigvalsh(damping)[-1])
        if integrator == "forward_euler" or gamma_top > 2.0 * np.sqrt(omega2):
            # An overdamped stiffest mode (or any mode under forward Euler, which needs
            # h gamma < 2 for them) is limited by its damping rather than its stiffness,
            # and deformation turns the springs' damping too (bunched springs can double
            # it): take the every-configuration (Gershgorin) bound for it.
            gamma_max = max(gamma_max, float(np.abs(damping).sum(axis=1).max()))
        w_max = float(model.point_inverse_masses[free].max())
        extra = 0.0
        if "pressure" in effects and model.body_gas_constants[body] > 0.0:
            # Each rim point's pressure force changes by P / 2 per metre of each
            # neighbour's motion: at most 2 P w by Gershgorin, P at the area floor.
            undamped = 2.0 * model.body_gas_constants[body] / model.body_min_areas[body] * w_max
            omega2 += undamped
            extra += undamped
        if "shape_matching" in effects and model.body_shape_stiffness[body] > 0.0:
            # F_i = k (m_i / M)(g_i - x_i): rate k / M per point, twice that with the
            # goal's rotation as a bound.
            mass = float(model.point_masses[start:stop].sum())
            undamped = 2.0 * model.body_shape_stiffness[body] / mass
            omega2 += undamped
            extra += undamped
        modes.append((float(np.sqrt(omega2)), max(gamma_top, 0.0), max(gamma_max, 0.0), body))
        if extra > 0.0:
            # Pressure and shape matching stiffen the body but nothing damps them: a
            # mode they dominate can be all but undamped (which forward Euler, unstable
            # for any undamped mode, cannot take at any step).
            modes.append((float(np.sqrt(extra)), 0.0, 0.0, body, EXPLICIT_ONLY))
    return modes


def _spring_matrices(
    model: Model, x: np.ndarray, free: np.ndarray, springs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The stiffness and damping matrices (2f, 2f), N/m and N s/m, of the `springs`
    (indices into model.spring_points) at the rest positions `x` (P, 2), over the free
    points `free` (f,): each spring adds k n n^T (c n n^T) to its two points' diagonal
    blocks and subtracts it from their cross blocks, n its unit direction."""
    size = 2 * len(free)
    stiffness, damping = np.zeros((size, size)), np.zeros((size, size))
    if not len(springs):
        return stiffness, damping
    row_of = np.full(model.num_points, -1)
    row_of[free] = 2 * np.arange(len(free))
    a, b = model.spring_points[springs, 0], model.spring_points[springs, 1]
    d = x[b] - x[a]
    length = np.linalg.norm(d, axis=1)
    blocks = d[:, :, None] * d[:, None, :] / (length * length)[:, None, None]  # (s, 2, 2)
    # Per spring the blocks (a, a), (b, b), (a, b), (b, a), in the order the sums take.
    p, q = np.stack([a, b, a, b], axis=1), np.stack([a, b, b, a], axis=1)  # (s, 4)
    sign = np.array([1.0, 1.0, -1.0, -1.0])
    kept = (row_of[p] >= 0) & (row_of[q] >= 0)  # a pinned point has no rows
    rows, cols = np.broadcast_arrays(
        row_of[p][..., None, None] + np.arange(2)[:, None],
        row_of[q][..., None, None] + np.arange(2)[None, :],
    )  # (s, 4, 2, 2)
    for coefficients, matrix in (
        (model.spring_stiffness, stiffness),
        (model.spring_damping, damping),
    ):
        values = (
            sign[None, :, None, None] * coefficients[springs, None, None, None] * blocks[:, None]
        )
        np.add.at(matrix, (rows[kept], cols[kept]), values[kept])
    return stiffness, damping


def _oscillator_model(omega: float, gamma: float) -> Model:
    """Point 1 (mass 1 kg) on a spring of stiffness omega^2 and damping gamma to a
    pinned point 0, 1 m away along x."""
    return point_mass_model([1.0, 1.0], [(0, 1)], [1.0], omega * omega, gamma, pinned=[0])


def amplification(integrator: str, omega: float, gamma: float, h: float) -> float:
    """Spectral radius of one substep of `integrator` on x'' = -omega^2 x - gamma x'.

    Measured by running the integrator (the compiled one the worlds run) from two
    unit perturbations of the oscillator of `_oscillator_model`; along the spring the
    system is linear, so the two runs give the exact 2 x 2 amplification matrix.
    """
    model = _oscillator_model(omega, gamma)
    program = np.array([SPRINGS], dtype=np.int64)
    columns = []
    for dx, dv in ((1e-3, 0.0), (0.0, 1e-3)):
        x = np.array([[0.0, 0.0], [1.0 + dx, 0.0]])
        v = np.array([[0.0, 0.0], [dv, 0.0]])
        integrate(
            INTEGRATORS[integrator],
            program,
            x,
            v,
            np.zeros((2, 2)),
            model,
            np.zeros((2, 2)),
            np.zeros((SCRATCH_SLOTS, 2, 2)),
            h,
            no_held_contacts(h),
        )
        columns.append([(x[1, 0] - 1.0) / 1e-3, v[1, 0] / 1e-3])
    matrix = np.array(columns).T
    if not np.isfinite(matrix).all():
        return np.inf
    return float(np.abs(np.linalg.eigvals(matrix)).max())


def _stable(integrator: str, modes: list[tuple], h: float) -> bool:
    for omega, gamma_top, gamma_max, _, *kind in modes:
        if omega == 0.0:
            continue
        if integrator != "implicit_euler" and omega * h > CONTACT_OMEGA_H:
            return False
        method = integrator
        if kind == [EXPLICIT_ONLY] and integrator == "implicit_euler":
            # Implicit Euler treats only the springs implicitly; pressure and shape
            # matching enter as in symplectic Euler (v += a h, x += v h).
            method = "semi_implicit_euler"
        for gamma in {gamma_top, gamma_max}:
            if amplification(method, omega / SAFETY, gamma, h) > 1.0 + GROWTH_TOLERANCE:
                return False
    return True


def stable_substeps(
    model: Model,
    layout: Layout,
    effects: tuple[str, ...],
    integrator: str,
    dt: float,
    requested: int,
) -> tuple[int, str]:
    """The fewest substeps >= `requested` per step of `dt` seconds at which every
    body's stiffest mode is stable (with the SAFETY margin), and a one-line account
    of the stiffest mode for error messages. Returns MAX_AUTO_SUBSTEPS + 1 if even
    MAX_AUTO_SUBSTEPS are not enough."""
    modes = body_modes(model, layout, effects, integrator)
    worst = int(np.argmax([m[0] for m in modes])) if modes else 0
    omega = modes[worst][0] if modes else 0.0
    name = layout.body_names[modes[worst][3]] if modes and layout.body_names else "?"
    h = dt / requested
    report = (
        f"{requested} substep{'s' if requested != 1 else ''} of dt = {dt:.4g} s (h = {h:.3g} s) "
        f"{'are' if requested != 1 else 'is'} unstable for "
        f"{integrator}: body {name!r} has a mode of {omega:.4g} rad/s (omega h = {omega * h:.3g})"
    )
    if _stable(integrator, modes, h):
        return requested, report
    low, high = requested, requested
    while not _stable(integrator, modes, dt / high):
        low = high
        high *= 2
        if high > MAX_AUTO_SUBSTEPS:
            if _stable(integrator, modes, dt / MAX_AUTO_SUBSTEPS):
                high = MAX_AUTO_SUBSTEPS
                break
            return MAX_AUTO_SUBSTEPS + 1, report
    # low is unstable, high stable: bisect to the fewest stable count.
    while high - low > 1:
        middle = (low + high) // 2
        if _stable(integrator, modes, dt / middle):
            high = middle
        else:
            low = middle
    return high, report


# --- health figures while running ------------------------------------------------------


@njit(cache=True, inline="always")
def depth_inside(px: float, py: float, loop: np.ndarray, n: int) -> float:
    """m: how far (px, py) lies inside the polygon `loop[:n]` (its distance to the
    closest edge), 0 if it is outside."""
    if not point_in_polygon(px, py, loop, n):
        return 0.0
    edge, _, distance, _, _ = closest_edge(px, py, loop, n)
    return distance if edge >= 0 else 0.0


@njit(cache=True, inline="always")
def on_outline_edge(x, m: Model, first: int, stop: int, k: int, s: float) -> tuple[float, float]:
    """m: the point at fraction s of edge k of the outline m.outline_points[first:stop],
    from its outline point k to the next (s = 0: that outline point itself)."""
    return point_on_edge(x, m.outline_points[k], next_outline_point(m, first, stop, k), s)


@njit(cache=True)
def world_penetration(x, m: Model, static_vertices, static_boxes, loop, boxes) -> float:
    """m: the deepest any outline point or outline edge's midpoint of one world lies
    inside a static collider or another body, or any static collider's vertex inside a
    body (its distance to that polygon's closest edge); 0 if none is inside. The
    midpoints see an edge run through a corner with no vertex of either inside the
    other, as the body contacts do. x (P, 2) is the world's positions, static_vertices
    (V, 2) and static_boxes (C, 4) its colliders, loop (>= E_max, 2) and boxes (B, 4)
    work space."""
    num_bodies = m.body_outline_ranges.shape[0]
    depth = 0.0
    compute_body_boxes(x, m, boxes)
    for b in range(num_bodies):
        first, stop = m.body_outline_ranges[b, 0], m.body_outline_ranges[b, 1]
        n = 0  # b's outline is gathered into `loop` only if a static corner needs it
        for c in range(m.static_ranges.shape[0]):
            if not box_meets(boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3], static_boxes, c):
                continue  # broadphase: no point of b in c's box, no corner of c in b's
            poly = static_vertices[m.static_ranges[c, 0] : m.static_ranges[c, 1]]
            corners = poly.shape[0]
            for k in range(first, stop):
                for s in (0.0, 0.5):
                    px, py = on_outline_edge(x, m, first, stop, k, s)
                    if in_box(px, py, static_boxes, c):
                        depth = max(depth, depth_inside(px, py, poly, corners))
            # Static corners inside the body (a body impaled on a thin collider).
            for q in range(corners):
                vx, vy = poly[q, 0], poly[q, 1]
                if not in_box(vx, vy, boxes, b):
                    continue
                if n == 0:
                    n = gather_outline(x, m, b, loop)
                depth = max(depth, depth_inside(vx, vy, loop, n))
        for target in range(num_bodies):
            if target == b or not boxes_overlap(boxes, b, target):
                continue
            n = gather_outline(x, m, target, loop)
            for k in range(first, stop):
                for s in (0.0, 0.5):
                    px, py = on_outline_edge(x, m, first, stop, k, s)
                    if in_box(px, py, boxes, target):
                        depth = max(depth, depth_inside(px, py, loop, n))
    return depth


@njit(cache=True)
def world_is_finite(x: np.ndarray, v: np.ndarray) -> bool:
    for p in range(x.shape[0]):
        for d in range(2):
            if not (np.isfinite(x[p, d]) and np.isfinite(v[p, d])):
                return False
    return True


@njit(cache=True)
def inverted_bodies(x: np.ndarray, m: Model) -> int:
    """How many bodies' outlines in positions `x` (P, 2) are inside out (signed area <= 0)."""
    inverted = 0
    for b in range(m.body_outline_ranges.shape[0]):
        if outline_area(x, m, b) <= 0.0:
            inverted += 1
    return inverted


@njit(cache=True)
def health_figures(positions, velocities, m: Model, static_vertices, static_boxes):
    """Per world: (finite (W,) bool, max_penetration (W,) m, inverted_bodies (W,) int).

    max_penetration is `world_penetration`; inverted_bodies counts bodies whose
    outline's signed area is <= 0. A non-finite world reports penetration 0 and no
    inverted bodies (its figures mean nothing; `finite` says so).
    """
    worlds = positions.shape[0]
    finite = np.ones(worlds, dtype=np.bool_)
    depth = np.zeros(worlds)
    inverted = np.zeros(worlds, dtype=np.int64)
    num_bodies = m.body_outline_ranges.shape[0]
    longest = 1
    for b in range(num_bodies):
        longest = max(longest, m.body_outline_ranges[b, 1] - m.body_outline_ranges[b, 0])
    loop = np.empty((longest, 2))
    boxes = np.empty((num_bodies, 4))
    for w in range(worlds):
        finite[w] = world_is_finite(positions[w], velocities[w])
        if not finite[w]:
            continue
        inverted[w] = inverted_bodies(positions[w], m)
        depth[w] = world_penetration(
            positions[w], m, static_vertices[w], static_boxes[w], loop, boxes
        )
    return finite, depth, inverted


# --- energy ----------------------------------------------------------------------------


@njit(cache=True)
def _shape_energy(positions, m: Model) -> np.ndarray:
    """E = k / (2 M) sum_i m_i |g_i - x_i|^2 per world, J (see add_shape_matching)."""
    out = np.zeros(positions.shape[0])
    for w in range(positions.shape[0]):
        x = positions[w]
        for body in range(m.body_shape_stiffness.shape[0]):
            stiffness = m.body_shape_stiffness[body]
            if stiffness == 0.0:
                continue
            start, stop = m.body_point_ranges[body, 0], m.body_point_ranges[body, 1]
            total, cx, cy, c, s = best_fit_frame(x, m, body)
            for p in range(start, stop):
                gx, gy = goal_offset(x, m, p, cx, cy, c, s)
                out[w] += 0.5 * stiffness * m.point_masses[p] / total * (gx * gx + gy * gy)
    return out


def energies(
    model: Model, effects: tuple[str, ...], positions: np.ndarray, velocities: np.ndarray
) -> dict[str, np.ndarray]:
    """Mechanical energy per world, J, (worlds,) each: "kinetic", "gravity" (-m g . x),
    "springs", "pressure" (-nRT ln A, continued linearly below the area floor, as the
    force is), "shape" (shape matching) and their "total". Terms of effects the scene
    does not run are 0."""
    worlds = positions.shape[0]
    zero = np.zeros(worlds)
    out = {"kinetic": 0.5 * np.einsum("p,wp->w", model.point_masses, (velocities**2).sum(axis=2))}
    out["gravity"] = (
        -np.einsum("p,wpi,i->w", model.point_masses, positions, model.gravity)
        if "gravity" in effects
        else zero.copy()
    )
    if "springs" in effects and len(model.spring_points):
        a, b = model.spring_points[:, 0], model.spring_points[:, 1]
        length = np.linalg.norm(positions[:, b] - positions[:, a], axis=2)
        stretch = length - model.spring_rest_lengths
        out["springs"] = 0.5 * (model.spring_stiffness * stretch**2).sum(axis=1)
    else:
        out["springs"] = zero.copy()
    pressure = zero.copy()
    if "pressure" in effects:
        from squishy_env.physics.forces import outline_areas

        areas = outline_areas(np.ascontiguousarray(positions), model)
        for body, gas in enumerate(model.body_gas_constants):
            if gas == 0.0:
                continue
            floor = model.body_min_areas[body]
            area = areas[:, body]
            above = -gas * np.log(np.maximum(area, floor))
            below = -gas * np.log(floor) - gas * (area - floor) / floor
            pressure += np.where(area >= floor, above, below)
    out["pressure"] = pressure
    out["shape"] = (
        _shape_energy(np.ascontiguousarray(positions), model)
        if "shape_matching" in effects
        else zero.copy()
    )
    out["total"] = sum(out[k] for k in ("kinetic", "gravity", "springs", "pressure", "shape"))
    return out
