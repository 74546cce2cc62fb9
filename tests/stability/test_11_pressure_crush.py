"""11. A pressure body crushed to near-zero area: the force stays bounded.

The gas law P = nRT / A has no bound as A -> 0; the pressure stage floors the area at
`min_area_fraction` of the rest area, so no point's pressure force can exceed
P_max L_max with P_max = nRT / A_min (L_max the longest adjacent edge). A balloon is
squeezed to a few per cent of its area by strong forces toward its centre, then let go.
Its area floor (on by default at a tenth of the rest area, which would stop the squeeze
above the gas law's floor) is off, to reach the law's own bound.
"""

from __future__ import annotations

import numpy as np

from squishy_env.physics.forces import add_pressure_forces, outline_areas
from squishy_env.physics.scene import Scene
from tests.stability.scenario import Run, scene

BALLOON = {
    "name": "balloon", "builder": "pressure_ring", "center": [5.0, 2.0], "radius": 0.5,
    "points": 16, "mass": 0.5, "stiffness": 800.0, "damping": 1.0, "pressure": 40.0,
    "area_floor": 0.0,
}  # fmt: skip


def test_a_balloon_squeezed_to_near_zero_area_keeps_a_bounded_force():
    spec = scene([BALLOON], gravity=[0.0, 0.0])
    run = Run({**spec, "effects": [*Scene(spec).effects, "control"]}, check_inversion=False)
    model = run.model
    gas, floor = model.body_gas_constants[0], model.body_min_areas[0]
    rest_area = outline_areas(run.world.layout.initial_positions[None], model)[0, 0]
    force = np.zeros((model.num_points, 2))
    smallest = np.inf
    for k in range(240):
        x = run.state.positions[0]
        squeeze = np.zeros_like(run.state.positions)
        if k < 60:  # 1 s of 200 N per point toward the centre
            inward = x.mean(axis=0) - x
            squeeze[0] = 200.0 * inward / np.maximum(np.linalg.norm(inward, axis=1)[:, None], 1e-9)
        run.step(squeeze)
        x = run.state.positions[0]
        smallest = min(smallest, abs(outline_areas(run.state.positions, model)[0, 0]))
        force[:] = 0.0
        add_pressure_forces(x, force, model)
        edges = np.linalg.norm(np.roll(x, -1, axis=0) - x, axis=1)
        bound = gas / floor * np.maximum(edges, np.roll(edges, 1))
        assert (np.linalg.norm(force, axis=1) <= bound * (1 + 1e-9) + 1e-12).all(), f"step {k}"
    assert smallest < 0.1 * rest_area, f"it was only squeezed to {smallest / rest_area:.2f}"
    run.assert_energy_bounded()
    # Let go, it re-inflates (finite throughout, checked by Run).
    run.run(300)
    assert np.isfinite(run.state.positions).all()


def test_a_balloon_collapsed_to_a_point_stays_finite():
    run = Run(scene([BALLOON, {**BALLOON, "name": "other", "center": [2.0, 1.0]}]),
              check_inversion=False)  # fmt: skip
    a, b = run.model.body_point_ranges[0]
    run.state.positions[0, a:b] = run.state.positions[0, a:b].mean(axis=0)
    run.run(240)
    assert run.world.health(run.state)["finite"].all()
