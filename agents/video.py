"""Headless recordings of SquishyDrop episodes as GIFs (rgb_array frames, Pillow).

python -m agents.video --policy heuristic|random|runs/NAME --episodes 3 --seed 0 --out x.gif
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)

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
    from PIL import Image

    images = []
    for frame in frames:
        image = Image.fromarray(frame)
        if scale != 1.0:
            size = (round(image.width * scale), round(image.height * scale))
            image = image.resize(size, Image.Resampling.LANCZOS)
        images.append(image.quantize(colors=128, method=Image.Quantize.MEDIANCUT))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    images[0].save(
        partial,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / fps),
        loop=0,
        optimize=True,
    )
    os.replace(partial, path)


def main(argv: list[str] | None = None) -> None:
    from agents.policies import load_policy

    parser = argparse.ArgumentParser(description="Record SquishyDrop episodes as a GIF.")
    parser.add_argument("--policy", default="heuristic", help="runs/NAME, heuristic or random")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("episodes.gif"))
    args = parser.parse_args(argv)
    policy = load_policy(args.policy, seed=args.seed)
    frames = record_episodes(lambda obs: policy(obs[None])[0], args.episodes, args.seed)
    write_gif(frames, args.out, fps=30)
    print(f"wrote {len(frames)} frames to {args.out}")


if __name__ == "__main__":
    main()
