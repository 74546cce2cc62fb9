"""The boundary into compiled code: what a user can hand the step refused with an error
that names it, never a crash (docs/reliability.md, "The boundary into compiled code").

Each probe that crashed the interpreter before runs in its own (`tests/isolated.py`), so
that a crash fails its test and not the test run."""

from __future__ import annotations

import numpy as np
import pytest

from squishy_env.physics import Layout, Model, Scene, State, World, load_scene
from squishy_env.physics.model import point_mass_model
from tests.isolated import raises_in_subprocess, run_python
from tests.physics.test_world import _busy_scene

_WORLD = """
import numpy as np
from squishy_env.physics import load_scene
world = load_scene("default").build(1)
state = world.initial_state()
"""
"""The start of a probe: a world of the default scene and its state."""


def test_a_read_only_state_is_refused():
    # Before: a state loaded with mmap_mode="r" crashed the step (it wrote to the map).
    raises_in_subprocess(
        _WORLD
        + """
import tempfile
from pathlib import Path
from squishy_env.physics import State
folder = Path(tempfile.mkdtemp())
np.save(folder / "x.npy", state.positions)
np.save(folder / "v.npy", state.velocities)
loaded = State(np.load(folder / "x.npy", mmap_mode="r"), np.load(folder / "v.npy", mmap_mode="r"))
world.step(loaded)
""",
        ValueError,
        "state positions is read-only",
    )


def test_the_model_cannot_be_changed_under_the_step():
    # Before: an out-of-range point index written into the model crashed the step.
    raises_in_subprocess(
        _WORLD
        + """
world.model.spring_points[0, 0] = 10**9
world.step(state)
""",
        ValueError,
        "read-only",
    )


def test_every_array_of_the_model_and_programs_is_read_only_and_the_workspace_is_not():
    world = Scene(_busy_scene()).build(2)
    for group in (world.model, world.programs):
        for name, value in zip(group._fields, group, strict=True):
            if isinstance(value, np.ndarray):
                assert not value.flags.writeable, name
    for name, value in zip(world.work._fields, world.work, strict=True):
        assert value.flags.writeable, name  # place_static and the step write it


def test_uncounted_is_private_and_refuses_python_callers():
    # Before: `uncounted(a)` returned a view that outlived `a` (use after free).
    raises_in_subprocess(
        """
import numpy as np
from squishy_env.physics import world
assert not hasattr(world, "uncounted"), "the public name is still there"
a = np.ones(10**6)
view = world._uncounted(a, None)
del a
view[:] = 5.0
""",
        TypeError,
        "compiled code only",
    )


def test_step_inputs_are_private_and_refuse_python_callers():
    # Before: `step_inputs(world.compiled_inputs[2])` returned views that outlived `world`.
    result = run_python(
        _WORLD
        + """
from numba.core.errors import TypingError
import squishy_env.physics.world as module
from squishy_env.physics.world import _step_inputs
assert not hasattr(module, "step_inputs") and not hasattr(world, "compiled_inputs")
try:
    programs, model, work = _step_inputs(world._compiled_inputs[2], None)
except TypingError as error:
    print("refused", "compiled code only" in str(error))
else:
    del world
    work.forces[...] = 1.0
"""
    )
    assert result.stdout.split() == ["refused", "True"], result.stderr[-3000:]


def test_no_uncounted_view_of_read_only_memory():
    # Before: `uncounted` of an array over an immutable bytes wrote into the bytes.
    raises_in_subprocess(
        """
import numpy as np
from numba import njit
from numba.core.errors import TypingError
from squishy_env.physics.world import _in_compiled_code, _uncounted

data = bytes(80)
read_only = np.frombuffer(data, dtype=np.float64)

@njit
def write_through(a):
    _uncounted(a, _in_compiled_code())[:] = 1.0

try:
    write_through(read_only)
except TypingError as error:
    assert "read-only" in str(error), error
else:
    raise AssertionError("a compiled uncounted view of read-only memory was made")
assert data == bytes(80)
_uncounted(read_only, None)[:] = 1.0
""",
        TypeError,
        "compiled code only",
    )


def test_health_and_energy_refuse_a_state_of_another_shape():
    raises_in_subprocess(
        _WORLD
        + """
small = type(state)(state.positions[:, :3].copy(), state.velocities[:, :3].copy())
try:
    world.energy(small)
except ValueError as error:
    assert "state arrays must have shape (1, 25, 2)" in str(error), error
else:
    raise AssertionError("energy took a state of 3 points")
world.health(small)
""",
        ValueError,
        "state arrays must have shape (1, 25, 2)",
    )


