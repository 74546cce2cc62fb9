"""How often random agents break a scene: SquishyDrop-v0 under random full-force actions.

An RL agent early in training pushes as hard as it can in every direction; this runs
that agent (each action component -1 or +1 at random, every step) on `--worlds` worlds
of the native vector env for `--steps` steps, in both action modes, and counts the
episodes that end with `info["physics_unstable"]` (a non-finite state, or a body turned
inside out). It also reports the deepest penetration seen at any step
(`info["max_penetration"]`; bodies in motion, so not the at-rest bound of
docs/stability.md).

`--plain` removes every body's shape matching and area floor, the default floor too
(docs/stability.md, F6, F7 and F15), to show what that protection buys a scene, e.g.

    python benchmarks/random_agents.py --scene boxes
    python benchmarks/random_agents.py --scene boxes --plain

The run is seeded (`--seed`), so the same arguments give the same counts.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import gymnasium as gym
import numpy as np

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)
from squishy_env.physics import load_scene
from squishy_env.physics.scene import plain_bodies


def unstable_episodes(
    env_kwargs: dict[str, Any], worlds: int, steps: int, seed: int
) -> tuple[int, int, float]:
    """(episodes ended, of them physics_unstable, deepest penetration in m) of a random
    full-force run of SquishyDrop-v0 made with `env_kwargs`."""
    envs = gym.make_vec("SquishyDrop-v0", num_envs=worlds, **env_kwargs)
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    episodes = unstable = 0
    deepest = 0.0
    for _ in range(steps):
        action = rng.choice([-1.0, 1.0], size=envs.action_space.shape).astype(np.float32)
        _, _, terminated, truncated, info = envs.step(action)
        done = terminated | truncated
        episodes += int(done.sum())
        unstable += int(info["physics_unstable"][done].sum())
        deepest = max(deepest, float(info["max_penetration"].max()))
    envs.close()
    return episodes, unstable, deepest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", default="default", help="bundled scene name or YAML path")
    parser.add_argument("--plain", action="store_true", help="remove the bodies' protection")
    parser.add_argument("--num-pegs", type=int, default=0)
    parser.add_argument("--wind", type=float, default=0.0, help="N")
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--steps", type=int, default=20_000, help="steps per world")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.worlds < 1 or args.steps < 1:
        parser.error("--worlds and --steps must be at least 1")
    scene = plain_bodies(load_scene(args.scene).spec) if args.plain else args.scene
    label = f"{args.scene}{' (plain)' if args.plain else ''}"
    if args.num_pegs or args.wind:
        label += f", {args.num_pegs} pegs, wind {args.wind:g} N"
    print("| scene | action mode | episodes | physics_unstable | deepest penetration |")
    print("|---|---|---|---|---|")
    for mode in ("centroid", "points"):
        env_kwargs = {"scene": scene, "action_mode": mode, "num_pegs": args.num_pegs,
                      "wind": args.wind}  # fmt: skip
        episodes, unstable, deepest = unstable_episodes(
            env_kwargs, args.worlds, args.steps, args.seed
        )
        print(f"| {label} | {mode} | {episodes} | {unstable} | {deepest * 1000:.0f} mm |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
