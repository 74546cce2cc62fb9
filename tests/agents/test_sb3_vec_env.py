"""SquishyDropSB3VecEnv: SB3's VecEnv contract, checked against a Gymnasium reference
(SyncVectorEnv over single envs, same-step autoreset) and under SB3's wrappers."""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from functools import partial

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from agents.sb3_vec_env import SquishyDropSB3VecEnv
from squishy_env import ENV_ID

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

INFO_KEYS = (
    "is_success",
    "landing_error",
    "impact_speed",
    "touched_down",
    "peak_strain",
    "physics_unstable",
)
Policy = Callable[[np.ndarray, np.random.Generator], np.ndarray]


# --- policies --------------------------------------------------------------------


def random_policy(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (len(obs), 2)).astype(np.float32)


def lander_policy(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Steer over the pad and brake to about 1 m/s near the floor, with a little noise:
    most episodes settle (terminate) within 170 steps, many on the pad (success)."""
    n, points = len(obs), (obs.shape[1] - 2) // 4
    x = (obs[:, 0 : 2 * points : 2].mean(axis=1) + 1.0) / 2.0 * 10.0
    y = (obs[:, 1 : 2 * points : 2].mean(axis=1) + 1.0) / 2.0 * 7.5
    velocity = obs[:, 2 * points : 4 * points].reshape(n, points, 2).mean(axis=1) * 10.0
    pad_x = (obs[:, 4 * points] + 1.0) / 2.0 * 10.0
    target_vy = np.where(y < 2.0, -1.0, -3.0)
    action = np.stack([pad_x - x - velocity[:, 0], target_vy - velocity[:, 1]], axis=1)
    action += 0.1 * rng.uniform(-1.0, 1.0, (n, 2))
    return np.clip(action, -1.0, 1.0).astype(np.float32)


def reference_env(num_envs: int, max_episode_steps: int) -> SyncVectorEnv:
    """Gymnasium's own vectorisation of the single env, resetting in the same step."""
    make = partial(gym.make, ENV_ID, max_episode_steps=max_episode_steps)
    return SyncVectorEnv([make for _ in range(num_envs)], autoreset_mode=AutoresetMode.SAME_STEP)


# --- 1. SB3 contract against the Gymnasium reference ----------------------------


@pytest.mark.parametrize(
    ("policy", "max_episode_steps", "steps"),
    [(random_policy, 40, 300), (lander_policy, 170, 400)],
    ids=["random-truncations", "lander-terminations"],
)
def test_matches_gymnasium_reference_step_for_step(
    policy: Policy, max_episode_steps: int, steps: int
) -> None:
    num_envs, seed = 4, 11
    venv = SquishyDropSB3VecEnv(num_envs, seed=seed, max_episode_steps=max_episode_steps)
    reference = reference_env(num_envs, max_episode_steps)
    ref_obs, _ = reference.reset(seed=seed)  # world i gets seed + i
    obs = venv.reset()
    np.testing.assert_array_equal(obs, ref_obs)
    rng = np.random.default_rng(0)
    seen = {"terminated": 0, "truncated": 0, "success": 0}
    for _ in range(steps):
        actions = policy(obs, rng)
        ref_obs, ref_rewards, ref_terminated, ref_truncated, ref_info = reference.step(actions)
        obs, rewards, dones, infos = venv.step(actions)

        assert obs.dtype == np.float32 and obs.shape == ref_obs.shape
        assert rewards.dtype == np.float32 and dones.dtype == np.bool_
        np.testing.assert_array_equal(obs, ref_obs)
        np.testing.assert_array_equal(rewards, ref_rewards.astype(np.float32))
        np.testing.assert_array_equal(dones, ref_terminated | ref_truncated)
        assert len(infos) == num_envs
        for i, info in enumerate(infos):
            time_limit = bool(ref_truncated[i] and not ref_terminated[i])
            assert info["TimeLimit.truncated"] is time_limit
            if dones[i]:
                # The final step's info, as the reference reports it in final_info.
                np.testing.assert_array_equal(
                    info["terminal_observation"], ref_info["final_obs"][i]
                )
                expected = {k: ref_info["final_info"][k][i] for k in INFO_KEYS}
                seen["terminated"] += bool(ref_terminated[i])
                seen["truncated"] += time_limit
                seen["success"] += bool(expected["is_success"])
            else:
                assert "terminal_observation" not in info
                expected = {k: ref_info[k][i] for k in INFO_KEYS}
            for key, value in expected.items():
                assert info[key] == value, key
                assert type(info[key]) in (bool, float), (key, type(info[key]))
    venv.close()
    reference.close()
    if policy is lander_policy:
        # The run covers termination and success (the random run covers truncation).
        assert seen["terminated"] >= 3 and seen["success"] >= 1, seen
    else:
        assert seen["truncated"] == num_envs * (steps // max_episode_steps), seen


def test_step_types_and_spaces() -> None:
    venv = SquishyDropSB3VecEnv(3, seed=0, max_episode_steps=5)
    assert isinstance(venv, VecEnv)
    assert venv.num_envs == 3
    assert venv.observation_space == venv.vector_env.single_observation_space
    assert venv.action_space == venv.vector_env.single_action_space
    obs = venv.reset()
    assert obs.dtype == np.float32 and obs.shape == (3, *venv.observation_space.shape)
    actions = np.zeros((3, *venv.action_space.shape), dtype=np.float32)
    for step in range(1, 6):
        obs, rewards, dones, infos = venv.step(actions)
        assert obs.shape == (3, *venv.observation_space.shape) and obs.dtype == np.float32
        assert rewards.shape == (3,) and rewards.dtype == np.float32
        assert dones.shape == (3,) and dones.dtype == np.bool_
        assert isinstance(infos, list) and all(isinstance(info, dict) for info in infos)
        assert dones.all() == (step == 5)
    assert all(info["TimeLimit.truncated"] for info in infos)
    assert all(venv.reset_infos[i] == {} for i in range(3))


def test_invalid_use_is_refused() -> None:
    with pytest.raises(TypeError, match="autoreset_mode"):
        SquishyDropSB3VecEnv(2, autoreset_mode=AutoresetMode.NEXT_STEP)
    venv = SquishyDropSB3VecEnv(2, seed=0)
    venv.reset()
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 2), np.nan, dtype=np.float32))
    venv.close()
    venv.close()  # closing twice is fine


