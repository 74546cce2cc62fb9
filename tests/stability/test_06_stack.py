"""6. A stack of 10 blobs settles; order kept; no interpenetration.

Ten round blobs stacked freely topple (as balls do), so they are stacked in a tube
1.1 m wide: the bottom one carries nine times its weight.
"""

from __future__ import annotations

import numpy as np

from tests.stability.scenario import Run, blob, scene, slab


def test_a_stack_of_ten_blobs_settles_in_order():
    bodies = [blob(f"b{i}", (5.0, 0.5 + 1.02 * i + 1e-3)) for i in range(10)]
    tube = [slab("left", (4.2, 6.0), (0.5, 12.0)), slab("right", (5.8, 6.0), (0.5, 12.0))]
    run = Run(scene(bodies, arena={"width": 10.0, "height": 12.0}, statics=tube))
    run.run(600)
    # The column bounces on its blobs' springs after the drop, and only their own damping
    # (1.5 N s/m per spring) calms it: the contacts, held from substep to substep, take
    # no energy out of a load they carry. Allow a minute.
    run.run_until_rest(3600)
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean()
    heights = [run.centroid(f"b{i}")[0, 1] for i in range(10)]
    assert np.all(np.diff(heights) > 0.5), heights  # still one on top of the other
