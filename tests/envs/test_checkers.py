"""Gymnasium's and Stable-Baselines3's env checkers, with warnings as failures."""

from __future__ import annotations

import itertools
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from tests.envs.conftest import CONFIGS, ENV_ID, INFO_KEYS, no_warnings

GYM_CHECK_CASES = [
    pytest.param(render_mode, kwargs, id=f"{render_mode}-{'-'.join(map(str, kwargs.values()))}")
    for render_mode, kwargs in itertools.product(
        [None, "rgb_array", "human"],
        [
            {"action_mode": action_mode, "obs_mode": obs_mode, **extra}
            for action_mode, obs_mode, extra in itertools.product(
                ["centroid", "points"], ["full", "positions"], [{}, {"num_pegs": 2, "wind": 3.0}]
            )
        ],
    )
]


@pytest.mark.parametrize(("render_mode", "kwargs"), GYM_CHECK_CASES)
def test_gymnasium_check_env_passes_with_warnings_as_errors(render_mode, kwargs):
    env = gym.make(ENV_ID, render_mode=render_mode, **kwargs)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            gym_check_env(env.unwrapped, skip_render_check=False, skip_close_check=False)
    finally:
        env.close()


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_sb3_check_env_emits_no_warning(kwargs):
    env = gym.make(ENV_ID, **kwargs)
    try:
        with no_warnings():
            sb3_check_env(env, warn=True)
    finally:
        env.close()


def _assert_plain_info(info: dict) -> None:
    assert set(info) == INFO_KEYS
    for key, value in info.items():
        expected = bool if key in {"is_success", "touched_down", "physics_unstable"} else float
        assert type(value) is expected, f"info[{key!r}] is {type(value).__name__}"


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_step_returns_plain_python_types(make_env, kwargs):
    """Reward a Python float, flags Python bools, info values Python scalars, through
    a whole episode (pushed down hard) and its last step."""
    env = make_env(**kwargs)
    obs, info = env.reset(seed=11)
    assert info == {}
    assert obs.dtype == np.float32
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    action[1::2] = -1.0  # every y component: push down
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        assert type(reward) is float
        assert type(terminated) is bool and type(truncated) is bool
        assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
        _assert_plain_info(info)
    assert steps <= 500


def test_unstable_step_returns_plain_python_types(make_env):
    env = make_env()
    env.reset(seed=0)
    env.unwrapped.task.state.velocities[:] = np.nan
    _, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    _assert_plain_info(info)
