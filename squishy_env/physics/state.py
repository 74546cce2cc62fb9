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