# --- 2. SB3 wrappers and callbacks ------------------------------------------------


def test_vec_monitor_episode_stats_sum_raw_rewards() -> None:
    num_envs, max_episode_steps = 3, 25
    venv = VecMonitor(SquishyDropSB3VecEnv(num_envs, seed=5, max_episode_steps=max_episode_steps))
    obs = venv.reset()
    rng = np.random.default_rng(1)
    returns = np.zeros(num_envs, dtype=np.float32)  # accumulated as VecMonitor does
    returns64 = np.zeros(num_envs)
    episodes = 0
    for _ in range(2 * max_episode_steps):
        obs, rewards, dones, infos = venv.step(random_policy(obs, rng))
        returns += rewards
        returns64 += rewards
        for i in range(num_envs):
            if dones[i]:
                episode = infos[i]["episode"]
                assert episode["r"] == returns[i]
                assert episode["r"] == pytest.approx(returns64[i], rel=1e-5, abs=1e-5)
                assert episode["l"] == max_episode_steps
                assert episode["t"] >= 0.0
                returns[i] = returns64[i] = 0.0
                episodes += 1
            else:
                assert "episode" not in infos[i]
    assert episodes == 2 * num_envs
    venv.close()


def test_vec_normalize_sees_raw_values() -> None:
    num_envs, max_episode_steps = 2, 15
    raw = SquishyDropSB3VecEnv(num_envs, seed=9, max_episode_steps=max_episode_steps)
    normalized = VecNormalize(
        SquishyDropSB3VecEnv(num_envs, seed=9, max_episode_steps=max_episode_steps)
    )
    raw_reset = raw.reset()
    obs = normalized.reset()
    np.testing.assert_array_equal(normalized.get_original_obs(), raw_reset)
    rng = np.random.default_rng(2)
    for _ in range(3 * max_episode_steps):
        actions = random_policy(obs, rng)
        raw_obs_, raw_rewards, raw_dones, raw_infos = raw.step(actions)
        obs, rewards, dones, infos = normalized.step(actions)
        np.testing.assert_array_equal(dones, raw_dones)
        np.testing.assert_array_equal(normalized.get_original_obs(), raw_obs_)
        np.testing.assert_array_equal(normalized.get_original_reward(), raw_rewards)
        np.testing.assert_allclose(obs, normalized.normalize_obs(raw_obs_))
        assert np.isfinite(obs).all() and np.isfinite(rewards).all()
        for i in np.flatnonzero(dones):
            np.testing.assert_allclose(
                infos[i]["terminal_observation"],
                normalized.normalize_obs(raw_infos[i]["terminal_observation"]),
            )
    raw.close()
    normalized.close()


