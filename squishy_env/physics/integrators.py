"""Time integrators, one signature for all, picked by name in the scene.

An integrator advances one world by one substep `h` (s):

    integrator(force_program, x, v, control, m, f, scratch, h, held)

`x`, `v` (P, 2) are updated in place; `f` (P, 2) and `scratch` (SCRATCH_SLOTS, P, 2)
are work buffers; forces come from `evaluate_forces(force_program, ..., held, kick)`, as
many times as the method needs: the program's forces, then the held contacts' forces
(`contacts.hold_contacts`; `held` is the last substep's contact records, their count and
h, or `contacts.no_held_contacts(h)`; `kick` is how long the evaluation's force acts on
the velocity before the positions next move). Contacts are otherwise not the
integrator's business: the contact stages run after it, the same whatever the
integrator, so the integrators can be compared fairly (docs/accuracy_cost.md does). One
exception: implicit Euler then passes the contacts' corrections on through its system
(`spread_contact_corrections`), since an implicit method answers an impulse with the
whole body.

| name                  | force evaluations | order | undamped oscillator, omega h  |
|-----------------------|-------------------|-------|-------------------------------|
| `forward_euler`       | 1                 | 1     | unstable for every h > 0      |
| `semi_implicit_euler` | 1                 | 1     | stable iff omega h < 2        |
| `velocity_verlet`     | 2                 | 2 (*) | stable iff omega h < 2        |
| `rk4`                 | 4                 | 4     | stable iff omega h < 2 sqrt 2 |
| `implicit_euler`      | 1 + a CG solve    | 1     | stable for every h (damps)    |

(*) second order for forces that depend on positions only; a velocity-dependent force
(spring damping, drag) is evaluated at the half-step velocity, which makes its part of
the error first order (see `velocity_verlet`).

Pinned points have inverse mass 0: every integrator leaves their velocity unchanged
(zero, as scenes build them), so they do not move.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from squishy_env.physics.contacts import hold_contacts
from squishy_env.physics.forces import MIN_SPRING_LENGTH, SPRINGS, accumulate_forces
from squishy_env.physics.model import Model

SEMI_IMPLICIT_EULER, FORWARD_EULER, VELOCITY_VERLET, RK4, IMPLICIT_EULER = 0, 1, 2, 3, 4
INTEGRATORS = {
    "semi_implicit_euler": SEMI_IMPLICIT_EULER,
    "forward_euler": FORWARD_EULER,
    "velocity_verlet": VELOCITY_VERLET,
    "rk4": RK4,
    "implicit_euler": IMPLICIT_EULER,
}
SCRATCH_SLOTS = 6
"""Number of (P, 2) scratch buffers the most demanding integrator needs (rk4: 4,
implicit_euler: 5, and 1 more for `spread_contact_corrections`)."""

CG_MAX_ITERATIONS = 50
"""Conjugate-gradient iterations of `implicit_euler`, at most, per substep."""
CG_TOLERANCE = 1e-10
"""`implicit_euler` stops when |residual| <= CG_TOLERANCE |right-hand side|."""


@njit(cache=True, inline="always")
def evaluate_forces(program, x, v, control, f, m: Model, held, kick: float) -> None:
    """One force evaluation into f (N, (P, 2)): the force program's forces, then the held
    contacts' answer to them (`contacts.hold_contacts`), which act on the velocity for
    `kick` s before the positions next move."""
    accumulate_forces(program, x, v, control, f, m)
    hold_contacts(held, kick, x, v, f, m)


def integrator_code(name: str) -> int:
    """The code of integrator `name`; `ValueError` listing the valid names."""
    if name not in INTEGRATORS:
        raise ValueError(f"unknown integrator {name!r}; valid integrators: {sorted(INTEGRATORS)}")
    return INTEGRATORS[name]


@njit(cache=True, inline="always")  # see world.py: a call pays for every array of Model
def semi_implicit_euler(
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
    held,
) -> None:
    """Symplectic Euler, the article's method: v += a h, then x += v h (new v)."""
    evaluate_forces(program, x, v, control, f, m, held, h)
    for p in range(x.shape[0]):
        w = m.point_inverse_masses[p]
        v[p, 0] += f[p, 0] * w * h
        v[p, 1] += f[p, 1] * w * h
        x[p, 0] += v[p, 0] * h
        x[p, 1] += v[p, 1] * h


