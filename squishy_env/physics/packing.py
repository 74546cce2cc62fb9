"""Many arrays crossing into numba as four: float64, int64 and bool buffers, and a table.

numba unboxes every array a compiled function is called with, about 75 ns each
(measured: the 37 arrays of `Model` and `Workspace` took 3.2 us of a one-world step's
18 us before the step did any work). `_pack` copies the fields of named tuples into one
buffer per dtype and returns the same named tuples with their fields as views of
those buffers, plus a table of where each field lies. Compiled code rebuilds the views
from the table without copying (`_scalar`, `_vector`, `_array2`, `_array3`, `_array4`,
one per number of dimensions, which numba must know when it compiles), so a call passes
four arrays however many fields the tuples have.

Private: the rebuilt views trust the table and read without bounds checks. Their
callers are `world.py` and `task.py` (the one sanctioned caller outside the physics),
which pack their own tuples and never hand a table of a user's to compiled code.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

MAX_DIMENSIONS = 4
OFFSET, DIMENSIONS, SHAPE = 0, 1, 2
"""Columns of a table row: offset into its buffer, number of dimensions, then the shape
(MAX_DIMENSIONS entries, 1 where unused)."""
DTYPES = (np.float64, np.int64, np.bool_)
"""What a packed array may hold; a Python float, int or bool is stored as one entry."""


class Packed(NamedTuple):
    """The buffers of packed named tuples (the argument a compiled call receives)."""

    floats: np.ndarray
    """Every float64 field, flattened, one after another."""
    ints: np.ndarray
    """Every int64 field."""
    flags: np.ndarray
    """Every bool field."""
    table: np.ndarray
    """(fields, 2 + MAX_DIMENSIONS) int64: where field i lies in its buffer, and its
    shape. Fields are numbered through the tuples in order: the first field of the
    second tuple comes after the last of the first."""


def _as_array(value: object) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, bool | np.bool_):
        return np.asarray(value, dtype=np.bool_)
    if isinstance(value, int | np.integer):
        return np.asarray(value, dtype=np.int64)
    return np.asarray(value, dtype=np.float64)


def _pack(*groups: tuple) -> tuple[list, Packed]:
    """Copy the fields of the named tuples `groups` into one buffer per dtype.

    Every field is a float, an int, a bool, or an array of one of `DTYPES` with at most
    MAX_DIMENSIONS dimensions. Returns the named tuples again, each array field now a
    view of the buffers (a number stays a number), and the buffers.
    """
    fields = [item for group in groups for item in group._asdict().items()]
    arrays = [_as_array(value) for _, value in fields]
    for (name, _), array in zip(fields, arrays, strict=True):
        if array.dtype.type not in DTYPES or array.ndim > MAX_DIMENSIONS:
            raise TypeError(
                f"cannot pack field {name!r}: {array.dtype} array of {array.ndim} "
                f"dimensions (float64, int64 or bool, at most {MAX_DIMENSIONS} dimensions)"
            )
    table = np.ones((len(arrays), 2 + MAX_DIMENSIONS), dtype=np.int64)
    used = dict.fromkeys(DTYPES, 0)
    for i, array in enumerate(arrays):
        table[i, OFFSET] = used[array.dtype.type]
        table[i, DIMENSIONS] = array.ndim
        table[i, SHAPE : SHAPE + array.ndim] = array.shape
        used[array.dtype.type] += array.size
    buffers = {dtype: np.zeros(max(size, 1), dtype=dtype) for dtype, size in used.items()}
    views = []
    for (_, value), array, row in zip(fields, arrays, table, strict=True):
        buffer = buffers[array.dtype.type]
        view = buffer[row[OFFSET] : row[OFFSET] + array.size].reshape(array.shape)
        view[...] = array
        views.append(view if isinstance(value, np.ndarray) else value)
    packed_groups, start = [], 0
    for group in groups:
        packed_groups.append(type(group)(*views[start : start + len(group)]))
        start += len(group)
    return packed_groups, Packed(*(buffers[dtype] for dtype in DTYPES), table)


def _make_read_only(group: tuple) -> None:
    """Make the array fields of a packed named tuple read-only for Python (compiled code
    writes the buffers, which stay writeable): fields the step indexes by must not be
    changed under it."""
    for value in group:
        if isinstance(value, np.ndarray):
            value.flags.writeable = False


def _restore(packed: Sequence[np.ndarray], saved: Sequence[np.ndarray]) -> None:
    """Copy the buffers of `saved` (a copy's source, pickled or deep-copied; `Packed`
    or its plain tuple) into `packed`, which must have the same table (the same tuples
    and shapes): a copy continues from its source's contents."""
    if not np.array_equal(saved[-1], packed[-1]):
        raise ValueError("cannot restore packed buffers of another layout (another version?)")
    for buffer, contents in zip(packed[:-1], saved[:-1], strict=True):
        buffer[...] = contents


@njit(cache=True, inline="always")
def _scalar(buffer: np.ndarray, table: np.ndarray, field: int):
    """Field number `field` of a packed tuple, a number."""
    return buffer[table[field, OFFSET]]


@njit(cache=True, inline="always")
def _vector(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 1-dimensional view of `buffer`."""
    start = table[field, OFFSET]
    return buffer[start : start + table[field, SHAPE]]


@njit(cache=True, inline="always")
def _array2(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 2-dimensional view of `buffer`."""
    start, n0, n1 = table[field, OFFSET], table[field, SHAPE], table[field, SHAPE + 1]
    return buffer[start : start + n0 * n1].reshape((n0, n1))


@njit(cache=True, inline="always")
def _array3(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 3-dimensional view of `buffer`."""
    start, n0 = table[field, OFFSET], table[field, SHAPE]
    n1, n2 = table[field, SHAPE + 1], table[field, SHAPE + 2]
    return buffer[start : start + n0 * n1 * n2].reshape((n0, n1, n2))


@njit(cache=True, inline="always")
def _array4(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 4-dimensional view of `buffer`."""
    start, n0, n1 = table[field, OFFSET], table[field, SHAPE], table[field, SHAPE + 1]
    n2, n3 = table[field, SHAPE + 2], table[field, SHAPE + 3]
    return buffer[start : start + n0 * n1 * n2 * n3].reshape((n0, n1, n2, n3))
