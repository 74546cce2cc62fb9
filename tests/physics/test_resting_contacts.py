"""Bodies at rest stay at rest, slopes hold, stacks stand: the held contacts.

A contact found in one substep is held through the next one's force evaluations
(`contacts.hold_contacts`): the normal force that stops the approach and the Coulomb
friction force that stops the slip act before the positions move, so a contact inside the
friction cone does not creep and a resting body keeps no velocity. The scenes are the
ones `benchmarks/contact_scenarios.py` reports on (docs/contacts.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.contact_scenarios import (
    INTEGRATORS,
    STACK_SETTLE,
    STIFF,
    alone_on_the_floor,
    bundled,
    on_the_slope,
    pyramid,
    random_offsets,
    stack,
    watch,
)

IMPLICIT_EULER_LIMIT = pytest.mark.xfail(
    strict=True,
    reason="implicit Euler holds contacts only where omega h <= 1 (World.programs.hold): its "
    "motion answers a force through its implicit system, which a force computed from the "
    "explicit forces does not predict; the stiff boxes' omega h is about 2 at 8 substeps, "
    "so their contacts are the contact stages' alone, and the stack slides apart",
)
STACK_INTEGRATORS = [
    *INTEGRATORS[:-1], pytest.param("implicit_euler", marks=IMPLICIT_EULER_LIMIT)
]  # fmt: skip
REST_KINETIC_ENERGY = 1e-6
"""J per kg of body: at rest, whatever the integrator."""
REST_DRIFT = 1e-4
"""m/s: the fastest a settled body's centre may move (over each second)."""
REST_CASES = [(scene, i) for scene in ("alone", "boxes", "balloons") for i in INTEGRATORS]


@pytest.mark.parametrize(("scene", "integrator"), REST_CASES)
def test_a_settled_body_keeps_no_kinetic_energy(scene, integrator):
    # The default blob alone on the floor, and the bundled scenes: settled for 20 s,
    # then watched for 60 s. (Before: the blob, balanced on its bottom vertex, tipped off
    # it at about 10 s and rocked for good, 1e-3 J/kg and 4 cm/s.)
    spec = alone_on_the_floor(integrator) if scene == "alone" else bundled(scene, integrator)
    figures = watch(spec, settle=20.0, seconds=60.0)
    assert figures["kinetic"] < REST_KINETIC_ENERGY, figures
    assert figures["drift"] < REST_DRIFT, figures


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize(("degrees", "mu"), [(20.0, 0.6), (30.0, 0.8)])
def test_a_box_inside_the_friction_cone_does_not_creep(degrees, mu, integrator):
    # tan 20 = 0.36 < 0.6 and tan 30 = 0.58 < 0.8. (Before: 7 to 29 mm/s down the slope.)
    drift, _ = on_the_slope(degrees, mu, integrator)
    assert abs(drift) < REST_DRIFT


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_a_box_outside_the_friction_cone_slides_as_coulomb_says(integrator):
    degrees, mu = 40.0, 0.3
    _, acceleration = on_the_slope(degrees, mu, integrator)
    angle = np.radians(degrees)
    assert acceleration == pytest.approx(9.81 * (np.sin(angle) - mu * np.cos(angle)), rel=0.02)


@pytest.mark.parametrize("integrator", STACK_INTEGRATORS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ten_boxes_offset_up_to_a_tenth_of_their_width_stand(seed, integrator):
    # Stiff boxes (1e5 N/m): a stack of ten soft ones buckles under its own weight, as a
    # column of sponges would (the bottom joint's tilt stiffness, about k w^2 / 2, is
    # under the moment of the nine boxes above it).
    figures = watch(stack(random_offsets(10, seed), integrator, STIFF), STACK_SETTLE, 60.0)
    assert figures["moved"] < 0.01, figures


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_box2ds_pyramid_of_fifteen_stands(integrator):
    figures = watch(pyramid(5, integrator, STIFF), STACK_SETTLE, 60.0)
    assert figures["moved"] < 0.01, figures
