"""Long random rollouts through `gym.make` and its default wrappers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from tests.envs.conftest import REWARD_RANGE, no_warnings


def _random_rollout(env, steps: int, seed: int) -> dict[str, int]:
    """`steps` random steps, resetting on every episode end; asserts each output."""
    env.action_space.seed(seed)
    space = env.observation_space
    obs, _ = env.reset(seed=seed)
    assert space.contains(obs)
    counts = {"terminated": 0, "truncated": 0, "episodes": 0, "max_length": 0}
    length = 0
    for t in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        length += 1
        assert space.contains(obs), f"step {t}: observation outside {space}"
        assert np.isfinite(obs).all(), f"step {t}: non-finite observation"
        assert math.isfinite(reward), f"step {t}: reward {reward}"
        assert REWARD_RANGE[0] <= reward <= REWARD_RANGE[1], f"step {t}: reward {reward}"
        for key, value in info.items():
            assert math.isfinite(value), f"step {t}: info[{key!r}] = {value}"
        assert not info["physics_unstable"], f"step {t}: unstable under random actions"
        if terminated or truncated:
            counts["terminated"] += terminated
            counts["truncated"] += truncated
            counts["episodes"] += 1
            counts["max_length"] = max(counts["max_length"], length)
            length = 0
            obs, _ = env.reset()
            assert space.contains(obs)
    return counts


def _assert_default_wrappers(env) -> None:
    layers = []
    while hasattr(env, "env"):
        layers.append(type(env))
        env = env.env
    for wrapper in (TimeLimit, OrderEnforcing, PassiveEnvChecker):
        assert wrapper in layers, f"{wrapper.__name__} missing from {layers}"


@pytest.mark.parametrize("action_mode", ["centroid", "points"])
def test_ten_thousand_random_steps(make_env, action_mode):
    with no_warnings():
        env = make_env(action_mode=action_mode)
        _assert_default_wrappers(env)
        counts = _random_rollout(env, 10_000, seed=0)
    # Episodes last at most 500 steps (TimeLimit), so 10,000 steps hold at least 20.
    assert counts["episodes"] >= 19, counts
    assert counts["max_length"] <= 500, counts
    if action_mode == "centroid":
        # Random pushes of the whole squishy keep some episodes going to the time limit;
        # random forces per point mostly cancel, and static friction holds the landed
        # squishy still (it settles every episode).
        assert counts["truncated"] > 0, counts


@pytest.mark.slow
@pytest.mark.parametrize(
    "kwargs",
    [
        {"num_pegs": 8, "wind": 5.0},
        {"action_mode": "points", "obs_mode": "positions", "num_pegs": 3},
    ],
)
def test_fifty_thousand_random_steps_with_pegs_and_wind(make_env, kwargs):
    with no_warnings():
        env = make_env(**kwargs)
        counts = _random_rollout(env, 50_000, seed=1)
    assert counts["episodes"] >= 99, counts
