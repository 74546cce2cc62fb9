"""`packing`: named tuples' fields in one buffer per dtype, rebuilt in compiled code
unchanged, and the step's and the task's own rebuilds reading every field from its place
(called here from a compiled function, as only compiled code may, while the world or
task that owns the buffers lives)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
from numba import njit

from squishy_env.physics import Scene
from squishy_env.physics.packing import _array2, _array3, _array4, _pack, _scalar, _vector
from squishy_env.physics.world import _in_compiled_code, _step_inputs
from squishy_env.task import DropTask, TaskConfig, _unpacked_task
from tests.physics.test_world import _busy_scene


class First(NamedTuple):
    number: float
    count: int
    floats1: np.ndarray
    ints2: np.ndarray


class Second(NamedTuple):
    flag: bool
    empty: np.ndarray
    flags1: np.ndarray
    floats3: np.ndarray
    ints4: np.ndarray


@njit
def _rebuilt(floats, ints, flags, table):
    # Rows run on from the first tuple into the second.
    return (
        _scalar(floats, table, 0),
        _scalar(ints, table, 1),
        _vector(floats, table, 2),
        _array2(ints, table, 3),
        _scalar(flags, table, 4),
        _array2(floats, table, 5),
        _vector(flags, table, 6),
        _array3(floats, table, 7),
        _array4(ints, table, 8),
    )


@njit
def _compiled_step_inputs(buffers):
    return _step_inputs(buffers, _in_compiled_code())


@njit
def _compiled_unpacked_task(buffers):
    return _unpacked_task(buffers, _in_compiled_code())


def _groups() -> tuple[First, Second]:
    rng = np.random.default_rng(0)
    return First(
        number=2.5,
        count=-7,
        floats1=rng.normal(size=5),
        ints2=rng.integers(-9, 9, size=(3, 2)),
    ), Second(
        flag=True,
        empty=np.zeros((0, 4)),
        flags1=rng.random(6) < 0.5,
        floats3=rng.normal(size=(2, 3, 4)),
        ints4=rng.integers(0, 99, size=(2, 1, 3, 2)),
    )


def test_the_compiled_views_equal_the_fields_and_share_the_buffers():
    groups = _groups()
    views, packed = _pack(*groups)
    originals = [value for group in groups for value in group]
    names = [name for group in groups for name in group._fields]
    rebuilt = _rebuilt(*packed)
    for name, original, view, compiled in zip(
        names, originals, [v for group in views for v in group], rebuilt, strict=True
    ):
        if isinstance(original, np.ndarray):
            assert compiled.shape == original.shape and compiled.dtype == original.dtype, name
            np.testing.assert_array_equal(compiled, original, err_msg=name)
            np.testing.assert_array_equal(view, original, err_msg=name)
            assert original.size == 0 or any(np.shares_memory(view, b) for b in packed[:3]), name
        else:
            assert compiled == original == view, name
    # A write through a Python view is seen by compiled code; the caller's arrays are
    # not the packed ones.
    views[1].floats3[1, 2, 3] = 7.0
    assert _rebuilt(*packed)[7][1, 2, 3] == 7.0
    assert groups[1].floats3[1, 2, 3] != 7.0


@pytest.mark.parametrize("bad", [np.zeros(3, dtype=np.float32), np.zeros(3, dtype=complex)])
def test_an_array_of_another_dtype_is_refused_by_name(bad):
    first, second = _groups()
    with pytest.raises(TypeError, match="'floats1'"):
        _pack(first._replace(floats1=bad), second)


def _fill_distinctly(group: tuple) -> None:
    # So that two fields of one shape and dtype cannot be confused.
    for number, view in enumerate(group, start=1):
        if isinstance(view, np.ndarray) and view.dtype != np.bool_:
            view[...] = number
        elif isinstance(view, np.ndarray):
            view[...] = np.arange(view.size).reshape(view.shape) % number == 0


def _assert_same_fields(expected: tuple, compiled: tuple) -> None:
    assert type(compiled) is type(expected)
    for name, want, got in zip(expected._fields, expected, compiled, strict=True):
        if isinstance(want, np.ndarray):
            assert got.shape == want.shape and got.dtype == want.dtype, name
            np.testing.assert_array_equal(got, want, err_msg=name)
        else:
            assert got == want, name


def test_the_step_reads_every_field_of_programs_model_and_workspace_from_its_place():
    spec = _busy_scene()
    spec["bodies"][0]["shape_stiffness"] = 300.0
    spec["bodies"][1]["area_floor"] = 0.5
    spec["drag"] = 0.25
    model, _ = Scene(spec).model()
    world = Scene(spec).build(3)
    _fill_distinctly(world.work)
    *_, buffers = world._compiled_inputs
    programs, compiled_model, work = _compiled_step_inputs(buffers)
    _assert_same_fields(world.programs, programs)
    _assert_same_fields(model, compiled_model)
    _assert_same_fields(world.work, work)


def test_the_task_reads_every_field_of_squishy_episodes_and_drive_from_its_place():
    task = DropTask(3, TaskConfig(wind=1.0))
    task.reset(np.ones(3, dtype=bool), [np.random.default_rng(k) for k in range(3)], None)
    _fill_distinctly(task.episodes)
    squishy, episodes, drive = _compiled_unpacked_task(task._task_buffers)
    _assert_same_fields(task.squishy, squishy)
    _assert_same_fields(task.episodes, episodes)
    assert np.array_equal(drive.control, task.control) and np.array_equal(drive.wind, task.wind)
    assert np.array_equal(drive.pad_x, task.pad_x) and drive.max_force == task.max_force
    assert np.array_equal(drive.arena, task.arena)
    assert np.array_equal(drive.actions, task._actions)
