"""12. Far from the origin (offset 1e4 m): the same scene behaves as at the origin.

At 1e4 m a double has a resolution of 2e-12 m, far below anything the contacts or
springs resolve, so the motion relative to the offset must agree with the scene at the
origin to well under a millimetre, and pass the same checks.
"""

from __future__ import annotations

import numpy as np

from tests.stability.scenario import Run, blob, box, scene, slab

OFFSET = np.array([1e4, 1e4])


def _scene(offset: np.ndarray) -> dict:
    ox, oy = offset

    def at(x, y):
        return (x + ox, y + oy)

    statics = [
        slab("floor", at(5.0, -0.5), (12.0, 1.0)),
        slab("left", at(-0.5, 4.0), (1.0, 8.0)),
        slab("right", at(10.5, 4.0), (1.0, 8.0)),
        {"name": "peg", "box": {"center": list(at(4.5, 1.5)), "size": [0.3, 0.3], "angle": 0.785}},
    ]
    bodies = [
        blob("squishy", at(4.0, 4.0), velocity=[2.0, -1.0], shape_stiffness=600.0),
        box("crate", at(6.0, 0.4 + 1e-3), (0.8, 0.8), mass=4.0, stiffness=2000.0, damping=5.0),
    ]
    return scene(bodies, arena=None, statics=statics)


def test_a_scene_far_from_the_origin_behaves_as_at_the_origin():
    near, far = Run(_scene(np.zeros(2))), Run(_scene(OFFSET))
    for _ in range(240):
        near.step()
        far.step()
        np.testing.assert_allclose(far.state.positions - OFFSET, near.state.positions, atol=1e-4)
    for run in (near, far):
        run.run_until_rest(1200)
        run.assert_energy_bounded()
        run.assert_at_rest_and_clean()
    np.testing.assert_allclose(far.state.positions - OFFSET, near.state.positions, atol=1e-3)
