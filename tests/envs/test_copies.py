"""Copies (`copy.deepcopy`, pickling) of worlds and envs are independent objects that
continue bit for bit like their original (docs/reliability.md, "Copies of worlds and
envs"). Before, an env's copy observed the original's worlds, paid reward 0.0, never
terminated and ignored reset options: its views no longer shared memory with the
packed buffers its compiled step wrote."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

from squishy_env.physics import Scene
from tests.envs.conftest import ENV_ID, assert_infos_equal, masked_infos
from tests.physics.test_world import _busy_scene

STEPS = 700
"""Steps of each run after the copy: two or more episode ends of a pushed-down squishy."""
COPIERS = {
    "deepcopy": copy.deepcopy,
    "pickle": lambda thing: pickle.loads(pickle.dumps(thing)),
}
PAD_LEFT = {"pad_x": 2.0}
"""A reset option that every other episode of a run uses."""


def _single_run(env: gym.Env, steps: int, seed: int) -> list:
    """Every output of `steps` random steps (actions from a generator seeded `seed`),
    resetting at each episode end, every other time with PAD_LEFT."""
    actions = np.random.default_rng(seed)
    out, episodes = [], 0
    for _ in range(steps):
        action = actions.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        action[0] *= 0.2
        action[1] = min(action[1], -0.5)  # push down: episodes end within the run
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            episodes += 1
            obs, info = env.reset(options=PAD_LEFT if episodes % 2 else None)
            out.append((obs, info))
    assert episodes >= 2, "the run should span episodes"
    return out


def _assert_same_run(a: list, b: list) -> None:
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x[0].dtype == y[0].dtype and np.array_equal(x[0], y[0]), f"entry {t}: obs"
        assert x[1:] == y[1:], f"entry {t}: {x[1:]} != {y[1:]}"


@pytest.mark.parametrize("copier", COPIERS)
@pytest.mark.parametrize("unwrapped", [False, True], ids=["gym.make", "unwrapped"])
def test_a_copied_env_continues_like_its_original_and_apart_from_it(copier, unwrapped):
    made = gym.make(ENV_ID, max_episode_steps=120, num_pegs=2, wind=3.0)
    env = made.unwrapped if unwrapped else made
    env.reset(seed=4, options={"pad_x": 8.0, "spawn_x": 3.0})
    for _ in range(40):  # mid-episode: touching down, with contacts and strain
        env.step(np.array([0.3, -1.0], dtype=np.float32))
    twin = COPIERS[copier](env)
    assert type(twin) is type(env) and twin.unwrapped.task is not env.unwrapped.task
    # The copy first, all the way: stepping it must not move the original.
    copied = _single_run(twin, STEPS, seed=5)
    original = _single_run(env, STEPS, seed=5)
    _assert_same_run(copied, original)
    # The options reach the copy's worlds: its pad is where a reset put it.
    twin.reset(options={"pad_x": 8.0})
    assert twin.unwrapped.task.pad_x[0] == 8.0
    assert twin.unwrapped.task.world.static_polygon(0, twin.unwrapped.task.pad_index)[
        :, 0
    ].mean() == pytest.approx(8.0)
    made.close()


def test_a_copy_makes_its_own_renderer():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=1)
    env.step(np.zeros(2, dtype=np.float32))
    frame = env.render()
    twin = copy.deepcopy(env)
    assert twin.unwrapped._renderer is None and env.unwrapped._renderer is not None
    assert np.array_equal(twin.render(), frame)
    env.close()
    twin.close()


def _vector_run(envs: gym.vector.VectorEnv, steps: int, seed: int) -> list:
    """("step" or "reset", its arrays, its infos as `masked_infos`) for `steps` random
    steps, with a reset with PAD_LEFT halfway."""
    actions = np.random.default_rng(seed)
    out = []
    for t in range(steps):
        action = actions.uniform(-1.0, 1.0, envs.action_space.shape).astype(np.float32)
        action[:, 0] *= 0.2
        action[:, 1] = np.minimum(action[:, 1], -0.5)
        *arrays, info = envs.step(action)
        out.append(("step", arrays, masked_infos(info, envs.num_envs)))
        if t == steps // 2:
            obs, info = envs.reset(options=PAD_LEFT)
            out.append(("reset", [obs], masked_infos(info, envs.num_envs)))
    return out


@pytest.mark.parametrize("copier", COPIERS)
def test_a_copied_vector_env_continues_like_its_original_and_apart_from_it(copier):
    # Threaded worlds, and a time limit at which these actions end episodes both ways.
    envs = gym.make_vec(ENV_ID, num_envs=4, max_episode_steps=230)
    envs.reset(seed=8)
    for _ in range(30):
        envs.step(np.tile([0.2, -1.0], (4, 1)).astype(np.float32))
    twin = COPIERS[copier](envs)
    copied = _vector_run(twin, STEPS, seed=9)
    original = _vector_run(envs, STEPS, seed=9)
    assert len(copied) == len(original)
    for t, ((kind_a, arrays_a, info_a), (kind_b, arrays_b, info_b)) in enumerate(
        zip(copied, original, strict=True)
    ):
        assert kind_a == kind_b
        for x, y in zip(arrays_a, arrays_b, strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y), f"entry {t}"
        assert_infos_equal(info_a, info_b, f"entry {t}")
    ends = [arrays[2:4] for kind, arrays, _ in original if kind == "step"]
    assert all(np.any(flags) for flags in zip(*ends, strict=True)), "episodes should end both ways"
    envs.close()
    twin.close()


@pytest.mark.parametrize("copier", COPIERS)
def test_a_copied_world_steps_on_like_its_original_and_apart_from_it(copier):
    world = Scene(_busy_scene()).build(5)  # the threaded step; bodies, pressure, friction
    state = world.initial_state()
    world.place_static(3, 0, (6.0, 1.0))  # a placement only this world has
    rng = np.random.default_rng(2)
    for _ in range(20):
        world.step(state, rng.normal(0.0, 3.0, state.positions.shape))
    twin, twin_state = COPIERS[copier]((world, state))
    assert np.array_equal(twin.work.static_vertices, world.work.static_vertices)
    controls = np.random.default_rng(3).normal(0.0, 3.0, (300, *state.positions.shape))
    runs = []
    for w, s in ((twin, twin_state), (world, state)):  # the copy first
        run = []
        for control in controls:
            w.step(s, control)
            run.append((s.positions.copy(), s.velocities.copy(), w.penetration.copy(),
                        w.contacts.counts.copy()))  # fmt: skip
        runs.append(run)
    for t, (a, b) in enumerate(zip(*runs, strict=True)):
        assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), f"step {t}"
    assert np.isfinite(state.positions).all() and runs[1][-1][3].any()  # contacts happened
