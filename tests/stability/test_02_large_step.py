"""2. A large step (1/30 s, one substep) with the default body.

One substep of 1/30 s gives the default blob's stiffest mode omega h = 14.7, far past
symplectic Euler's limit of 2 (on the code before this suite it turned to NaN at step
77). The scene is sub-stepped to a stable substep, or refused when auto_substeps is
off; the stiff integrator runs it as asked.
"""

from __future__ import annotations

import pytest

from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.scene import Scene
from tests.stability.scenario import Run, blob, scene


def _large_step(**keys) -> dict:
    return scene([blob("squishy", (5.0, 5.5), velocity=[2.0, -1.0])], dt=1 / 30, substeps=1, **keys)


def test_a_large_step_is_substepped_to_a_stable_one():
    run = Run(_large_step())
    assert run.world.substeps > 1
    run.run(300)  # 10 s
    run.run_until_rest(1200)  # it was thrown sideways: it rolls for a while
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()


def test_a_large_step_without_auto_substeps_is_refused():
    with pytest.raises(ValueError, match=r"^substeps: 1 substep.* it needs substeps >= \d+"):
        Scene(_large_step(auto_substeps=False))


def _implicit() -> Run:
    if "implicit_euler" not in INTEGRATORS:
        pytest.skip("integrator 'implicit_euler' is not in INTEGRATORS yet")
    run = Run(_large_step(integrator="implicit_euler"))
    assert run.world.substeps == 1
    run.run(300)
    run.run_until_rest(1200)
    return run


def test_a_large_step_with_the_stiff_integrator_runs_as_asked():
    _implicit().assert_at_rest_and_clean()


def test_a_large_step_with_the_stiff_integrator_keeps_the_energy_bound():
    # Before `spread_contact_corrections` the contact stage alone pushed the rim out
    # against springs of omega h = 15, storing far more energy than the impact removed.
    _implicit().assert_energy_bounded()
