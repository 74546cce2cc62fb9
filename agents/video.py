"""Headless recordings of SquishyDrop episodes as GIFs (rgb_array frames, Pillow).

python -m agents.video --policy heuristic|random|runs/NAME --episodes 3 --seed 0 --out x.gif
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)
from agents.cli import Parser, non_negative_int, positive_int, report_error
from agents.files import write_file

Policy = Callable[[np.ndarray], np.ndarray]
"""Maps one observation (obs_dim,) to one action (act_dim,)."""


def record_episodes(
    policy: Policy, episodes: int, seed: int, frame_skip: int = 2, **env_kwargs
) -> list[np.ndarray]:
    """Frames (H, W, 3) uint8 of `episodes` episodes, seeds seed, seed + 1, ...,
    keeping every `frame_skip`-th frame."""
    env = gym.make("SquishyDrop-v0", render_mode="rgb_array", **env_kwargs)
    frames: list[np.ndarray] = []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            frames.append(env.render())
            for step in range(1, 10**6):
                obs, _, terminated, truncated, _ = env.step(policy(obs))
                if step % frame_skip == 0 or terminated or truncated:
                    frames.append(env.render())
                if terminated or truncated:
                    frames.extend([frames[-1]] * 15)  # a short pause on the landing
                    break
    finally:
        env.close()
    return frames


def write_gif(frames: list[np.ndarray], path: str | Path, fps: float, scale: float = 0.5) -> None:
    """Write `frames` as a looping GIF at `fps`, resized by `scale`, atomically."""
    from squishy_env.render import save_gif

    write_file(Path(path), lambda partial: save_gif(frames, partial, 1.0 / fps, scale))


def main(argv: list[str] | None = None) -> int:
    from agents.evaluate import check_writable
    from agents.policies import default_env, load_policy, trained_env

    parser = Parser(description="Record SquishyDrop episodes as a GIF.")
    parser.add_argument("--policy", default="heuristic", help="runs/NAME, heuristic or random")
    parser.add_argument("--episodes", type=positive_int, default=3)
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--out", type=Path, default=Path("episodes.gif"))
    args = parser.parse_args(argv)
    try:
        check_writable(args.out, "--out")
        # A run is recorded on the env it was trained on (its config.yaml).
        env = default_env(trained_env(args.policy))
        policy = load_policy(args.policy, env["env_kwargs"], seed=args.seed)
        frames = record_episodes(
            lambda obs: policy(obs[None])[0], args.episodes, args.seed,
            max_episode_steps=env["max_episode_steps"], **env["env_kwargs"],
        )  # fmt: skip
    except ValueError as error:
        return report_error(error)
    write_gif(frames, args.out, fps=30)
    print(f"wrote {len(frames)} frames to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
