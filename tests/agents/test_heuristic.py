"""The scripted controller solves SquishyDrop-v0 and random actions do not."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import squishy_env  # noqa: F401
from agents.heuristic import heuristic_actions

EPISODES = 50


def first_episode_outcomes(policy, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Success and return of the first episode of each of EPISODES worlds (seeds
    seed .. seed + EPISODES - 1), run side by side in the vector env."""
    envs = gym.make_vec("SquishyDrop-v0", num_envs=EPISODES)
    obs, _ = envs.reset(seed=seed)
    finished = np.zeros(EPISODES, dtype=bool)
    success = np.zeros(EPISODES, dtype=bool)
    returns = np.zeros(EPISODES)
    while not finished.all():
        obs, reward, terminated, truncated, info = envs.step(policy(obs))
        returns[~finished] += reward[~finished]
        done = (terminated | truncated) & ~finished
        success[done] = info["is_success"][done]
        finished |= done
    envs.close()
    return success, returns


def test_heuristic_lands_far_more_often_than_random():
    num_points = gym.make("SquishyDrop-v0").unwrapped.task.num_points
    heuristic_success, heuristic_returns = first_episode_outcomes(
        lambda obs: heuristic_actions(obs, num_points)
    )
    rng = np.random.default_rng(0)
    random_success, random_returns = first_episode_outcomes(
        lambda obs: rng.uniform(-1.0, 1.0, (len(obs), 2)).astype(np.float32)
    )
    assert heuristic_success.mean() >= 0.9
    assert random_success.mean() <= 0.1
    assert heuristic_returns.mean() > gym.spec("SquishyDrop-v0").reward_threshold
    assert random_returns.mean() < 0.0
