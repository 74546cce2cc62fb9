"""Plot PPO learning curves from the EvalCallback logs of one or more runs.

    python -m agents.plot_learning_curves runs/ppo_seed0 runs/ppo_seed1 runs/ppo_seed2
        [--baseline heuristic=1.0 --baseline random=0.0] [--out docs/learning_curve.png]

Each run's `eval/evaluations.npz` holds, per evaluation, the timestep, the episode
returns and the successes; the plot shows the success rate and the mean return
against env steps, one line per run, with optional horizontal baselines.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def load_curve(run_dir: Path) -> dict[str, np.ndarray]:
    """(timesteps, success rate, mean return) of one run's evaluations."""
    path = run_dir / "eval" / "evaluations.npz"
    if not path.is_file():
        raise ValueError(f"{path} does not exist: was the run trained with evaluations?")
    data = np.load(path)
    return {
        "timesteps": data["timesteps"],
        "success": data["successes"].mean(axis=1),
        "return": data["results"].mean(axis=1),
    }


def plot(runs: list[Path], baselines: dict[str, float], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (success_axis, return_axis) = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    for run in runs:
        curve = load_curve(run)
        success_axis.plot(curve["timesteps"], curve["success"], marker=".", label=run.name)
        return_axis.plot(curve["timesteps"], curve["return"], marker=".", label=run.name)
    for name, rate in baselines.items():
        success_axis.axhline(rate, linestyle="--", color="grey", linewidth=1)
        success_axis.text(0, rate, f" {name}", va="bottom", color="grey", fontsize=8)
    success_axis.set(xlabel="env steps", ylabel="success rate (eval)", ylim=(-0.03, 1.03))
    return_axis.set(xlabel="env steps", ylabel="mean return (eval)")
    for axis in (success_axis, return_axis):
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    figure.suptitle("PPO on SquishyDrop-v0 (deterministic evaluation episodes)")
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Plot PPO learning curves.")
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument(
        "--baseline", action="append", default=[], help="NAME=SUCCESS_RATE, e.g. heuristic=1.0"
    )
    parser.add_argument("--out", type=Path, default=Path("docs/learning_curve.png"))
    args = parser.parse_args(argv)
    baselines = {}
    for item in args.baseline:
        name, _, value = item.partition("=")
        baselines[name] = float(value)
    plot(args.runs, baselines, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
