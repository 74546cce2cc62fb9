"""Regression tests for the defects measured in the article's demo (shared/seeds/NOTES.md)
that this simulator must not repeat. Momentum conservation, t-aware effective mass
and Coulomb friction are covered in test_contacts.py and test_collisions.py."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from squishy_env.physics import load_scene
from squishy_env.physics.contacts import point_in_polygon
from tests.physics import helpers as H

G = 9.81
BUNDLED = sorted(
    p.name.removesuffix(".yaml")
    for p in resources.files("squishy_env.scenes").iterdir()
    if p.name.endswith(".yaml")
)


def _points_inside(world, state, points, loop_points) -> int:
    """How many of `points` lie inside the loop through `loop_points` (world 0)."""
    x = state.positions[0]
    loop = np.ascontiguousarray(x[loop_points])
    return sum(point_in_polygon(x[p, 0], x[p, 1], loop, len(loop)) for p in points)


def _points_inside_statics(world, state) -> int:
    m = world.model
    x = state.positions[0]
    count = 0
    for start, stop in m.static_ranges:
        loop = m.static_vertices[start:stop]
        count += sum(point_in_polygon(x[p, 0], x[p, 1], loop, len(loop)) for p in m.outline_points)
    return count


@pytest.mark.parametrize("name", BUNDLED)
def test_no_point_ends_a_step_inside_a_wall(name):
    # The demo clamped to the walls before resolving body collisions, so body contacts
    # could leave points outside the world at the end of a frame. Here static contacts
    # run after body contacts, in every substep.
    world = load_scene(name).build(1)
    if "body_contacts" in world.stages:
        assert world.stages.index("body_contacts") < world.stages.index("static_contacts")
    state = world.initial_state()
    for _ in range(240):
        world.step(state)
        assert _points_inside_statics(world, state) == 0
        assert np.isfinite(state.positions).all()


def test_walls_have_coulomb_friction():
    # The demo had no wall friction. A box pushed against the right wall with force F
    # slides down at g - mu F / m.
    mu, mass = 0.4, 1.0
    push = mass * G / (2 * mu)  # friction then carries half the weight
    box = H.rectangle(
        "box", (10 - 0.2 - 1e-6, 4.0), (0.4, 0.4), mass=mass,
        stiffness=5000.0, damping=5.0, restitution=0.0, friction=mu,
    )  # fmt: skip
    spec = H.scene(
        [box],
        gravity=[0.0, -G],
        arena={"width": 10.0, "height": 7.5, "friction": mu, "restitution": 0.0},
        effects=["gravity", "springs", "control", "static_contacts", "friction"],
    )
    world = H.build(spec)
    state = world.initial_state()
    control = np.zeros_like(state.positions)
    control[0, :, 0] = push / 4
    speeds = []
    for _ in range(60):
        world.step(state, control)
        speeds.append(H.body_velocity(world, state, "box")[0, 1])
    times = world.dt * np.arange(1, 61)
    slope = np.polyfit(times[10:], np.array(speeds)[10:], 1)[0]
    assert slope == pytest.approx(-(G - mu * push / mass), rel=0.01)


@pytest.mark.parametrize("speed", [4.0, 8.0, 12.0])
def test_a_small_box_dropped_on_a_big_box_does_not_nest_inside_it(speed):
    # The demo picked the closest edge by distance alone and pushed points that had
    # passed a body's midline out of its far side: a 0.4 m box dropped on a 0.6 m box
    # nested inside it for good from about 4 m/s (dt = 1/30 s) or 8-10 m/s (1/60 s).
    material = {"stiffness": 500.0, "damping": 5.0}
    spec = H.scene(
        [
            H.rectangle("big", (5.0, 0.3 + 1e-6), (0.6, 0.6), **material),
            H.rectangle("small", (5.0, 1.0), (0.4, 0.4), velocity=[0.0, -speed], **material),
        ],
        gravity=[0.0, -G],
        arena={"width": 10.0, "height": 7.5},
    )
    world = H.build(spec)
    state = world.initial_state()
    small, big = H.outline_of(world, "small"), H.outline_of(world, "big")
    for _ in range(180):
        world.step(state)
        assert _points_inside(world, state, small, big) == 0
        assert _points_inside(world, state, big, small) == 0
    x = state.positions[0]
    assert H.shoelace(x[small]) > 0 and H.shoelace(x[big]) > 0
    top_of_big = x[big, 1].max()
    assert x[small, 1].min() > top_of_big - 0.05  # it ended on top, not inside


@pytest.mark.parametrize("speed", [12.0, 20.0])
def test_a_fast_box_neither_tunnels_through_a_wall_nor_turns_inside_out(speed):
    # The demo had no continuous detection (a frame moved 0.2-0.4 m at 12 m/s) and no
    # self-collision, so a box could pass through a wall or stay inverted. Substeps keep
    # the motion per substep small (here 12-20 m/s x 1/480 s = 2.5-4 cm).
    spec = H.scene(
        [H.rectangle("box", (5.0, 3.0), (0.4, 0.4), velocity=[speed, 0.0], damping=5.0)],
        arena={"width": 10.0, "height": 7.5},
    )
    world = H.build(spec)
    state = world.initial_state()
    outline = H.outline_of(world, "box")
    rest_area = H.shoelace(state.positions[0, outline])
    for _ in range(120):
        world.step(state)
        x = state.positions[0]
        assert (x[:, 0] > 0).all() and (x[:, 0] < 10).all()
        assert H.shoelace(x[outline]) > 0
    assert H.body_velocity(world, state, "box")[0, 0] < 0  # it bounced back
    assert H.shoelace(state.positions[0, outline]) == pytest.approx(rest_area, rel=0.02)
