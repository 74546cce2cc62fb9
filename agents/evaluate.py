"""Evaluate a policy on SquishyDrop-v0, headless, with numbers that repeat.

    python -m agents.evaluate --policy runs/NAME | random | heuristic --episodes 100
        --seed 0 [--video out.gif] [--json out.json] [--env-kwargs '{"num_pegs": 2}']

Episode k (k = 0 .. episodes-1) is the first episode of a world seeded seed + k, run
side by side in the native vector env (at most 256 worlds at a time). The physics and
the task are batch-invariant, and trained policies act on one observation at a time
(torch's matrix maths rounds differently with the batch size), so the same seed gives
the same numbers for any number of episodes. Reports the mean and standard
deviation of the return, the success rate with a 95% Wilson interval, and the means of
landing error, impact speed and episode length.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies import BatchPolicy, load_policy
from squishy_env.vector_env import SquishyDropVectorEnv

MAX_WORLDS = 256
Z_95 = 1.959963984540054


def run_episodes(
    policy: BatchPolicy,
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    max_episode_steps: int = 500,
) -> dict[str, np.ndarray]:
    """Per-episode outcomes (episodes,): return, length, success, landing error, impact."""
    columns: dict[str, list[np.ndarray]] = {}
    for start in range(0, episodes, MAX_WORLDS):
        n = min(MAX_WORLDS, episodes - start)
        envs = SquishyDropVectorEnv(n, max_episode_steps=max_episode_steps, **(env_kwargs or {}))
        obs, _ = envs.reset(seed=seed + start)
        finished = np.zeros(n, dtype=bool)
        outcome = {
            "return": np.zeros(n),
            "length": np.zeros(n, dtype=np.int64),
            "success": np.zeros(n, dtype=bool),
            "landing_error": np.zeros(n),
            "impact_speed": np.zeros(n),
        }
        while not finished.all():
            obs, reward, terminated, truncated, info = envs.step(policy(obs))
            live = ~finished
            outcome["return"][live] += reward[live]
            outcome["length"][live] += 1
            done = (terminated | truncated) & live
            outcome["success"][done] = info["is_success"][done]
            outcome["landing_error"][done] = info["landing_error"][done]
            outcome["impact_speed"][done] = info["impact_speed"][done]
            finished |= done
        envs.close()
        for key, values in outcome.items():
            columns.setdefault(key, []).append(values)
    return {key: np.concatenate(parts) for key, parts in columns.items()}


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """95% Wilson score interval of a success rate."""
    if trials == 0:
        return (0.0, 1.0)
    rate = successes / trials
    denominator = 1.0 + Z_95**2 / trials
    centre = (rate + Z_95**2 / (2 * trials)) / denominator
    half = Z_95 * math.sqrt(rate * (1 - rate) / trials + Z_95**2 / (4 * trials**2)) / denominator
    # Rounding must not push the bounds past the rate itself at 0/n or n/n.
    return (min(rate, max(0.0, centre - half)), max(rate, min(1.0, centre + half)))


def summarize(outcomes: dict[str, np.ndarray]) -> dict[str, Any]:
    """The reported figures of per-episode outcomes."""
    episodes = len(outcomes["return"])
    successes = int(outcomes["success"].sum())
    low, high = wilson_interval(successes, episodes)
    return {
        "episodes": episodes,
        "mean_return": float(outcomes["return"].mean()),
        "std_return": float(outcomes["return"].std()),
        "success_rate": successes / episodes,
        "success_rate_ci95": [low, high],
        "mean_landing_error_m": float(outcomes["landing_error"].mean()),
        "mean_impact_speed_m_per_s": float(outcomes["impact_speed"].mean()),
        "mean_episode_length": float(outcomes["length"].mean()),
    }


def evaluate(
    policy_name: str,
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    max_episode_steps: int = 500,
) -> dict[str, Any]:
    """Load `policy_name` and summarise `episodes` seeded episodes."""
    policy = load_policy(policy_name, env_kwargs, seed)
    outcomes = run_episodes(policy, episodes, seed, env_kwargs, max_episode_steps)
    return {"policy": policy_name, "seed": seed, **summarize(outcomes)}


def format_report(report: dict[str, Any]) -> str:
    low, high = report["success_rate_ci95"]
    return "\n".join(
        [
            f"policy {report['policy']}: {report['episodes']} episodes, seeds "
            f"{report['seed']}..{report['seed'] + report['episodes'] - 1}",
            f"  return        {report['mean_return']:8.3f} +- {report['std_return']:.3f} (std)",
            f"  success rate  {report['success_rate']:8.3f}  (95% CI {low:.3f} to {high:.3f})",
            f"  landing error {report['mean_landing_error_m']:8.3f} m",
            f"  impact speed  {report['mean_impact_speed_m_per_s']:8.3f} m/s",
            f"  length        {report['mean_episode_length']:8.1f} steps",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="evaluate", description=__doc__.split("\n")[0])
    parser.add_argument("--policy", required=True, help="runs/NAME, 'random' or 'heuristic'")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-episode-steps", type=int, default=500)
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON mapping")
    parser.add_argument("--video", type=Path, help="also record 3 episodes to this GIF")
    parser.add_argument("--json", type=Path, help="write the report to this JSON file")
    args = parser.parse_args(argv)
    try:
        if args.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
        report = evaluate(
            args.policy, args.episodes, args.seed, args.env_kwargs, args.max_episode_steps
        )
        if args.video is not None:
            from agents.video import record_episodes, write_gif

            policy = load_policy(args.policy, args.env_kwargs, args.seed)
            frames = record_episodes(
                lambda obs: policy(obs[None])[0], 3, args.seed, **args.env_kwargs
            )
            write_gif(frames, args.video, fps=30)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(format_report(report))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
