"""Train PPO on SquishyDrop-v0, headless, from a YAML config.

    python -m agents.train_ppo --config configs/ppo_squishydrop.yaml [--seed S]
        [--total-timesteps N] [--n-envs N] [--vec-env native|dummy|subproc]
        [--run-dir runs/NAME]
    python -m agents.train_ppo --resume runs/NAME [--total-timesteps N] [...]

A run directory ends up holding: `final_model.zip`, `vecnormalize.pkl`, `config.yaml`
(the resolved config), `metrics.json`, `checkpoints/` (each checkpoint a directory
holding the model, its VecNormalize statistics and a manifest: `agents.checkpoints`),
`eval/` (EvalCallback's log and best model), `tb/` (TensorBoard) and `episodes.gif`
(evaluation episodes rendered with rgb_array). Every file is written to a temporary
name, flushed and renamed, so a killed run never leaves a half-written file; the final
model is written after its statistics, so a run holding `final_model.zip` has them.

At a terminal a progress bar shows how far training is; otherwise (under `nohup`, in CI,
piped to a file) a plain line at most every 10 s gives the steps, steps/s and the latest
evaluation's success rate. A first run says so before the simulator compiles.

The whole config (and the command line's overrides) is checked before any work; a user
error is one `error: ...` line and exit status 2. A new run refuses a run directory that
already holds one. Ctrl-C saves a checkpoint first. `--resume RUN` continues from the
latest checkpoint and says which ("resuming from ... at N steps"); what killed writes
left behind is ignored and removed. A latest checkpoint damaged after it was written
(its files do not match its manifest, or it fails to load) is refused with an error
naming it and the previous complete one: delete the damaged one to resume from that.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)
from agents.checkpoints import (
    Checkpoint,
    damaged_checkpoint,
    find_checkpoints,
    remove_leftovers,
    resumable_checkpoint,
    save_checkpoint,
)
from agents.cli import finish_run, non_negative_int, positive_int, tool_parser
from agents.config import TrainConfig, check_device, load_config, parse_config
from agents.files import remove_file, write_file, write_text
from agents.progress import ProgressLines, announce_compile

DEFAULT_CONFIG = Path("configs/ppo_squishydrop.yaml")
FINAL_MODEL = "final_model.zip"
FINAL_STATS = "vecnormalize.pkl"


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


def make_callbacks(config: TrainConfig, run_dir: Path, eval_env, progress_lines: bool):
    """Checkpoints, evaluation and, with `progress_lines`, plain progress lines (for a
    stdout that is not a terminal, where the progress bar does not draw)."""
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
                save_run_checkpoint(self.model, run_dir)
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

    class PlainProgress(BaseCallback):
        """A progress line at most every 10 s: steps, steps/s, the latest evaluation."""

        def __init__(self) -> None:
            super().__init__()
            self.lines = ProgressLines(config.n_timesteps, "last evaluation")

        def _on_step(self) -> bool:
            successes = evaluate.evaluations_successes
            latest = float(np.mean(successes[-1])) if successes else None
            self.lines.update(self.num_timesteps, latest)
            return True

    callbacks = [AtomicCheckpoint(config.checkpoint_freq), evaluate]
    if progress_lines:
        callbacks.append(PlainProgress())  # after evaluate, so it reports this step's
    return CallbackList(callbacks), evaluate


def save_run_checkpoint(model, run_dir: Path) -> Path:
    """Checkpoint `model` and its VecNormalize statistics as one unit in the run."""
    stats = model.get_vec_normalize_env()
    return save_checkpoint(
        run_dir / "checkpoints",
        model.num_timesteps,
        model.save,
        None if stats is None else stats.save,
    )


def save_final(model, stats, run_dir: Path) -> None:
    """The final model and statistics (`stats` None without normalisation): the model
    goes first and comes back last, so whenever final_model.zip is there, the
    statistics beside it are its own."""
    remove_file(run_dir / FINAL_MODEL)
    if stats is not None:
        write_file(run_dir / FINAL_STATS, stats.save)
    write_file(run_dir / FINAL_MODEL, model.save)


def refuse_existing_run(run_dir: Path) -> None:
    """ValueError if `run_dir` already holds a run: a new one would overwrite it piece
    by piece, and a --resume of the mixture could pick the old run's checkpoints."""
    if (run_dir / FINAL_MODEL).exists() or find_checkpoints(run_dir / "checkpoints", False):
        raise ValueError(
            f"{run_dir} already holds a run: continue it with --resume {run_dir}, or give "
            f"another --run-dir (or delete it)"
        )


