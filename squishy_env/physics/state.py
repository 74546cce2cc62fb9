"""The changing part of a batch of worlds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class State:
    """Positions and velocities of every point in every world of a batch."""

    positions: np.ndarray
    """m, shape (worlds, points, 2), float64, C-contiguous."""
    velocities: np.ndarray
    """m/s, shape (worlds, points, 2), float64, C-contiguous."""

    @property
    def num_worlds(self) -> int:
        return self.positions.shape[0]

    def copy(self) -> State:
        return State(self.positions.copy(), self.velocities.copy())

    def finite_worlds(self) -> np.ndarray:
        """Boolean (worlds,): True where every position and velocity is finite."""
        finite = np.isfinite(self.positions).all(axis=(1, 2))
        return finite & np.isfinite(self.velocities).all(axis=(1, 2))


def check_state(state: State, shape: tuple[int, int, int], writeable: bool = True) -> None:
    """`ValueError` naming the array of `state` that compiled code could not use safely:
    not a C-contiguous float64 ndarray of `shape` (worlds, points, 2); and, when
    `writeable` (the caller writes them in place), read-only or sharing memory with the
    other one."""
    arrays = (("positions", state.positions), ("velocities", state.velocities))
    for name, array in arrays:
        if not isinstance(array, np.ndarray):
            raise ValueError(f"state {name} must be a numpy array, got {type(array).__name__}")
    if state.positions.shape != shape or state.velocities.shape != shape:
        raise ValueError(
            f"state arrays must have shape {shape}, got positions {state.positions.shape} "
            f"and velocities {state.velocities.shape}"
        )
    for name, array in arrays:
        if array.dtype != np.float64 or not array.flags.c_contiguous:
            raise ValueError(f"state {name} must be a C-contiguous float64 array")
        if writeable and not array.flags.writeable:
            raise ValueError(
                f"state {name} is read-only (e.g. loaded with mmap_mode='r'); the step "
                "writes it in place: pass a writeable copy"
            )
    if writeable and np.may_share_memory(state.positions, state.velocities):
        raise ValueError("state positions and velocities must not share memory")
