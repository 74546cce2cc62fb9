"""14. SquishyDrop-v0 under random full-force actions, in both action modes.

Every action component is -1 or +1 (full force), resetting on every episode end.
Observations stay finite and inside the observation space, every info value is
finite, and the resident memory does not grow after warm-up. 5,000 steps per mode by
default; the full 100,000 are marked slow.
"""

from __future__ import annotations

import math
import os

import gymnasium as gym
import numpy as np
import pytest

import squishy_env  # noqa: F401  (registers SquishyDrop-v0)

WARM_UP = 1000
MAX_GROWTH = 16 * 2**20
"""bytes: resident memory may grow this much after warm-up (allocator noise), no more."""


def _resident_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _long_run(action_mode: str, steps: int) -> None:
    env = gym.make("SquishyDrop-v0", action_mode=action_mode)
    rng = np.random.default_rng(0)
    space = env.observation_space
    obs, _ = env.reset(seed=0)
    baseline = None
    unstable = 0
    try:
        for t in range(steps):
            action = rng.choice([-1.0, 1.0], size=env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            assert np.isfinite(obs).all(), f"step {t}: non-finite observation"
            assert space.contains(obs), f"step {t}: observation outside the space"
            assert math.isfinite(reward), f"step {t}"
            for key, value in info.items():
                assert math.isfinite(value), f"step {t}: info[{key!r}] = {value}"
            unstable += info["physics_unstable"]
            if terminated or truncated:
                obs, _ = env.reset()
                assert space.contains(obs)
            if t == WARM_UP:
                baseline = _resident_bytes()
        growth = _resident_bytes() - baseline
        assert growth < MAX_GROWTH, f"resident memory grew by {growth / 2**20:.1f} MiB"
    finally:
        env.close()
    # Episodes that went unstable are ended and reset (counted, not forbidden).
    assert unstable <= steps // 500


@pytest.mark.parametrize("action_mode", ["centroid", "points"])
def test_squishydrop_random_full_force(action_mode):
    _long_run(action_mode, 5_000)


@pytest.mark.slow
@pytest.mark.parametrize("action_mode", ["centroid", "points"])
def test_squishydrop_random_full_force_100k_steps(action_mode):
    _long_run(action_mode, 100_000)
