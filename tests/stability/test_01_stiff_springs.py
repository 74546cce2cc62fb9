"""1. Stiff springs (k raised 100x and 10,000x) at the default step.

With the stiff integrator (implicit Euler) the scene runs at the requested 8 substeps
and stays finite. With an explicit integrator the scene is either sub-stepped
automatically to a stable step (`auto_substeps: true`, the default) or refused at
build time with an error that says what it needs; never a silent blow-up.
"""

from __future__ import annotations

import re

import pytest

from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.scene import Scene
from tests.stability.scenario import Run, blob, scene

EXPLICIT = [name for name in ("semi_implicit_euler", "velocity_verlet", "rk4", "forward_euler")
            if name in INTEGRATORS]  # fmt: skip


def _stiff_drop(factor: float, **keys) -> dict:
    body = blob("squishy", (5.0, 2.0), stiffness=600.0 * factor, velocity=[0.0, -3.0])
    return scene([body], **keys)


def _implicit(factor: float) -> Run:
    if "implicit_euler" not in INTEGRATORS:
        pytest.skip("integrator 'implicit_euler' is not in INTEGRATORS yet")
    run = Run(_stiff_drop(factor, integrator="implicit_euler"))
    assert run.world.substeps == 8  # unconditionally stable: nothing added
    run.run(240)
    return run


@pytest.mark.parametrize("factor", [100, 10_000])
def test_stiff_springs_with_the_stiff_integrator_stay_finite(factor):
    run = _implicit(factor)  # finite and never inverted, checked every step
    run.assert_at_rest_and_clean()


@pytest.mark.parametrize("factor", [100, 10_000])
def test_stiff_springs_with_the_stiff_integrator_keep_the_energy_bound(factor):
    # The springs have omega h of 9 and 92: pushed out alone by the contact stage, the
    # rim points stored k d^2 / 2 in them (55 J at x100 from a 4.5 J drop) and the body
    # settled squashed, until `spread_contact_corrections` passed the correction on.
    _implicit(factor).assert_energy_bounded()


def _explicit_cases():
    for factor in (100, 10_000):
        for integrator in EXPLICIT:
            if integrator == "forward_euler":
                continue  # refused: next test
            # Keep one fast case of each kind in the default run.
            fast = integrator == "semi_implicit_euler" or factor == 100
            marks = () if fast else (pytest.mark.slow,)
            yield pytest.param(factor, integrator, marks=marks, id=f"{factor}-{integrator}")


@pytest.mark.parametrize("factor", [100, 10_000])
def test_stiff_springs_with_forward_euler_are_refused(factor):
    # Forward Euler's limit is set by the damping of every mode (h < 2 zeta / omega):
    # with the same damping and 100 times the stiffness no count up to 4096 will do.
    if "forward_euler" not in INTEGRATORS:
        pytest.skip("integrator 'forward_euler' is not in INTEGRATORS yet")
    with pytest.raises(ValueError, match=r"no substep count up to 4096 is stable"):
        Scene(_stiff_drop(factor, integrator="forward_euler"))


@pytest.mark.parametrize(("factor", "integrator"), list(_explicit_cases()))
def test_stiff_springs_with_an_explicit_integrator_are_substepped_automatically(factor, integrator):
    run = Run(_stiff_drop(factor, integrator=integrator))
    assert run.world.substeps > 8
    assert run.world.substeps == run.scene.substeps
    assert run.scene.requested_substeps == 8
    # A stiff ball bounces (and may roll to a wall) for a long time: up to 60 s.
    run.run_until_rest(3600)
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()


@pytest.mark.parametrize("factor", [100, 10_000])
def test_stiff_springs_without_auto_substeps_are_refused_with_the_step_they_need(factor):
    spec = _stiff_drop(factor, auto_substeps=False)
    with pytest.raises(ValueError, match=r"^substeps: .* it needs substeps >= (\d+)") as error:
        Scene(spec)
    needed = int(re.search(r"it needs substeps >= (\d+)", str(error.value)).group(1))
    assert "implicit_euler" in str(error.value)
    # The count it names is the fewest that the check accepts, and it runs stably.
    with pytest.raises(ValueError):
        Scene({**spec, "substeps": needed - 1})
    run = Run({**spec, "substeps": needed})
    assert run.world.substeps == needed
    run.run(120)
    run.assert_energy_bounded()


def test_a_scene_no_substep_count_can_stabilise_is_refused():
    spec = _stiff_drop(1e6, integrator="semi_implicit_euler")
    with pytest.raises(ValueError, match=r"no substep count up to 4096 is stable"):
        Scene(spec)
