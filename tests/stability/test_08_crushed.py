"""8. Crushed: a blob squeezed between the floor and a heavy body, and between closing
walls.

When a point is squeezed so that it has no crossing to go back by, it leaves by the
closest edge of the other body that faces its own body (for a static collider, the
closest edge): a blob under a heavy box is pushed out sideways or down, never up
through the box. Each blob has shape matching (it must carry many times its weight).
"""

from __future__ import annotations

import numpy as np
import pytest

from squishy_env.physics.scene import Scene
from tests.stability.scenario import Run, blob, box, scene, slab

SHAPE_STIFFNESS = 6000.0
"""N/m: the blob of these tests (it must carry many times its weight)."""
SQUISHY = {"shape_stiffness": SHAPE_STIFFNESS}


SLOT = [slab("left", (4.2, 2.0), (0.5, 4.0)), slab("right", (5.8, 2.0), (0.5, 4.0))]
"""Walls 1.1 m apart, so that the load cannot tip off the blob: a piston."""


OVERLOAD = (
    "100 kg on a blob of shape stiffness 6000 N/m, which resists about 1.5 kN per m of "
    "compression (a 30 kg load dropped 5 cm stops 0.43 m down): the 100 kg load needs more "
    "than the blob's 1 m height, so it is crushed flat against the floor and squeezed up "
    "beside the load, its top 0.19 m above the load's bottom, and its element floors, "
    "fighting the load's contacts, gain 35 J (10.3 J allowed). Before the element floors "
    "its outline folded through itself; before the relax round of contacts a point ended "
    "0.17 m inside the load; before every body had an area floor it turned inside out; "
    "self-contact alone squeezes it out above the load: docs/stability.md. (The 1:100 mass "
    "ratio itself is carried: the same load on a blob stiff enough for it passes.) pymunk "
    "(Chipmunk2D) fails the same case worse, as a spring body (it has no shape matching): "
    "39 to 206 J gained, points pushed through the floor or the load, or inside out "
    "(benchmarks/anchor_overload.py, docs/stability.md)."
)


def blob_under_a_box(mass: float, shape_stiffness: float, damping: float = 1.5) -> dict:
    """The scene: a blob (body 0) under a box "load" of `mass` kg (body 1) in the SLOT
    (benchmarks/anchor_overload.py runs it in pymunk too)."""
    bodies = [
        blob("squishy", (5.0, 0.5 + 1e-3), shape_stiffness=shape_stiffness, damping=damping),
        box("load", (5.0, 1.25), (1.04, 0.4), mass=mass, stiffness=500.0 * mass,
            damping=mass, friction=0.1),
    ]  # fmt: skip
    return scene(bodies, statics=SLOT)


def _blob_under_a_box(mass: float, shape_stiffness: float, damping: float = 1.5) -> Run:
    run = Run(blob_under_a_box(mass, shape_stiffness, damping))
    run.run(300)
    run.run_until_rest(1200)
    return run


@pytest.mark.parametrize(
    ("mass", "shape_stiffness", "damping"),
    [(10.0, SHAPE_STIFFNESS, 1.5), (30.0, SHAPE_STIFFNESS, 1.5), (100.0, 20_000.0, 30.0)],
)
def test_a_blob_under_a_heavy_box(mass, shape_stiffness, damping):
    # 100 kg on 1 kg: the contacts carry a 1:100 mass ratio once the blob is stiff
    # enough to hold the weight (20,000 N/m: it rests 0.44 m down, at 0.77 of its area).
    # The load bounces on the blob's shape-matching pull (undamped) at about 2 Hz, and
    # the held contacts take no energy out of it: the blob's springs are damped 20 times
    # the default so that it comes to rest within the run.
    run = _blob_under_a_box(mass, shape_stiffness, damping)
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()
    # Squashed but carrying the box: the box rests on it, not on the floor.
    load = run.state.positions[0, run.outlines[1]]
    assert load[:, 1].min() > 0.1
    assert 0.3 < run.area_ratio("squishy")[0] < 1.0


