"""Evaluate a policy on SquishyDrop-v0, headless, with numbers that repeat.

    python -m agents.evaluate --policy runs/NAME | random | heuristic --episodes 100
        --seed 0 [--video out.gif] [--json out.json] [--env-kwargs '{"num_pegs": 2}']
        [--max-episode-steps 500]

Episode k (k = 0 .. episodes-1) is the first episode of a world seeded seed + k, run
side by side in the native vector env (at most 256 worlds at a time). The physics and
the task are batch-invariant, and trained policies act on one observation at a time
(torch's matrix maths rounds differently with the batch size), so the same seed gives
the same numbers for any number of episodes. Reports the mean and standard
deviation of the return, the success rate with a 95% Wilson interval, and the means of
landing error, impact speed and episode length, and what it ran on: the env kwargs,
the episode length and the normalisation statistics.

A run is evaluated on the env kwargs and episode length it was trained with (its
config.yaml) unless `--env-kwargs` / `--max-episode-steps` say otherwise, and the report
says where they differ; the scripted policies run on `{}` and 500 steps. A run that
cannot be evaluated as it was trained (see `agents.policies`), a bad argument, or an
output path that cannot be written (checked before any episode runs) is one
`error: ...` line and exit status 2.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents.cli import Parser, json_mapping, non_negative_int, positive_int, report_error
from agents.config import check_env_kwargs
from agents.files import write_text
from agents.policies import BatchPolicy, default_env, load_policy, trained_env
from squishy_env.vector_env import SquishyDropVectorEnv

MAX_WORLDS = 256
ENV_KWARGS_ELSEWHERE = {
    "render_mode": "evaluation is headless (--video renders with rgb_array)",
    "max_episode_steps": "give --max-episode-steps",
}
"""Env arguments that do not belong in --env-kwargs, and where they go instead."""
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
    max_episode_steps: int | None = None,
) -> dict[str, Any]:
    """Load `policy_name` and summarise `episodes` seeded episodes on `env_kwargs` and
    `max_episode_steps` (None: those the policy was trained with), with what it ran on."""
    trained = trained_env(policy_name)
    if env_kwargs is not None:
        check_env_kwargs(env_kwargs, "env_kwargs")
    defaults = default_env(trained)
    given = {"env_kwargs": env_kwargs, "max_episode_steps": max_episode_steps}
    used = {key: defaults[key] if given[key] is None else given[key] for key in defaults}
    policy = load_policy(policy_name, used["env_kwargs"], seed)
    outcomes = run_episodes(policy, episodes, seed, used["env_kwargs"], used["max_episode_steps"])
    normalization = None if trained is None else trained.normalization
    return {
        "policy": policy_name,
        "seed": seed,
        **used,
        "observation_normalization": None if normalization is None else str(normalization),
        "trained_with": None if trained is None else defaults,
        "differs_from_training": sorted(
            k for k in used if trained is not None and used[k] != defaults[k]
        ),
        **summarize(outcomes),
    }


def format_report(report: dict[str, Any]) -> str:
    low, high = report["success_rate_ci95"]
    trained = report["trained_with"]
    differences = [f"{key} {json.dumps(trained[key])}" for key in report["differs_from_training"]]
    return "\n".join(
        [
            f"policy {report['policy']}: {report['episodes']} episodes, seeds "
            f"{report['seed']}..{report['seed'] + report['episodes'] - 1}",
            f"  env           env_kwargs {json.dumps(report['env_kwargs'])}, "
            f"max_episode_steps {report['max_episode_steps']}"
            + (f" (trained with {', '.join(differences)})" if differences else ""),
            f"  normalisation {report['observation_normalization'] or 'none'}",
            f"  return        {report['mean_return']:8.3f} +- {report['std_return']:.3f} (std)",
            f"  success rate  {report['success_rate']:8.3f}  (95% CI {low:.3f} to {high:.3f})",
            f"  landing error {report['mean_landing_error_m']:8.3f} m",
            f"  impact speed  {report['mean_impact_speed_m_per_s']:8.3f} m/s",
            f"  length        {report['mean_episode_length']:8.1f} steps",
        ]
    )


def check_writable(path: Path, flag: str) -> None:
    """ValueError naming `flag` unless a file can be written at `path` (tried with a
    temporary file beside it), so that a long evaluation does not end in a failed write."""
    if path.is_dir():
        raise ValueError(f"{flag}: {path} is a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        probe = path.with_name(f".{path.name}.probe")
        probe.touch()
        probe.unlink()
    except OSError as error:
        raise ValueError(f"{flag}: cannot write {path} ({error})") from None


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="evaluate", description=__doc__.split("\n")[0])
    parser.add_argument("--policy", required=True, help="runs/NAME, 'random' or 'heuristic'")
    parser.add_argument("--episodes", type=positive_int, default=100)
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument(
        "--max-episode-steps", type=positive_int, help="default: the run's (500 if scripted)"
    )
    parser.add_argument(
        "--env-kwargs", type=json_mapping, help="JSON mapping (default: the run's, {} if scripted)"
    )
    parser.add_argument("--video", type=Path, help="also record 3 episodes to this GIF")
    parser.add_argument("--json", type=Path, help="write the report to this JSON file")
    args = parser.parse_args(argv)
    try:
        if args.env_kwargs is not None:
            check_env_kwargs(args.env_kwargs, "--env-kwargs", ENV_KWARGS_ELSEWHERE)
        for flag, path in (("--json", args.json), ("--video", args.video)):
            if path is not None:
                check_writable(path, flag)
        report = evaluate(
            args.policy, args.episodes, args.seed, args.env_kwargs, args.max_episode_steps
        )
        if args.video is not None:
            from agents.video import record_episodes, write_gif

            policy = load_policy(args.policy, report["env_kwargs"], args.seed)
            frames = record_episodes(
                lambda obs: policy(obs[None])[0], 3, args.seed,
                max_episode_steps=report["max_episode_steps"], **report["env_kwargs"],
            )  # fmt: skip
            write_gif(frames, args.video, fps=30)
    except ValueError as error:
        return report_error(error)
    print(format_report(report))
    if args.json is not None:
        write_text(args.json, json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
