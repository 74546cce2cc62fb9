"""Every integrator against analytic answers: convergence order, energy behaviour,
stiffness, pinned points, and the default blob's drop.

The smooth problem is the two-point spring of test_integrator.py (masses 1 and 3 kg,
k = 100 N/m, along a tilted axis, released at rest): its relative coordinate is a
linear oscillator r'' = -w^2 r - g r' with w^2 = k / mu and g = c / mu (mu the reduced
mass), so every method's discrete map on it has a closed form to compare with.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from squishy_env.physics.contacts import no_held_contacts
from squishy_env.physics.forces import accumulate_forces, outline_areas
from squishy_env.physics.integrators import (
    CG_TOLERANCE,
    INTEGRATORS,
    POSITIONS_BEFORE_CONTACTS,
    SCRATCH_SLOTS,
    SPRINGS,
    implicit_euler,
    integrator_code,
    spread_contact_corrections,
)
from squishy_env.physics.model import Layout, point_mass_model
from squishy_env.physics.scene import Scene, load_scene
from squishy_env.physics.world import World
from tests.physics import helpers as H

METHODS = ["forward_euler", "semi_implicit_euler", "velocity_verlet", "rk4", "implicit_euler"]

M_A, M_B, K = 1.0, 3.0, 100.0
MU = M_A * M_B / (M_A + M_B)  # reduced mass, kg
OMEGA = np.sqrt(K / MU)  # rad/s
REST = 1.0
AXIS = np.array([np.cos(0.4), np.sin(0.4)])


def _spring_world(integrator: str, h: float, substeps: int, damping=0.0, stretch=0.2) -> World:
    """The two-point spring; one `step` is `substeps` substeps of `h` seconds."""
    model = H.point_model([M_A, M_B], [(0, 1)], [REST], stiffness=K, damping=damping)
    positions = np.array([[0.3, -0.2], [0.3, -0.2]]) + np.outer([0.0, REST + stretch], AXIS)
    layout = Layout((), (), (), positions, np.zeros_like(positions))
    return World(model, layout, ("springs",), integrator, h * substeps, substeps)


def _exact_world(spec: dict) -> World:
    """The scene's world stepping exactly spec["substeps"] substeps, built from its model
    (these tests are about what each count does, stable or not)."""
    scene = Scene(spec)
    model, layout = scene.model()
    return World(model, layout, scene.effects, scene.integrator, scene.dt, spec["substeps"])


def _relative(state) -> tuple[float, float]:
    """(stretch r = L - L0, closing speed u = dL/dt) of world 0's spring."""
    d = state.positions[0, 1] - state.positions[0, 0]
    length = np.linalg.norm(d)
    u = float(np.dot(state.velocities[0, 1] - state.velocities[0, 0], d / length))
    return length - REST, u


def _exact(t: float, gamma: float, r0: float = 0.2) -> tuple[float, float]:
    """r(t), u(t) of r'' + gamma r' + w^2 r = 0 from (r0, 0), underdamped."""
    wd = np.sqrt(OMEGA**2 - gamma**2 / 4)
    decay = np.exp(-gamma * t / 2)
    r = r0 * decay * (np.cos(wd * t) + gamma / (2 * wd) * np.sin(wd * t))
    u = -r0 * decay * OMEGA**2 / wd * np.sin(wd * t)
    return r, u


def _energy(r, u):
    return 0.5 * MU * np.asarray(u) ** 2 + 0.5 * K * np.asarray(r) ** 2


# --- names ------------------------------------------------------------------------------


def test_every_integrator_is_registered_with_a_distinct_code():
    assert sorted(INTEGRATORS) == sorted(METHODS)
    assert len(set(INTEGRATORS.values())) == len(INTEGRATORS)
    assert INTEGRATORS["semi_implicit_euler"] == 0  # the code scenes have always used


def test_unknown_integrator_name_lists_the_valid_ones():
    with pytest.raises(ValueError, match="unknown integrator 'leapfrog'") as error:
        integrator_code("leapfrog")
    for name in METHODS:
        assert name in str(error.value)


# --- convergence order --------------------------------------------------------------------

