"""Train PPO on SquishyDrop-v0 with Ray RLlib (new API stack), on one machine or a cluster.

    python -m agents.train_rllib [--address auto] [--env-runners 2]
        [--envs-per-env-runner 16] [--total-timesteps 500000] [--seed S]
        [--env-kwargs '{"num_pegs": 2}'] [--max-episode-steps 500] [--run-dir runs/NAME]

Each env runner steps the native vector env, `gym.make_vec` with
`VectorizeMode.VECTOR_ENTRY_POINT`: all its worlds in one simulator call. The env is named
by its module-qualified id `squishy_env:SquishyDrop-v0`, so every Ray worker imports
squishy_env (which registers the id) before making it; with the plain id a worker on
which nothing imported squishy_env fails to find it.

Without `--address` the script starts a local Ray instance with enough logical CPUs for
the env runners and the learner, even if the machine has fewer cores (they then share
them). On a cluster, start Ray on every machine first (`ray start --head` on one,
`ray start --address=HEAD_IP:6379` on the others; squishy_env installed on each) and run
this on the head node with `--address auto`.

The PPO settings follow configs/ppo_squishydrop.yaml's (rollouts of 256 steps a world,
minibatches of 512, 10 epochs, a [64, 64] tanh network); observations are not
normalised, as they already lie in [-1, 1]. Prints a progress line at most every 10 s
(steps, steps/s, the success rate of the last 100 training episodes), then the metrics
as JSON. The run directory gets `checkpoint/` (`Algorithm.from_checkpoint` restores it)
and `metrics.json`. A bad argument, or Ray missing, is one `error: ...` line and exit
status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any

from agents.cli import finish_run, json_mapping, non_negative_int, positive_int, tool_parser
from agents.config import check_env_kwargs
from agents.files import write_text
from agents.progress import ProgressLines, announce_compile

ENV = "squishy_env:SquishyDrop-v0"
"""Module-qualified, so that each Ray worker imports squishy_env, which registers it."""
ROLLOUT_STEPS = 256
"""Steps per world per rollout, as n_steps in configs/ppo_squishydrop.yaml."""
MINIBATCH_SIZE = 512
SUCCESS = "success"
"""The env runners' metric: the share of the last 100 episodes that ended in success."""
SUCCESS_WINDOW = 100
MAX_CPUS_PER_ENV_RUNNER = 1024
"""An env runner steps one vector env, whose worlds run on at most that many threads."""
ENV_KWARGS_ELSEWHERE = {
    "render_mode": "training is headless",
    "max_episode_steps": "give --max-episode-steps",
}
"""Env arguments that do not belong in --env-kwargs, and where they go instead."""


def log_success(episode: Any, metrics_logger: Any, **_: Any) -> None:
    """RLlib's on_episode_end callback: log whether the episode ended in success."""
    success = bool(episode.get_infos(-1).get("is_success", False))
    metrics_logger.log_value(SUCCESS, float(success), reduce="mean", window=SUCCESS_WINDOW)


def ppo_config(
    env_runners: int,
    envs_per_env_runner: int,
    seed: int,
    env_kwargs: dict[str, Any],
    max_episode_steps: int,
    cpus_per_env_runner: float = 1.0,
    vectorize_mode: str = "vector_entry_point",
):
    """The RLlib PPOConfig: `env_runners` runners (0: sample in the driver) of
    `envs_per_env_runner` worlds each, one native vector env per runner (or, with
    `vectorize_mode` "sync", RLlib's SyncVectorEnv of single envs, for comparison)."""
    import gymnasium as gym
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    batch = ROLLOUT_STEPS * envs_per_env_runner * max(env_runners, 1)
    return (
        PPOConfig()
        .environment(ENV, env_config={**env_kwargs, "max_episode_steps": max_episode_steps})
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=envs_per_env_runner,
            gym_env_vectorize_mode=gym.VectorizeMode(vectorize_mode),
            num_cpus_per_env_runner=cpus_per_env_runner,
            rollout_fragment_length=ROLLOUT_STEPS,
        )
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=min(MINIBATCH_SIZE, batch),
            num_epochs=10,
            lr=3e-4,
            gamma=0.99,
            lambda_=0.95,
            clip_param=0.2,
            entropy_coeff=0.0,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64], fcnet_activation="tanh"))
        .callbacks(on_episode_end=log_success)
        .debugging(seed=seed)
    )


def _runner_env(runner: Any) -> str:
    """Which vector env an env runner steps, on which machine, on how many threads."""
    import numba

    env, host, threads = (
        type(runner.env.unwrapped).__name__,
        socket.gethostname(),
        numba.get_num_threads(),
    )
    return f"{env} on {host}, {threads} simulator thread{'s' if threads > 1 else ''}"


