"""Seeding: same seed and actions give bitwise-identical rollouts; nothing reads the
global `random` or `np.random` state."""

from __future__ import annotations

import random

import numpy as np
import pytest

from tests.envs.conftest import CONFIGS, NUM_POINTS


def _rollout(env, seed: int, steps: int, action_seed: int = 0) -> list:
    """Every output of `steps` steps with actions from their own generator, resetting
    (unseeded, so the env's generator carries on) at each episode end."""
    actions = np.random.default_rng(action_seed)
    shape = env.action_space.shape
    obs, info = env.reset(seed=seed)
    out = [("reset", obs, info)]
    for _ in range(steps):
        # Mostly push down, so episodes end (and reset) within the rollout.
        action = actions.uniform(-1.0, 1.0, shape).astype(np.float32)
        action[1::2] = np.clip(action[1::2] - 0.8, -1.0, 1.0)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append(("step", obs, reward, terminated, truncated, info))
        if terminated or truncated:
            obs, info = env.reset()
            out.append(("reset", obs, info))
    return out


def _assert_identical(a: list, b: list) -> None:
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x[0] == y[0], f"entry {t}: {x[0]} vs {y[0]}"
        assert x[1].dtype == y[1].dtype and np.array_equal(x[1], y[1]), f"entry {t}: obs differ"
        assert x[2:] == y[2:], f"entry {t}: {x[2:]} != {y[2:]}"  # rewards, flags, infos


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_same_seed_same_actions_identical_rollouts(make_env, kwargs):
    a = _rollout(make_env(**kwargs), seed=7, steps=1200)
    b = _rollout(make_env(**kwargs), seed=7, steps=1200)
    assert sum(entry[0] == "reset" for entry in a) >= 3, "the rollout should span episodes"
    _assert_identical(a, b)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_different_seeds_differ(make_env, kwargs):
    env = make_env(**kwargs)
    first = {seed: env.reset(seed=seed)[0] for seed in range(5)}
    for s in range(5):
        for t in range(s + 1, 5):
            assert not np.array_equal(first[s], first[t]), f"seeds {s} and {t}"
    a = _rollout(make_env(**kwargs), seed=1, steps=50)
    b = _rollout(make_env(**kwargs), seed=2, steps=50)
    assert not all(np.array_equal(x[1], y[1]) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_reset_with_same_seed_twice_gives_same_first_obs(make_env, kwargs):
    env = make_env(**kwargs)
    first, _ = env.reset(seed=42)
    env.action_space.seed(0)
    for _ in range(30):
        env.step(env.action_space.sample())
    again, _ = env.reset(seed=42)
    assert np.array_equal(first, again)
    # The episode after it, unseeded, follows the same generator too.
    second, _ = env.reset()
    env.reset(seed=42)
    assert np.array_equal(env.reset()[0], second)
    assert not np.array_equal(first, second)


def test_wind_and_pegs_are_drawn_from_the_seed(make_env):
    """Pegs and wind differ per seed and repeat with it (they are not in the obs, so
    look at the task's placement)."""
    env = make_env(num_pegs=2, wind=3.0)
    task = env.unwrapped.task

    def draw(seed):
        env.reset(seed=seed)
        pegs = [task.world.static_polygon(0, i).copy() for i in task.peg_indices]
        return np.concatenate(pegs), float(task.wind[0])

    pegs_a, wind_a = draw(3)
    pegs_b, wind_b = draw(4)
    pegs_c, wind_c = draw(3)
    assert np.array_equal(pegs_a, pegs_c) and wind_a == wind_c
    assert not np.array_equal(pegs_a, pegs_b) and wind_a != wind_b
    assert 0.0 < abs(wind_a) <= 3.0


def test_reset_option_does_not_shift_other_draws(make_env):
    """Fixing pad_x changes only the pad entries; the spawn drawn from the seed stays."""
    env = make_env()
    plain, _ = env.reset(seed=5)
    fixed, _ = env.reset(seed=5, options={"pad_x": 3.0})
    pad = 4 * NUM_POINTS
    assert np.array_equal(plain[:pad], fixed[:pad])
    assert fixed[pad] == np.float32(3.0 / 10.0 * 2.0 - 1.0)
    assert plain[pad] != fixed[pad]
    # ... and the next episode's draws are the same as without the option.
    after_plain = (env.reset(seed=5), env.reset())[1][0]
    after_fixed = (env.reset(seed=5, options={"pad_x": 3.0}), env.reset())[1][0]
    assert np.array_equal(after_plain, after_fixed)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_global_rng_state_does_not_matter(make_env, kwargs):
    # The legacy global generators, on purpose: the env must not read them.
    np.random.seed(0)  # noqa: NPY002
    random.seed(0)
    a = _rollout(make_env(**kwargs), seed=9, steps=300)
    np.random.seed(12345)  # noqa: NPY002
    random.seed(999)
    np.random.random(17)  # noqa: NPY002 (and move the global streams on)
    random.random()
    b = _rollout(make_env(**kwargs), seed=9, steps=300)
    _assert_identical(a, b)


LEGACY_NP_RANDOM = [
    "seed", "random", "rand", "randn", "randint", "random_sample", "uniform", "normal",
    "choice", "shuffle", "permutation", "get_state", "set_state", "standard_normal",
]  # fmt: skip
STDLIB_RANDOM = ["seed", "random", "uniform", "randint", "randrange", "choice", "shuffle",
                 "gauss", "getstate", "setstate", "sample"]  # fmt: skip


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_no_global_rng_is_used(make_env, make_vec, monkeypatch, kwargs):
    """Make, seed, reset, step and autoreset with every global-RNG function raising."""

    def forbidden(name):
        def raiser(*args, **kwargs):
            raise AssertionError(f"the env used the global RNG: {name}")

        return raiser

    for name in LEGACY_NP_RANDOM:
        monkeypatch.setattr(np.random, name, forbidden(f"np.random.{name}"))
    for name in STDLIB_RANDOM:
        monkeypatch.setattr(random, name, forbidden(f"random.{name}"))
    _rollout(make_env(**kwargs), seed=3, steps=300)
    _rollout(make_env(**kwargs), seed=None, steps=20)  # unseeded: OS entropy, not globals
    vec = make_vec(3, max_episode_steps=40, **kwargs)
    vec.reset(seed=3)
    actions = np.random.default_rng(0)
    for _ in range(100):
        vec.step(actions.uniform(-1, 1, vec.action_space.shape).astype(np.float32))
    vec.reset()


def test_vector_env_same_seed_identical(make_vec):
    actions = np.random.default_rng(0).uniform(-1, 1, (200, 4, 2)).astype(np.float32)

    def run():
        env = make_vec(4, max_episode_steps=70)
        out = [env.reset(seed=21)[0]]
        for action in actions:
            obs, reward, terminated, truncated, _ = env.step(action)
            out += [obs, reward, terminated, truncated]
        return out

    a, b = run(), run()
    assert all(x.dtype == y.dtype and np.array_equal(x, y) for x, y in zip(a, b, strict=True))
