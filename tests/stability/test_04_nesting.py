"""4. Nesting: the demo's case, a 0.4 m box dropped onto a 0.6 m box, at up to 30 m/s.

The article's demo picked the escape edge by distance alone, so a point that had passed
the big box's midline was pushed out of its far side, and the small box ended inside
for good from about 4 m/s (dt 1/30 s) or 8-10 m/s (1/60 s). Here a point found inside
leaves by the edge it crossed during the substep, found from the motion of the point
and of that edge. The small box must never have a point inside the big one at the end
of a step deeper than 1% of its size (a corner resting on a corner may sit a few
skin widths in), and must never end inside it: its centre is not inside the big box.
"""

from __future__ import annotations

import pytest

from squishy_env.physics.contacts import point_in_polygon
from squishy_env.physics.scene import RECOVERY_EFFECTS, load_scene
from tests.stability.scenario import Run, box, scene

DEMO = {"mass": 1.0, "stiffness": 500.0, "damping": 5.0}
"""The demo's boxes: 1 kg (its points have mass 1 each, 4 per box; here 1 kg per box)."""
PROTECTED = {"shape_stiffness": 2000.0, "area_floor": 0.3}
"""Shape matching (N/m) and an area floor (fraction of the rest area)."""
BOXES_SCENE = {
    key: load_scene("boxes").spec["bodies"][0][key]
    for key in ("mass", "stiffness", "damping", "shape_stiffness", "area_floor")
}
"""The bundled `boxes` scene's boxes: 4 kg, 2000 N/m, protected as above."""
HEAVY = {key: value for key, value in BOXES_SCENE.items() if key not in RECOVERY_EFFECTS}
"""The same boxes without their shape matching and their own area floor (the default
floor, a tenth of the rest area, stays)."""


def _drop(speed: float, material: dict, **keys) -> dict:
    return scene(
        [
            box("big", (5.0, 0.3 + 1e-6), (0.6, 0.6), **material),
            box("small", (5.0, 1.0), (0.4, 0.4), velocity=[0.0, -speed], **material),
        ],
        **keys,
    )


def _check(run: Run, every_step: bool = True) -> None:
    limit = 0.01 * 0.4
    for _ in range(240):
        run.step()
        depth = run.penetration()[0]
        assert depth < limit or not every_step, f"step {run.steps}: a point is {depth:.3g} m in"
    run.run_until_rest(1200)
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()
    x = run.state.positions[0]
    big = run.outlines[run.world.layout.body_index("big")]
    centre = run.centroid("small")[0]
    assert not point_in_polygon(centre[0], centre[1], x[big].copy(), len(big))


@pytest.mark.parametrize("speed", [4.0, 10.0, 20.0, 25.0])
def test_the_demo_boxes_never_nest(speed):
    _check(Run(_drop(speed, DEMO)))


NEAR_30 = (28.0, 29.0, 30.0, 31.0, 32.0)
"""m/s: a crushing impact's outcome is chaotic in the speed, so a claim at 30 m/s is
checked at its neighbours too."""

# From about 26 m/s (450 J at 30 m/s) the impact crushes the big demo box flat, more than
# it can hold (it stores at most ~210 J): all four corners on the floor, every spring
# along it, an equilibrium of a box of springs alone, and the small box's bottom edge
# holds it there. Without an area floor the sign of its area is then rounding, and it
# ended inside out (strict xfails until the default area floor, scene.DEFAULT_AREA_FLOOR,
# made every body keep a tenth of its area).


def test_the_demo_boxes_never_end_nested_near_30_m_s():
    for speed in NEAR_30:
        _check(Run(_drop(speed, DEMO)), every_step=False)


def test_the_demo_boxes_stay_apart_at_every_step_at_30_m_s():
    _check(Run(_drop(30.0, DEMO)))


@pytest.mark.parametrize("speed", NEAR_30)
def test_protected_demo_boxes_stay_apart_at_every_step_near_30_m_s(speed):
    _check(Run(_drop(speed, {**DEMO, **PROTECTED})))


@pytest.mark.parametrize("speed", [4.0, 10.0])
def test_the_demo_boxes_never_nest_at_the_demo_step(speed):
    # dt = 1/30 s and one substep, as in the demo (sub-stepped to a stable step here).
    run = Run(_drop(speed, DEMO, dt=1 / 30, substeps=1))
    _check(run)


@pytest.mark.parametrize("speed", [10.0, 20.0])
def test_heavy_boxes_never_nest(speed):
    _check(Run(_drop(speed, HEAVY)))


@pytest.mark.parametrize("speed", NEAR_30)
def test_the_boxes_scene_boxes_never_nest_near_30_m_s(speed):
    _check(Run(_drop(speed, BOXES_SCENE)))


# Crushed flat and held flat by the small box, as the demo boxes above.
def test_heavy_plain_boxes_never_nest_near_30_m_s():
    for speed in NEAR_30:
        _check(Run(_drop(speed, HEAVY)))
