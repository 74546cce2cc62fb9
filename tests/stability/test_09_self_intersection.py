"""9. Self-intersection: a blob folded by strong per-point forces recovers its shape.

For 0.1 s a force of 300 N (750 times a point's weight) drives the rim points of each
half of a resting blob toward the other half, so that the two halves pass through each
other and the rim crosses itself; then the forces stop. Recovery comes from shape
matching (Mueller et al. 2005): every point is pulled toward the best-fit proper
rotation of the rest shape, so a folded or mirrored rim is pulled back rather than held
in a folded equilibrium of its springs; the area floor keeps the fold from turning the
outline inside out meanwhile. A ring blob of springs alone turned inside out (a strict
xfail) until every body had an area floor by default (a tenth of its rest area): with
that floor alone it recovers too.
"""

from __future__ import annotations

import numpy as np
import pytest

from squishy_env.physics.scene import Scene
from tests.stability.scenario import Run, blob, scene, simple

PROTECTED = {"shape_stiffness": 2000.0, "area_floor": 0.3}


def _fold_and_release(body: dict) -> Run:
    spec = scene([blob("squishy", (5.0, 0.5 + 1e-3), **body)])
    run = Run({**spec, "effects": [*Scene(spec).effects, "control"]})
    x = run.state.positions[0, :24]
    control = np.zeros_like(run.state.positions)
    control[0, np.flatnonzero(x[:, 0] > 5.0 + 1e-9), 0] = -300.0
    control[0, np.flatnonzero(x[:, 0] < 5.0 - 1e-9), 0] = 300.0
    crossed = 0
    for _ in range(6):
        run.step(control)
        crossed += not simple(run.state.positions[0, :24])
    assert crossed, "the forces did not fold the rim"
    run.run(600)
    run.run_until_rest(1200)
    return run


def _assert_recovered(run: Run) -> None:
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()
    assert run.area_ratio("squishy")[0] == pytest.approx(1.0, abs=0.03)


def test_a_folded_blob_with_shape_matching_recovers():
    _assert_recovered(_fold_and_release(PROTECTED))


def test_a_folded_blob_with_only_the_default_area_floor_recovers():
    _assert_recovered(_fold_and_release({}))
