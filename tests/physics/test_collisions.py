"""Whole scenes with contacts: conservation laws, Coulomb friction, settling, pins."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from squishy_env.physics import load_scene
from squishy_env.physics.contacts import C_DEPTH, C_EDGE_A, escape_edge
from squishy_env.physics.scene import Scene
from tests.physics import helpers as H

# --- two bodies colliding in free space ---------------------------------------------------


def _pair(effects, restitution=0.3, friction=0.5, substeps=8, stiffness=2000.0, damping=2.0):
    """A light box flying into a heavier, offset, slightly rising box: an off-centre
    collision that also spins them. No gravity, no statics."""
    material = {
        "stiffness": stiffness,
        "damping": damping,
        "restitution": restitution,
        "friction": friction,
    }
    bodies = [
        H.rectangle("a", (-0.5, 0.0), (0.4, 0.4), mass=1.0, velocity=[2.0, 0.0], **material),
        H.rectangle("b", (0.5, 0.15), (0.5, 0.3), mass=3.0, velocity=[-1.0, 0.1], **material),
    ]
    spec = H.scene(
        bodies, effects=effects, restitution_threshold=0.0, dt=1 / 240, substeps=substeps
    )
    return H.build(spec)


def _soft_pair(effects):
    bodies = [
        H.blob("blob", (-0.8, 0.1), radius=0.4, points=16, mass=1.5, velocity=[3.0, 0.0]),
        H.balloon("balloon", (0.6, -0.1), radius=0.45, points=20, mass=0.5, velocity=[-2.0, 0.5]),
        H.polygon("wedge", [(2, -1), (3, -1), (2.2, 0.8)], mass=2.0, velocity=[-4.0, 0.3]),
    ]
    return H.build(H.scene(bodies, effects=effects, dt=1 / 240, substeps=4))


@pytest.mark.parametrize(
    "make",
    [
        lambda: _pair(["springs", "body_contacts"]),
        lambda: _pair(["springs", "body_contacts", "friction"], friction=0.8),
        lambda: _pair(["springs", "body_contacts", "friction"], restitution=1.0, damping=0.0),
        lambda: _soft_pair(["springs", "pressure", "body_contacts", "friction"]),
    ],
    ids=["frictionless", "friction", "elastic-friction", "blob-balloon-wedge"],
)
def test_collisions_conserve_linear_momentum(make):
    world = make()
    state = world.initial_state()
    model = world.model
    p0 = H.momentum(model, state.velocities)[0]
    scale = H.momentum_scale(model, state.velocities)[0]
    v_start = {name: H.body_velocity(world, state, name)[0] for name in world.layout.body_names}
    for _ in range(240):
        world.step(state)
        drift = np.abs(H.momentum(model, state.velocities)[0] - p0).max()
        assert drift <= 1e-12 * scale
    for name, v in v_start.items():  # every body took part in the collision
        assert np.linalg.norm(H.body_velocity(world, state, name)[0] - v) > 0.1


def _elastic_energy_ratio(restitution: float, substeps: int) -> float:
    """Mean total energy (kinetic + elastic) over the second after the collision, divided
    by the energy before it, for two undamped frictionless boxes."""
    world = _pair(
        ["springs", "body_contacts"], restitution=restitution, friction=0.0, damping=0.0,
        substeps=substeps,
    )  # fmt: skip
    state = world.initial_state()
    model = world.model

    def energy():
        return (
            H.kinetic_energy(model, state.velocities) + H.spring_energy(model, state.positions)
        )[0]

    before = energy()
    H.run(world, state, 240)
    after = []
    for _ in range(240):
        world.step(state)
        after.append(energy())
    gap = H.centroid(world, state, "b")[0] - H.centroid(world, state, "a")[0]
    assert gap[0] > 1.0  # they have separated
    return float(np.mean(after)) / before


def test_elastic_collision_keeps_energy_within_the_integrators_error():
    # With e = 1 each contact impulse conserves kinetic energy exactly (see
    # test_contacts); what is left is the O(h) error of the integrator and of the
    # positional correction, which must shrink as the substep does. Soft bodies keep part
    # of the energy as vibration, hence the comparison of total (kinetic + elastic) energy
    # averaged over many vibration periods.
    coarse, fine = (abs(1 - _elastic_energy_ratio(1.0, n)) for n in (4, 64))
    assert fine < 0.01
    assert fine < coarse / 4


def test_collision_energy_loss_grows_as_restitution_falls():
    # Soft bodies bounce off each other even at e = 0 (their springs are elastic), so
    # this asserts the ordering and a clear gap rather than a particular loss.
    ratios = [_elastic_energy_ratio(e, 16) for e in (1.0, 0.5, 0.0)]
    assert ratios[0] > ratios[1] > ratios[2]
    assert ratios[0] - ratios[2] > 0.2


# --- the escape edge of a point with no crossing to go by -----------------------------------

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
"""A unit square, counter-clockwise: edge 0 bottom, 1 right, 2 top, 3 left."""


@pytest.mark.parametrize(
    ("point", "toward", "edge", "depth"),
    [
        # A corner of a box to the left that slid in along the floor: nearest to the
        # bottom edge (1e-9 m), whose normal is square to the way out; it leaves left.
        ((0.05, 1e-9), (-1.0, 1e-7), 3, 0.05),
        ((0.05, 1e-9), (-1.0, -1e-7), 3, 0.05),
        # Its own body 25 degrees below straight left: the left edge (25 degrees off)
        # qualifies, the nearer bottom edge (65 degrees off) does not.
        ((0.3, 0.2), (-np.cos(0.44), -np.sin(0.44)), 3, 0.3),
        # Straight below: the bottom edge, the nearest within 60 degrees.
        ((0.3, 0.2), (0.0, -1.0), 0, 0.2),
    ],
)
def test_a_point_leaves_by_the_nearest_edge_facing_its_own_body(point, toward, edge, depth):
    found, _, distance, nx, ny = escape_edge(*point, SQUARE, 4, *toward)
    assert found == edge
    assert distance == pytest.approx(depth)
    assert nx * toward[0] + ny * toward[1] > 0.5 * np.hypot(*toward)


def test_with_no_edge_within_60_degrees_a_point_leaves_by_the_nearest_facing_one():
    """A thin triangle whose two long edges face 66 and 61 degrees off +x and whose
    short edge faces -x: toward +x none is within 60 degrees, and of the two long edges
    the nearer (edge 1, 0.39 m) is taken, not the nearest of all (the short edge, 0.1 m,
    facing away)."""
    triangle = np.array([[0.0, 0.0], [1.0, 0.45], [0.0, 1.0]])
    found, _, distance, _, _ = escape_edge(0.1, 0.5, triangle, 3, 1.0, 0.0)
    assert found == 1
    assert distance == pytest.approx(0.445 / np.hypot(1.0, 0.55))


# --- Coulomb friction ------------------------------------------------------------------------

G = 9.81


def _box_on_floor(mu: float, v0: float = 0.0, substeps: int = 8, control: bool = False):
    """A stiff 0.4 m x 0.2 m box, 1 kg, resting on a long floor (friction mu for both)."""
    box = H.rectangle(
        "box", (0.0, 0.1 + 1e-6), (0.4, 0.2), mass=1.0, velocity=[v0, 0.0],
        stiffness=5000.0, damping=5.0, restitution=0.0, friction=mu,
    )  # fmt: skip
    effects = ["gravity", "springs", "static_contacts", "friction"]
    if control:
        effects.insert(2, "control")
    spec = H.scene(
        [box],
        statics=[H.floor(0.0, friction=mu, restitution=0.0)],
        gravity=[0.0, -G],
        effects=effects,
        substeps=substeps,
    )
    return H.build(spec)


@pytest.mark.parametrize(("mu", "v0"), [(0.2, 1.5), (0.4, 2.0), (0.8, 3.0)])
def test_sliding_box_stops_at_the_coulomb_distance(mu, v0):
    world = _box_on_floor(mu, v0)
    state = world.initial_state()
    x0 = H.centroid(world, state, "box")[0]
    stop_time = v0 / (mu * G)
    speeds = []
    for _ in range(int(1.5 * stop_time / world.dt) + 30):
        world.step(state)
        speeds.append(H.body_velocity(world, state, "box")[0, 0])
    speeds = np.array(speeds)
    travelled = H.centroid(world, state, "box")[0, 0] - x0[0]
    # Continuous: v0^2 / (2 mu g). The friction force acts within each substep (a held
    # contact), so this is symplectic Euler's discrete stop under a constant
    # deceleration: the speed falls before the box moves in each substep, which takes
    # v0 h / 2 off (a relative error of mu g h / v0, here < 0.5 %).
    assert travelled == pytest.approx(v0**2 / (2 * mu * G), rel=0.02)
    h = world.substep
    assert travelled == pytest.approx(v0**2 / (2 * mu * G) - v0 * h / 2, rel=2e-4)
    # The deceleration is mu g while it slides, and it stays stopped afterwards (but for
    # the box's own vibration, set off by stopping).
    times = world.dt * np.arange(1, len(speeds) + 1)
    sliding = (speeds > 0.2 * v0) & (speeds < 0.8 * v0)
    slope = np.polyfit(times[sliding], speeds[sliding], 1)[0]
    assert slope == pytest.approx(-mu * G, rel=0.01)
    assert np.abs(speeds[-30:]).max() < 1e-3 * v0
    assert np.abs(state.positions[0, :, 1].min()) < 1e-3


def test_frictionless_box_keeps_its_horizontal_speed():
    world = _box_on_floor(0.0, v0=2.0)
    state = world.initial_state()
    for _ in range(120):
        world.step(state)
        assert world.contacts.counts[0] > 0  # it is resting on the floor all along
        assert H.body_velocity(world, state, "box")[0, 0] == pytest.approx(2.0, rel=1e-12)


@pytest.mark.parametrize("push", [1.5, 3.0])
def test_push_above_the_friction_limit_accelerates_at_f_over_m_minus_mu_g(push):
    mu = 0.4
    world = _box_on_floor(mu, control=True)
    state = world.initial_state()
    H.run(world, state, 30)  # settle onto the floor
    force = push * mu * 1.0 * G
    control = np.zeros_like(state.positions)
    control[0, :, 0] = force / 4
    speeds = []
    for _ in range(60):
        world.step(state, control)
        speeds.append(H.body_velocity(world, state, "box")[0, 0])
    times = world.dt * np.arange(1, 61)
    slope = np.polyfit(times[10:], np.array(speeds)[10:], 1)[0]
    assert slope == pytest.approx(force / 1.0 - mu * G, rel=0.01)


def test_a_push_below_the_friction_limit_does_not_creep():
    # Static friction: below mu m g the box does not slide at all, at any substep (the
    # held contacts' friction force stops the slip within each substep; before, the
    # positions moved before a friction impulse cancelled the substep's tangential
    # velocity, and the box crept at a speed proportional to h).
    mu = 0.4
    for substeps in (8, 32):
        world = _box_on_floor(mu, substeps=substeps, control=True)
        state = world.initial_state()
        H.run(world, state, 30)
        control = np.zeros_like(state.positions)
        control[0, :, 0] = 0.5 * mu * 1.0 * G / 4
        x0 = H.centroid(world, state, "box")[0, 0]
        H.run(world, state, 60, control)
        assert abs(H.centroid(world, state, "box")[0, 0] - x0) < 1e-4  # m over 1 s


# --- the default scene: a blob dropped on the floor ---------------------------------------


def test_default_blob_settles_on_the_floor():
    world = load_scene("default").build(1)
    state = world.initial_state()
    model = world.model
    rim = H.outline_of(world, "squishy")
    diameter = np.ptp(state.positions[0, rim, 0])
    drop = state.positions[0, :, 1].min()  # m: height of the lowest point above the floor
    drop_energy = model.point_masses.sum() * -model.gravity[1] * drop
    rest_area = H.shoelace(state.positions[0, rim])
    seconds, settled_from = 10.0, 8.0
    for k in range(1, round(seconds / world.dt) + 1):
        world.step(state)
        x = state.positions[0]
        assert np.isfinite(x).all() and np.isfinite(state.velocities).all()
        assert x[:, 1].min() > -0.01 * diameter  # never more than 1 % into the floor
        assert (x[:, 0] > 0).all() and (x[:, 0] < 10).all() and (x[:, 1] < 7.5).all()
        count = world.contacts.counts[0]
        # The depth at which the last substep found its contacts, before correcting them.
        depth = world.contacts.floats[0, :count, C_DEPTH].max() if count else 0.0
        assert depth < 0.05 * diameter
        if k * world.dt >= settled_from:
            assert depth < 0.01 * diameter
            # at rest: negligible kinetic energy and centre-of-mass speed, right side up
            assert H.kinetic_energy(model, state.velocities)[0] < 1e-4 * drop_energy
            impact_speed = np.sqrt(2 * -model.gravity[1] * drop)
            com_speed = np.linalg.norm(H.body_velocity(world, state, "squishy")[0])
            assert com_speed < 0.01 * impact_speed
            assert 0.8 * rest_area < H.shoelace(x[rim]) < 1.05 * rest_area
            assert x[rim, 1].min() < 1e-3  # touching the floor, not hovering


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "velocity_verlet", "rk4"])
def test_default_blob_at_rest_reports_no_spurious_point_velocities(integrator):
    spec = copy.deepcopy(load_scene("default").spec)
    spec["integrator"] = integrator
    world = Scene(spec).build(1)
    state = world.initial_state()
    H.run(world, state, round(8.0 / world.dt))
    for _ in range(round(2.0 / world.dt)):
        before = state.positions.copy()
        world.step(state)
        com_speed = np.linalg.norm(H.body_velocity(world, state, "squishy")[0])
        point_speed = np.linalg.norm(state.velocities[0], axis=1).max()
        moved = np.linalg.norm(state.positions[0] - before[0], axis=1).max() / world.dt
        # A point at rest on the floor moves with the body; its velocity should too.
        assert point_speed < 2 * max(com_speed, moved) + 1e-3


# --- pinned points ------------------------------------------------------------------------------


def test_pinned_points_never_move():
    spec = H.scene(
        [
            H.rectangle("pendulum", (3.0, 4.0), (1.2, 0.3), angle=0.3, pinned=[0, 3]),
            H.blob("hub_pinned", (6.0, 3.0), radius=0.4, points=12, pinned=[12]),
            H.rectangle("dropped", (3.3, 5.5), (0.3, 0.3), velocity=[0.0, -2.0]),
        ],
        gravity=[0.0, -9.81],
        arena={"width": 10.0, "height": 7.5},
        effects=["gravity", "springs", "control", "body_contacts", "static_contacts", "friction"],
    )
    world = H.build(spec, num_worlds=2)
    state = world.initial_state()
    pend, blob = H.points_of(world, "pendulum"), H.points_of(world, "hub_pinned")
    pinned = np.array([pend.start, pend.start + 3, blob.start + 12])
    assert np.all(world.model.point_inverse_masses[pinned] == 0.0)
    assert np.count_nonzero(world.model.point_inverse_masses == 0.0) == 3
    anchor = state.positions[:, pinned].copy()
    start = state.positions.copy()
    rng = np.random.default_rng(20)
    pinned_contacts = 0  # contacts on an edge that has a pinned end (the box lands on it)
    for _ in range(180):
        control = rng.normal(0.0, 2.0, state.positions.shape)
        world.step(state, control)
        np.testing.assert_array_equal(state.positions[:, pinned], anchor)
        np.testing.assert_array_equal(state.velocities[:, pinned], 0.0)
        records = world.contacts.ints[0, : world.contacts.counts[0]]
        pinned_contacts += np.isin(records[:, C_EDGE_A:], pinned).any(axis=1).sum()
    assert pinned_contacts > 0
    free = np.setdiff1d(np.arange(world.model.num_points), pinned)
    assert np.linalg.norm(state.positions[:, free] - start[:, free], axis=2).max() > 0.1
