"""Registration: on import, once, with string entry points that work in a fresh process."""

from __future__ import annotations

import importlib
import json
import multiprocessing
import subprocess
import sys

import gymnasium as gym
import numpy as np

import squishy_env
from tests.envs.conftest import ENV_ID, no_warnings


def test_spec():
    spec = gym.spec(ENV_ID)
    assert spec.id == ENV_ID == squishy_env.ENV_ID
    assert spec.max_episode_steps == 500
    assert isinstance(spec.reward_threshold, float)
    assert (
        isinstance(spec.entry_point, str) and spec.entry_point == "squishy_env.env:SquishyDropEnv"
    )
    assert isinstance(spec.vector_entry_point, str)
    assert spec.vector_entry_point == "squishy_env.vector_env:SquishyDropVectorEnv"
    assert spec.kwargs == {}


def test_reimport_does_not_warn_or_change_the_spec():
    before = gym.spec(ENV_ID)
    with no_warnings():
        importlib.reload(squishy_env)
        importlib.reload(squishy_env)
    assert gym.spec(ENV_ID) == before
    assert sum(env_id == ENV_ID for env_id in gym.registry) == 1


_CHILD = """
import json, sys
import gymnasium as gym
import numpy as np
assert "squishy_env" not in sys.modules
env = gym.make("squishy_env:SquishyDrop-v0")
obs, _ = env.reset(seed=3)
total = 0.0
for _ in range(20):
    obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    total += reward
print(json.dumps({"obs": obs.tolist(), "return": total, "type": type(env.unwrapped).__name__}))
"""


def test_make_with_module_prefix_in_a_fresh_process():
    result = subprocess.run(
        [sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=300, check=False
    )
    assert result.returncode == 0, result.stderr
    child = json.loads(result.stdout.strip().splitlines()[-1])
    assert child["type"] == "SquishyDropEnv"
    # Same seed and actions here give the same result as in the child.
    env = gym.make(ENV_ID)
    env.reset(seed=3)
    total = 0.0
    for _ in range(20):
        obs, reward, *_ = env.step(np.zeros(2, dtype=np.float32))
        total += reward
    env.close()
    assert np.array_equal(np.array(child["obs"], dtype=np.float32), obs)
    assert child["return"] == total


def make_and_step_in_worker(seed: int) -> tuple[list[float], bool]:
    """Run in a spawned process: only the module-prefixed id is known there."""
    env = gym.make("squishy_env:SquishyDrop-v0")
    obs, _ = env.reset(seed=seed)
    for _ in range(10):
        obs, _, _, _, _ = env.step(np.zeros(2, dtype=np.float32))
    vec = gym.make_vec("squishy_env:SquishyDrop-v0", num_envs=2)
    vec.reset(seed=seed)
    vec.step(np.zeros((2, 2), dtype=np.float32))
    return obs.tolist(), type(vec).__name__ == "SquishyDropVectorEnv"


def test_make_in_a_spawned_worker():
    context = multiprocessing.get_context("spawn")
    with context.Pool(1) as pool:
        obs, vector_ok = pool.apply(make_and_step_in_worker, (4,))
    assert vector_ok
    env = gym.make(ENV_ID)
    env.reset(seed=4)
    for _ in range(10):
        expected, *_ = env.step(np.zeros(2, dtype=np.float32))
    env.close()
    assert np.array_equal(np.array(obs, dtype=np.float32), expected)
