"""7. Mass ratio 1:100: a heavy blob (100 kg) on a light one (1 kg).

The heavy blob has 100 times the stiffness too (the same shape under its own weight).
It lands on the light one, crushes it for a moment and rolls off; the light blob must
come back whole and nothing may end inside anything. The light blob's springs (k =
600 N/m) cannot take 100 times its weight: it is crushed flat. It turned inside out until
every body had an area floor by default, and then ended folded (a strict xfail) until
each of its elements (the triangles of its springs) had a floor too: now it comes back
with its default floors alone, and with shape matching. Held in a channel so
that the heavy blob cannot roll off, the light one would have to carry the load for
good: that is a crushing case (8).
"""

from __future__ import annotations

from tests.stability.scenario import Run, blob, scene

HEAVY = {"mass": 100.0, "stiffness": 60_000.0, "damping": 150.0}


def _stack(light: dict) -> dict:
    # 0.2 m off the light blob's centre, so that it rolls off (dropped dead centre, static
    # friction and rolling resistance hold it on the flattened light blob, as they would
    # a real ball).
    bodies = [blob("light", (5.0, 0.5 + 1e-3), **light), blob("heavy", (5.2, 1.6), **HEAVY)]
    return scene(bodies)


def _assert_light_blob_comes_back(light: dict) -> None:
    run = Run(_stack(light))
    run.run(600)
    run.run_until_rest(3000)
    run.assert_energy_bounded()
    run.assert_at_rest_and_clean(max_speed=None)  # the heavy blob may still roll
    assert run.area_ratio("light")[0] > 0.9  # it recovered once the load was gone


def test_a_heavy_blob_rolls_off_a_light_one():
    _assert_light_blob_comes_back({"shape_stiffness": 6000.0})


def test_a_light_blob_with_only_its_default_floors_survives_a_heavy_one():
    _assert_light_blob_comes_back({})
