"""Train PPO on SquishyDrop-v0, headless, from a YAML config.

    python -m agents.train_ppo --config configs/ppo_squishydrop.yaml [--seed S]
        [--total-timesteps N] [--n-envs N] [--vec-env native|dummy|subproc]
        [--run-dir runs/NAME] [--resume runs/NAME]

A run directory ends up holding: `final_model.zip`, `vecnormalize.pkl`, `config.yaml`
(the resolved config), `metrics.json`, `checkpoints/` (model and VecNormalize stats),
`eval/` (EvalCallback's log and best model), `tb/` (TensorBoard) and `episodes.gif`
(evaluation episodes rendered with rgb_array). Every file is written to a temporary
name and renamed, so a killed run never leaves a half-written model. Ctrl-C saves a
checkpoint first; `--resume` continues from the latest one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)
from agents.config import TrainConfig, load_config, parse_config

CHECKPOINT_PATTERN = re.compile(r"model_(\d+)_steps\.zip$")


# --- atomic files ------------------------------------------------------------------


def replace_atomically(write, path: Path) -> None:
    """Call write(temporary_path), then rename it to `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    write(partial)
    # SB3 appends .zip to a model path that lacks it.
    written = partial if partial.exists() else partial.with_name(partial.name + ".zip")
    os.replace(written, path)


def save_model(model, path: Path) -> None:
    replace_atomically(lambda p: model.save(str(p)), path)


def save_vecnormalize(venv, path: Path) -> None:
    replace_atomically(lambda p: venv.save(str(p)), path)


def write_text(path: Path, text: str) -> None:
    replace_atomically(lambda p: p.write_text(text), path)


# --- environments --------------------------------------------------------------------


def make_vec_env(config: TrainConfig, n_envs: int, seed: int, render_mode: str | None = None):
    """An SB3 VecEnv of `n_envs` worlds, seeded seed + i, with episode statistics."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    from agents.sb3_vec_env import SquishyDropSB3VecEnv

    kwargs = {"max_episode_steps": config.max_episode_steps, **config.env_kwargs}
    if config.vec_env == "native":
        venv = SquishyDropSB3VecEnv(n_envs, seed=seed, render_mode=render_mode, **kwargs)
        return VecMonitor(venv, info_keywords=("is_success",))
    vec_cls = DummyVecEnv if config.vec_env == "dummy" else SubprocVecEnv
    return sb3_make_vec_env(
        f"squishy_env:{config.env_id}",
        n_envs=n_envs,
        seed=seed,
        vec_env_cls=vec_cls,
        env_kwargs={"render_mode": render_mode, **kwargs},
        monitor_kwargs={"info_keywords": ("is_success",)},
    )


def policy_kwargs(config: TrainConfig) -> dict[str, Any]:
    import torch

    activations = {
        "tanh": torch.nn.Tanh,
        "relu": torch.nn.ReLU,
        "elu": torch.nn.ELU,
        "leaky_relu": torch.nn.LeakyReLU,
        "gelu": torch.nn.GELU,
        "silu": torch.nn.SiLU,
    }
    kwargs = dataclasses.asdict(config.policy_kwargs)
    kwargs["activation_fn"] = activations[kwargs["activation_fn"]]
    return kwargs


# --- callbacks -------------------------------------------------------------------------


def make_callbacks(config: TrainConfig, run_dir: Path, eval_env):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

    class AtomicCheckpoint(BaseCallback):
        """Save the model and VecNormalize stats every `save_freq` env steps."""

        def __init__(self, save_freq: int) -> None:
            super().__init__()
            self.save_freq = save_freq
            self.next_save = save_freq

        def _init_callback(self) -> None:
            # self.num_timesteps is only set once training starts; the model knows already.
            self.next_save = (self.model.num_timesteps // self.save_freq + 1) * self.save_freq

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_save:
                save_checkpoint(self.model, run_dir)
                self.next_save += self.save_freq
            return True

    evaluate = EvalCallback(
        eval_env,
        n_eval_episodes=config.eval_episodes,
        eval_freq=max(config.eval_freq // config.n_envs, 1),
        log_path=str(run_dir / "eval"),
        best_model_save_path=str(run_dir / "eval"),
        deterministic=True,
        verbose=0,
    )
    return CallbackList([AtomicCheckpoint(config.checkpoint_freq), evaluate]), evaluate


def save_checkpoint(model, run_dir: Path) -> Path:
    path = run_dir / "checkpoints" / f"model_{model.num_timesteps}_steps.zip"
    save_model(model, path)
    if model.get_vec_normalize_env() is not None:
        save_vecnormalize(
            model.get_vec_normalize_env(),
            run_dir / "checkpoints" / f"vecnormalize_{model.num_timesteps}_steps.pkl",
        )
    return path


def latest_checkpoint(run_dir: Path) -> tuple[Path, int] | None:
    found = [
        (path, int(match.group(1)))
        for path in (run_dir / "checkpoints").glob("model_*_steps.zip")
        if (match := CHECKPOINT_PATTERN.search(path.name))
    ]
    return max(found, key=lambda item: item[1]) if found else None


# --- the run -----------------------------------------------------------------------------


def train(config: TrainConfig, run_dir: Path, resume: bool = False) -> dict[str, Any]:
    """Train, save everything into `run_dir`, and return the metrics."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    run_dir.mkdir(parents=True, exist_ok=True)
    write_text(run_dir / "config.yaml", yaml.safe_dump(config.to_yaml_entry(), sort_keys=False))
    env = make_vec_env(config, config.n_envs, config.seed)
    eval_env = make_vec_env(config, min(config.eval_episodes, 64), config.eval_seed)
    checkpoint = latest_checkpoint(run_dir) if resume else None
    if resume and checkpoint is None:
        raise ValueError(f"--resume: no checkpoint in {run_dir / 'checkpoints'}")
    if config.normalize:
        if checkpoint is not None:
            stats = run_dir / "checkpoints" / f"vecnormalize_{checkpoint[1]}_steps.pkl"
            env = VecNormalize.load(str(stats), env)
        else:
            env = VecNormalize(env, gamma=config.ppo.gamma)
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False, gamma=config.ppo.gamma)
    if checkpoint is not None:
        model = PPO.load(
            str(checkpoint[0]), env=env, device=config.device, tensorboard_log=str(run_dir / "tb")
        )
    else:
        model = PPO(
            config.policy,
            env,
            seed=config.seed,
            device=config.device,
            tensorboard_log=str(run_dir / "tb"),
            policy_kwargs=policy_kwargs(config),
            verbose=0,
            **dataclasses.asdict(config.ppo),
        )
    callbacks, evaluation = make_callbacks(config, run_dir, eval_env)
    remaining = config.n_timesteps - model.num_timesteps
    start = time.perf_counter()
    try:
        if remaining > 0:
            model.learn(
                remaining,
                callback=callbacks,
                progress_bar=True,
                reset_num_timesteps=checkpoint is None,
                tb_log_name="ppo",
            )
    except KeyboardInterrupt:
        path = save_checkpoint(model, run_dir)
        print(f"\ninterrupted: checkpoint saved to {path}; continue with --resume {run_dir}")
        raise
    wall = time.perf_counter() - start
    save_model(model, run_dir / "final_model.zip")
    if config.normalize:
        save_vecnormalize(env, run_dir / "vecnormalize.pkl")
    from agents.evaluate import evaluate

    final = evaluate(
        str(run_dir), config.eval_episodes, config.eval_seed, config.env_kwargs,
        config.max_episode_steps,
    )  # fmt: skip
    metrics = {
        "timesteps": int(model.num_timesteps),
        "wall_seconds_this_session": round(wall, 1),
        "seed": config.seed,
        "final_evaluation": final,
        "eval_timesteps": [int(t) for t in evaluation.evaluations_timesteps],
        "eval_success_rates": [float(np.mean(s)) for s in evaluation.evaluations_successes],
    }
    write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2))
    if config.video_episodes > 0:
        from agents.policies import load_policy
        from agents.video import record_episodes, write_gif

        policy = load_policy(str(run_dir), config.env_kwargs)
        frames = record_episodes(
            lambda obs: policy(obs[None])[0], config.video_episodes, config.eval_seed,
            max_episode_steps=config.max_episode_steps, **config.env_kwargs,
        )  # fmt: skip
        write_gif(frames, run_dir / "episodes.gif", fps=30)
    env.close()
    eval_env.close()
    return metrics


def resolve(args: argparse.Namespace) -> tuple[TrainConfig, Path, bool]:
    """The config and run directory from the command line (overrides applied)."""
    if args.resume is not None:
        run_dir = Path(args.resume)
        config_path = run_dir / "config.yaml"
        if not config_path.is_file():
            raise ValueError(f"--resume: {config_path} does not exist")
        config = load_config(config_path)
    else:
        config = load_config(args.config)
    overrides = {
        "seed": args.seed,
        "n_timesteps": args.total_timesteps,
        "n_envs": args.n_envs,
        "vec_env": args.vec_env,
    }
    entry = config.to_yaml_entry()
    entry[config.env_id].update({k: v for k, v in overrides.items() if v is not None})
    config = parse_config(entry)
    if args.resume is None:
        run_dir = Path(args.run_dir or f"runs/ppo_seed{config.seed}")
    return config, run_dir, args.resume is not None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="train_ppo", description=__doc__.split("\n")[0])
    parser.add_argument("--config", default="configs/ppo_squishydrop.yaml", help="YAML config")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--total-timesteps", type=int, help="override n_timesteps")
    parser.add_argument("--n-envs", type=int, help="override n_envs")
    parser.add_argument(
        "--vec-env", choices=["native", "dummy", "subproc"], help="override vec_env"
    )
    parser.add_argument("--run-dir", help="where to write the run (default runs/ppo_seed{S})")
    parser.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its checkpoint")
    args = parser.parse_args(argv)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        config, run_dir, resume = resolve(args)
        metrics = train(config, run_dir, resume)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print(json.dumps(metrics, indent=2))
    print(f"run saved in {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