def test_vec_video_recorder_writes_mp4(tmp_path) -> None:
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    venv = SquishyDropSB3VecEnv(2, seed=0, max_episode_steps=10, render_mode="rgb_array")
    recorder = VecVideoRecorder(
        venv, str(tmp_path), record_video_trigger=lambda step: step == 0, video_length=5
    )
    recorder.reset()
    for _ in range(7):
        recorder.step(np.zeros((2, 2), dtype=np.float32))
    recorder.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0


def test_ppo_learns_with_eval_callback(tmp_path) -> None:
    n_envs, max_episode_steps = 2, 20
    train_env = VecMonitor(
        SquishyDropSB3VecEnv(n_envs, seed=0, max_episode_steps=max_episode_steps)
    )
    eval_env = VecMonitor(
        SquishyDropSB3VecEnv(n_envs, seed=100, max_episode_steps=max_episode_steps)
    )
    # EvalCallback keeps its evaluations_* lists only with a log_path.
    callback = EvalCallback(
        eval_env, n_eval_episodes=2, eval_freq=128 // n_envs, log_path=str(tmp_path), verbose=0
    )
    model = PPO("MlpPolicy", train_env, n_steps=64, batch_size=64, device="cpu", seed=0)
    model.learn(total_timesteps=256, callback=callback)
    # 256 steps / 2 envs = 128 calls: evaluations at calls 64 and 128.
    assert model.num_timesteps == 256
    assert len(callback.evaluations_results) == 2
    assert len(callback.evaluations_successes) == 2
    assert all(
        len(s) == 2 and all(isinstance(x, bool) for x in s) for s in callback.evaluations_successes
    )
    assert np.isfinite(callback.last_mean_reward)
    assert all(lengths == [max_episode_steps] * 2 for lengths in callback.evaluations_length)
    saved = np.load(tmp_path / "evaluations.npz")
    np.testing.assert_array_equal(saved["successes"], callback.evaluations_successes)
    train_env.close()
    eval_env.close()


# --- 3. reset infos, seeds and options --------------------------------------------


def test_reset_infos_one_dict_per_world() -> None:
    venv = SquishyDropSB3VecEnv(5, seed=0)
    venv.reset()
    assert len(venv.reset_infos) == 5 and all(info == {} for info in venv.reset_infos)


def test_seed_makes_reset_reproducible() -> None:
    venv = SquishyDropSB3VecEnv(3)
    assert venv.seed(3) == [3, 4, 5]
    first = venv.reset()
    assert venv._seeds == [None, None, None]  # used once, as in SB3's DummyVecEnv
    unseeded = venv.reset()
    venv.seed(3)
    second = venv.reset()
    venv.seed(4)
    other = venv.reset()
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, unseeded)
    assert not np.array_equal(first, other)
    # World i gets seed + i: seed(4)'s world 0 is seed(3)'s world 1.
    np.testing.assert_array_equal(other[:2], first[1:])
    # The constructor's seed is the same as seed() before the first reset.
    np.testing.assert_array_equal(SquishyDropSB3VecEnv(3, seed=3).reset(), first)


def test_seeded_rollouts_are_identical() -> None:
    results = []
    for _ in range(2):
        venv = SquishyDropSB3VecEnv(2, seed=21, max_episode_steps=30)
        obs, rng, trace = venv.reset(), np.random.default_rng(3), []
        for _ in range(70):
            obs, rewards, dones, _ = venv.step(random_policy(obs, rng))
            trace.append((obs, rewards, dones))
        results.append(trace)
    for (o1, r1, d1), (o2, r2, d2) in zip(*results, strict=True):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)


def test_set_options_apply_to_next_reset_only() -> None:
    venv = SquishyDropSB3VecEnv(3, seed=0)
    pad_index = venv.observation_space.shape[0] - 2
    venv.set_options({"pad_x": 5.0})
    obs = venv.reset()
    np.testing.assert_allclose(obs[:, pad_index], 0.0, atol=1e-7)  # 5 m / 10 m * 2 - 1
    obs = venv.reset()
    assert not np.allclose(obs[:, pad_index], 0.0)
    venv.set_options([{"pad_x": 5.0}, {"pad_x": 6.0}, {}])
    with pytest.raises(ValueError, match="different options"):
        venv.reset()


