"""Health figures are reported, not printed: `World.health(state)` gives (worlds,)
arrays, `World.penetration` the figure after each step, and SquishyDrop puts it in
`info["max_penetration"]`; nothing of it ever prints."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import squishy_env  # noqa: F401
from tests.stability.scenario import Run, blob, box, scene, slab


def test_health_reports_penetration_inversion_and_non_finite_state_per_world():
    run = Run(scene([blob("a", (3.0, 2.0)), blob("b", (6.0, 2.0))]), num_worlds=4)
    state = run.state
    state.positions[1, 5, 1] = -0.2  # world 1: a point 0.2 m into the floor
    a = slice(0, 25)
    state.positions[2, a, 0] = 6.0 - (state.positions[2, a, 0] - 6.0)  # world 2: mirrored
    state.velocities[3, 7, 0] = np.nan  # world 3: not finite
    health = run.world.health(state)
    assert set(health) == {"finite", "max_penetration", "inverted_bodies", "unstable"}
    assert all(v.shape == (4,) for v in health.values())
    assert health["finite"].tolist() == [True, True, True, False]
    assert health["max_penetration"][0] == 0.0
    assert health["max_penetration"][1] == pytest.approx(0.2)
    assert health["inverted_bodies"].tolist() == [0, 0, 1, 0]
    assert health["unstable"].tolist() == [False, False, True, True]
    assert np.isfinite(health["max_penetration"]).all()


def test_a_static_corner_inside_a_body_counts_as_penetration():
    spec = scene([blob("a", (5.0, 4.0))], statics=[{"name": "peg", "box": {
        "center": [5.0, 1.55], "size": [0.2, 0.2]}}])  # fmt: skip
    run = Run(spec)
    run.state.positions[..., 1] -= 2.0  # onto the peg: a scene may not start it there
    # The peg's top corners (y = 1.65) are 0.15 m inside the blob's bottom (y = 1.5).
    assert run.world.health(run.state)["max_penetration"][0] > 0.1


@pytest.mark.parametrize("crossed", ["static", "body"])
def test_an_edge_through_an_edge_with_no_vertex_inside_counts_as_penetration(crossed):
    # A plus sign: a 0.1 x 1 m upright box across a 1 x 0.1 m bar (a static slab or a
    # body). No vertex of either is inside the other; the upright's side edges run
    # through the bar, their midpoints 0.05 m inside it (and the bar's long edges' 0.05
    # m inside the upright).
    upright = box("upright", (5.0, 5.0), (0.1, 1.0))
    bar = {"center": (5.0, 3.0), "size": (1.0, 0.1)}
    if crossed == "static":
        spec = scene([upright], statics=[slab("bar", bar["center"], bar["size"])])
    else:
        spec = scene([upright, box("bar", bar["center"], bar["size"])])
    run = Run(spec)
    run.state.positions[:, :4, 1] -= 2.0  # the upright onto the bar (not a legal start)
    assert run.world.health(run.state)["max_penetration"][0] == pytest.approx(0.05)


def test_the_step_records_the_penetration_it_leaves(capfd):
    run = Run(scene([blob("a", (5.0, 0.5 + 1e-3), velocity=[0.0, -5.0])]), num_worlds=2)
    assert (run.world.penetration == 0.0).all()
    for _ in range(60):
        run.step()
        np.testing.assert_array_equal(
            run.world.penetration, run.world.health(run.state)["max_penetration"]
        )
    assert capfd.readouterr() == ("", "")


@pytest.mark.parametrize("action_mode", ["centroid", "points"])
def test_squishydrop_reports_max_penetration_in_info(action_mode, capfd):
    env = gym.make("SquishyDrop-v0", action_mode=action_mode)
    env.reset(seed=3)
    try:
        for _ in range(300):
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            assert type(info["max_penetration"]) is float
            assert math.isfinite(info["max_penetration"])
            assert 0.0 <= info["max_penetration"] < 0.01  # under 1% of the 1 m squishy
            if terminated or truncated:
                env.reset()
    finally:
        env.close()
    assert capfd.readouterr() == ("", "")
