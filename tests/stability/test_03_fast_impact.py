"""3. Fast impact: a blob at 30 and 100 m/s into the floor and into a thin platform.

At 100 m/s a substep of 1/480 s moves a point 0.21 m, four times the platform's
0.05 m: without continuous detection the blob tunnels through (it did before this
suite, at 30 m/s too). Static contacts follow each point's path over the substep, and
static corners are tested against bodies, so a thin platform neither lets points
through nor slips between two of them.

The default body survives 30 m/s impacts straight down as it is, at 8 substeps and at
16. At 100 m/s it is crushed flat: into the floor it came through at 8 substeps by luck
and, at 12, 16 or 24, turned inside out until every body had an area floor by default
(a tenth of its rest area), and then, there, into the thin platform, and obliquely at 30
m/s, kept a local fold of its rim (a folded rim is an equilibrium of its springs: strict
xfails) until each of its elements (the triangles of its springs) had a floor too
(`scene.ELEMENT_AREA_FLOOR`): now it comes back whole from every case. The recovery
effects (a higher area floor against flattening, shape matching to restore the shape)
make it survive every case too, at 8 substeps and at 24.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.stability.scenario import Run, blob, scene, slab

PLATFORM = {"x": (3.0, 7.0), "bottom": 1.475, "top": 1.525}
PROTECTED = {"shape_stiffness": 2000.0, "area_floor": 0.3}


def _impact(speed: float, target: str, angle: float, substeps: int = 8, **body) -> dict:
    velocity = [speed * np.sin(angle), -speed * np.cos(angle)]
    x = 5.0 - 1.5 * np.tan(angle)
    statics = [slab("platform", (5.0, 1.5), (4.0, 0.05))] if target == "platform" else None
    squishy = blob("squishy", (x, 3.0), velocity=velocity, **body)
    return scene([squishy], statics=statics, substeps=substeps)


def _fly(run: Run, target: str) -> None:
    """10 s with every per-step check, plus: no point ever below the floor, and none
    ever passes from above the platform to below it while within its width (a tunnel),
    nor is ever inside it."""
    side = np.zeros(run.model.num_points)  # +1 above, -1 below, 0 beside
    for _ in range(600):
        run.step()
        x = run.state.positions[0]
        assert x[:, 1].min() > 0.0, f"step {run.steps}: a point is below the floor"
        if target != "platform":
            continue
        within = (x[:, 0] > PLATFORM["x"][0]) & (x[:, 0] < PLATFORM["x"][1])
        now = np.where(x[:, 1] >= PLATFORM["top"], 1.0, 0.0)
        now = np.where(x[:, 1] <= PLATFORM["bottom"], -1.0, now)
        assert not (within & (now == 0.0)).any(), f"step {run.steps}: a point is inside"
        assert not (within & (side * now < 0)).any(), f"step {run.steps}: a point tunnelled"
        side = np.where(within, now, 0.0)


def _run_and_check(run: Run, target: str) -> None:
    """`_fly`, then on (a body sent off at an angle rolls for a while) until it is at
    rest, with the at-rest checks."""
    _fly(run, target)
    run.run_until_rest(3000)
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()


@pytest.mark.parametrize("substeps", [8, 16])
@pytest.mark.parametrize("target", ["floor", "platform"])
def test_a_30_m_s_impact_straight_down_leaves_the_default_body_whole(target, substeps):
    _run_and_check(Run(_impact(30.0, target, 0.0, substeps)), target)


def test_a_100_m_s_impact_into_the_floor_leaves_the_default_body_whole():
    _run_and_check(Run(_impact(100.0, "floor", 0.0, 16)), "floor")


def test_a_100_m_s_impact_into_the_platform_leaves_the_default_body_whole():
    _run_and_check(Run(_impact(100.0, "platform", 0.0)), "platform")


@pytest.mark.parametrize("angle", [0.0, 0.3])
@pytest.mark.parametrize("target", ["floor", "platform"])
@pytest.mark.parametrize("speed", [30.0, 100.0])
def test_a_fast_impact_neither_tunnels_nor_breaks_a_protected_body(speed, target, angle):
    _run_and_check(Run(_impact(speed, target, angle, **PROTECTED)), target)


@pytest.mark.parametrize("target", ["floor", "platform"])
def test_a_100_m_s_impact_leaves_a_protected_body_whole_at_finer_substeps(target):
    _run_and_check(Run(_impact(100.0, target, 0.0, 24, **PROTECTED)), target)


def test_an_oblique_30_m_s_impact_leaves_the_default_body_whole():
    _run_and_check(Run(_impact(30.0, "floor", 0.3)), "floor")
