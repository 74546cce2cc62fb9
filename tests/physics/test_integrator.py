"""Semi-implicit (symplectic) Euler against the exact solutions of its discrete maps.

One substep of h seconds is v += a(x, v) h, then x += v h with the new v. For the
problems below that map has closed-form solutions, so every test checks the simulated
trajectory against the discrete answer tightly and against the continuous (physical)
answer within the discretisation error that the discrete answer quantifies.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.physics import helpers as H

G = np.array([1.5, -9.81])  # m/s^2: a tilted gravity, so both axes are exercised


# --- free fall -----------------------------------------------------------------------


def _free_fall_scene(substeps: int) -> dict:
    bodies = [
        H.rectangle("light", (1.0, 20.0), (0.4, 0.3), mass=0.2, velocity=[0.5, 3.0]),
        H.polygon("heavy", [(4, 20), (5, 20), (4.5, 21)], mass=7.0, velocity=[-1.0, 0.0]),
    ]
    # Only gravity: no springs, no contacts, no statics.
    return H.scene(bodies, gravity=G.tolist(), effects=["gravity"], dt=0.01, substeps=substeps)


@pytest.mark.parametrize("substeps", [1, 4, 10])
def test_free_fall_matches_the_discrete_and_continuous_parabolas(substeps):
    world = H.build(_free_fall_scene(substeps))
    state = world.initial_state()
    # Every point gets its own initial velocity: were any spring force acting, the
    # bodies would deform and the points would leave their parabolas.
    rng = np.random.default_rng(1)
    state.velocities[:] += rng.uniform(-2.0, 2.0, state.velocities.shape)
    x0, v0 = state.positions[0].copy(), state.velocities[0].copy()
    h = world.substep
    steps = 100
    for k in range(1, steps + 1):
        world.step(state)
        t = k * world.dt
        # x_n = x0 + h sum_{i=1..n} v_i with v_i = v0 + i g h, so
        # x_n = x0 + v0 t + g t^2 / 2 + g h t / 2: symplectic Euler runs ahead of the
        # exact parabola by g h t / 2 along g (it falls further).
        discrete = x0 + v0 * t + G * (t * t + h * t) / 2
        continuous = x0 + v0 * t + G * t * t / 2
        np.testing.assert_allclose(state.positions[0], discrete, rtol=0, atol=1e-10)
        np.testing.assert_allclose(state.velocities[0], v0 + G * t, rtol=0, atol=1e-10)
        bound = np.abs(G) * h * t / 2 + 1e-10
        assert np.all(np.abs(state.positions[0] - continuous) <= bound)
    # The error is really there and is h-dependent (not a coincidence of the bound).
    lead = state.positions[0] - (x0 + v0 * t + G * t * t / 2)
    np.testing.assert_allclose(lead, np.broadcast_to(G * h * t / 2, lead.shape), atol=1e-10)


def test_free_fall_error_halves_with_the_substep():
    leads = []
    for substeps in (2, 4):
        world = H.build(_free_fall_scene(substeps))
        state = world.initial_state()
        x0, v0 = state.positions[0].copy(), state.velocities[0].copy()
        H.run(world, state, 50)
        t = 50 * world.dt
        leads.append(state.positions[0, :, 1] - (x0[:, 1] + v0[:, 1] * t + G[1] * t * t / 2))
    np.testing.assert_allclose(leads[1], leads[0] / 2, rtol=1e-8)


# --- a two-point spring ----------------------------------------------------------------

M_A, M_B, K = 1.0, 3.0, 100.0
MU = M_A * M_B / (M_A + M_B)  # reduced mass, kg
OMEGA = np.sqrt(K / MU)  # rad/s
REST = 1.0
AXIS = np.array([np.cos(0.4), np.sin(0.4)])  # the spring lies along a tilted axis


def _spring_world(h: float, damping: float = 0.0, stretch: float = 0.2, substeps: int = 1):
    model = H.point_model([M_A, M_B], [(0, 1)], [REST], stiffness=K, damping=damping)
    positions = np.array([[0.3, -0.2], [0.3, -0.2]]) + np.outer([0.0, REST + stretch], AXIS)
    return H.point_world(model, positions, dt=h * substeps, substeps=substeps)


def _relative_coordinates(state) -> tuple[float, float]:
    """(stretch r = L - L0, closing speed u = dL/dt) of world 0's spring."""
    d = state.positions[0, 1] - state.positions[0, 0]
    length = np.linalg.norm(d)
    u = float(np.dot(state.velocities[0, 1] - state.velocities[0, 0], d / length))
    return length - REST, u


def _simulate_stretch(h: float, steps: int, **kw) -> np.ndarray:
    world = _spring_world(h, **kw)
    state = world.initial_state()
    out = np.empty((steps + 1, 2))
    out[0] = _relative_coordinates(state)
    for k in range(steps):
        world.step(state)
        out[k + 1] = _relative_coordinates(state)
    return out


