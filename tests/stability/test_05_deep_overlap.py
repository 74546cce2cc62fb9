"""5. Deep initial overlap: two blobs spawned half inside each other.

No point has a crossing to go by, so each leaves by the closest edge of the other body
that faces its own body, and a point that was already inside at the start of a substep
is pushed out at most MAX_PUSH_OUT_SPEED * h per substep. The blobs must separate
within 1 s without exploding: no point faster than four times the push-out speed (the
dents the push-out makes spring back), and from the moment they are apart the energy
never grows.
"""

from __future__ import annotations

import numpy as np
import pytest

from squishy_env.physics.contacts import MAX_PUSH_OUT_SPEED
from tests.stability.scenario import REST_SPEED, Run, blob, scene


@pytest.mark.parametrize("gravity", [0.0, -9.81], ids=["floating", "on-the-floor"])
def test_blobs_spawned_half_inside_each_other_separate_within_a_second(gravity):
    y = 3.0 if gravity == 0.0 else 0.5 + 1e-3
    spec = scene([blob("a", (4.75, y)), blob("b", (6.25, y))], gravity=[0.0, gravity])
    run = Run(spec)
    # Built apart (a scene may not start bodies inside each other), then b is moved to 5.25.
    start, stop = run.model.body_point_ranges[1]
    run.state.positions[:, start:stop, 0] -= 1.0
    assert run.points_inside("a", "b") > 0
    separated = None
    for _ in range(600):
        run.step()
        speed = np.linalg.norm(run.state.velocities, axis=2).max()
        assert speed < 4.0 * MAX_PUSH_OUT_SPEED, f"step {run.steps}: {speed:.3g} m/s"
        apart = run.points_inside("a", "b") == 0 and run.points_inside("b", "a") == 0
        if separated is None and apart:
            separated = run.steps
            # From here on the push-out has done its work: the energy may only fall.
            run.lowest[:] = np.inf
            run.max_excess[:] = 0.0
        if separated is not None:
            assert apart, f"step {run.steps}: they overlap again"
    assert separated is not None and separated <= 60, f"separated after {separated} steps"
    if gravity != 0.0:
        run.run_until_rest(1200)
    run.assert_energy_bounded()
    # Floating, they drift apart for ever: at rest only on the floor.
    run.assert_at_rest_and_clean(max_speed=None if gravity == 0.0 else REST_SPEED)
    # Side by side, in their original order.
    assert run.centroid("a")[0, 0] < run.centroid("b")[0, 0]