T_END = 1.0  # s: 1.84 periods, so no error cancels at a whole period

# Substep counts over T_END in each method's asymptotic range (w h from 6e-3 to 7e-4
# for the first-order methods, 1e-2 to 1.4e-3 for Verlet, 0.23 to 0.03 for RK4).
ORDERS = {
    "forward_euler": (1, [2000, 4000, 8000, 16000]),
    "semi_implicit_euler": (1, [2000, 4000, 8000, 16000]),
    "implicit_euler": (1, [2000, 4000, 8000, 16000]),
    "velocity_verlet": (2, [1000, 2000, 4000, 8000]),
    "rk4": (4, [50, 100, 200, 400]),
}


def _fitted_order(method: str, counts, damping: float) -> tuple[float, np.ndarray]:
    gamma = damping / MU
    errors = []
    for n in counts:
        world = _spring_world(method, T_END / n, n, damping=damping)
        state = world.initial_state()
        world.step(state)
        r, u = _relative(state)
        r_exact, u_exact = _exact(T_END, gamma)
        errors.append(np.hypot(r - r_exact, (u - u_exact) / OMEGA))
    errors = np.array(errors)
    slope = np.polyfit(np.log(T_END / np.array(counts)), np.log(errors), 1)[0]
    return slope, errors


@pytest.mark.parametrize("method", METHODS)
def test_convergence_order_on_the_undamped_oscillator(method):
    order, counts = ORDERS[method]
    slope, errors = _fitted_order(method, counts, damping=0.0)
    assert slope == pytest.approx(order, abs=0.3)
    # Each halving of h divides the error by about 2^p (not just on average).
    ratios = errors[:-1] / errors[1:]
    np.testing.assert_allclose(np.log2(ratios), order, atol=0.3)
    assert errors[-1] > 1e-12  # above round-off: the fit measures the method


@pytest.mark.parametrize("method", METHODS)
def test_convergence_order_with_damping_and_verlets_documented_drop_to_first(method):
    # Velocity Verlet takes the damping force at the half-step velocity: on
    # v' = -g v one substep is (1 - g h / 2)^2 = 1 - g h + (g h)^2 / 4, not
    # 1 - g h + (g h)^2 / 2, so with damping its global error is O(h). RK4 treats
    # the velocity dependence exactly and stays fourth order.
    expected = {"velocity_verlet": 1}.get(method, ORDERS[method][0])
    counts = ORDERS[method][1]
    slope, _ = _fitted_order(method, counts, damping=0.5)
    assert slope == pytest.approx(expected, abs=0.3)


def test_verlets_damped_error_is_the_predicted_first_order_term():
    # The local velocity error of the second kick is (g h / 2)^2 u... summed, the
    # leading global error is linear in g h; doubling the damping doubles it.
    n = 8000
    errors = []
    for damping in (0.25, 0.5):
        world = _spring_world("velocity_verlet", T_END / n, n, damping=damping)
        state = world.initial_state()
        world.step(state)
        r, u = _relative(state)
        r_exact, u_exact = _exact(T_END, damping / MU)
        errors.append(np.hypot(r - r_exact, (u - u_exact) / OMEGA))
    # Not exactly 2 (the trajectories themselves differ), but clearly linear in g.
    assert 1.6 < errors[1] / errors[0] < 2.4


# --- energy over long runs ----------------------------------------------------------------

WH = 0.1  # omega h of the energy tests


def _energy_run(method: str, steps: int, substeps: int, stretch: float = 0.2) -> np.ndarray:
    """(steps + 1, 2): (r, u) after every `substeps` substeps of h = WH / OMEGA."""
    world = _spring_world(method, WH / OMEGA, substeps, stretch=stretch)
    state = world.initial_state()
    out = np.empty((steps + 1, 2))
    out[0] = _relative(state)
    for k in range(steps):
        world.step(state)
        out[k + 1] = _relative(state)
    return out


PERIOD_SUBSTEPS = 2 * np.pi / WH  # substeps per period