@njit(cache=True)
def forward_euler(
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
    held,
) -> None:
    """Explicit Euler: x += v h and v += a(x, v) h, both from the old x and v.

    First order. On an undamped oscillator it multiplies the energy by exactly
    1 + (omega h)^2 every substep, so it is unstable at every step size; damping
    stabilises a mode only while omega h < 2 zeta (zeta its damping ratio).
    """
    evaluate_forces(program, x, v, control, f, m, held, h)
    for p in range(x.shape[0]):
        w = m.point_inverse_masses[p]
        x[p, 0] += v[p, 0] * h
        x[p, 1] += v[p, 1] * h
        v[p, 0] += f[p, 0] * w * h
        v[p, 1] += f[p, 1] * w * h


@njit(cache=True, inline="always")  # see world.py: a call pays for every array of Model
def velocity_verlet(
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
    held,
) -> None:
    """Velocity Verlet (kick, drift, kick), two force evaluations per substep:

        v_half = v + a(x, v) h / 2,   x' = x + v_half h,   v' = v_half + a(x', v_half) h / 2.

    Second order and symplectic for forces that depend on positions only (springs
    without damping, pressure, gravity, control). A velocity-dependent force (spring
    damping, drag) is evaluated at the half-step velocity v_half in the second kick,
    because the end-of-step velocity is not known yet; that keeps the method explicit
    but makes the damping's part of the error first order: on v' = -gamma v one
    substep gives (1 - gamma h / 2)^2 = 1 - gamma h + (gamma h)^2 / 4 instead of
    exp(-gamma h), so the global error has a term of size gamma h.

    The force at the end of a substep is not reused at the start of the next, since
    the contact stages change x and v in between: hence two evaluations, not one.
    """
    half = 0.5 * h
    # One call site for both evaluations: each site compiles its own inlined copy of
    # the held contacts (`evaluate_forces`), the longest part of a cold start. Each
    # evaluation's force acts for a half kick before the positions next move (the
    # drift, or the next substep's): the held contacts stop a motion over that.
    for kick in range(2):
        evaluate_forces(program, x, v, control, f, m, held, half)
        for p in range(x.shape[0]):
            w = m.point_inverse_masses[p]
            v[p, 0] += f[p, 0] * w * half
            v[p, 1] += f[p, 1] * w * half
            if kick == 0:
                x[p, 0] += v[p, 0] * h
                x[p, 1] += v[p, 1] * h


@njit(cache=True)
def rk4(
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
    held,
) -> None:
    """Classic fourth-order Runge-Kutta on (x, v), four force evaluations per substep.

    x and v themselves hold each stage's state; scratch[0] and scratch[1] keep the
    substep's start, scratch[2] and scratch[3] the weighted sums k1 + 2 k2 + 2 k3 of
    the stages' dx/dt and dv/dt. Control is held over the substep.
    """
    x0, v0, dx_sum, dv_sum = scratch[0], scratch[1], scratch[2], scratch[3]
    x0[:] = x
    v0[:] = v
    dx_sum[:] = 0.0
    dv_sum[:] = 0.0
    # Stages 1-3: k_i from the current stage state, then the next stage state
    # x0 + c k_i h with c = 1/2, 1/2, 1; the sums weigh k1 by 1 and k2, k3 by 2.
    # Stage 4 ends the substep. One call site for the four evaluations (see
    # `velocity_verlet`).
    sixth = h / 6.0
    for stage in range(4):
        # The held contacts stop a motion over h / 2, as far as the first stages carry
        # a force before the next evaluation. (No damping stops a motion within one
        # RK4 substep exactly: its stability polynomial has no real root.)
        evaluate_forces(program, x, v, control, f, m, held, 0.5 * h)
        c = 1.0 if stage == 2 else 0.5
        weight = 1.0 if stage == 0 else 2.0
        for p in range(x.shape[0]):
            w = m.point_inverse_masses[p]
            for d in range(2):
                if stage == 3:
                    x[p, d] = x0[p, d] + sixth * (dx_sum[p, d] + v[p, d])
                    v[p, d] = v0[p, d] + sixth * (dv_sum[p, d] + f[p, d] * w)
                    continue
                kx = v[p, d]
                kv = f[p, d] * w
                dx_sum[p, d] += weight * kx
                dv_sum[p, d] += weight * kv
                x[p, d] = x0[p, d] + c * h * kx
                v[p, d] = v0[p, d] + c * h * kv