@pytest.mark.xfail(strict=True, reason=OVERLOAD)
def test_a_blob_under_a_load_it_cannot_carry():
    run = _blob_under_a_box(100.0, SHAPE_STIFFNESS)  # inversion is checked every step
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()
    # Crushed flat under the load, not squeezed out past it: (a self-contact prototype
    # kept the outline simple, but the blob came out above the load at 41 m/s.)
    load = run.state.positions[0, run.outlines[1]]
    squishy = run.state.positions[0, run.outlines[0]]
    assert squishy[:, 1].max() <= load[:, 1].min() + 0.01
    assert np.all((squishy[:, 0] > 4.45) & (squishy[:, 0] < 5.55))  # between the walls


def _closing_walls(force: float, bodies: list[dict]) -> tuple[Run, np.ndarray]:
    """`bodies` in the arena (floor friction 0.2), and the control that pushes "left" to
    the right and "right" to the left by `force` (N) each, spread over their points."""
    spec = scene(bodies, arena={"width": 10.0, "height": 7.5, "friction": 0.2})
    run = Run({**spec, "effects": [*Scene(spec).effects, "control"]})
    control = np.zeros_like(run.state.positions)
    for name, sign in (("left", 1.0), ("right", -1.0)):
        a, b = run.model.body_point_ranges[run.world.layout.body_index(name)]
        control[0, a:b, 0] = sign * force / (b - a)
    return run, control


BLOCK = {"mass": 20.0, "stiffness": 20_000.0, "damping": 20.0, "friction": 0.2}


def test_a_blob_between_closing_walls():
    """Two heavy blocks on the floor, taller than the blob (2 m) so that it cannot be
    squeezed out over them, pushed together by 600 N each until the blob between them
    (1 m wide) is squeezed into less than half its width; every check while still
    pushed. (With blocks lower than the blob it pops out over them, and is then not
    squeezed at all.)"""
    bodies = [
        blob("squishy", (5.0, 0.5 + 1e-3), **SQUISHY),
        box("left", (3.7, 1.0 + 1e-3), (1.6, 2.0), **BLOCK),
        box("right", (6.3, 1.0 + 1e-3), (1.6, 2.0), **BLOCK),
    ]
    run, control = _closing_walls(600.0, bodies)
    run.run(600, lambda _: control)
    run.run_until_rest(1200, control=control)  # still pushing
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()
    gap = run.centroid("right")[0, 0] - run.centroid("left")[0, 0] - 1.6
    assert gap < 0.5, f"the walls closed to {gap:.2f} m only"
    squishy = run.state.positions[0, run.outlines[0]]
    assert run.centroid("left")[0, 0] < squishy[:, 0].min()
    assert squishy[:, 0].max() < run.centroid("right")[0, 0]
    assert squishy[:, 1].max() < 2.0, "the blob was squeezed out over the blocks"
    assert 0.3 < run.area_ratio("squishy")[0] < 0.95


@pytest.mark.parametrize("force", [200.0, 600.0, 1000.0, 2000.0, 3000.0])
def test_two_equal_boxes_pushed_together_stay_apart(force):
    """Two equal 4-point boxes side by side on the floor meet corner to corner at the
    same heights. A bottom corner that slid into the other box along the floor is
    nearest to that box's bottom edge, whose normal is square to the way out; it must
    leave by the side edge facing its own box, or the boxes slide through each other
    (they did, 0.74 m deep within 50 steps at 600 N). Pushed harder (5 g and more), the
    corners pass each other a fraction of a millimetre apart, each just outside the
    other box, and the side edges cut through each other with all four ends outside:
    the edge-midpoint contacts hold them (before them, 6.5 cm at 1000 N, and at 2000 N
    the boxes passed each other). Then every check at rest."""
    bodies = [box("left", (4.5, 0.3 + 1e-3), (0.6, 0.6), **BLOCK),
              box("right", (5.5, 0.3 + 1e-3), (0.6, 0.6), **BLOCK)]  # fmt: skip
    run, control = _closing_walls(force, bodies)
    for _ in range(300):
        run.step(control)
        deepest = run.world.health(run.state)["max_penetration"][0]
        assert deepest < 0.006, f"step {run.steps}: a corner is {deepest:.3f} m inside"
    assert run.centroid("left")[0, 0] < run.centroid("right")[0, 0] - 0.5
    run.run_until_rest(600, control=control)
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()