def test_semi_implicit_euler_energy_is_bounded_over_10000_periods():
    # It conserves E~ = E - h k r u / 2 exactly, so E stays within
    # E~ / (1 + w h / 2) <= E <= E~ / (1 - w h / 2), and E~ = E0 from rest.
    substeps = 997  # samples at many phases
    steps = int(10_000 * PERIOD_SUBSTEPS / substeps) + 1
    r, u = _energy_run("semi_implicit_euler", steps, substeps).T
    energy = _energy(r, u)
    h = WH / OMEGA
    modified = energy - 0.5 * h * K * r * u
    np.testing.assert_allclose(modified, energy[0], rtol=1e-9)
    assert np.all(energy >= energy[0] / (1 + WH / 2) * (1 - 1e-9))
    assert np.all(energy <= energy[0] / (1 - WH / 2) * (1 + 1e-9))
    assert steps * substeps >= 10_000 * PERIOD_SUBSTEPS


def test_velocity_verlet_energy_is_bounded_over_10000_periods():
    # It conserves E~ = mu u^2 / 2 + k r^2 (1 - (w h)^2 / 4) / 2 exactly, so from rest
    # E0 (1 - (w h)^2 / 4) <= E <= E0: an error of second order.
    substeps = 997
    steps = int(10_000 * PERIOD_SUBSTEPS / substeps) + 1
    r, u = _energy_run("velocity_verlet", steps, substeps).T
    energy = _energy(r, u)
    modified = 0.5 * MU * u**2 + 0.5 * K * r**2 * (1 - WH**2 / 4)
    np.testing.assert_allclose(modified, modified[0], rtol=1e-9)
    assert np.all(energy >= energy[0] * (1 - WH**2 / 4) * (1 - 1e-9))
    assert np.all(energy <= energy[0] * (1 + 1e-9))
    assert energy.min() < energy[0] * (1 - 0.9 * WH**2 / 4)  # the bound is reached


def test_forward_euler_energy_grows_by_one_plus_w_h_squared_per_substep():
    # x' = x + h v, v' = v + h a(x): E' = E (1 + (w h)^2) exactly on a linear spring.
    # A small stretch keeps the spring linear (length > 0) while the energy grows 2e4x.
    steps = 1000
    r, u = _energy_run("forward_euler", steps, 1, stretch=1e-3).T
    energy = _energy(r, u)
    expected = energy[0] * (1 + WH**2) ** np.arange(steps + 1)
    np.testing.assert_allclose(energy, expected, rtol=1e-9)
    assert energy[-1] > 1e4 * energy[0]


def test_implicit_euler_energy_decays_by_one_plus_w_h_squared_per_substep():
    # Backward Euler on a linear spring (one Newton step is exact for it): the inverse
    # of forward Euler's growth, E' = E / (1 + (w h)^2): its numerical damping.
    steps = 1000
    r, u = _energy_run("implicit_euler", steps, 1).T
    energy = _energy(r, u)
    expected = energy[0] * (1 + WH**2) ** -np.arange(steps + 1.0)
    np.testing.assert_allclose(energy, expected, rtol=1e-7)
    assert energy[-1] < 1e-4 * energy[0]


def test_rk4_energy_decays_by_its_stability_function_per_substep():
    # On a linear oscillator RK4's map is R(h A) with R(z) = 1 + z + z^2/2 + z^3/6 +
    # z^4/24; A is skew in (r, u / w), so the energy shrinks by |R(i w h)|^2 per
    # substep, about 1 - (w h)^6 / 72.
    z = 1j * WH
    factor = abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) ** 2
    assert factor == pytest.approx(1 - WH**6 / 72 + WH**8 / 576, rel=1e-14)
    steps = 20
    r, u = _energy_run("rk4", steps, 5000).T
    energy = _energy(r, u)
    expected = energy[0] * factor ** (5000 * np.arange(steps + 1))
    np.testing.assert_allclose(energy, expected, rtol=1e-9)
    assert energy[-1] < energy[0] * (1 - 1e-4)


