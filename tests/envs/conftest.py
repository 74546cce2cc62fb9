"""Shared set-up and helpers of the environment tests.

The SDL variables are set, and DISPLAY unset, before anything can import pygame, so
every render test is headless (pygame is only imported when a `Renderer` is built).
"""

from __future__ import annotations

import os

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ["SDL_AUDIODRIVER"] = "dummy"
os.environ.pop("DISPLAY", None)
os.environ.pop("WAYLAND_DISPLAY", None)

import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)

ENV_ID = "SquishyDrop-v0"
NUM_POINTS = 25
"""Points of the default squishy (24 rim points and a hub)."""
INFO_KEYS = frozenset(
    {
        "is_success",
        "landing_error",
        "impact_speed",
        "touched_down",
        "peak_strain",
        "physics_unstable",
        "max_penetration",
    }
)
REWARD_RANGE = (-40.05, 30.0)
"""Bounds of one step's reward, as documented in SquishyDropEnv's docstring."""

CONFIGS = [
    pytest.param({}, id="centroid-full"),
    pytest.param({"action_mode": "points"}, id="points-full"),
    pytest.param({"obs_mode": "positions"}, id="centroid-positions"),
    pytest.param({"action_mode": "points", "obs_mode": "positions"}, id="points-positions"),
    pytest.param({"num_pegs": 2, "wind": 3.0}, id="pegs-wind"),
]
"""Env keyword arguments that every kind of test should hold for."""


# --- warnings ----------------------------------------------------------------------


@contextmanager
def no_warnings() -> Iterator[list[warnings.WarningMessage]]:
    """Record every warning in the block, then fail listing them if there were any."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield caught
    messages = [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught]
    assert not messages, "unexpected warnings:\n" + "\n".join(messages)


# --- observations and controllers --------------------------------------------------


def centroid_velocity(obs: np.ndarray, num_points: int = NUM_POINTS) -> np.ndarray:
    """m/s (2,): the mean point velocity, read back from a "full" observation."""
    velocities = np.asarray(obs[2 * num_points : 4 * num_points], dtype=np.float64)
    return velocities.reshape(num_points, 2).mean(axis=0) * 10.0


def braking_action(obs: np.ndarray) -> np.ndarray:
    """Centroid action that holds the descent at about 0.8 m/s, no horizontal push
    (1/1.5 of a full action balances the squishy's weight)."""
    vy = centroid_velocity(obs)[1]
    return np.array([0.0, np.clip(1.0 / 1.5 + 0.8 * (-0.8 - vy), -1.0, 1.0)], dtype=np.float32)


def zero_action(obs: np.ndarray) -> np.ndarray:
    return np.zeros(2, dtype=np.float32)


def run_episode(
    env: gym.Env,
    policy: Callable[[np.ndarray], np.ndarray],
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int = 10_000,
) -> dict[str, Any]:
    """One episode to its end: the steps, the return and the last step's outputs."""
    obs, _ = env.reset(seed=seed, options=options)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        if terminated or truncated or steps >= max_steps:
            return {
                "steps": steps,
                "return": total,
                "reward": reward,
                "terminated": terminated,
                "truncated": truncated,
                "info": info,
                "obs": obs,
            }


# --- vector infos ------------------------------------------------------------------


def masked_infos(info: dict[str, Any], num_envs: int) -> dict[str, Any]:
    """A vector env's info dict as {key: (mask, values where mask)}, recursively for
    nested dicts ("final_info"), so two envs compare on what they report, not on the
    filler in masked-off slots or on keys whose mask is all False."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = np.asarray(info.get(f"_{key}", np.ones(num_envs, dtype=bool)), dtype=bool)
        if not mask.any():
            continue
        if isinstance(value, dict):
            out[key] = (mask, masked_infos(value, num_envs))
        elif key == "final_obs":
            out[key] = (mask, [np.asarray(value[i]) for i in np.flatnonzero(mask)])
        else:
            out[key] = (mask, np.asarray(value)[mask])
    return out


def assert_infos_equal(ours: dict[str, Any], reference: dict[str, Any], where: str = "") -> None:
    """Exact equality (values, dtypes and masks) of two `masked_infos` results."""
    assert set(ours) == set(reference), f"{where}: info keys {sorted(ours)} != {sorted(reference)}"
    for key in reference:
        mask_a, a = ours[key]
        mask_b, b = reference[key]
        assert np.array_equal(mask_a, mask_b), f"{where}: mask of {key!r}: {mask_a} != {mask_b}"
        if isinstance(b, dict):
            assert_infos_equal(a, b, f"{where}[{key}]")
        elif isinstance(b, list):
            assert len(a) == len(b)
            for x, y in zip(a, b, strict=True):
                assert x.dtype == y.dtype and np.array_equal(x, y), f"{where}: {key!r} differs"
        else:
            assert a.dtype == b.dtype, f"{where}: dtype of {key!r}: {a.dtype} != {b.dtype}"
            assert np.array_equal(a, b), f"{where}: {key!r}: {a} != {b}"


# --- fixtures ----------------------------------------------------------------------


@pytest.fixture
def make_env() -> Iterator[Callable[..., gym.Env]]:
    """`gym.make(ENV_ID, **kwargs)`, closed after the test."""
    made: list[gym.Env] = []

    def factory(**kwargs: Any) -> gym.Env:
        env = gym.make(ENV_ID, **kwargs)
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()


@pytest.fixture
def make_vec() -> Iterator[Callable[..., gym.vector.VectorEnv]]:
    """`gym.make_vec(ENV_ID, num_envs, **kwargs)`, closed after the test."""
    made: list[gym.vector.VectorEnv] = []

    def factory(num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
        env = gym.make_vec(ENV_ID, num_envs=num_envs, **kwargs)
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()