def load_checkpoint(checkpoint: Checkpoint, config: TrainConfig, run_dir: Path, env):
    """The PPO model of `checkpoint` on `env` (wrapped in its VecNormalize statistics
    when the run normalises); a checkpoint that fails to load is refused as damaged."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    try:
        if checkpoint.stats is not None:
            env = VecNormalize.load(str(checkpoint.stats), env)
        return PPO.load(
            str(checkpoint.model),
            env=env,
            device=config.device,
            tensorboard_log=str(run_dir / "tb"),
        )
    except Exception as error:  # a damaged zip or pickle can fail in almost any way
        found = find_checkpoints(checkpoint.path.parent, config.normalize)
        earlier = [c for c in found if c.steps < checkpoint.steps]
        problem = f"it fails to load ({type(error).__name__}: {error})"
        raise damaged_checkpoint(checkpoint, problem, earlier) from None


# --- the run -----------------------------------------------------------------------------


def train(config: TrainConfig, run_dir: Path, resume: bool = False) -> dict[str, Any]:
    """Train, save everything into `run_dir`, and return the metrics."""
    checkpoint = None
    if resume:
        remove_leftovers(run_dir)
        checkpoint = resumable_checkpoint(run_dir / "checkpoints", config.normalize)
        if checkpoint is None:
            raise ValueError(
                f"--resume: no complete checkpoint in {run_dir / 'checkpoints'} (the first "
                f"comes after {config.checkpoint_freq} steps): train the run anew with "
                f"--config {run_dir / 'config.yaml'} --run-dir {run_dir}"
            )
    else:
        refuse_existing_run(run_dir)
    check_device(config.device)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    announce_compile()
    try:
        env = make_vec_env(config, config.n_envs, config.seed)
    except ValueError as error:  # the rest of the config is checked: the scene it names
        raise ValueError(f"env_kwargs: {error}") from None
    eval_env = make_vec_env(config, min(config.eval_episodes, 64), config.eval_seed)
    if config.normalize:
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False, gamma=config.ppo.gamma)
    if checkpoint is not None:
        model = load_checkpoint(checkpoint, config, run_dir, env)
        print(f"resuming from {checkpoint.path} at {checkpoint.steps} steps", flush=True)
    else:
        if config.normalize:
            env = VecNormalize(env, gamma=config.ppo.gamma)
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
    env = model.get_env()
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text(run_dir / "config.yaml", yaml.safe_dump(config.to_yaml_entry(), sort_keys=False))
    at_terminal = sys.stdout.isatty()
    callbacks, evaluation = make_callbacks(config, run_dir, eval_env, not at_terminal)
    remaining = config.n_timesteps - model.num_timesteps
    start = time.perf_counter()
    try:
        if remaining > 0:
            model.learn(
                remaining,
                callback=callbacks,
                progress_bar=at_terminal,
                reset_num_timesteps=checkpoint is None,
                tb_log_name="ppo",
            )
    except KeyboardInterrupt:
        path = save_run_checkpoint(model, run_dir)
        print(f"\ninterrupted: checkpoint saved to {path}; continue with --resume {run_dir}")
        raise
    wall = time.perf_counter() - start
    save_final(model, model.get_vec_normalize_env(), run_dir)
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
        for flag, value in (("--config", args.config), ("--run-dir", args.run_dir)):
            if value is not None:
                raise ValueError(f"{flag}: a resumed run keeps its own; give --resume alone")
        run_dir = Path(args.resume)
        config_path = run_dir / "config.yaml"
        if not config_path.is_file():
            raise ValueError(f"--resume: {config_path} does not exist")
        config = load_config(config_path)
    else:
        config = load_config(args.config or DEFAULT_CONFIG)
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
    parser = tool_parser("train_ppo", __doc__)
    parser.add_argument("--config", help=f"YAML config (default {DEFAULT_CONFIG})")
    parser.add_argument("--seed", type=non_negative_int, help="override the config's seed")
    parser.add_argument("--total-timesteps", type=positive_int, help="override n_timesteps")
    parser.add_argument("--n-envs", type=positive_int, help="override n_envs")
    parser.add_argument(
        "--vec-env", choices=["native", "dummy", "subproc"], help="override vec_env"
    )
    parser.add_argument("--run-dir", help="where to write the run (default runs/ppo_seed{S})")
    parser.add_argument(
        "--resume", metavar="RUN_DIR", help="continue a run from its latest checkpoint"
    )
    args = parser.parse_args(argv)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

    def run() -> tuple[dict[str, Any], Path]:
        config, run_dir, resume = resolve(args)
        return train(config, run_dir, resume), run_dir

    return finish_run(run)


if __name__ == "__main__":
    sys.exit(main())