@njit(cache=True)
def spring_jacobian_coefficients(
    x: np.ndarray,
    spring_points: np.ndarray,
    rest_lengths: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
    h: float,
) -> np.ndarray:
    """Per spring (nx, ny, along, across), shape (S, 4): the block the spring adds to
    the implicit system matrix M - h D - h^2 K is

        along n n^T + across (I - n n^T),   along = h^2 k + h c,   across = h^2 k g,

    on its two ends' diagonal blocks (and minus that off-diagonal), where n is the unit
    vector along the spring and g = max(0, 1 - L0 / L) is the geometric term kept only
    where the spring is stretched: where it is compressed it is negative and could
    make the matrix indefinite, so it is dropped. A spring shorter than
    MIN_SPRING_LENGTH exerts no force and adds nothing (all four are 0).

    (The model's arrays are passed one by one, not as the `Model`: a call that takes
    the whole tuple costs far more than these loops on a small body.)"""
    coefficients = np.zeros((spring_points.shape[0], 4))
    for s in range(spring_points.shape[0]):
        a = spring_points[s, 0]
        b = spring_points[s, 1]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        length = np.sqrt(dx * dx + dy * dy)
        if length < MIN_SPRING_LENGTH:
            continue
        geometric = max(0.0, 1.0 - rest_lengths[s] / length)
        coefficients[s, 0] = dx / length
        coefficients[s, 1] = dy / length
        coefficients[s, 2] = h * h * stiffness[s] + h * damping[s]
        coefficients[s, 3] = h * h * stiffness[s] * geometric
    return coefficients


