"""13. Property-based: random valid scene parameters and random actions at full force
stay finite over a few thousand steps.

Hypothesis draws the squishy's build (ring blob, balloon or box) and material, the
step, the substeps and the integrator; every step each point gets a full-strength push
(1.5 times the body's weight spread over its points, as SquishyDrop's full action) in
a random direction. The run must stay finite, report finite health, and its energy
must never grow beyond what the pushes put in.

Bodies have some damping (at least 0.1 N s/m). Where symplectic Euler integrates an
undamped body's forces (semi-implicit Euler, the article's method; shape matching and
pressure under implicit Euler, which treats them explicitly) the run fails: that
method's energy error on an undamped mode is bounded for a given modal energy (about
omega h / 2 of it), but the pushes raise that energy without limit when nothing
dissipates it, and the error grows with it. An undamped blob in free space, no contacts
at all, exceeds the energy bound within 2,000 steps. An undamped, perfectly elastic,
frictionless one in the arena used to turn non-finite; since every integrator cuts a
substep into pieces it stays finite under each (the test below). Drawing undamped bodies
for the other integrators only moved the derandomized examples onto a known limitation
(an e = 1 blob under RK4 just over the bound). A drawn scene the build refuses (forward
Euler on undamped forces: unstable at every step; a turned box reaching into the floor)
is not a valid scene and is rejected.
The examples are derandomized, so the default run is the same every time. Random (not
derandomized) runs of 150 examples find more, listed in docs/stability.md: nearly
elastic (e ~ 0.95), lightly damped stiff boxes whose energy grows at impact beyond the
bound; a light stiff blob under implicit Euler at one large substep that gained energy
in its floor and wall contacts, with no pushes at all (fixed: implicit Euler now limits
how far a point travels per piece of a substep; the test below); and a pressure ring
whose first inflation exceeds the bound, which does not count the pressure's stored
energy in the scale it is a fraction of.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.scene import Scene
from tests.stability.scenario import Run, scene

STEPS = 2000


@st.composite
def squishy(draw) -> dict:
    kind = draw(st.sampled_from(["ring_blob", "pressure_ring", "rectangle"]))
    body = {
        "name": "squishy",
        "builder": kind,
        "center": [5.0, draw(st.floats(1.0, 5.5))],
        "mass": draw(st.floats(0.1, 10.0)),
        "stiffness": draw(st.floats(50.0, 5000.0)),
        "damping": draw(st.floats(0.1, 10.0)),
        "restitution": draw(st.floats(0.0, 1.0)),
        "friction": draw(st.floats(0.0, 1.5)),
        "velocity": [draw(st.floats(-10.0, 10.0)), draw(st.floats(-10.0, 10.0))],
        "shape_stiffness": draw(st.sampled_from([0.0, 500.0, 3000.0])),
        "area_floor": draw(st.sampled_from([0.0, 0.2])),
    }
    if kind == "rectangle":
        body["size"] = [draw(st.floats(0.2, 1.5)), draw(st.floats(0.2, 1.5))]
        body["angle"] = draw(st.floats(-3.0, 3.0))
    else:
        body["radius"] = draw(st.floats(0.2, 0.9))
        body["points"] = draw(st.integers(6, 32))
    if kind == "pressure_ring":
        body["pressure"] = draw(st.floats(5.0, 200.0))
    return body


@settings(
    max_examples=15,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    body=squishy(),
    dt=st.sampled_from([1 / 30, 1 / 60, 1 / 120]),
    substeps=st.integers(1, 8),
    integrator=st.sampled_from(sorted(INTEGRATORS)),
    seed=st.integers(0, 2**32 - 1),
)
def test_random_scenes_under_random_full_force_stay_finite(body, dt, substeps, integrator, seed):
    _random_full_force(body, dt, substeps, integrator, seed)


def _random_full_force(body, dt, substeps, integrator, seed):
    spec = scene([body], dt=dt, substeps=substeps, integrator=integrator)
    try:
        spec["effects"] = [*Scene(spec).effects, "control"]
    except ValueError as error:
        assert "no substep count up to" in str(error) or "starts inside" in str(error), error
        assume(False)
    run = Run(spec, check_inversion=False)  # full force may fold a soft body: allowed
    model = run.model
    rng = np.random.default_rng(seed)
    full = 1.5 * model.point_masses.sum() * 9.81 / model.num_points
    for _ in range(STEPS):
        direction = rng.normal(size=(1, model.num_points, 2))
        direction /= np.linalg.norm(direction, axis=2, keepdims=True)
        run.step(full * direction)  # finite state asserted every step
    health = run.world.health(run.state)
    assert health["finite"].all() and np.isfinite(health["max_penetration"]).all()
    run.assert_energy_bounded()


UNDAMPED_ELASTIC = {"name": "squishy", "builder": "ring_blob", "center": [5.0, 1.0],
                    "mass": 1.0, "stiffness": 50.0, "damping": 0.0, "restitution": 1.0,
                    "friction": 0.0, "radius": 0.5, "points": 6}  # fmt: skip


# Semi-implicit Euler used to fail this one: its points reached 30-70 m/s, moved a large
# part of the blob's size per substep, the contacts returned (e = 1) what their
# corrections stored, and the state turned non-finite at step ~1600. Every integrator
# now cuts such a substep into pieces (world.TRAVEL_FRACTION).
@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "velocity_verlet", "rk4"])
def test_an_undamped_elastic_blob_under_random_full_force(integrator):
    _random_full_force(UNDAMPED_ELASTIC, 1 / 30, 1, integrator, 0)


def test_a_damped_blob_at_one_large_substep_under_random_full_force():
    # Found by this test: stable at rest, its overdamped stiffest mode went past RK4's
    # limit once the pushes bunched its spokes (the damping along one direction doubled).
    # The stable-step check now takes the every-configuration damping bound for an
    # overdamped mode.
    body = {"name": "squishy", "builder": "ring_blob", "center": [5.0, 1.0], "mass": 1.0,
            "stiffness": 50.0, "damping": 3.0, "restitution": 0.0, "friction": 0.0,
            "radius": 0.5, "points": 6}  # fmt: skip
    _random_full_force(body, 1 / 30, 1, "rk4", 0)


# Found by random runs of this test: implicit Euler at one 1/30 s substep carried this
# blob 0.17 m (a quarter of its size) into the floor in one substep, and its energy rose
# 6 J above its lowest within 300 steps (from 13 J; 99 J within 2,000) with no pushes at
# all. Implicit Euler now cuts a substep into pieces in which no point moves more than
# 5% of the smallest body's size (world.TRAVEL_FRACTION).
def test_a_light_stiff_blob_thrown_at_a_wall_under_implicit_euler_at_one_large_substep():
    body = {"name": "squishy", "builder": "ring_blob", "center": [5.0, 3.26], "mass": 0.158,
            "stiffness": 2318.0, "damping": 6.23, "restitution": 0.94, "friction": 1.37,
            "velocity": [9.17, -4.06], "radius": 1 / 3, "points": 13}  # fmt: skip
    run = Run(scene([body], dt=1 / 30, substeps=1, integrator="implicit_euler"))
    run.run(300)
    run.assert_energy_bounded()