def _period_from_zero_crossings(signal: np.ndarray, dt: float) -> float:
    """Mean period from the linearly interpolated upward zero crossings of `signal`."""
    s0, s1 = signal[:-1], signal[1:]
    up = np.nonzero((s0 < 0) & (s1 >= 0))[0]
    crossings = (up + s0[up] / (s0[up] - s1[up])) * dt
    assert len(crossings) >= 10, "too few oscillations to measure a period"
    return (crossings[-1] - crossings[0]) / (len(crossings) - 1)


def _discrete_period(h: float) -> float:
    """Symplectic Euler on x'' = -w^2 x is the linear map with trace 2 - (w h)^2 and
    determinant 1: it rotates by theta = arccos(1 - (w h)^2 / 2) per substep."""
    return 2 * np.pi * h / np.arccos(1 - (OMEGA * h) ** 2 / 2)


def test_two_point_spring_period_at_a_fine_step():
    h = 1e-3
    assert OMEGA * h < 0.02
    period = 2 * np.pi * np.sqrt(MU / K)
    steps = int(12 * period / h)
    measured = _period_from_zero_crossings(_simulate_stretch(h, steps)[:, 0], h)
    assert measured == pytest.approx(period, rel=0.01)
    assert measured == pytest.approx(_discrete_period(h), rel=1e-4)


def test_two_point_spring_period_resolves_the_integrators_frequency_error():
    # At w h = 0.8 symplectic Euler runs about 3 % fast; the measurement must see it.
    h = 0.8 / OMEGA
    period = 2 * np.pi * np.sqrt(MU / K)
    discrete = _discrete_period(h)
    assert discrete < 0.975 * period
    measured = _period_from_zero_crossings(_simulate_stretch(h, 800)[:, 0], h)
    assert measured == pytest.approx(discrete, rel=1e-3)


def test_two_point_spring_keeps_its_centre_of_mass():
    world = _spring_world(1e-3)
    state = world.initial_state()
    masses = world.model.point_masses
    com0 = masses @ state.positions[0] / masses.sum()
    H.run(world, state, 2000)
    np.testing.assert_allclose(masses @ state.positions[0] / masses.sum(), com0, atol=1e-12)
    np.testing.assert_allclose(H.momentum(world.model, state.velocities), 0.0, atol=1e-12)


def test_stable_below_w_h_2_with_the_predicted_amplitude_bound():
    # The map's invariant Q = u^2 - h w^2 r u + w^2 r^2 is positive definite iff w h < 2;
    # minimising over u gives |r| <= r0 / sqrt(1 - (w h)^2 / 4) when starting at rest.
    h = 1.9 / OMEGA
    stretch = 0.2
    r = _simulate_stretch(h, 3000, stretch=stretch)[:, 0]
    bound = stretch / np.sqrt(1 - (OMEGA * h) ** 2 / 4)
    assert np.abs(r).max() <= bound * (1 + 1e-9)
    assert np.abs(r).max() > 0.9 * bound


def test_unstable_above_w_h_2_at_the_predicted_growth_rate():
    # For w h > 2 the trace 2 - (w h)^2 is below -2: an eigenvalue lambda < -1 with
    # lambda + 1 / lambda = 2 - (w h)^2, so |r| grows by |lambda| per substep.
    h = 2.1 / OMEGA
    trace = 2 - (OMEGA * h) ** 2
    growth = (-trace + np.sqrt(trace**2 - 4)) / 2
    r = _simulate_stretch(h, 30, stretch=1e-12)[:, 0]
    assert np.abs(r[-1]) < 0.5 * REST  # still in the linear regime (length > 0)
    measured = np.exp(np.polyfit(np.arange(10, 31), np.log(np.abs(r[10:])), 1)[0])
    assert measured == pytest.approx(growth, rel=1e-4)
    assert np.all(np.sign(r[11:]) != np.sign(r[10:-1]))  # and it flips sign every substep


# --- energy -------------------------------------------------------------------------------


