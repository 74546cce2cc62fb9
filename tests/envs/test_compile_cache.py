"""numba's on-disk cache, filled in any order, loads code that runs.

The task's compiled step calls the physics' compiled code. numba's cache crashed a
cached function that calls a parallel function from another module once both came
from the cache (numba issue 8578): a first step in a fresh process segfaulted after
the physics had been compiled alone in an earlier one. Each step below runs in its own
process against a cache that starts empty.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

_RUN = """
import sys
import gymnasium as gym
import squishy_env  # noqa: F401
from squishy_env.physics import load_scene

kind = sys.argv[1]
if kind == "physics":
    for num_worlds in (1, 8):
        world = load_scene("default").build(num_worlds)
        world.step(world.initial_state())
else:
    env = gym.make("SquishyDrop-v0") if kind == "single" else gym.make_vec(
        "SquishyDrop-v0", num_envs=8
    )
    env.reset(seed=0)
    for _ in range(20):
        env.step(env.action_space.sample())
print("ran", kind)
"""


@pytest.mark.slow
def test_processes_sharing_a_cache_filled_physics_first_run(tmp_path):
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba_cache")}
    for kind in ("physics", "single", "single", "vector", "vector", "single"):
        result = subprocess.run(
            [sys.executable, "-c", _RUN, kind],
            capture_output=True,
            text=True,
            env=environment,
            timeout=600,
        )
        assert result.returncode == 0, f"{kind}: exit {result.returncode}\n{result.stderr[-2000:]}"
        assert result.stdout.strip().endswith(f"ran {kind}")
