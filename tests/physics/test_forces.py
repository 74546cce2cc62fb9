"""Force stages against Newton's third law, the gradients of their potentials and the
closed-form pressure of a regular polygon."""

from __future__ import annotations

import numpy as np
import pytest

from squishy_env.physics import forces
from squishy_env.physics.builders import signed_area
from tests.physics import helpers as H

NUM_WORLDS = 6


def _model(kind: str):
    bodies = {
        "blob": [H.blob("b", (0.0, 0.0), radius=0.5, points=24, stiffness=600.0, damping=1.5)],
        "rectangle": [H.rectangle("r", (0.3, -0.2), (0.8, 0.3), stiffness=900.0, damping=3.0)],
        "polygon": [H.polygon("p", [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], damping=2.0)],
        "mixed": [
            H.blob("b", (0.0, 0.0), points=10, mass=2.0),
            H.rectangle("r", (3.0, 0.0), mass=0.5, damping=7.0),
            H.balloon("g", (6.0, 0.0), points=12, pressure=80.0),
        ],
    }[kind]
    world = H.build(H.scene(bodies))
    return world.model, world.layout.initial_positions


def _random_states(positions: np.ndarray, seed: int):
    """NUM_WORLDS perturbed copies of `positions` and random velocities."""
    rng = np.random.default_rng(seed)
    scale = np.ptp(positions, axis=0).max()
    for _ in range(NUM_WORLDS):
        x = positions + rng.normal(0.0, 0.08 * scale, positions.shape)
        v = rng.normal(0.0, 2.0, positions.shape)
        yield np.ascontiguousarray(x), np.ascontiguousarray(v)


def _spring_forces(model, x, v):
    f = np.zeros_like(x)
    forces.add_spring_forces(x, v, f, model)
    return f


def _pressure_forces(model, x):
    f = np.zeros_like(x)
    forces.add_pressure_forces(x, f, model)
    return f


def _torque(x, f) -> float:
    return float(np.sum(x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0]))


@pytest.mark.parametrize("kind", ["blob", "rectangle", "polygon", "mixed"])
def test_spring_forces_sum_to_zero_and_exert_no_torque(kind):
    model, positions = _model(kind)
    for x, v in _random_states(positions, seed=3):
        f = _spring_forces(model, x, v)
        scale = np.abs(f).sum()
        assert scale > 1.0  # the perturbation really loads the springs
        assert np.abs(f.sum(axis=0)).max() <= 1e-12 * scale
        lever = np.linalg.norm(x, axis=1).max()
        assert abs(_torque(x, f)) <= 1e-12 * scale * lever


@pytest.mark.parametrize("kind", ["blob", "rectangle", "polygon"])
def test_elastic_spring_forces_are_minus_the_gradient_of_the_spring_energy(kind):
    model, positions = _model(kind)
    eps = 1e-6
    for x, _ in _random_states(positions, seed=4):
        f = _spring_forces(model, x, np.zeros_like(x))
        numeric = np.zeros_like(x)
        for p in range(x.shape[0]):
            for axis in range(2):
                plus, minus = x.copy(), x.copy()
                plus[p, axis] += eps
                minus[p, axis] -= eps
                energy = H.spring_energy(model, np.stack([plus, minus]))
                numeric[p, axis] = -(energy[0] - energy[1]) / (2 * eps)
        np.testing.assert_allclose(f, numeric, rtol=0, atol=1e-6 * np.abs(f).max())


@pytest.mark.parametrize("kind", ["blob", "rectangle"])
def test_spring_damping_dissipates_exactly_c_times_closing_speed_squared(kind):
    # At the rest shape only damping acts; its power sum f . v is -sum c (dL/dt)^2.
    model, positions = _model(kind)
    rng = np.random.default_rng(5)
    a, b = model.spring_points[:, 0], model.spring_points[:, 1]
    axis = positions[b] - positions[a]
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    for _ in range(NUM_WORLDS):
        v = rng.normal(0.0, 1.0, positions.shape)
        f = _spring_forces(model, positions.copy(), v)
        closing = np.einsum("si,si->s", v[b] - v[a], axis)
        power = float(np.sum(f * v))
        expected = -float(np.sum(model.spring_damping * closing**2))
        assert expected < 0
        assert power == pytest.approx(expected, rel=1e-10)


# --- pressure ----------------------------------------------------------------------------


