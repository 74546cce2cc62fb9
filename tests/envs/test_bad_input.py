"""Bad input gets a ValueError that says what was wrong."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from tests.envs.conftest import ENV_ID


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(3, dtype=np.float32), r"shape.*\(2,\).*\(3,\)"),
        (np.zeros((1, 2), dtype=np.float32), r"shape.*\(2,\).*\(1, 2\)"),
        (np.zeros((2, 1), dtype=np.float32), r"\(2, 1\)"),
        (np.float32(0.0), r"shape.*\(\)"),
        ([0.0], r"\(1,\)"),
        (np.array([np.nan, 0.0], dtype=np.float32), "finite"),
        (np.array([0.0, np.inf], dtype=np.float32), "finite"),
        (np.array([-np.inf, 0.0]), "finite"),
    ],
)
def test_bad_action_raises(make_env, action, match):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    with pytest.raises(ValueError, match=match):
        env.unwrapped.step(action)


def test_bad_action_does_not_advance_the_env(make_env):
    env = make_env()
    env.reset(seed=0)
    task = env.unwrapped.task
    before = task.state.positions.copy()
    with pytest.raises(ValueError):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    assert np.array_equal(task.state.positions, before)


def test_points_mode_wants_one_force_per_point(make_env):
    env = make_env(action_mode="points")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(50,\).*\(2,\)"):
        env.step(np.zeros(2, dtype=np.float32))


def test_out_of_range_actions_are_clipped_not_refused(make_env):
    big, unit = make_env(), make_env()
    big.reset(seed=1)
    unit.reset(seed=1)
    for _ in range(50):
        a = big.step(np.array([7.0, -3.0], dtype=np.float32))
        b = unit.step(np.array([1.0, -1.0], dtype=np.float32))
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]


def test_unknown_make_argument_is_named():
    with pytest.raises(ValueError, match="'gravity'"):
        gym.make(ENV_ID, gravity=3.0)
    with pytest.raises(ValueError, match="'gravity'"):
        gym.make_vec(ENV_ID, num_envs=2, gravity=3.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"action_mode": "joints"}, "action_mode"),
        ({"action_mode": None}, "action_mode"),
        ({"obs_mode": "pixels"}, "obs_mode"),
        ({"num_pegs": -1}, "num_pegs"),
        ({"num_pegs": 9}, "num_pegs"),
        ({"num_pegs": 1.5}, "num_pegs"),
        ({"num_pegs": "2"}, "num_pegs"),
        ({"num_pegs": True}, "num_pegs"),
        ({"wind": -1.0}, "wind"),
        ({"wind": float("nan")}, "wind"),
        ({"wind": float("inf")}, "wind"),
        ({"wind": "3"}, "wind"),
        ({"scene": "no_such_scene"}, "no_such_scene"),
    ],
)
def test_bad_make_values_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, **kwargs)
    with pytest.raises(ValueError, match=match):
        gym.make_vec(ENV_ID, num_envs=2, **kwargs)


def test_bad_render_mode_raises():
    # gym.make warns about an undeclared render mode before the env refuses it.
    with pytest.warns(UserWarning, match="render_mode"), pytest.raises(ValueError, match="ansi"):
        gym.make(ENV_ID, render_mode="ansi")


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"spawn_height": 3.0}, "'spawn_height'"),
        ({"spawn_x": 100.0}, "spawn_x"),
        ({"spawn_x": "left"}, "spawn_x"),
        ({"pad_x": float("nan")}, "pad_x"),
        ({"pad_x": True}, "pad_x"),
        ({"spawn_velocity": (1.0,)}, "spawn_velocity"),
        ({"spawn_velocity": (float("inf"), 0.0)}, "spawn_velocity"),
    ],
)
def test_bad_reset_option_raises(make_env, make_vec, options, match):
    env = make_env()
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)
    vec = make_vec(2)
    with pytest.raises(ValueError, match=match):
        vec.reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("shape", "match"),
    [((4,), r"\(4,\)"), ((3, 2), r"\(3, 2\)"), ((4, 3), r"\(4, 3\)"), ((2,), r"\(2,\)")],
)
def test_vector_env_bad_action_shape_raises(make_vec, shape, match):
    env = make_vec(4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(4, 2\).*" + match):
        env.step(np.zeros(shape, dtype=np.float32))


def test_vector_env_non_finite_action_raises(make_vec):
    env = make_vec(3)
    env.reset(seed=0)
    action = np.zeros((3, 2), dtype=np.float32)
    action[1, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        env.step(action)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps"),
        ({"num_envs": 2, "render_mode": "ansi"}, "rgb_array"),
    ],
)
def test_vector_env_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make_vec(ENV_ID, **kwargs)


def test_vector_env_wrong_number_of_seeds_raises(make_vec):
    env = make_vec(3)
    with pytest.raises(ValueError, match="3 seeds"):
        env.reset(seed=[1, 2])


def test_reset_options_accept_numpy_scalars(make_env):
    env = make_env()
    obs, _ = env.reset(seed=0)
    pad_x = (obs[-2] + 1.0) / 2.0 * 10.0  # np.float32: the pad centre from the obs
    env.reset(seed=0, options={"spawn_x": pad_x, "pad_x": np.float32(5.0)})
    assert env.unwrapped.task.pad_x[0] == 5.0


def test_make_accepts_numpy_scalars():
    env = gym.make(ENV_ID, num_pegs=np.int64(2), wind=np.float32(1.5))
    env.close()


def test_bool_wind_is_refused():
    with pytest.raises(ValueError, match="wind"):
        gym.make(ENV_ID, wind=True)
