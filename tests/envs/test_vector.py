"""SquishyDropVectorEnv against the reference: gymnasium's SyncVectorEnv over single
envs from `gym.make`, step for step and bit for bit, in all three autoreset modes (in
DISABLED mode the test resets the finished worlds with a reset mask, as a caller does)."""

from __future__ import annotations

import contextlib
import functools
import gc
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from squishy_env.vector_env import SquishyDropVectorEnv
from tests.envs.conftest import ENV_ID, assert_infos_equal, masked_infos, no_warnings

MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED]


def _reference(num_envs: int, mode: AutoresetMode, max_episode_steps: int, **kwargs):
    fns = [
        functools.partial(gym.make, ENV_ID, max_episode_steps=max_episode_steps, **kwargs)
        for _ in range(num_envs)
    ]
    return SyncVectorEnv(fns, autoreset_mode=mode)


def _actions(rng: np.random.Generator, shape: tuple[int, ...], pushers: np.ndarray) -> np.ndarray:
    """Random actions; the worlds in `pushers` push down hard, so that they land and
    settle (terminate) well within the time limit while the others run into it."""
    action = rng.uniform(-1.0, 1.0, shape)
    action[pushers, 0::2] *= 0.1
    action[pushers, 1::2] = -1.0 + 0.15 * (action[pushers, 1::2] + 1.0)
    return action.astype(np.float32)


def _compare(ours, reference, mode, seed, steps, action_seed=0, check_ends=True) -> dict[str, int]:
    """Step both with the same actions; assert every output equal; count events."""
    n = ours.num_envs
    assert ours.metadata["autoreset_mode"] == mode == reference.metadata["autoreset_mode"]
    obs_a, info_a = ours.reset(seed=seed)
    obs_b, info_b = reference.reset(seed=seed)
    assert obs_a.dtype == obs_b.dtype and np.array_equal(obs_a, obs_b)
    assert_infos_equal(masked_infos(info_a, n), masked_infos(info_b, n), "reset")
    rng = np.random.default_rng(action_seed)
    pushers = np.arange(n) % 2 == 0
    counts = {"terminated": 0, "truncated": 0, "restarts": 0}
    previous_done = np.zeros(n, dtype=bool)
    for t in range(steps):
        action = _actions(rng, ours.action_space.shape, pushers)
        a = ours.step(action)
        b = reference.step(action)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), a, b, strict=False):
            assert x.dtype == y.dtype, f"step {t}: dtype of {name}: {x.dtype} != {y.dtype}"
            assert np.array_equal(x, y), f"step {t}: {name}:\n{x}\n!=\n{y}"
        assert ours.observation_space.contains(a[0])
        assert_infos_equal(masked_infos(a[4], n), masked_infos(b[4], n), f"step {t}")
        _, reward, terminated, truncated, info = a
        done = terminated | truncated
        if mode == AutoresetMode.NEXT_STEP:
            # The step after an end is the reset: reward 0, not done, no step info.
            assert (reward[previous_done] == 0.0).all()
            assert not done[previous_done].any()
            assert not info.get("_is_success", np.zeros(n, bool))[previous_done].any()
            counts["restarts"] += int(previous_done.sum())
            previous_done = done
        elif mode == AutoresetMode.SAME_STEP:
            assert np.array_equal(info.get("_final_obs", np.zeros(n, bool)), done)
            for i in np.flatnonzero(done):
                assert ours.single_observation_space.contains(info["final_obs"][i])
            counts["restarts"] += int(done.sum())
        elif done.any():
            _reset_finished(ours, reference, done, seed=None if counts["restarts"] % 2 else t)
            counts["restarts"] += int(done.sum())
        counts["terminated"] += int(terminated.sum())
        counts["truncated"] += int(truncated.sum())
    if check_ends:
        assert counts["terminated"] > 0 and counts["truncated"] > 0, counts
    return counts