def _build(model: Model, layout: Layout) -> World:
    return World(model, layout, ("gravity", "springs", "static_contacts"), "velocity_verlet",
                 1 / 60, 8)  # fmt: skip


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("spring_points", lambda m: m.spring_points + 30, r"model\.spring_points: point indices"),
        ("spring_points", lambda m: m.spring_points.astype(np.float64), "must be a int64 array"),
        ("outline_points", lambda m: m.outline_points - 1, r"model\.outline_points: point"),
        ("body_point_ranges", lambda m: m.body_point_ranges + 1, r"body_point_ranges\[0\]"),
        ("body_outline_ranges", lambda m: np.array([[0, 2]]), r"outline_ranges\[0\].*least 3"),
        ("static_ranges", lambda m: m.static_ranges[:, ::-1].copy(), r"static_ranges\[0\]"),
        ("static_boxes", lambda m: m.static_boxes[1:], r"static_boxes must have shape \(4, 4\)"),
        ("point_masses", lambda m: m.point_masses[:3], r"point_masses must have shape \(25,\)"),
        ("gravity", lambda m: np.zeros(3), r"gravity must have shape \(2,\)"),
        ("body_area_floors", lambda m: np.zeros(2), r"body_area_floors must have shape \(1,\) or"),
        ("drag", lambda m: "none", r"model\.drag must be a number"),
    ],
    ids=lambda value: value if isinstance(value, str) else "",
)  # fmt: skip
def test_a_hand_built_model_the_step_cannot_use_safely_is_refused_by_field(field, value, message):
    model, layout = load_scene("default").model()
    with pytest.raises(ValueError, match=message):
        _build(model._replace(**{field: value(model)}), layout)


def test_a_layout_that_does_not_fit_the_model_is_refused():
    model, layout = load_scene("default").model()
    short = type(layout)(layout.body_names, layout.body_builders, layout.static_names,
                         layout.initial_positions[:3], layout.initial_velocities)  # fmt: skip
    with pytest.raises(ValueError, match=r"layout\.initial_positions must have shape \(25, 2\)"):
        _build(model, short)


def test_hand_built_point_mass_models_still_build_and_step():
    model = point_mass_model([1.0, 2.0], springs=[(0, 1)], rest_lengths=[1.0], stiffness=10.0)
    layout = Layout((), (), (), np.array([[0.0, 0.0], [1.5, 0.0]]), np.zeros((2, 2)))
    world = World(model, layout, ("springs",), "semi_implicit_euler", 0.01, 1)
    state = world.initial_state()
    world.step(state)
    assert state.positions[0, 0, 0] > 0.0  # the stretched spring pulls the ends together


@pytest.mark.parametrize(
    ("argument", "value", "message"),
    [("dt", 0.0, "dt must be"), ("dt", float("nan"), "dt must be"), ("substeps", 0, "substeps"),
     ("substeps", 2.5, "substeps"), ("num_worlds", 0, "num_worlds")],
)  # fmt: skip
def test_bad_world_arguments_are_refused(argument, value, message):
    scene = load_scene("default")
    model, layout = scene.model()
    arguments = {"dt": scene.dt, "substeps": scene.substeps, "num_worlds": 1, argument: value}
    with pytest.raises(ValueError, match=message):
        World(model, layout, scene.effects, scene.integrator, **arguments)


def test_a_state_whose_arrays_share_memory_is_refused():
    world = load_scene("default").build(1)
    state = world.initial_state()
    with pytest.raises(ValueError, match="must not share memory"):
        world.step(State(state.positions, state.positions))


def test_a_read_only_control_is_used_not_refused():
    world = Scene(_busy_scene()).build(1)
    state, copy = world.initial_state(), world.initial_state()
    control = np.full(state.positions.shape, 0.5)
    fixed = control.copy()
    fixed.flags.writeable = False
    world.step(state, control)
    world.step(copy, fixed)
    assert np.array_equal(state.positions, copy.positions)


@pytest.mark.parametrize(
    ("world", "collider", "center", "message"),
    [(2, 0, (1.0, 1.0), "world must be"), (-1, 0, (1.0, 1.0), "world must be"),
     (0, 99, (1.0, 1.0), "collider must be"), (0, 0, (np.nan, 1.0), "center must be"),
     (0, 0, (1.0,), "center must be")],
)  # fmt: skip
def test_place_static_refuses_what_is_not_there(world, collider, center, message):
    batch = load_scene("default").build(2)
    before = batch.work.static_vertices.copy()
    with pytest.raises(ValueError, match=message):
        batch.place_static(world, collider, center)
    assert np.array_equal(batch.work.static_vertices, before)
