"""10. Degenerate input: coincident points, zero-length springs, zero-area or collinear
outlines. A clear error at build time where the config is at fault (the message starts
with the key's path), and no NaN at run time when the motion makes them degenerate.
"""

from __future__ import annotations

import numpy as np
import pytest

from squishy_env.physics.forces import MIN_SPRING_LENGTH
from squishy_env.physics.scene import Scene
from tests.stability.scenario import Run, blob, box, scene

SQUARE = [[4.0, 1.0], [5.0, 1.0], [5.0, 2.0], [4.0, 2.0]]


def _polygon(vertices, **keys) -> dict:
    return {"name": "p", "builder": "polygon", "vertices": vertices, **keys}


BAD = [
    pytest.param(
        [_polygon([[4.0, 1.0], [5.0, 1.0], [5.0, 1.0], [4.0, 2.0]])],
        None, r"^bodies\[0\]\.vertices: vertices 1 and 2 coincide", id="coincident vertices",
    ),
    pytest.param(
        [_polygon([[4.0, 1.0], [5.0, 1.0], [6.0, 1.0]])],
        None, r"^bodies\[0\]\.vertices: outline has zero area", id="collinear outline",
    ),
    pytest.param(
        [_polygon([[4.0, 1.0], [6.0, 2.0], [6.0, 1.0], [4.0, 3.0]])],
        None, r"^bodies\[0\]\.vertices: outline crosses itself", id="bow-tie outline",
    ),
    pytest.param(
        [blob("tiny", (5.0, 2.0), radius=1e-7)],
        None, r"^bodies\[0\] outline: vertices \d+ and \d+ coincide", id="zero-size blob",
    ),
    pytest.param(
        [blob("tiny", (5.0, 2.0), radius=8e-7, points=3)],
        None, r"^bodies\[0\]: points \d+ and \d+ coincide", id="hub on the rim",
    ),
    pytest.param(
        [{"name": "b", "builder": "pressure_ring", "center": [5.0, 2.0], "radius": 1e-8}],
        None, r"^bodies\[0\] outline: vertices \d+ and \d+ coincide", id="zero-size balloon",
    ),
    pytest.param(
        [box("b", (5.0, 2.0), (0.0, 1.0))],
        None, r"^bodies\[0\]\.size: both sides must be > 0", id="zero-width box",
    ),
    pytest.param(
        [blob("b", (5.0, 2.0))],
        [{"name": "flat", "polygon": [[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]]}],
        r"^statics\[0\]\.polygon: outline has zero area", id="collinear static",
    ),
    pytest.param(
        [blob("b", (5.0, 2.0), area_floor=1.5)],
        None, r"^bodies\[0\]\.area_floor: must be <= 0\.9", id="area floor above the area",
    ),
    pytest.param(
        [blob("b", (5.0, 2.0), shape_stiffness=-1.0)],
        None, r"^bodies\[0\]\.shape_stiffness: must be >= 0", id="negative shape stiffness",
    ),
]  # fmt: skip


@pytest.mark.parametrize(("bodies", "statics", "pattern"), BAD)
def test_degenerate_configs_are_refused_at_build_time_with_the_key(bodies, statics, pattern):
    with pytest.raises(ValueError, match=pattern):
        Scene(scene(bodies, statics=statics))


def _collapse(run: Run, name: str, how: str) -> None:
    a, b = run.model.body_point_ranges[run.world.layout.body_index(name)]
    x = run.state.positions[0]
    if how == "to a point":
        x[a:b] = x[a:b].mean(axis=0)
    elif how == "onto a line":
        x[a:b, 1] = x[a:b, 1].mean()
    elif how == "two points coincide":
        x[a + 1] = x[a]
    run.state.velocities[0, a:b] = 0.0


CASES = [
    ("blob", blob("body", (5.0, 2.0))),
    ("blob with shape matching", blob("body", (5.0, 2.0), shape_stiffness=2000.0)),
    ("box", box("body", (5.0, 2.0), (0.6, 0.4), stiffness=500.0, damping=2.0)),
    ("box with shape matching", box("body", (5.0, 2.0), (0.6, 0.4), shape_stiffness=500.0)),
    ("balloon", {"name": "body", "builder": "pressure_ring", "center": [5.0, 2.0],
                 "radius": 0.5, "points": 16, "mass": 0.5, "stiffness": 800.0,
                 "damping": 1.0, "pressure": 40.0}),
]  # fmt: skip


@pytest.mark.parametrize("how", ["to a point", "onto a line", "two points coincide"])
@pytest.mark.parametrize(("kind", "body"), CASES, ids=[c[0] for c in CASES])
def test_a_body_made_degenerate_at_run_time_stays_finite(kind, body, how):
    run = Run(scene([body, blob("other", (2.0, 0.5 + 1e-3))]), check_inversion=False)
    _collapse(run, "body", how)
    run.run(240)  # finite every step (checked by Run)
    health = run.world.health(run.state)
    assert health["finite"].all()
    assert np.isfinite(health["max_penetration"]).all()
    if "shape matching" in kind:
        # The best-fit frame of a collapsed body is the rest shape's: it comes back.
        run.run_until_rest(1200)
        run.assert_at_rest_and_clean()
        assert run.area_ratio("body")[0] == pytest.approx(1.0, abs=0.05)


def test_springs_between_coincident_points_exert_no_force():
    run = Run(scene([blob("body", (5.0, 2.0))], gravity=[0.0, 0.0]), check_inversion=False)
    _collapse(run, "body", "to a point")
    before = run.state.positions.copy()
    run.run(10)
    # Every spring is shorter than MIN_SPRING_LENGTH: no direction, no force, no motion.
    assert MIN_SPRING_LENGTH > 0
    np.testing.assert_array_equal(run.state.positions, before)