# --- free fall: each method's discrete parabola ------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_free_fall_follows_each_methods_discrete_parabola(method):
    # Constant acceleration g: RK4 and Verlet are exact; semi-implicit Euler runs ahead
    # of the parabola by g h t / 2, forward Euler lags by as much; implicit Euler with
    # springs at rest and a uniform velocity solves M dv = h M g: semi-implicit Euler.
    g = np.array([1.5, -9.81])
    spec = H.scene(
        [H.blob("blob", (0.0, 10.0), radius=0.4, points=10, velocity=[0.7, 2.0])],
        gravity=g.tolist(),
        effects=["gravity", "springs"],
        integrator=method,
        dt=0.01,
        substeps=3,
    )
    world = H.build(spec)
    state = world.initial_state()
    x0, v0 = state.positions[0].copy(), state.velocities[0].copy()
    H.run(world, state, 50)
    t, h = 0.5, world.substep
    lead = {"semi_implicit_euler": 1, "implicit_euler": 1, "forward_euler": -1}.get(method, 0)
    expected = x0 + v0 * t + g * (t * t + lead * h * t) / 2
    np.testing.assert_allclose(state.positions[0], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(state.velocities[0], v0 + g * t, rtol=0, atol=1e-9)


# --- implicit Euler's linear solve ---------------------------------------------------------


def _dense_implicit_step(x, v, f, m, h):
    """dv of (M - h D - h^2 K) dv = h (f + h K v), assembled densely with numpy; pinned
    points removed. K keeps the geometric term only for stretched springs."""
    size = 2 * x.shape[0]
    a_matrix = np.diag(np.repeat(m.point_masses, 2))
    rhs = h * f.reshape(-1)
    for s, (a, b) in enumerate(m.spring_points):
        d = x[b] - x[a]
        length = np.linalg.norm(d)
        n = d / length
        g = max(0.0, 1 - m.spring_rest_lengths[s] / length)
        nn = np.outer(n, n)
        k_block = m.spring_stiffness[s] * (nn + g * (np.eye(2) - nn))
        block = h * h * k_block + h * m.spring_damping[s] * nn
        for i, j, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            a_matrix[2 * i : 2 * i + 2, 2 * j : 2 * j + 2] += sign * block
        kv = k_block @ (v[a] - v[b])
        rhs[2 * a : 2 * a + 2] -= h * h * kv
        rhs[2 * b : 2 * b + 2] += h * h * kv
    free = np.repeat(m.point_inverse_masses > 0, 2)
    dv = np.zeros(size)
    dv[free] = np.linalg.solve(a_matrix[np.ix_(free, free)], rhs[free])
    return dv.reshape(-1, 2)


def test_implicit_euler_solves_its_linear_system():
    # A deformed blob (springs stretched and compressed, moving), two points pinned,
    # gravity and drag: the matrix-free CG step against a dense solve of the system.
    spec = H.scene(
        [H.blob("blob", (0.0, 0.0), radius=0.5, points=12, stiffness=5000.0, damping=3.0,
                pinned=[0, 5])],
        gravity=[0.0, -9.81], drag=0.3, effects=["gravity", "springs", "drag"],
        integrator="implicit_euler",
    )  # fmt: skip
    world = H.build(spec)
    rng = np.random.default_rng(5)
    state = world.initial_state()
    x = state.positions[0] + rng.normal(0.0, 0.05, state.positions[0].shape)
    v = rng.normal(0.0, 1.0, x.shape)
    pinned = world.model.point_inverse_masses == 0
    x[pinned] = state.positions[0][pinned]
    v[pinned] = 0.0
    h = 1.0 / 60.0
    m = world.model
    f = np.zeros_like(x)
    accumulate_forces(world.programs.forces, x, v, np.zeros_like(x), f, m)
    dv = _dense_implicit_step(x, v, f, m, h)
    x1, v1 = x.copy(), v.copy()
    scratch = np.zeros((SCRATCH_SLOTS, *x.shape))
    implicit_euler(
        world.programs.forces, x1, v1, np.zeros_like(x), m, np.zeros_like(x), scratch, h,
        no_held_contacts(h),
    )  # fmt: skip
    scale = np.abs(dv).max()
    np.testing.assert_allclose(v1 - v, dv, rtol=0, atol=1e3 * CG_TOLERANCE * scale + 1e-13)
    np.testing.assert_allclose(x1, x + h * (v + dv), rtol=0, atol=1e-12)
    assert np.all(x1[pinned] == x[pinned]) and np.all(v1[pinned] == 0.0)


@pytest.mark.parametrize("stiffness", [10.0, 1e6])
def test_a_contact_correction_reaches_the_body_through_the_implicit_system(stiffness):
    # Point 0 is moved by y (as a contact stage would); along the spring the system is
    # 1 x 1 for the free point: (m + h c + h^2 k) y_1 = (h c + h^2 k) y, so the free end
    # follows by that fraction (nearly all of y for a stiff spring, little for a soft
    # one), its velocity changes by y_1 / h, and the pinned point 2 stays put.
    mass, damping, h, y = 0.5, 2.0, 1.0 / 60.0, 1e-3
    m = point_mass_model([mass, mass, mass], springs=[(0, 1), (1, 2)], rest_lengths=[1.0, 1.0],
                         stiffness=stiffness, damping=damping, pinned=[2])  # fmt: skip
    x = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    v = np.zeros_like(x)
    scratch = np.zeros((SCRATCH_SLOTS, *x.shape))
    scratch[POSITIONS_BEFORE_CONTACTS] = x
    x[0, 0] -= y  # moved along spring (0, 1), across spring (1, 2)
    program = np.array([SPRINGS], dtype=np.int64)
    spread_contact_corrections(program, x, v, m, scratch, h)
    coupling = h * damping + h * h * stiffness
    # Spring (1, 2) is across x and at its rest length: no geometric stiffness along x.
    follow = coupling / (mass + coupling)
    assert x[1, 0] - 1.0 == pytest.approx(-follow * y, rel=1e-8)
    assert v[1, 0] == pytest.approx(-follow * y / h, rel=1e-8)
    assert x[1, 1] == 0.0 and v[1, 1] == 0.0
    assert x[0, 0] == -y and v[0, 0] == 0.0  # the moved point keeps its correction
    assert (x[2] == [1.0, 1.0]).all() and (v[2] == 0.0).all()


def test_implicit_euler_without_the_springs_stage_ignores_the_springs():
    # A stage a scene does not declare is absent: no spring Jacobian either.
    spec = H.scene(
        [H.rectangle("box", (0.0, 0.0), (1.0, 1.0), stiffness=1e4)],
        gravity=[0.0, -9.81], effects=["gravity"], integrator="implicit_euler",
    )  # fmt: skip
    world = H.build(spec)
    state = world.initial_state()
    state.positions[0, 2] += [0.3, 0.3]
    side = np.linalg.norm(state.positions[0, 2] - state.positions[0, 1])
    H.run(world, state, 10)
    assert np.linalg.norm(state.positions[0, 2] - state.positions[0, 1]) == pytest.approx(side)


# --- the stiff option ----------------------------------------------------------------------


def _stiff_blob_spec(integrator: str, center_y: float) -> dict:
    spec = copy.deepcopy(load_scene("default").spec)
    body = spec["bodies"][0]
    point_mass = body["mass"] / (body["points"] + 1)
    body["stiffness"] = 1e6 * point_mass  # k / m_point = 1e6 per kg
    body["center"] = [5.0, center_y]
    spec.update(integrator=integrator, substeps=1)  # dt = 1/60 s, one substep
    return spec


def _mechanical_energy(world, state) -> float:
    m = world.model
    gravity = -np.einsum("p,pi,i->", m.point_masses, state.positions[0], m.gravity)
    elastic = H.spring_energy(m, state.positions)[0]
    return float(H.kinetic_energy(m, state.velocities)[0] + elastic + gravity)


@pytest.mark.parametrize("start", ["resting", "dropped"])
def test_implicit_euler_is_stable_for_k_1e6_per_kg_at_one_substep(start):
    # omega h is about 17 per spring (and higher for the stiffest modes) at 1/60 s: the
    # explicit methods diverge within a few steps (next test); implicit Euler stays
    # finite with bounded energy and comes to rest on the floor, as the rigid 24-gon it
    # nearly is: dropped straight, it lands balanced on its bottom vertex, an unstable
    # equilibrium that roundoff tips over after about 10 s, and it ends on a face.
    radius = 0.5
    world = _exact_world(_stiff_blob_spec("implicit_euler", 0.501 if start == "resting" else 5.5))
    assert world.dt == pytest.approx(1 / 60) and world.substeps == 1
    state = world.initial_state()
    energies, areas = [], []
    for _ in range(1200):  # 20 s
        world.step(state)
        assert state.finite_worlds().all()
        energies.append(_mechanical_energy(world, state))
        areas.append(outline_areas(state.positions, world.model)[0, 0])
    energies = np.array(energies)
    assert min(areas) > 0.5 * areas[0]  # never crushed, never inside out
    # Bounded and not growing: the last 15 s never exceed the first 5 s, and the last
    # 2 s are constant (at rest). The peak is the drop's kinetic energy.
    assert energies[300:].max() <= energies[:300].max()
    assert np.ptp(energies[-120:]) <= 1e-9 * energies.max()
    assert energies.max() < 1e3 * abs(energies[0])
    assert H.kinetic_energy(world.model, state.velocities)[0] < 1e-12
    # Resting on the floor at its own height, not squashed: a vertex (the radius) or a
    # face (the apothem) down, within 1 mm (`spread_contact_corrections`; before it the
    # contact stage alone pushed the rim into the stiff springs and the blob settled
    # a few cm squashed).
    centroid = H.centroid(world, state, "squishy")[0]
    apothem = radius * np.cos(np.pi / 24)
    assert min(abs(centroid[1] - radius), abs(centroid[1] - apothem)) < 1e-3


@pytest.mark.parametrize(
    "method", ["forward_euler", "semi_implicit_euler", "velocity_verlet", "rk4"]
)
def test_explicit_methods_diverge_at_k_1e6_per_kg_at_one_substep(method):
    # What the stiff option buys: the same blob, resting on the floor, blows up.
    world = _exact_world(_stiff_blob_spec(method, 0.501))
    state = world.initial_state()
    e0 = _mechanical_energy(world, state)
    blown = False
    with np.errstate(all="ignore"):
        for _ in range(60):
            world.step(state)
            energy = _mechanical_energy(world, state)
            if not np.isfinite(energy) or energy > 1e6 * e0:
                blown = True
                break
    assert blown


# --- pinned points ------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_pinned_points_never_move(method):
    # A shelf pinned at three corners carries a blob dropped onto it, under gravity,
    # drag and control forces on every point (pinned ones included), with body and
    # floor contacts and friction pushing on it.
    spec = H.scene(
        [
            H.rectangle("shelf", (0.0, 0.5), (2.0, 0.2), stiffness=800.0, pinned=[0, 1, 3]),
            H.blob("blob", (0.2, 1.5), radius=0.3, points=10, stiffness=500.0),
        ],
        gravity=[0.0, -9.81], drag=0.05, statics=[H.floor(0.0)], integrator=method,
        substeps=16,
        effects=["gravity", "springs", "drag", "control", "static_contacts", "body_contacts",
                 "friction"],
    )  # fmt: skip
    world = H.build(spec)
    state = world.initial_state()
    pinned = world.model.point_inverse_masses == 0
    assert pinned.sum() == 3
    start = state.positions[0].copy()
    rng = np.random.default_rng(3)
    contacts = 0
    for _ in range(90):
        control = rng.normal(0.0, 2.0, state.positions.shape)
        world.step(state, control)
        contacts += int(world.contacts.counts[0])
        assert state.finite_worlds().all()
        assert np.array_equal(state.positions[0, pinned], start[pinned])
        assert np.all(state.velocities[0, pinned] == 0.0)
    assert contacts > 0  # the blob really landed on the shelf
    shelf = H.points_of(world, "shelf")
    free_corner = np.flatnonzero(~pinned[shelf])[0]
    assert np.linalg.norm(state.positions[0, free_corner] - start[free_corner]) > 1e-4


# --- the default blob ---------------------------------------------------------------------


# Substeps per 1/60 s step of the drop test: 8 for every method but
# forward Euler, whose limit on this blob is h < c/k = 2.5 ms (its only damping is the
# springs'); at 8 substeps (h = 2.08 ms) it is stable but settles slowly, so it gets 16.
DROP_SUBSTEPS = {method: 8 for method in METHODS} | {"forward_euler": 16}


@pytest.mark.parametrize("method", METHODS)
def test_default_blob_drop_lands_and_settles(method):
    # (Below 8 substeps the one-evaluation explicit methods diverge: next test. By
    # theory, docs/accuracy_cost.md: symplectic Euler needs w_max h below about 2 with
    # the springs' damping, 7+ substeps; Verlet and RK4 4+; implicit Euler any.)
    spec = copy.deepcopy(load_scene("default").spec)
    spec.update(integrator=method, substeps=DROP_SUBSTEPS[method])
    world = _exact_world(spec)
    state = world.initial_state()
    e0 = _mechanical_energy(world, state)
    rest_area = outline_areas(state.positions, world.model)[0, 0]
    landed_at = None
    for k in range(1, 721):  # 12 s
        world.step(state)
        assert state.finite_worlds().all()
        assert outline_areas(state.positions, world.model)[0, 0] > 0.5 * rest_area
        assert _mechanical_energy(world, state) <= e0 * (1 + 1e-2)
        if landed_at is None and state.positions[0, :, 1].min() < 0.01:
            landed_at = k / 60
    # Free fall of the 5 m below the blob takes sqrt(2 * 5 / g) = 1.01 s.
    assert landed_at == pytest.approx(1.01, abs=0.03)
    centroid = H.centroid(world, state, "squishy")[0]
    speed = np.linalg.norm(H.body_velocity(world, state, "squishy")[0])
    assert 0.4 < centroid[1] < 0.55  # resting on the floor (radius 0.5 m)
    assert speed < 0.05
    assert H.kinetic_energy(world.model, state.velocities)[0] < 0.05


def test_the_default_scene_meets_the_accuracy_criterion():
    # docs/accuracy_cost.md's criterion: every point of the default drop within 1 cm of
    # the converged run at 1 s (the end of the free fall) and 1.5 s (after the first
    # bounce), a third of the task's 3 cm touch tolerance. Converged: RK4 at 1024
    # substeps, itself within 0.03 cm of semi-implicit Euler at 1024 there.
    default = load_scene("default").spec
    reference = copy.deepcopy(default)
    reference.update(integrator="rk4", substeps=1024)
    runs = [_exact_world(default), _exact_world(reference)]
    states = [world.initial_state() for world in runs]
    errors = {}
    for k in range(1, 91):
        for world, state in zip(runs, states, strict=True):
            world.step(state)
        if k in (60, 90):
            gap = np.linalg.norm(states[0].positions[0] - states[1].positions[0], axis=1)
            errors[k / 60] = gap.max()
    assert errors[1.0] < 0.01 and errors[1.5] < 0.01, errors


@pytest.mark.parametrize("method", ["forward_euler", "semi_implicit_euler"])
def test_default_blob_needs_8_substeps_with_the_one_evaluation_explicit_methods(method):
    # At 4 substeps they fail: the state stops being finite, or the energy rises 10%
    # past the start's (a damped blob dropped onto an inelastic floor can never gain
    # any), or the outline collapses or turns inside out.
    spec = copy.deepcopy(load_scene("default").spec)
    spec.update(integrator=method, substeps=4)
    world = _exact_world(spec)
    state = world.initial_state()
    e0 = _mechanical_energy(world, state)
    rest_area = outline_areas(state.positions, world.model)[0, 0]
    diverged = False
    with np.errstate(all="ignore"):
        for _ in range(120):
            world.step(state)
            energy = _mechanical_energy(world, state)
            area = outline_areas(state.positions, world.model)[0, 0]
            if not state.finite_worlds().all() or energy > 1.1 * e0 or area < 0.1 * rest_area:
                diverged = True
                break
    assert diverged