def _energy(r: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Mechanical energy of the spring's relative motion (the centre of mass is at rest)."""
    return 0.5 * MU * u**2 + 0.5 * K * r**2


def test_undamped_spring_energy_oscillates_within_the_symplectic_bound():
    # Undamped symplectic Euler conserves exactly the modified energy
    #   E~ = mu u^2 / 2 + k r^2 / 2 - h k r u / 2
    # (the quadratic form invariant under its map), so the true energy E = E~ + h k r u / 2
    # oscillates; |h k r u / 2| <= (w h / 2) E by AM-GM, i.e.
    #   E~ / (1 + w h / 2) <= E <= E~ / (1 - w h / 2).
    h = 0.1 / OMEGA
    r, u = _simulate_stretch(h, 3000).T
    energy = _energy(r, u)
    modified = energy - 0.5 * h * K * r * u
    np.testing.assert_allclose(modified, modified[0], rtol=1e-12)
    wh = OMEGA * h
    assert np.all(energy >= modified[0] / (1 + wh / 2) * (1 - 1e-12))
    assert np.all(energy <= modified[0] / (1 - wh / 2) * (1 + 1e-12))
    # The oscillation is real and of the predicted size, not numerical noise.
    assert np.abs(energy / modified[0] - 1).max() > 0.4 * wh


def _energy_change_form(h: float, gamma: float) -> tuple[float, float, float]:
    """E(n+1) - E(n) = A r^2 + B r u + C u^2 for symplectic Euler with the damping
    force evaluated at the old velocity (u' = u - h (w^2 r + gamma u), r' = r + h u')."""
    w2 = OMEGA**2
    a = h**2 * w2**2 * (h**2 * w2 - 1)
    b = 2 * h**3 * w2**2 * (gamma * h - 1)
    c = h * (gamma**2 * h**3 * w2 + gamma**2 * h - 2 * gamma * h**2 * w2 - 2 * gamma + h * w2)
    return a, b, c


def test_damped_spring_energy_never_increases():
    h, damping = 1e-3, 0.5
    gamma = damping / MU  # 1/s
    # The discrete energy change is a quadratic form in (r, u); it is negative
    # semi-definite (the energy can never increase) exactly when this holds:
    a, b, c = _energy_change_form(h, gamma)
    assert a <= 0 and c <= 0 and 4 * a * c >= b * b
    r, u = _simulate_stretch(h, 4000, damping=damping).T
    energy = _energy(r, u)
    assert np.all(np.diff(energy) <= 1e-13 * energy[0])
    # ... and it decays at the physical rate: E ~ exp(-gamma t) on average over a period.
    period = 2 * np.pi / OMEGA
    window = round(period / h)
    t_end = (len(energy) - 1) * h
    mean_late = energy[-window:].mean()
    expected = energy[0] * np.exp(-gamma * (t_end - period / 2))
    assert mean_late == pytest.approx(expected, rel=0.05)


def test_lightly_damped_discrete_energy_can_rise_so_the_condition_matters():
    # Below the condition above, symplectic Euler's energy does rise at some substeps
    # (near the turning points) although it decays on average: the monotonicity of the
    # previous test is a property of its parameters, which this test shows is not vacuous.
    h, damping = 0.05 / OMEGA, 0.01
    a, b, c = _energy_change_form(h, damping / MU)
    assert 4 * a * c < b * b
    r, u = _simulate_stretch(h, 2000, damping=damping).T
    energy = _energy(r, u)
    assert np.any(np.diff(energy) > 1e-9 * energy[0])
    window = round(2 * np.pi / (OMEGA * h))
    assert energy[-window:].mean() < 0.95 * energy[:window].mean()


def test_damped_spring_follows_the_exact_discrete_recurrence():
    # With the damping force taken at the old velocity one substep is the linear map
    # M = [[1 - h^2 w^2, h (1 - g h)], [-h w^2, 1 - g h]] on (r, u); by Cayley-Hamilton
    # r(n+2) = tr(M) r(n+1) - det(M) r(n) with tr = 2 - g h - h^2 w^2, det = 1 - g h.
    h, damping = 2e-3, 2.0
    gamma = damping / MU
    r = _simulate_stretch(h, 1500, damping=damping)[:, 0]
    trace, det = 2 - gamma * h - (OMEGA * h) ** 2, 1 - gamma * h
    residual = r[2:] - trace * r[1:-1] + det * r[:-2]
    assert np.abs(residual).max() <= 1e-12 * np.abs(r).max()
    # ... and it is damped at the physical rate: the envelope falls as exp(-g t / 2).
    period = 2 * np.pi / OMEGA
    window = round(period / h)
    t_end = (len(r) - 1) * h
    peak = np.abs(r[-window:]).max()
    assert 0.95 * np.exp(-gamma * t_end / 2) < peak / r[0]
    assert peak / r[0] < 1.05 * np.exp(-gamma * (t_end - period) / 2)


# --- angular momentum of a spinning soft body ----------------------------------------------


def test_springs_conserve_angular_momentum_of_a_spinning_blob():
    # Spring forces are central and pairwise, so one kick changes sum m x x v by
    # h sum x x f = 0 and one drift leaves it unchanged: exactly conserved.
    spec = H.scene([H.blob("spinner", (0.0, 0.0), radius=0.5, points=12, stiffness=800.0)])
    world = H.build(spec)
    state = world.initial_state()
    x = state.positions[0]
    spin = 6.0  # rad/s, plus a wobble so that the springs are working
    state.velocities[0] = spin * np.stack([-x[:, 1], x[:, 0]], axis=1)
    state.velocities[0, ::3] *= 1.3
    masses = world.model.point_masses

    def angular_momentum():
        p, v = state.positions[0], state.velocities[0]
        return float(masses @ (p[:, 0] * v[:, 1] - p[:, 1] * v[:, 0]))

    before = angular_momentum()
    shape_before = H.spring_energy(world.model, state.positions)[0]
    H.run(world, state, 120)
    assert H.spring_energy(world.model, state.positions)[0] != shape_before
    assert angular_momentum() == pytest.approx(before, rel=1e-12)
