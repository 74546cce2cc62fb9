"""The batch driver: stage programs, batch invariance, determinism, step validation."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from squishy_env.physics import Scene, load_scene
from squishy_env.physics.contacts import CONTACT_STAGES
from squishy_env.physics.forces import FORCE_STAGES
from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.scene import RECOVERY_EFFECTS, plain_bodies
from squishy_env.physics.world import (
    MAX_TRAVEL_PIECES,
    PARALLEL_MIN_WORLDS,
    TRAVEL_FRACTION,
    World,
    travel_pieces,
)
from tests.physics import helpers as H


def _busy_scene(control: bool = True) -> dict:
    """Two bodies with friction in a closed arena (plus a balloon and a ramp)."""
    effects = ["gravity", "springs", "pressure", "body_contacts", "static_contacts", "friction"]
    if control:
        effects.insert(3, "control")
    return H.scene(
        [
            H.blob("blob", (3.0, 3.0), radius=0.5, points=16, velocity=[2.0, 0.0], friction=0.7),
            H.rectangle("box", (4.2, 3.2), (0.6, 0.4), angle=0.2, velocity=[-1.0, 0.5]),
            H.balloon("balloon", (6.5, 4.0), radius=0.4, points=12, pressure=60.0),
        ],
        gravity=[0.0, -9.81],
        arena={"width": 10.0, "height": 7.5, "friction": 0.6},
        statics=[{"name": "ramp", "polygon": [[5, 0], [9, 0], [9, 1.5]], "friction": 0.4}],
        effects=effects,
    )


def _perturbed_state(world, num_worlds: int, seed: int):
    """Different initial translations and velocities per world and per body."""
    rng = np.random.default_rng(seed)
    state = world.initial_state()
    for b in range(world.model.num_bodies):
        start, stop = world.model.body_point_ranges[b]
        for w in range(num_worlds):
            state.positions[w, start:stop] += rng.uniform(-0.3, 0.3, 2)
            state.velocities[w, start:stop] += rng.uniform(-2.0, 2.0, 2)
    return state


def _controls(shape, steps: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, 3.0, (steps, *shape))


# --- stages --------------------------------------------------------------------------------


def test_a_scene_without_springs_pressure_or_body_contacts_has_none_of_those_stages():
    spec = H.scene(
        [H.rectangle("box", (2.0, 2.0))],
        gravity=[0.0, -9.81],
        arena={"width": 5.0, "height": 5.0},
        effects=["gravity", "static_contacts"],
    )
    world = H.build(spec)
    assert world.stages == ("gravity", "semi_implicit_euler", "static_contacts")
    assert world.programs.forces.tolist() == [FORCE_STAGES["gravity"]]
    assert world.programs.contacts.tolist() == [CONTACT_STAGES["static_contacts"]]
    # Really absent: a stretched box stays stretched (no spring restores it).
    state = world.initial_state()
    state.positions[0, 2] += [0.3, 0.3]
    side = np.linalg.norm(state.positions[0, 2] - state.positions[0, 1])
    H.run(world, state, 10)
    assert np.linalg.norm(state.positions[0, 2] - state.positions[0, 1]) == pytest.approx(side)


def test_stages_run_in_order_forces_then_integrator_then_contacts():
    spec = H.scene(
        [H.balloon("balloon", (2.0, 2.0)), H.blob("blob", (4.0, 2.0))],
        gravity=[0.0, -9.81],
        drag=0.1,
        arena={"width": 6.0, "height": 5.0},
        # declared out of order, and with a duplicate
        effects=["friction", "static_contacts", "body_contacts", "drag", "pressure",
                 "springs", "control", "gravity", "springs"],
    )  # fmt: skip
    world = H.build(spec)
    forces = ["gravity", "springs", "pressure", "drag", "control"]
    contact_stages = ["body_contacts", "static_contacts", "friction"]
    assert world.stages == (*forces, "semi_implicit_euler", *contact_stages)
    assert world.programs.forces.tolist() == [FORCE_STAGES[s] for s in forces]
    assert world.programs.integrator == INTEGRATORS["semi_implicit_euler"]
    assert world.programs.contacts.tolist() == [CONTACT_STAGES[s] for s in contact_stages]


def test_stages_inferred_from_the_scene_contents():
    one_body = H.scene([H.rectangle("box", (2.0, 2.0))], gravity=[0.0, -9.81])
    # Every body has the default area floor (scene.DEFAULT_AREA_FLOOR): the guard is on.
    assert H.build(one_body).stages == ("gravity", "springs", "semi_implicit_euler", "area_floor")
    unguarded = H.scene([H.rectangle("box", (2.0, 2.0), area_floor=0.0)], gravity=[0.0, -9.81])
    assert H.build(unguarded).stages == ("gravity", "springs", "semi_implicit_euler")
    full = H.scene(
        [H.balloon("balloon", (2.0, 2.0)), H.blob("blob", (4.0, 2.0), friction=0.5)],
        gravity=[0.0, -9.81],
        drag=0.1,
        arena={"width": 6.0, "height": 5.0},
    )
    assert H.build(full).stages == (
        "gravity", "springs", "pressure", "drag", "semi_implicit_euler",
        "area_floor", "body_contacts", "static_contacts", "friction",
    )  # fmt: skip
    frictionless = H.scene(
        [H.rectangle("a", (1.0, 1.0), friction=0.0), H.rectangle("b", (3.0, 1.0), friction=0.0)]
    )
    assert H.build(frictionless).stages == (
        "springs", "semi_implicit_euler", "area_floor", "body_contacts"
    )  # fmt: skip


@pytest.mark.parametrize("declared", [False, True])
def test_the_boxes_scene_runs_the_recovery_effects_and_its_plain_copy_does_not(declared):
    spec = load_scene("boxes").spec
    if declared:  # a scene that lists its effects names the recovery ones too
        spec["effects"] = list(Scene(spec).effects)
    plain = plain_bodies(spec)
    recovery = {"shape_matching", "area_floor"}
    assert recovery <= set(Scene(spec).build().stages)
    assert not recovery & set(Scene(plain).build().stages)
    for body, plain_body in zip(spec["bodies"], plain["bodies"], strict=True):
        # No floor at all, not even the default one.
        unprotected = {k: v for k, v in body.items() if k not in RECOVERY_EFFECTS}
        assert plain_body == {**unprotected, "area_floor": 0.0}
    others = {k: v for k, v in spec.items() if k not in ("bodies", "effects")}
    assert {k: v for k, v in plain.items() if k not in ("bodies", "effects")} == others
    if declared:
        assert plain["effects"] == [e for e in spec["effects"] if e not in recovery]


@pytest.mark.parametrize(
    ("effect", "spec", "message"),
    [
        ("pressure", H.scene([H.blob("b", (0, 0))]), "'pressure' is declared but no body"),
        ("drag", H.scene([H.blob("b", (0, 0))]), "'drag' is declared but drag is 0"),
        ("static_contacts", H.scene([H.blob("b", (0, 0))]), "no static colliders"),
        ("body_contacts", H.scene([H.blob("b", (0, 0))]), "only one body"),
        ("friction", H.scene([H.blob("b", (0, 0))]), "'friction' needs"),
    ],
)
def test_declaring_an_effect_the_scene_cannot_have_is_an_error(effect, spec, message):
    with pytest.raises(ValueError, match=message):
        Scene({**spec, "effects": ["springs", effect]})


# --- batch invariance ------------------------------------------------------------------------


@pytest.mark.parametrize("with_control", [False, True], ids=["free", "controlled"])
def test_each_world_of_a_batch_evolves_bitwise_like_it_does_alone(with_control):
    num_worlds, steps = 5, 90
    assert num_worlds >= PARALLEL_MIN_WORLDS
    spec = _busy_scene(control=with_control)
    batch = Scene(spec).build(num_worlds)
    assert batch.parallel
    state = _perturbed_state(batch, num_worlds, seed=21)
    initial = state.copy()
    controls = _controls(state.positions.shape, steps, seed=22) if with_control else None
    for k in range(steps):
        batch.step(state, None if controls is None else controls[k])
    assert len({hashlib.sha256(state.positions[w].tobytes()).hexdigest() for w in range(5)}) == 5
    for w in range(num_worlds):
        alone = Scene(spec).build(1)
        assert not alone.parallel
        single = alone.initial_state()
        single.positions[0], single.velocities[0] = initial.positions[w], initial.velocities[w]
        for k in range(steps):
            alone.step(single, None if controls is None else controls[k][w : w + 1])
        assert np.array_equal(single.positions[0], state.positions[w])
        assert np.array_equal(single.velocities[0], state.velocities[w])
        assert np.isfinite(single.positions).all()


def test_a_batch_of_identical_worlds_stays_identical():
    batch = Scene(_busy_scene(control=False)).build(6)
    state = batch.initial_state()
    H.run(batch, state, 60)
    assert all(np.array_equal(state.positions[0], state.positions[w]) for w in range(6))


# --- determinism ---------------------------------------------------------------------------------

_HASH_SCRIPT = """
import hashlib, json, sys
import numpy as np
from squishy_env.physics import Scene
spec, num_worlds, steps = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
world = Scene(spec).build(num_worlds)
state = world.initial_state()
rng = np.random.default_rng(23)
state.velocities[:] += rng.uniform(-1.0, 1.0, (num_worlds, 1, 2))
for _ in range(steps):
    world.step(state)
