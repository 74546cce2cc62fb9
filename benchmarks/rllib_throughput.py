"""RLlib PPO's env-steps/s on SquishyDrop-v0 with 1 and 2 env runners (needs the extra
`rllib`).

Each setting builds `agents.train_rllib.ppo_config` (rollouts of 256 steps of 16 worlds
per env runner, PPO's 10 epochs of minibatches of 512) on one local Ray instance, trains
one iteration untimed (actors start, the policy's first passes), then times --iterations
iterations. Reported per setting: the training loop's env-steps/s (sampling and learning,
steps sampled / wall seconds), the sampling alone (steps per iteration / RLlib's mean
sampling time per iteration, all runners together) and the learner's update time. The
settings: the native vector env (`VECTOR_ENTRY_POINT`) with 1 and 2 env runners, and, for
comparison, 1 env runner with RLlib's default SYNC vectorisation of 16 single envs.

    python benchmarks/rllib_throughput.py [--iterations 5]

Prints a Markdown table, then the machine and the command.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import statistics
import sys
import time
from dataclasses import dataclass

from physics_throughput import command_line, machine_line  # this folder: run as a script

from agents.train_rllib import ppo_config, start_ray

ENVS_PER_ENV_RUNNER = 16
SETTINGS = [
    ("native vector env", "vector_entry_point", 1),
    ("native vector env", "vector_entry_point", 2),
    ("SYNC of single envs", "sync", 1),
]


@dataclass
class Result:
    vectorisation: str
    env_runners: int
    steps_per_iteration: int
    training_rate: float
    """Env steps sampled per wall second of the timed iterations."""
    sampling_rate: float
    """Env steps per second of sampling, all runners together."""
    learner_seconds: float
    """Median learner update time per iteration."""


def benchmark(vectorisation: str, mode: str, runners: int, iterations: int) -> Result:
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        ENV_RUNNER_SAMPLING_TIMER,
        LEARNER_UPDATE_TIMER,
        NUM_ENV_STEPS_SAMPLED,
        TIMERS,
    )

    config = ppo_config(runners, ENVS_PER_ENV_RUNNER, 0, {}, 500, vectorize_mode=mode)
    algo = config.build_algo()
    try:
        algo.train()  # untimed: actors warm up
        steps, sampling, learning = 0, [], []
        start = time.perf_counter()
        for _ in range(iterations):
            result = algo.train()
            steps += int(result[ENV_RUNNER_RESULTS][NUM_ENV_STEPS_SAMPLED])
            sampling.append(result[TIMERS][ENV_RUNNER_SAMPLING_TIMER])
            learning.append(result[TIMERS][LEARNER_UPDATE_TIMER])
        wall = time.perf_counter() - start
    finally:
        algo.stop()
    per_iteration = steps // iterations
    return Result(
        vectorisation, runners, per_iteration, steps / wall,
        per_iteration / statistics.median(sampling), statistics.median(learning),
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=5, help="timed iterations a setting")
    args = parser.parse_args(argv)
    if args.iterations < 1:
        parser.error(f"--iterations must be >= 1, got {args.iterations}")
    import ray

    start_ray(None, max(runners for *_, runners in SETTINGS), 1.0)
    try:
        results = [benchmark(*setting, args.iterations) for setting in SETTINGS]
    finally:
        ray.shutdown()
    print("| vectorisation | env runners | env steps an iteration | training env-steps/s "
          "| sampling env-steps/s | learner update, s |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|")
    for r in results:
        print(
            f"| {r.vectorisation} | {r.env_runners} | {r.steps_per_iteration:,} "
            f"| {r.training_rate:,.0f} | {r.sampling_rate:,.0f} | {r.learner_seconds:.2f} |"
        )
    versions = ", ".join(
        f"{name} {importlib.metadata.version(name)}" for name in ("ray", "gymnasium", "torch")
    )
    print(f"\n{ENVS_PER_ENV_RUNNER} worlds per env runner; medians and totals over "
          f"{args.iterations} iterations after one untimed.")  # fmt: skip
    print(f"Machine: {machine_line()}; {versions}.")
    print(f"Command: `{command_line()}`")
    return 0


if __name__ == "__main__":
    sys.exit(main())
