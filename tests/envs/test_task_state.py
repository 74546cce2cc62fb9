"""The task's state at the boundary into compiled code: it cannot be replaced, and arrays
put in it by hand are checked before the compiled step uses them (docs/reliability.md,
"The boundary into compiled code")."""

from __future__ import annotations

import numpy as np
import pytest

from tests.isolated import raises_in_subprocess


def test_the_task_state_cannot_be_replaced_and_its_arrays_are_checked():
    # Before: a State of another shape put in the task's place crashed the next step.
    raises_in_subprocess(
        """
import gymnasium as gym
import numpy as np
import squishy_env
from squishy_env.physics import State

env = gym.make("SquishyDrop-v0")
env.reset(seed=0)
task = env.unwrapped.task
try:
    task.state = State(np.zeros((1, 3, 2)), np.zeros((1, 3, 2)))
except AttributeError as error:
    assert "state" in str(error), error
else:
    raise AssertionError("the task's state was replaced")
task.state.positions = np.zeros((1, 3, 2))
env.step(np.zeros(2, dtype=np.float32))
""",
        ValueError,
        "state arrays must have shape (1, 25, 2)",
    )


def test_task_state_arrays_given_by_hand_are_checked_once_and_then_stepped(make_env):
    env = make_env()
    env.reset(seed=0)
    task = env.unwrapped.task
    moved = task.state.positions + np.array([1.0, 0.0])  # 1 m to the right
    task.state.positions = moved
    observation, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert task.state.positions is moved
    centroid_x = moved[0, task.points, 0].mean()
    assert (observation[0:50:2].mean() + 1.0) / 2.0 * 10.0 == pytest.approx(centroid_x, abs=1e-4)
    task.state.velocities = np.asfortranarray(np.zeros((1, 25, 2)))
    with pytest.raises(ValueError, match="state velocities must be a C-contiguous float64"):
        env.step(np.zeros(2, dtype=np.float32))
