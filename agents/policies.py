"""Policies for evaluation and recording, each a function of a batch of observations.

`load_policy("random" | "heuristic" | RUN_DIR, env_kwargs, seed)` returns a
`BatchPolicy`: observations (N, obs_dim) float32 -> actions (N, act_dim) float32.
`trained_env(name)` says what the policy was trained on: a run's env kwargs, episode
length and normalisation statistics, read from the run's resolved `config.yaml`.

A run directory must hold `final_model.zip` and `config.yaml`; a run without
`config.yaml` is refused, since nothing else says which env, env kwargs and
normalisation its model was trained with (a model of another env with the same spaces
would otherwise act, meaninglessly, without a word). A run trained with
`normalize: true` must hold its `vecnormalize.pkl`: evaluated without it, the policy
would see unnormalised observations and do worse, silently. Every refusal, and a
damaged file, is a `ValueError` naming the run and the file.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)
from agents.config import TrainConfig, load_config
from agents.heuristic import heuristic_actions

BatchPolicy = Callable[[np.ndarray], np.ndarray]
SCRIPTED = ("random", "heuristic")
DEFAULT_MAX_EPISODE_STEPS = 500
"""SquishyDrop-v0's registered episode length: what the scripted policies run with."""
EVALUATION_KEYS = ("normalize", "max_episode_steps", "env_kwargs")
"""The keys of a run's config.yaml that say how to evaluate it (besides the env id)."""
Loaded = TypeVar("Loaded")


@dataclass(frozen=True)
class TrainedEnv:
    """The env a policy was trained on."""

    env_kwargs: dict[str, Any]
    max_episode_steps: int
    normalization: Path | None
    """The VecNormalize statistics its observations go through; None if none."""


def trained_env(name: str) -> TrainedEnv | None:
    """The env run `name` was trained on (its config.yaml); None for a scripted policy."""
    if name in SCRIPTED:
        return None
    run_dir = Path(name)
    config = run_config(run_dir)
    stats = run_dir / "vecnormalize.pkl" if config.normalize else None
    return TrainedEnv(config.env_kwargs, config.max_episode_steps, stats)


def default_env(trained: TrainedEnv | None) -> dict[str, Any]:
    """The env kwargs and max episode steps a policy runs on unless told otherwise:
    those it was trained on (`trained_env`), or {} and 500 for a scripted policy (None)."""
    if trained is None:
        return {"env_kwargs": {}, "max_episode_steps": DEFAULT_MAX_EPISODE_STEPS}
    return {"env_kwargs": trained.env_kwargs, "max_episode_steps": trained.max_episode_steps}


def run_config(run_dir: Path) -> TrainConfig:
    """What a run's config.yaml says about evaluating it; ValueError if it is not a
    finished run of this project's env."""
    if not (run_dir / "final_model.zip").is_file():
        unfinished = (
            f" (it has checkpoints: continue it with python -m agents.train_ppo --resume {run_dir})"
            if (run_dir / "checkpoints").is_dir()
            else ""
        )
        raise ValueError(
            f"policy {str(run_dir)!r}: expected 'random', 'heuristic' or a run directory "
            f"holding final_model.zip{unfinished}"
        )
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise ValueError(
            f"policy {str(run_dir)!r}: no config.yaml, so which env, env_kwargs and "
            f"normalisation its model was trained with is unknown"
        )
    try:
        return load_config(path, keys=EVALUATION_KEYS)
    except ValueError as error:
        raise ValueError(f"policy {str(run_dir)!r}: {error}") from None


def load_policy(name: str, env_kwargs: dict[str, Any] | None = None, seed: int = 0) -> BatchPolicy:
    """The policy called `name` for SquishyDrop-v0 made with `env_kwargs` (None: those
    a run was trained with; {} for a scripted policy).

    A model whose spaces differ from the env's is refused with a `ValueError` saying how.
    """
    trained = trained_env(name)
    if env_kwargs is None:
        env_kwargs = default_env(trained)["env_kwargs"]
    env = gym.make("SquishyDrop-v0", **env_kwargs)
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
    return _trained_policy(Path(name), trained, observation_space, action_space)


def _trained_policy(
    run_dir: Path, trained: TrainedEnv, observation_space, action_space
) -> BatchPolicy:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    model = _read(run_dir / "final_model.zip", lambda path: PPO.load(str(path), device="cpu"))
    for kind, model_space, env_space in (
        ("observation", model.observation_space, observation_space),
        ("action", model.action_space, action_space),
    ):
        if model_space.shape != env_space.shape:
            raise ValueError(
                f"policy {str(run_dir)!r} was trained with {kind} space {model_space}, but the "
                f"env has {env_space}: evaluate with the env_kwargs it was trained with"
            )
    normalizer = None
    if trained.normalization is not None:
        if not trained.normalization.is_file():
            raise ValueError(
                f"policy {str(run_dir)!r}: its config.yaml says normalize: true, but "
                f"{trained.normalization.name} is missing (without it the policy would see "
                f"unnormalised observations)"
            )
        normalizer = _read(trained.normalization, _unpickle)
        if (
            not isinstance(normalizer, VecNormalize)
            or np.shape(normalizer.obs_rms.mean) != observation_space.shape
        ):
            raise ValueError(
                f"{trained.normalization}: not VecNormalize statistics of "
                f"{observation_space.shape} observations"
            )

    def act(obs: np.ndarray) -> np.ndarray:
        if normalizer is not None:
            obs = normalizer.normalize_obs(obs)
        # Row by row: torch rounds a batched matrix product differently with the batch
        # size, and an episode's actions must not depend on how many run beside it.
        actions = [model.predict(row, deterministic=True)[0] for row in obs]
        return np.asarray(actions, dtype=np.float32).reshape(len(obs), -1)

    return act


def _unpickle(path: Path) -> Any:
    with path.open("rb") as file:
        return pickle.load(file)


def _read(path: Path, read: Callable[[Path], Loaded]) -> Loaded:
    """read(path); any failure of it is a ValueError naming the file as damaged."""
    try:
        return read(path)
    except Exception as error:  # a truncated zip or pickle can fail in almost any way
        raise ValueError(
            f"{path} cannot be read, it is damaged ({type(error).__name__}: {error})"
        ) from None
