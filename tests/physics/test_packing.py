"""`packing`: a named tuple's arrays in two buffers, rebuilt in compiled code unchanged."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
from numba import njit

from squishy_env.physics.packing import array2, array3, array4, pack, scalar, vector
from squishy_env.physics.world import unpacked_workspace


class Mixed(NamedTuple):
    number: float
    floats1: np.ndarray
    ints2: np.ndarray
    empty: np.ndarray
    floats3: np.ndarray
    ints4: np.ndarray


@njit
def _unpacked(floats, ints, table):
    return (
        scalar(floats, table, 0),
        vector(floats, table, 1),
        array2(ints, table, 2),
        array2(floats, table, 3),
        array3(floats, table, 4),
        array4(ints, table, 5),
    )


def _mixed() -> Mixed:
    rng = np.random.default_rng(0)
    return Mixed(
        number=2.5,
        floats1=rng.normal(size=5),
        ints2=rng.integers(-9, 9, size=(3, 2)),
        empty=np.zeros((0, 4)),
        floats3=rng.normal(size=(2, 3, 4)),
        ints4=rng.integers(0, 99, size=(2, 1, 3, 2)),
    )


def test_the_compiled_views_equal_the_fields_and_share_the_buffers():
    fields = _mixed()
    views, packed = pack(fields)
    rebuilt = _unpacked(*packed)
    assert rebuilt[0] == views.number == 2.5
    for name, original, view, compiled in zip(
        fields._fields[1:], fields[1:], views[1:], rebuilt[1:], strict=True
    ):
        assert compiled.shape == original.shape and compiled.dtype == original.dtype, name
        np.testing.assert_array_equal(compiled, original, err_msg=name)
        np.testing.assert_array_equal(view, original, err_msg=name)
        assert (
            view.size == 0
            or np.shares_memory(view, packed.floats)
            or np.shares_memory(view, packed.ints)
        ), name
    # A write through a Python view is seen by compiled code, and the packed copy is
    # independent of the caller's arrays.
    views.floats3[1, 2, 3] = 7.0
    assert _unpacked(*packed)[4][1, 2, 3] == 7.0
    assert fields.floats3[1, 2, 3] != 7.0


@pytest.mark.parametrize("bad", [np.zeros(3, dtype=np.float32), np.zeros(3, dtype=bool)])
def test_an_array_of_another_dtype_is_refused_by_name(bad):
    with pytest.raises(TypeError, match="'floats1'"):
        pack(_mixed()._replace(floats1=bad))


def test_the_step_sees_every_workspace_field_unchanged():
    from tests.physics import helpers as H
    from tests.physics.test_world import _busy_scene

    world = H.build(_busy_scene(), num_worlds=3)
    for number, view in enumerate(world.work):
        view[...] = number  # so that two fields of one shape cannot be confused
    *_, work_buffers = world.compiled_inputs
    rebuilt = unpacked_workspace(work_buffers)
    for name, view, compiled in zip(world.work._fields, world.work, rebuilt, strict=True):
        assert compiled.shape == view.shape and compiled.dtype == view.dtype, name
        np.testing.assert_array_equal(compiled, view, err_msg=name)