def _reset_finished(ours, reference, done: np.ndarray, seed: int | None) -> None:
    """DISABLED mode: reset the worlds marked `done` in both envs (alternately with a
    new seed and with each world's own generator), and assert the same outcome."""
    obs_a, info_a = ours.reset(seed=seed, options={"reset_mask": done.copy()})
    obs_b, info_b = reference.reset(seed=seed, options={"reset_mask": done.copy()})
    assert obs_a.dtype == obs_b.dtype and np.array_equal(obs_a, obs_b), "after a masked reset"
    assert_infos_equal(masked_infos(info_a, len(done)), masked_infos(info_b, len(done)))


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize(
    ("num_envs", "max_episode_steps", "steps"),
    [
        pytest.param(4, 300, 700, id="4worlds-parallel-mixed-ends"),
        pytest.param(4, 60, 250, id="4worlds-parallel-truncations"),
        pytest.param(2, 300, 700, id="2worlds-serial-mixed-ends"),
    ],
)
def test_vector_env_matches_sync_vector_env(mode, num_envs, max_episode_steps, steps):
    with no_warnings():
        ours = gym.make_vec(
            ENV_ID, num_envs=num_envs, max_episode_steps=max_episode_steps, autoreset_mode=mode
        )
    reference = _reference(num_envs, mode, max_episode_steps)
    try:
        assert isinstance(ours, SquishyDropVectorEnv)
        counts = _compare(
            ours, reference, mode, seed=123, steps=steps, check_ends=max_episode_steps > 100
        )
        assert counts["restarts"] >= num_envs, counts
        if max_episode_steps == 60:
            assert counts["truncated"] >= num_envs * (steps // 60), counts
    finally:
        ours.close()
        reference.close()


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize(
    "kwargs",
    [
        pytest.param({"num_pegs": 3, "wind": 3.0}, id="pegs-wind"),
        pytest.param({"action_mode": "points", "obs_mode": "positions"}, id="points-positions"),
    ],
)
def test_vector_env_matches_sync_vector_env_long(mode, kwargs):
    ours = gym.make_vec(ENV_ID, num_envs=8, max_episode_steps=320, autoreset_mode=mode, **kwargs)
    reference = _reference(8, mode, 320, **kwargs)
    try:
        _compare(ours, reference, mode, seed=2024, steps=2000, action_seed=5)
    finally:
        ours.close()
        reference.close()


def _first_termination(make_env, seed: int, action: np.ndarray) -> int:
    """The step on which a single env, pushed with `action`, first terminates."""
    env = make_env(max_episode_steps=1000)
    env.reset(seed=seed)
    for step in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            assert terminated, "the push should settle the squishy within 1000 steps"
            return step
    raise AssertionError("no termination")


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
def test_termination_on_the_last_allowed_step_is_also_truncated(make_env, mode):
    """With the time limit set to the very step an episode terminates on, TimeLimit
    (and so SyncVectorEnv) reports terminated and truncated both True."""
    action = np.array([0.0, -1.0], dtype=np.float32)
    limit = _first_termination(make_env, seed=1, action=action)
    # One world: a second (seeded 2) may end sooner, which DISABLED mode refuses to step.
    ours = gym.make_vec(ENV_ID, num_envs=1, max_episode_steps=limit, autoreset_mode=mode)
    reference = _reference(1, mode, limit)
    try:
        ours.reset(seed=1)
        reference.reset(seed=1)
        for _ in range(limit):
            a = ours.step(action[None])
            b = reference.step(action[None])
        assert b[2][0] and b[3][0], "the scenario: world 0 terminates at the time limit"
        for name, x, y in zip(("terminated", "truncated"), a[2:4], b[2:4], strict=True):
            assert np.array_equal(x, y), f"{name}: ours {x}, reference {y}"
    finally:
        ours.close()
        reference.close()


@pytest.mark.parametrize(
    ("requested", "expected"),
    [
        (None, AutoresetMode.NEXT_STEP),
        (AutoresetMode.NEXT_STEP, AutoresetMode.NEXT_STEP),
        (AutoresetMode.SAME_STEP, AutoresetMode.SAME_STEP),
        ("SameStep", AutoresetMode.SAME_STEP),
        (AutoresetMode.DISABLED, AutoresetMode.DISABLED),
        ("Disabled", AutoresetMode.DISABLED),
    ],
)
def test_autoreset_mode_metadata(make_vec, requested, expected):
    kwargs = {} if requested is None else {"autoreset_mode": requested}
    with no_warnings():
        env = make_vec(3, **kwargs)
    assert env.metadata["autoreset_mode"] == expected
    assert env.autoreset_mode == expected
    assert SquishyDropVectorEnv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP


def test_unknown_autoreset_mode_is_refused(make_vec):
    with pytest.raises(ValueError, match="Bounce"):
        make_vec(2, autoreset_mode="Bounce")


def _run_until_a_world_ends(ours, reference, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Push both envs (DISABLED mode) down until some world ends: the last action and
    which worlds ended."""
    ours.reset(seed=seed)
    reference.reset(seed=seed)
    action = np.tile(np.array([0.0, -1.0], dtype=np.float32), (ours.num_envs, 1))
    action[1:, 1] = 1.0 / 1.5  # only world 0 is pushed down; the others hover (weight)
    for _ in range(1000):
        _, _, terminated_a, truncated_a, _ = ours.step(action)
        _, _, terminated_b, truncated_b, _ = reference.step(action)
        done = terminated_a | truncated_a
        assert np.array_equal(done, terminated_b | truncated_b)
        if done.any():
            return action, done
    raise AssertionError("no world ended within 1000 steps")


def test_disabled_mode_refuses_to_step_an_ended_world_as_sync_vector_env_does():
    """Stepping an ended world without resetting it: SyncVectorEnv asserts, ours raises
    ResetNeeded naming the worlds, before anything moves; after the masked reset both go
    on identically, the other worlds untouched."""
    mode = AutoresetMode.DISABLED
    ours = gym.make_vec(ENV_ID, num_envs=3, max_episode_steps=300, autoreset_mode=mode)
    reference = _reference(3, mode, 300)
    try:
        action, done = _run_until_a_world_ends(ours, reference, seed=4)
        assert done.tolist() == [True, False, False]
        with pytest.raises(AssertionError):
            reference.step(action)
        positions = ours.unwrapped.task.state.positions.copy()
        with pytest.raises(ResetNeeded, match=r"worlds \[0\].*reset_mask"):
            ours.step(action)
        assert np.array_equal(ours.unwrapped.task.state.positions, positions)
        _reset_finished(ours, reference, done, seed=None)
        for _ in range(5):
            a, b = ours.step(action), reference.step(action)
            for x, y in zip(a[:4], b[:4], strict=True):
                assert np.array_equal(x, y)
    finally:
        ours.close()
        reference.close()


@pytest.mark.parametrize(
    ("mask", "fragment"),
    [
        pytest.param([True, False], "NumPy array of dtype bool", id="list"),
        pytest.param(np.array([1, 0]), "NumPy array of dtype bool", id="int-array"),
        pytest.param(np.array([True, False, True]), "shape (2,)", id="wrong-shape"),
        pytest.param(np.zeros(2, dtype=bool), "at least one world", id="none-marked"),
    ],
)
def test_bad_reset_mask_is_refused(make_vec, mask, fragment):
    env = make_vec(2, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"reset_mask") as error:
        env.reset(options={"reset_mask": mask})
    assert fragment in str(error.value)


def test_reset_mask_on_the_first_reset_is_refused(make_vec):
    env = make_vec(2, autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match=r"reset_mask.*first reset"):
        env.reset(seed=0, options={"reset_mask": np.array([True, False])})


def test_make_vec_uses_registered_time_limit(make_vec):
    env = make_vec(2)
    assert env.max_episode_steps == gym.spec(ENV_ID).max_episode_steps == 500


@pytest.mark.parametrize("num_envs", [1, 3, 5])
def test_observations_inside_batched_space(make_vec, num_envs):
    env = make_vec(num_envs, max_episode_steps=80)
    assert env.observation_space.shape == (num_envs, *env.single_observation_space.shape)
    assert env.action_space.shape == (num_envs, *env.single_action_space.shape)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(200):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert all(env.single_observation_space.contains(o) for o in obs)
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
        assert reward.shape == terminated.shape == truncated.shape == (num_envs,)


def test_render_returns_one_frame_per_world_matching_single_env(make_vec, make_env):
    n, seed = 3, 8
    env = make_vec(n, render_mode="rgb_array")
    singles = [make_env(render_mode="rgb_array") for _ in range(n)]
    env.reset(seed=seed)
    for i, single in enumerate(singles):
        single.reset(seed=seed + i)
    actions = np.random.default_rng(1).uniform(-1, 1, (30, n, 2)).astype(np.float32)
    for t in (0, 30):
        if t:
            for action in actions:
                env.step(action)
                for single, a in zip(singles, action, strict=True):
                    single.step(a)
        frames = env.render()
        assert isinstance(frames, tuple) and len(frames) == n
        for i, frame in enumerate(frames):
            assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
            assert frame.flags["C_CONTIGUOUS"]
            assert np.array_equal(frame, singles[i].render()), f"world {i} after {t} steps"
        assert not np.array_equal(frames[0], frames[1])


def test_render_without_render_mode_returns_none(make_vec):
    env = make_vec(2)
    env.reset(seed=0)
    assert env.render() is None


def test_every_declared_vector_render_mode_is_accepted(make_vec):
    modes = SquishyDropVectorEnv.metadata["render_modes"]
    assert "rgb_array" in modes
    for mode in modes:
        env = make_vec(2, render_mode=mode)
        env.reset(seed=0)
        env.render()


def test_a_refused_construction_closes_cleanly():
    """Gymnasium 1.2's VectorEnv.__del__ closes even an env whose __init__ raised (1.4
    has no __del__): that close must not fail for want of attributes."""
    caught = []
    hook, sys.unraisablehook = sys.unraisablehook, caught.append
    try:
        with contextlib.suppress(ValueError):
            SquishyDropVectorEnv(num_envs=0)
        gc.collect()
    finally:
        sys.unraisablehook = hook
    assert [str(c.exc_value) for c in caught] == []