@njit(cache=True)
def apply_system_matrix(
    coefficients: np.ndarray,
    spring_points: np.ndarray,
    masses: np.ndarray,
    fixed: np.ndarray,
    springs_on: bool,
    p: np.ndarray,
    out: np.ndarray,
) -> None:
    """out = (M - h D - h^2 K) p on the points not `fixed` ((P,) bool), 0 on fixed
    ones, with the spring blocks of `spring_jacobian_coefficients`: each spring adds
    B (p_a - p_b) to a and its opposite to b."""
    for i in range(p.shape[0]):
        out[i, 0] = masses[i] * p[i, 0]
        out[i, 1] = masses[i] * p[i, 1]
    if springs_on:
        for s in range(spring_points.shape[0]):
            a = spring_points[s, 0]
            b = spring_points[s, 1]
            nx, ny = coefficients[s, 0], coefficients[s, 1]
            along, across = coefficients[s, 2], coefficients[s, 3]
            dx = p[a, 0] - p[b, 0]
            dy = p[a, 1] - p[b, 1]
            dn = dx * nx + dy * ny
            bx = along * dn * nx + across * (dx - dn * nx)
            by = along * dn * ny + across * (dy - dn * ny)
            out[a, 0] += bx
            out[a, 1] += by
            out[b, 0] -= bx
            out[b, 1] -= by
    for i in range(p.shape[0]):
        if fixed[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0


@njit(cache=True)
def system_diagonal(
    coefficients: np.ndarray,
    spring_points: np.ndarray,
    masses: np.ndarray,
    springs_on: bool,
    diagonal: np.ndarray,
) -> None:
    """diagonal (P, 2) = the diagonal of M - h D - h^2 K, the preconditioner."""
    for i in range(masses.shape[0]):
        diagonal[i, 0] = masses[i]
        diagonal[i, 1] = masses[i]
    if springs_on:
        for s in range(spring_points.shape[0]):
            nx, ny = coefficients[s, 0], coefficients[s, 1]
            along, across = coefficients[s, 2], coefficients[s, 3]
            for q in (spring_points[s, 0], spring_points[s, 1]):
                diagonal[q, 0] += along * nx * nx + across * (1.0 - nx * nx)
                diagonal[q, 1] += along * ny * ny + across * (1.0 - ny * ny)


@njit(cache=True)
def solve_system(
    coefficients: np.ndarray,
    spring_points: np.ndarray,
    masses: np.ndarray,
    fixed: np.ndarray,
    springs_on: bool,
    r: np.ndarray,
    solution: np.ndarray,
    scratch: np.ndarray,
) -> None:
    """solution = (M - h D - h^2 K)^-1 r on the points not `fixed` ((P,) bool; their
    rows and columns are removed and their solution is 0), by conjugate gradients with
    a Jacobi preconditioner from 0, for at most CG_MAX_ITERATIONS iterations or until
    |residual| <= CG_TOLERANCE |r|. `r` (P, 2) is overwritten with the residual;
    scratch[2], [3] and [4] hold the search direction, the matrix times it and the
    diagonal."""
    d, ad, diagonal = scratch[2], scratch[3], scratch[4]
    system_diagonal(coefficients, spring_points, masses, springs_on, diagonal)
    n = r.shape[0]
    rhs_norm2 = 0.0
    for i in range(n):
        solution[i, 0] = 0.0
        solution[i, 1] = 0.0
        if fixed[i]:
            r[i, 0] = 0.0
            r[i, 1] = 0.0
        rhs_norm2 += r[i, 0] * r[i, 0] + r[i, 1] * r[i, 1]
    # The search direction starts at z = r / diagonal.
    rz = 0.0
    for i in range(n):
        for k in range(2):
            d[i, k] = r[i, k] / diagonal[i, k]
            rz += r[i, k] * d[i, k]
    if rhs_norm2 == 0.0:
        return
    stop2 = CG_TOLERANCE * CG_TOLERANCE * rhs_norm2
    for _ in range(CG_MAX_ITERATIONS):
        apply_system_matrix(coefficients, spring_points, masses, fixed, springs_on, d, ad)
        curvature = 0.0
        for i in range(n):
            curvature += d[i, 0] * ad[i, 0] + d[i, 1] * ad[i, 1]
        if curvature <= 0.0:
            break
        alpha = rz / curvature
        residual2 = 0.0
        for i in range(n):
            for k in range(2):
                solution[i, k] += alpha * d[i, k]
                r[i, k] -= alpha * ad[i, k]
                residual2 += r[i, k] * r[i, k]
        if residual2 <= stop2:
            break
        rz_next = 0.0
        for i in range(n):
            for k in range(2):
                rz_next += r[i, k] * r[i, k] / diagonal[i, k]
        beta = rz_next / rz
        rz = rz_next
        for i in range(n):
            for k in range(2):
                d[i, k] = r[i, k] / diagonal[i, k] + beta * d[i, k]


@njit(cache=True)
def has_springs(program: np.ndarray) -> bool:
    """Whether the force program runs the spring stage."""
    return np.any(program == SPRINGS)


@njit(cache=True)
def implicit_euler(
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
    held,
) -> None:
    """Linearised backward Euler (one Newton step, Baraff & Witkin 1998):

        (M - h D - h^2 K) dv = h (f(x, v) + h K v),   v += dv,   x += v h,

    where K = df/dx and D = df/dv are the springs' Jacobians: K without the geometric
    term of compressed springs (see `spring_jacobian_coefficients`) and without the
    dependence of the damping force on x, so the matrix is symmetric positive
    definite. Every other force stage (gravity, pressure, drag, control, ...) enters
    f explicitly only. The system is solved matrix-free by conjugate gradients
    (`solve_system`). Pinned points have infinite mass: their rows are removed from
    the system (dv = 0 there). A scene without the "springs" stage has K = D = 0, and
    the method is then exactly v += a h, x += v h. After the contact stages,
    `spread_contact_corrections` passes their position corrections on to the rest of
    each body through the same system.

    What it buys: stable at any step for any spring stiffness. What it costs:
    numerical damping. On an undamped oscillator of angular frequency omega it
    multiplies the energy by exactly 1 / (1 + (omega h)^2) per substep, an artificial
    damping ratio of about omega h / 2 for omega h << 1, and kills modes with
    omega h >> 1 within a substep or two. It also lengthens the period by a
    fraction (omega h)^2 / 3, as forward Euler does (both turn by atan(omega h) per
    substep). Stiff vibrations vanish and a bounce loses energy to the integrator as
    well as to restitution.

    scratch: [0] dv, [1] residual, [2]-[4] the solver's (see `solve_system`). The
    per-spring blocks, (S, 4), are allocated per substep (the scratch is per point).
    """
    evaluate_forces(program, x, v, control, f, m, held, h)
    springs_on = has_springs(program)
    dv, r = scratch[0], scratch[1]
    springs = m.spring_points
    if springs_on:
        coefficients = spring_jacobian_coefficients(
            x, springs, m.spring_rest_lengths, m.spring_stiffness, m.spring_damping, h
        )
    else:
        coefficients = np.zeros((0, 4))
    # Right-hand side h f + h^2 K v (K v: the stiffness part of the spring blocks, the
    # damping h c is not in K).
    for i in range(x.shape[0]):
        r[i, 0] = h * f[i, 0]
        r[i, 1] = h * f[i, 1]
    if springs_on:
        for s in range(springs.shape[0]):
            a, b = springs[s, 0], springs[s, 1]
            nx, ny = coefficients[s, 0], coefficients[s, 1]
            if nx == 0.0 and ny == 0.0:
                continue  # shorter than MIN_SPRING_LENGTH: no force, no stiffness
            stiff = h * h * m.spring_stiffness[s]
            across = coefficients[s, 3]
            dx = v[a, 0] - v[b, 0]
            dy = v[a, 1] - v[b, 1]
            dn = dx * nx + dy * ny
            bx = stiff * dn * nx + across * (dx - dn * nx)
            by = stiff * dn * ny + across * (dy - dn * ny)
            r[a, 0] -= bx
            r[a, 1] -= by
            r[b, 0] += bx
            r[b, 1] += by
    pinned = m.point_inverse_masses == 0.0
    solve_system(coefficients, springs, m.point_masses, pinned, springs_on, r, dv, scratch)
    for i in range(x.shape[0]):
        v[i, 0] += dv[i, 0]
        v[i, 1] += dv[i, 1]
        x[i, 0] += v[i, 0] * h
        x[i, 1] += v[i, 1] * h


POSITIONS_BEFORE_CONTACTS = 5
"""scratch[5]: positions before the contact stages, for `spread_contact_corrections`."""


@njit(cache=True)
def spread_contact_corrections(
    program: np.ndarray, x: np.ndarray, v: np.ndarray, m: Model, scratch: np.ndarray, h: float
) -> None:
    """Implicit Euler's answer to the contact stages: the position corrections they
    made reach the rest of each body through the implicit system.

    The contact stages move a penetrating point back, alone. On a body whose springs
    have omega h >> 1 that compresses the springs next to it by the whole correction
    d (storing k d^2 / 2, far more than the impact removes), and a body resting on
    the floor settles squashed. Had the contact been a constraint of the solve, the
    other points would have answered it; with the moved points' corrections y_c
    prescribed, that answer is

        A_ff y_f = -A_fc y_c,   A = M - h D - h^2 K at the current positions:

    the free points move by y_f and, since x = x_0 + h v in the method, their
    velocities change by y_f / h. The moved points keep the velocities the contact
    stages gave them (restitution, friction). Soft springs pass little of a
    correction on; stiff ones move the body almost as a whole. Pinned points stay put.
    """
    x_before = scratch[POSITIONS_BEFORE_CONTACTS]
    n = x.shape[0]
    moved = np.empty(n, dtype=np.bool_)
    for i in range(n):
        moved[i] = x[i, 0] != x_before[i, 0] or x[i, 1] != x_before[i, 1]
    if not moved.any() or not has_springs(program):
        return  # nothing to pass on, or no springs to pass it
    fixed = moved | (m.point_inverse_masses == 0.0)
    coefficients = spring_jacobian_coefficients(
        x, m.spring_points, m.spring_rest_lengths, m.spring_stiffness, m.spring_damping, h
    )
    correction, r = scratch[0], scratch[1]
    for i in range(n):
        for k in range(2):
            correction[i, k] = x[i, k] - x_before[i, k] if moved[i] else 0.0
    # r = -A y_c on the free rows.
    apply_system_matrix(coefficients, m.spring_points, m.point_masses, fixed, True, correction, r)
    for i in range(n):
        r[i, 0] = -r[i, 0]
        r[i, 1] = -r[i, 1]
    solve_system(coefficients, m.spring_points, m.point_masses, fixed, True, r, correction,
                 scratch)  # fmt: skip
    for i in range(n):
        if not fixed[i]:
            for k in range(2):
                x[i, k] += correction[i, k]
                v[i, k] += correction[i, k] / h


@njit(cache=True, inline="always")  # see world.py: a call pays for every array of Model
def integrate(
    integrator: int,
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
    held,
) -> None:
    """Run integrator number `integrator` (a value of `INTEGRATORS`)."""
    if integrator == SEMI_IMPLICIT_EULER:
        semi_implicit_euler(program, x, v, control, m, f, scratch, h, held)
    elif integrator == FORWARD_EULER:
        forward_euler(program, x, v, control, m, f, scratch, h, held)
    elif integrator == VELOCITY_VERLET:
        velocity_verlet(program, x, v, control, m, f, scratch, h, held)
    elif integrator == RK4:
        rk4(program, x, v, control, m, f, scratch, h, held)
    elif integrator == IMPLICIT_EULER:
        implicit_euler(program, x, v, control, m, f, scratch, h, held)