def _balloon_model(points=16, pressure=80.0, radius=0.5, min_area_fraction=0.05):
    spec = H.scene(
        [
            H.balloon(
                "g",
                (1.0, 2.0),
                radius=radius,
                points=points,
                pressure=pressure,
                min_area_fraction=min_area_fraction,
            )
        ]
    )
    world = H.build(spec)
    return world.model, world.layout.initial_positions


@pytest.mark.parametrize("kind", ["balloon", "mixed"])
def test_pressure_forces_sum_to_zero_and_exert_no_torque(kind):
    # Uniform pressure on a closed outline: sum over edges of the edge normals is zero,
    # and so is the moment (each edge's share acts at its midpoint).
    model, positions = _balloon_model() if kind == "balloon" else _model("mixed")
    for x, _ in _random_states(positions, seed=6):
        f = _pressure_forces(model, x)
        scale = np.abs(f).sum()
        assert scale > 1.0
        assert np.abs(f.sum(axis=0)).max() <= 1e-12 * scale
        lever = np.linalg.norm(x, axis=1).max()
        assert abs(_torque(x, f)) <= 1e-12 * scale * lever


@pytest.mark.parametrize("points", [3, 8, 16])
def test_pressure_on_a_regular_polygon_is_radial_with_the_closed_form_magnitude(points):
    # At rest the gas is at the scene's pressure P; each rim point feels P dA/dr per point,
    # i.e. P r sin(2 pi / n) along its radius.
    pressure, radius = 80.0, 0.5
    model, x = _balloon_model(points=points, pressure=pressure, radius=radius)
    f = _pressure_forces(model, x)
    outward = x - x.mean(axis=0)
    outward /= np.linalg.norm(outward, axis=1)[:, None]
    expected = pressure * radius * np.sin(2 * np.pi / points)
    np.testing.assert_allclose(f, expected * outward, rtol=1e-12, atol=1e-12 * expected)


def _area_gradient(loop: np.ndarray, eps: float = 1e-2) -> np.ndarray:
    """Central differences of the shoelace area: the area is affine in each single
    coordinate, so they are exact for any eps (a large one keeps round-off small)."""
    grad = np.zeros_like(loop)
    for p in range(loop.shape[0]):
        for axis in range(2):
            plus, minus = loop.copy(), loop.copy()
            plus[p, axis] += eps
            minus[p, axis] -= eps
            grad[p, axis] = (signed_area(plus) - signed_area(minus)) / (2 * eps)
    return grad


def test_pressure_force_is_the_gas_law_times_the_area_gradient():
    # An ideal gas nRT / A does work P dA: the force on each point is (nRT / A) dA/dx.
    model, positions = _balloon_model()
    gas = model.body_gas_constants[0]
    for x, _ in _random_states(positions, seed=7):
        f = _pressure_forces(model, x)
        area = signed_area(x)
        assert area > model.body_min_areas[0]
        np.testing.assert_allclose(f, gas / area * _area_gradient(x), rtol=1e-9, atol=1e-9)


def test_crushed_balloon_pressure_is_floored_at_the_minimum_area():
    model, positions = _balloon_model(min_area_fraction=0.2)
    centre = positions.mean(axis=0)
    crushed = centre + (positions - centre) * np.array([1.0, 0.05])  # 5 % of the area
    assert signed_area(crushed) < model.body_min_areas[0]
    f = _pressure_forces(model, crushed)
    bounded = model.body_gas_constants[0] / model.body_min_areas[0]
    np.testing.assert_allclose(f, bounded * _area_gradient(crushed), rtol=1e-9, atol=1e-9)


def test_accumulated_forces_total_the_weight_minus_drag():
    # Internal forces cancel, so the sum of every stage is M g - drag sum v (+ control).
    spec = H.scene(
        [
            H.blob("b", (0.0, 0.0), points=10, mass=2.0),
            H.balloon("g", (3.0, 0.0), points=12, pressure=80.0),
        ],
        gravity=[0.5, -9.81],
        drag=0.3,
        effects=["gravity", "springs", "pressure", "drag", "control"],
    )
    world = H.build(spec)
    model = world.model
    rng = np.random.default_rng(8)
    for x, v in _random_states(world.layout.initial_positions, seed=9):
        control = rng.normal(0.0, 1.0, x.shape)
        f = np.zeros_like(x)
        forces.accumulate_forces(world.programs.forces, x, v, control, f, model)
        expected = model.point_masses.sum() * model.gravity - model.drag * v.sum(axis=0)
        expected += control.sum(axis=0)
        np.testing.assert_allclose(f.sum(axis=0), expected, rtol=0, atol=1e-10 * np.abs(f).sum())
