"""What a change costs per step: two checkouts timed in one run, interleaved.

    python benchmarks/compare_step.py OLD_CHECKOUT NEW_CHECKOUT [--rounds 9] [--block 20000]
        [--scene default]

Each checkout runs in a process of its own (PYTHONPATH set to it, the same Python and
packages), kept alive for the whole run, so that both have compiled (or loaded from
numba's cache) before timing starts. The runs then alternate, block by block, the order
swapped every round, so that the machine's drifting speed hits both alike; a block times
`--block` calls of, in turn:

- "env": `gym.make("SquishyDrop-v0", scene=SCENE).step` with random actions (resets
  not timed);
- "physics": `World.step` of SCENE (`--scene`, the default scene unless given), one
  world, from its settled state.

Reported: each side's median microseconds per call over the rounds, and the median of
the per-round ratios new / old (with their range), which is the figure to quote.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = r"""
import json, sys, time
import numpy as np
import gymnasium as gym
import squishy_env
from squishy_env.physics import load_scene

block, scene = int(sys.argv[1]), sys.argv[2]
env = gym.make("SquishyDrop-v0", scene=scene)
actions = np.random.default_rng(0).uniform(-1, 1, (block, 2)).astype(np.float32)
env.reset(seed=0)
world = load_scene(scene).build(1)
state = world.initial_state()
for _ in range(240):  # settle (and compile)
    world.step(state)
settled = state.copy()
for action in actions[:2000]:
    *_, terminated, truncated, _ = env.step(action)
    if terminated or truncated:
        env.reset()
print(json.dumps({"ready": squishy_env.__file__}), flush=True)
for line in sys.stdin:
    spent, k = 0.0, 0
    while k < block:
        start = time.perf_counter()
        while k < block:
            *_, terminated, truncated, _ = env.step(actions[k])
            k += 1
            if terminated or truncated:
                break
        spent += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    state.positions[:] = settled.positions
    state.velocities[:] = settled.velocities
    start = time.perf_counter()
    for _ in range(block):
        world.step(state)
    physics = time.perf_counter() - start
    print(json.dumps({"env": spent / block * 1e6, "physics": physics / block * 1e6}), flush=True)
"""


def start(checkout: str, block: int, scene: str) -> subprocess.Popen:
    environment = {**os.environ, "PYTHONPATH": checkout}
    process = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(block), scene], stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, text=True, env=environment, cwd=checkout,
    )  # fmt: skip
    print(f"{checkout}: {json.loads(process.stdout.readline())['ready']}", flush=True)
    return process


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", help="checkout of the code before the change")
    parser.add_argument("new", help="checkout of the code after it")
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--block", type=int, default=20_000, help="calls per block")
    parser.add_argument("--scene", default="default", help="bundled scene name or YAML path")
    args = parser.parse_args(argv)
    sides = {side: start(checkout, args.block, args.scene)
             for side, checkout in (("old", args.old), ("new", args.new))}  # fmt: skip
    times: dict[str, dict[str, list[float]]] = {s: {"env": [], "physics": []} for s in sides}
    for r in range(args.rounds):
        for side in ("old", "new") if r % 2 == 0 else ("new", "old"):
            sides[side].stdin.write("go\n")
            sides[side].stdin.flush()
            for key, value in json.loads(sides[side].stdout.readline()).items():
                times[side][key].append(value)
    print(f"| call | old, us (median) | new, us (median) | new / old (median of {args.rounds} "
          "rounds) | range |")  # fmt: skip
    print("|---|---|---|---|---|")
    for key in ("env", "physics"):
        ratios = [n / o for n, o in zip(times["new"][key], times["old"][key], strict=True)]
        print(f"| {key} | {statistics.median(times['old'][key]):.2f} | "
              f"{statistics.median(times['new'][key]):.2f} | {statistics.median(ratios):.3f} | "
              f"{min(ratios):.3f} to {max(ratios):.3f} |")  # fmt: skip
    for process in sides.values():
        process.stdin.close()
        process.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