print(hashlib.sha256(state.positions.tobytes() + state.velocities.tobytes()).hexdigest())
"""


def _hash_in_subprocess(spec: dict, num_worlds: int, steps: int, **env) -> str:
    result = subprocess.run(
        [sys.executable, "-c", _HASH_SCRIPT, json.dumps(spec), str(num_worlds), str(steps)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, **env},
        timeout=300,
    )
    return result.stdout.strip()


def test_runs_are_deterministic_across_fresh_processes():
    spec = H.scene(
        [
            H.rectangle("a", (3.0, 2.0), (0.6, 0.4), velocity=[3.0, 0.0], friction=0.8),
            H.blob("b", (5.0, 2.2), radius=0.4, points=12, velocity=[-2.0, 1.0], friction=0.6),
        ],
        gravity=[0.0, -9.81],
        arena={"width": 10.0, "height": 7.5, "friction": 0.5},
    )
    assert "friction" in Scene(spec).effects
    num_worlds = PARALLEL_MIN_WORLDS  # the threaded driver
    first = _hash_in_subprocess(spec, num_worlds, 500, PYTHONHASHSEED="1")
    second = _hash_in_subprocess(spec, num_worlds, 500, PYTHONHASHSEED="2")
    one_thread = _hash_in_subprocess(spec, num_worlds, 500, NUMBA_NUM_THREADS="1")
    assert len(first) == 64
    assert first == second == one_thread
    # Not a constant: a different number of steps gives a different state.
    assert _hash_in_subprocess(spec, num_worlds, 499) != first


# --- step validation ---------------------------------------------------------------------------


def _controlled_world(num_worlds=2):
    spec = H.scene([H.rectangle("box", (0.0, 0.0))], effects=["springs", "control"])
    return Scene(spec).build(num_worlds)


@pytest.mark.parametrize(
    "shape", [(2, 4), (1, 4, 2), (2, 5, 2), (2, 4, 3), (4, 2, 2)], ids=lambda s: str(s)
)
def test_control_of_the_wrong_shape_is_rejected(shape):
    world = _controlled_world()
    state = world.initial_state()
    with pytest.raises(ValueError, match=r"control must have shape \(2, 4, 2\)"):
        world.step(state, np.zeros(shape))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_control_is_rejected_and_leaves_the_state_alone(bad):
    world = _controlled_world()
    state = world.initial_state()
    before = state.copy()
    control = np.zeros((2, 4, 2))
    control[1, 2, 0] = bad
    with pytest.raises(ValueError, match="non-finite"):
        world.step(state, control)
    np.testing.assert_array_equal(state.positions, before.positions)
    np.testing.assert_array_equal(state.velocities, before.velocities)


def test_control_without_the_control_effect_is_rejected():
    world = Scene(H.scene([H.rectangle("box", (0.0, 0.0))])).build(1)
    state = world.initial_state()
    with pytest.raises(ValueError, match="'control'"):
        world.step(state, np.zeros((1, 4, 2)))


def test_a_state_of_the_wrong_shape_is_rejected():
    world = _controlled_world()
    state = Scene(H.scene([H.rectangle("box", (0.0, 0.0))])).build(3).initial_state()
    with pytest.raises(ValueError, match="state arrays must have shape"):
        world.step(state)


def test_control_force_accelerates_points_by_f_over_m():
    world = _controlled_world(num_worlds=1)
    state = world.initial_state()
    spec_mass = world.model.point_masses
    control = np.zeros((1, 4, 2))
    control[0, :, 1] = 2.0  # N on every point: the box translates rigidly
    H.run(world, state, 30, control)
    t = 30 * world.dt
    np.testing.assert_allclose(state.velocities[0, :, 1], 2.0 / spec_mass * t, rtol=1e-12)
    np.testing.assert_allclose(state.velocities[0, :, 0], 0.0, atol=1e-12)


def test_place_static_moves_a_collider_in_one_world_only():
    spec = {
        "gravity": [0.0, -9.81],
        "bodies": [{"name": "box", "builder": "rectangle", "center": [1.0, 2.0],
                    "size": [0.4, 0.4], "stiffness": 2000.0}],
        "statics": [{"name": "shelf", "box": {"center": [5.0, 1.0], "size": [1.0, 0.2]}}],
    }  # fmt: skip
    world = Scene(spec).build(2)
    state = world.initial_state()
    # Move world 1's shelf under the box; world 0's stays far away.
    world.place_static(1, 0, (1.0, 1.0))
    np.testing.assert_allclose(world.static_polygon(1, 0).mean(axis=0), [1.0, 1.0])
    np.testing.assert_allclose(world.static_polygon(0, 0).mean(axis=0), [5.0, 1.0])
    for _ in range(120):
        world.step(state)
    lowest = state.positions[:, :, 1].min(axis=1)
    assert lowest[1] == pytest.approx(1.1, abs=2e-3)  # resting on the moved shelf's top
    assert lowest[0] < -1.0  # nothing under it: still falling


def test_a_state_that_is_not_c_contiguous_float64_is_rejected():
    world = H.build(_busy_scene(), num_worlds=2)
    state = world.initial_state()
    strided = np.asfortranarray(state.positions)
    with pytest.raises(ValueError, match="positions must be a C-contiguous float64"):
        world.step(type(state)(strided, state.velocities))
    with pytest.raises(ValueError, match="velocities must be a C-contiguous float64"):
        world.step(type(state)(state.positions, state.velocities.astype(np.float32)))


# --- travel pieces ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("speed", "pieces"), [(0.0, 1), (1.5, 1), (3.0, 2), (30.0, 15), (1e6, 64), (np.nan, 1)]
)
def test_a_substep_is_cut_so_that_no_point_travels_more_than_the_limit(speed, pieces):
    """0.1 m per piece, a substep of 1/20 s: a point at v m/s travels v / 20 m."""
    v = np.zeros((5, 2))
    v[3] = [0.6 * speed, -0.8 * speed]
    assert travel_pieces(v, 1 / 20, 0.1) == min(pieces, MAX_TRAVEL_PIECES)


@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
@pytest.mark.parametrize(("arena", "cut"), [(True, True), (False, False)])
def test_a_substep_in_pieces_is_that_many_substeps(integrator, arena, cut):
    """A blob flying at 30 m/s at one 1/60 s substep travels 0.5 m per substep: in a
    scene with contacts (an arena) it is cut into the pieces that keep each to 5% of
    its 1 m size, and agrees bitwise with a run of that many substeps; in free space
    it is not cut (the two runs differ)."""
    blob = H.blob("blob", (2.0, 1.5), velocity=[0.0, -30.0])
    pieces = int(np.ceil(30.0 / 60.0 / (TRAVEL_FRACTION * 1.0)))
    assert pieces == 10
    walls = {"arena": {"width": 4.0, "height": 3.0}} if arena else {}
    spec = H.scene([blob], gravity=[0.0, 0.0], **walls)
    scene = Scene({**spec, "integrator": integrator, "dt": 1 / 60})
    model, layout = scene.model()
    runs = [World(model, layout, scene.effects, scene.integrator, scene.dt, n) for n in (1, pieces)]
    states = [world.initial_state() for world in runs]
    for world, state in zip(runs, states, strict=True):
        world.step(state)  # 0.5 m of free flight: the blob's bottom stays 0.5 m up
    assert np.array_equal(states[0].positions, states[1].positions) == cut
