"""Policies for evaluation and recording, each a function of a batch of observations.

`load_policy("random" | "heuristic" | RUN_DIR, env_kwargs, seed)` returns a
`BatchPolicy`: observations (N, obs_dim) float32 -> actions (N, act_dim) float32.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)
from agents.heuristic import heuristic_actions

BatchPolicy = Callable[[np.ndarray], np.ndarray]


def load_policy(name: str, env_kwargs: dict[str, Any] | None = None, seed: int = 0) -> BatchPolicy:
    """The policy called `name` for SquishyDrop-v0 made with `env_kwargs`.

    A run directory must hold `final_model.zip` (and `vecnormalize.pkl` if it was
    trained with normalisation); a model whose spaces differ from the env's is refused
    with a `ValueError` saying how.
    """
    env = gym.make("SquishyDrop-v0", **(env_kwargs or {}))
    observation_space, action_space = env.observation_space, env.action_space
    task = env.unwrapped.task
    env.close()
    if name == "random":
        rng = np.random.default_rng(seed)
        return lambda obs: rng.uniform(-1.0, 1.0, (len(obs), *action_space.shape)).astype(
            np.float32
        )
    if name == "heuristic":
        if task.config.obs_mode != "full" or task.config.action_mode != "centroid":
            raise ValueError("the heuristic needs obs_mode='full' and action_mode='centroid'")
        return lambda obs: heuristic_actions(obs, task.num_points, tuple(task.arena))
    return _trained_policy(Path(name), observation_space, action_space)


def _trained_policy(run_dir: Path, observation_space, action_space) -> BatchPolicy:
    from stable_baselines3 import PPO

    model_path = run_dir / "final_model.zip"
    if not model_path.is_file():
        raise ValueError(
            f"policy {str(run_dir)!r}: expected 'random', 'heuristic' or a run directory "
            f"holding final_model.zip"
        )
    model = PPO.load(str(model_path), device="cpu")
    for kind, model_space, env_space in (
        ("observation", model.observation_space, observation_space),
        ("action", model.action_space, action_space),
    ):
        if model_space.shape != env_space.shape:
            raise ValueError(
                f"policy {str(run_dir)!r} was trained with {kind} space {model_space}, but the "
                f"env has {env_space}: evaluate with the env_kwargs it was trained with"
            )
    stats_path = run_dir / "vecnormalize.pkl"
    normalizer = None
    if stats_path.is_file():
        with stats_path.open("rb") as file:
            normalizer = pickle.load(file)

    def act(obs: np.ndarray) -> np.ndarray:
        if normalizer is not None:
            obs = normalizer.normalize_obs(obs)
        # Row by row: torch rounds a batched matrix product differently with the batch
        # size, and an episode's actions must not depend on how many run beside it.
        actions = [model.predict(row, deterministic=True)[0] for row in obs]
        return np.asarray(actions, dtype=np.float32).reshape(len(obs), -1)

    return act