def start_ray(address: str | None, env_runners: int, cpus_per_env_runner: float) -> None:
    """Join the cluster at `address`, or start a local instance with a logical CPU for
    each env runner and one for the learner (RLlib waits forever for CPUs it lacks).
    Either way each worker's simulator runs on as many threads as an env runner has
    CPUs: with more, the threads of its parallel loop over worlds wait for cores that
    other runners and the learner hold (16 worlds a runner sampled 5x slower so here)."""
    import ray

    threads = max(1, math.floor(cpus_per_env_runner))
    runtime_env = {"env_vars": {"NUMBA_NUM_THREADS": str(threads)}}
    if address is not None:
        ray.init(address=address, runtime_env=runtime_env)
        return
    needed = math.ceil(env_runners * cpus_per_env_runner) + 1
    ray.init(
        num_cpus=max(needed, os.cpu_count() or 1),
        include_dashboard=False,
        runtime_env=runtime_env,
    )


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Train, save the checkpoint and metrics into `args.run_dir`, return the metrics."""
    import ray
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        EPISODE_RETURN_MEAN,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
    )

    run_dir = Path(args.run_dir or f"runs/rllib_seed{args.seed}")
    if (run_dir / "checkpoint").exists():
        raise ValueError(f"{run_dir} already holds a run: give another --run-dir (or delete it)")
    announce_compile()  # the workers share this machine's numba cache
    start_ray(args.address, args.env_runners, args.cpus_per_env_runner)
    try:
        config = ppo_config(
            args.env_runners, args.envs_per_env_runner, args.seed, args.env_kwargs,
            args.max_episode_steps, args.cpus_per_env_runner,
        )  # fmt: skip
        algo = config.build_algo()
        progress = ProgressLines(args.total_timesteps, f"last {SUCCESS_WINDOW} episodes")
        steps, iterations, start = 0, 0, time.perf_counter()
        results: dict[str, Any] = {}
        while steps < args.total_timesteps:
            results = algo.train()[ENV_RUNNER_RESULTS]
            steps = int(results[NUM_ENV_STEPS_SAMPLED_LIFETIME])
            iterations += 1
            progress.update(steps, results.get(SUCCESS))
        wall = time.perf_counter() - start
        sampling = algo.env_runner_group.foreach_env_runner(
            _runner_env, local_env_runner=args.env_runners == 0
        )
        checkpoint = algo.save_to_path(str((run_dir / "checkpoint").resolve()))
        algo.stop()
    finally:
        ray.shutdown()
    metrics = {
        "timesteps": steps,
        "iterations": iterations,
        "wall_seconds": round(wall, 1),
        "env_steps_per_second": round(steps / wall),
        "env_runners": args.env_runners,
        "envs_per_env_runner": args.envs_per_env_runner,
        "sampled_by": sorted(sampling),
        "seed": args.seed,
        "env_kwargs": args.env_kwargs,
        "max_episode_steps": args.max_episode_steps,
        "episode_return_mean": _number(results.get(EPISODE_RETURN_MEAN)),
        f"success_rate_last_{SUCCESS_WINDOW}_episodes": _number(results.get(SUCCESS)),
        "checkpoint": str(checkpoint),
    }
    write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2))
    return metrics


def _number(value: Any) -> float | None:
    """A metric as a float, None while RLlib has none (no episode has ended yet)."""
    return None if value is None else float(value)


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("train_rllib", __doc__)
    parser.add_argument("--address", help="Ray cluster to join ('auto' on a node of one)")
    parser.add_argument("--env-runners", type=non_negative_int, default=2)
    parser.add_argument("--envs-per-env-runner", type=positive_int, default=16)
    parser.add_argument("--cpus-per-env-runner", type=float, default=1.0)
    parser.add_argument("--total-timesteps", type=positive_int, default=500_000)
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--env-kwargs", type=json_mapping, default={}, help="JSON mapping")
    parser.add_argument("--max-episode-steps", type=positive_int, default=500)
    parser.add_argument("--run-dir", help="where to write the run (default runs/rllib_seed{S})")
    args = parser.parse_args(argv)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

    def run() -> tuple[dict[str, Any], str]:
        if not 0 < args.cpus_per_env_runner <= MAX_CPUS_PER_ENV_RUNNER:
            raise ValueError(
                f"--cpus-per-env-runner: must be in (0, {MAX_CPUS_PER_ENV_RUNNER}], "
                f"got {args.cpus_per_env_runner}"
            )
        check_env_kwargs(args.env_kwargs, "--env-kwargs", ENV_KWARGS_ELSEWHERE)
        try:
            import ray.rllib  # noqa: F401
        except ImportError:
            raise ValueError(
                "Ray RLlib is not installed: pip install -c constraints.txt -e '.[rllib]'"
            ) from None
        metrics = train(args)
        return metrics, metrics["checkpoint"]

    return finish_run(run)


if __name__ == "__main__":
    sys.exit(main())