# --- 4. rendering -------------------------------------------------------------------


def test_get_images_returns_one_rgb_frame_per_world() -> None:
    venv = SquishyDropSB3VecEnv(3, seed=0, render_mode="rgb_array")
    venv.reset()
    frames = venv.get_images()
    assert len(frames) == 3
    for frame in frames:
        assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert not np.array_equal(frames[0], frames[1])  # different worlds, different pictures
    height, width, _ = frames[0].shape
    # SB3's base render tiles the frames: 3 worlds make a 2 x 2 grid.
    tiled = venv.render()
    assert tiled.shape == (2 * height, 2 * width, 3) and tiled.dtype == np.uint8
    np.testing.assert_array_equal(tiled[:height, :width], frames[0])
    np.testing.assert_array_equal(venv.render("rgb_array"), tiled)
    assert venv.metadata["render_fps"] == 60
    venv.close()


def test_get_images_without_render_mode_warns() -> None:
    venv = SquishyDropSB3VecEnv(2, seed=0)
    venv.reset()
    with pytest.warns(UserWarning, match="rgb_array"):
        assert venv.get_images() == [None, None]
    with pytest.warns(UserWarning, match="render_mode"):
        assert venv.render() is None


# --- attribute access -----------------------------------------------------------


def test_get_attr() -> None:
    venv = SquishyDropSB3VecEnv(3, seed=0, max_episode_steps=77, render_mode="rgb_array")
    obs = venv.reset()
    assert venv.get_attr("render_mode") == ["rgb_array"] * 3
    assert venv.get_attr("observation_space", indices=1) == [venv.observation_space]
    assert venv.get_attr("action_space", indices=[0, 2]) == [venv.action_space] * 2
    assert venv.get_attr("max_episode_steps") == [77] * 3
    assert venv.get_attr("obs_dim") == [obs.shape[1]] * 3  # from the task
    pad_x = np.array(venv.get_attr("pad_x"))
    np.testing.assert_allclose(pad_x / 10.0 * 2.0 - 1.0, obs[:, -2], rtol=1e-6)
    generators = venv.get_attr("np_random")
    assert len({id(g) for g in generators}) == 3
    assert venv.has_attr("peak_strain") and not venv.has_attr("no_such_thing")
    with pytest.raises(AttributeError, match="no_such_thing"):
        venv.get_attr("no_such_thing")
    with pytest.raises(AttributeError, match="_rngs"):
        venv.get_attr("_rngs")
    with pytest.raises(IndexError):
        venv.get_attr("render_mode", indices=[3])


def test_set_attr() -> None:
    venv = SquishyDropSB3VecEnv(2, seed=0, max_episode_steps=50)
    venv.reset()
    venv.set_attr("max_episode_steps", 3)
    zeros = np.zeros((2, 2), dtype=np.float32)
    dones = [venv.step(zeros)[2] for _ in range(3)]
    assert [d.all() for d in dones] == [False, False, True]
    with pytest.raises(NotImplementedError, match="indices"):
        venv.set_attr("max_episode_steps", 5, indices=[0])
    with pytest.raises(NotImplementedError, match="pad_x"):
        venv.set_attr("pad_x", 1.0)
    with pytest.raises(NotImplementedError, match="render_mode"):
        venv.set_attr("render_mode", "rgb_array")
    with pytest.raises(AttributeError, match="no_such_thing"):
        venv.set_attr("no_such_thing", 1)


def test_env_method_and_env_is_wrapped() -> None:
    venv = SquishyDropSB3VecEnv(2, seed=0, render_mode="rgb_array")
    venv.reset()
    frames = venv.env_method("render", indices=[1])
    assert len(frames) == 1
    np.testing.assert_array_equal(frames[0], venv.get_images()[1])
    for name in ("reset", "step", "close"):
        with pytest.raises(NotImplementedError, match=name):
            venv.env_method(name)
    with pytest.raises(AttributeError, match="no_such_method"):
        venv.env_method("no_such_method")
    with pytest.raises(NotImplementedError, match="indices"):
        venv.env_method("close_extras", indices=[0])
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit) == [False, False]
    assert venv.env_is_wrapped(gym.Wrapper, indices=1) == [False]
    assert SquishyDropSB3VecEnv(2).env_method("render") == [None, None]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        venv.close()
