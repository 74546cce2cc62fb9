"""A scripted SquishyDrop controller: the bar a learned policy has to clear.

PD control of the centroid: horizontally toward the pad, vertically onto a descent
speed that shrinks with height, so the squishy brakes before it touches down. It reads
only the observation (default `obs_mode="full"`, `action_mode="centroid"`).
"""

from __future__ import annotations

import numpy as np

from squishy_env.task import FORCE_PER_WEIGHT, PAD_HEIGHT, VELOCITY_SCALE

HORIZONTAL_GAIN = 0.8
"""Action per metre of horizontal error."""
HORIZONTAL_DAMPING = 1.2
"""Action per m/s of horizontal speed."""
VERTICAL_GAIN = 0.8
"""Action per m/s of descent-speed error."""
BRAKING = 0.25
"""Deceleration the descent profile plans for, in g: well inside what a full action gives."""
FINAL_DESCENT_SPEED = 0.3
"""m/s: the speed the profile allows just above the ground."""
MAX_DESCENT_SPEED = 4.0
"""m/s."""
BODY_RADIUS = 0.5
"""m: the default squishy's radius (the profile aims the rim, not the centre, at the pad)."""


def heuristic_actions(
    observations: np.ndarray, num_points: int, arena: tuple[float, float] = (10.0, 7.5)
) -> np.ndarray:
    """Actions (N, 2) float32 in [-1, 1] for observations (N, 4 * num_points + 2)."""
    observations = np.atleast_2d(observations)
    size = np.asarray(arena)
    n = num_points
    positions = (observations[:, : 2 * n].reshape(-1, n, 2) + 1.0) / 2.0 * size
    velocities = observations[:, 2 * n : 4 * n].reshape(-1, n, 2) * VELOCITY_SCALE
    pad_x = (observations[:, 4 * n] + 1.0) / 2.0 * size[0]
    centroid, velocity = positions.mean(axis=1), velocities.mean(axis=1)

    error = pad_x - centroid[:, 0]
    push_x = HORIZONTAL_GAIN * error - HORIZONTAL_DAMPING * velocity[:, 0]
    height = np.maximum(centroid[:, 1] - PAD_HEIGHT - BODY_RADIUS, 0.0)
    # v^2 = 2 a h: the fastest descent from which braking at BRAKING g still stops in time.
    descent = np.sqrt(2.0 * BRAKING * 9.81 * height) + FINAL_DESCENT_SPEED
    descent = np.minimum(descent, MAX_DESCENT_SPEED)
    # Far off target and low: hover-ish descent, so it arrives above the pad first.
    descent = np.where((np.abs(error) > 0.6) & (height < 1.5), FINAL_DESCENT_SPEED, descent)
    push_y = 1.0 / FORCE_PER_WEIGHT + VERTICAL_GAIN * (-descent - velocity[:, 1])
    return np.clip(np.stack([push_x, push_y], axis=1), -1.0, 1.0).astype(np.float32)
