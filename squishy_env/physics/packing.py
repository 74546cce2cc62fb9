"""Many arrays crossing into numba as three: a float64 buffer, an int64 buffer, a table.

numba unboxes every array a compiled function is called with, about 75 ns each
(measured: the 37 arrays of `Model` and `Workspace` took 3.2 us of a one-world step's
18 us before the step did any work). `pack` copies the arrays and numbers of a named
tuple into one float64 and one int64 buffer and returns the same named tuple with its
fields as views of those buffers, plus a table of where each field lies. Compiled code
rebuilds the views from the table without copying (`scalar`, `vector`, `array2`,
`array3`, `array4`, one per number of dimensions, which numba must know when it
compiles), so a call passes three arrays however many fields the tuple has.
"""

from __future__ import annotations

from typing import NamedTuple, TypeVar

import numpy as np
from numba import njit

Fields = TypeVar("Fields", bound=tuple)

MAX_DIMENSIONS = 4
OFFSET, DIMENSIONS, SHAPE = 0, 1, 2
"""Columns of a table row: offset into its buffer, number of dimensions, then the shape
(MAX_DIMENSIONS entries, 1 where unused)."""


class Packed(NamedTuple):
    """The buffers of a packed named tuple (the argument a compiled call receives)."""

    floats: np.ndarray
    """Every float64 field, flattened, one after another; a float field is one entry."""
    ints: np.ndarray
    """Every int64 field, flattened, one after another."""
    table: np.ndarray
    """(fields, 2 + MAX_DIMENSIONS) int64: where field i lies in its buffer, and its shape."""


def pack(fields: Fields) -> tuple[Fields, Packed]:
    """Copy the fields of the named tuple `fields` into two buffers.

    Every field is a float (stored as one float64), a float64 array or an int64 array
    of at most MAX_DIMENSIONS dimensions. Returns the same type of named tuple with each
    array field a view of the buffers (a float field stays a float), and the buffers.
    """
    arrays = [
        value if isinstance(value, np.ndarray) else np.asarray(value, dtype=np.float64)
        for value in fields
    ]
    for name, array in zip(fields._fields, arrays, strict=True):
        if array.dtype not in (np.float64, np.int64) or array.ndim > MAX_DIMENSIONS:
            raise TypeError(
                f"cannot pack field {name!r}: {array.dtype} array of {array.ndim} "
                f"dimensions (float64 or int64, at most {MAX_DIMENSIONS} dimensions)"
            )
    table = np.ones((len(arrays), 2 + MAX_DIMENSIONS), dtype=np.int64)
    used = {np.float64: 0, np.int64: 0}
    for i, array in enumerate(arrays):
        table[i, OFFSET] = used[array.dtype.type]
        table[i, DIMENSIONS] = array.ndim
        table[i, SHAPE : SHAPE + array.ndim] = array.shape
        used[array.dtype.type] += array.size
    buffers = {dtype: np.zeros(max(size, 1), dtype=dtype) for dtype, size in used.items()}
    views = []
    for value, array, row in zip(fields, arrays, table, strict=True):
        buffer = buffers[array.dtype.type]
        view = buffer[row[OFFSET] : row[OFFSET] + array.size].reshape(array.shape)
        view[...] = array
        views.append(view if isinstance(value, np.ndarray) else value)
    return type(fields)(*views), Packed(buffers[np.float64], buffers[np.int64], table)


@njit(cache=True, inline="always")
def scalar(buffer: np.ndarray, table: np.ndarray, field: int) -> float:
    """Field number `field` of a packed tuple, a number."""
    return buffer[table[field, OFFSET]]


@njit(cache=True, inline="always")
def vector(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 1-dimensional view of `buffer`."""
    start = table[field, OFFSET]
    return buffer[start : start + table[field, SHAPE]]


@njit(cache=True, inline="always")
def array2(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 2-dimensional view of `buffer`."""
    start, n0, n1 = table[field, OFFSET], table[field, SHAPE], table[field, SHAPE + 1]
    return buffer[start : start + n0 * n1].reshape((n0, n1))


@njit(cache=True, inline="always")
def array3(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 3-dimensional view of `buffer`."""
    start, n0 = table[field, OFFSET], table[field, SHAPE]
    n1, n2 = table[field, SHAPE + 1], table[field, SHAPE + 2]
    return buffer[start : start + n0 * n1 * n2].reshape((n0, n1, n2))


@njit(cache=True, inline="always")
def array4(buffer: np.ndarray, table: np.ndarray, field: int) -> np.ndarray:
    """Field number `field` of a packed tuple, a 4-dimensional view of `buffer`."""
    start, n0, n1 = table[field, OFFSET], table[field, SHAPE], table[field, SHAPE + 1]
    n2, n3 = table[field, SHAPE + 2], table[field, SHAPE + 3]
    return buffer[start : start + n0 * n1 * n2 * n3].reshape((n0, n1, n2, n3))
