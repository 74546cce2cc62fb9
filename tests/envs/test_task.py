"""The task itself: spaces, observation layout, landings, rewards and episode ends,
against what SquishyDropEnv's docstring specifies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from squishy_env.physics import load_scene
from squishy_env.physics.builders import signed_area
from squishy_env.physics.scene import plain_bodies
from squishy_env.task import PAD_WIDTH, DropTask, TaskConfig
from tests.envs.conftest import (
    CONFIGS,
    INFO_KEYS,
    NUM_POINTS,
    braking_action,
    centroid_velocity,
    run_episode,
    zero_action,
)

STILL = (0.0, 0.0)
"""spawn_velocity that drops the squishy straight down."""


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_spaces_are_finite_unit_boxes(make_env, kwargs):
    env = make_env(**kwargs)
    n = NUM_POINTS
    obs_dim = 2 * n if kwargs.get("obs_mode") == "positions" else 4 * n + 2
    act_dim = 2 * n if kwargs.get("action_mode") == "points" else 2
    for space, dim in ((env.observation_space, obs_dim), (env.action_space, act_dim)):
        assert space.shape == (dim,) and space.dtype == np.float32
        assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
        assert (space.low == -1.0).all() and (space.high == 1.0).all()
    obs, _ = env.reset(seed=0)
    assert obs.shape == (obs_dim,) and (np.abs(obs) <= 1.0).all()


def test_observation_layout(make_env):
    """Positions x/10*2-1, y/7.5*2-1; velocities /10; pad centre and width."""
    env = make_env()
    obs, _ = env.reset(
        seed=0, options={"spawn_x": 3.0, "pad_x": 6.5, "spawn_velocity": (0.5, -1.0)}
    )
    task = env.unwrapped.task
    n = NUM_POINTS
    positions = task.state.positions[0, task.points]
    expected = (positions / np.array([10.0, 7.5]) * 2.0 - 1.0).reshape(-1).astype(np.float32)
    assert np.allclose(obs[: 2 * n], expected, atol=1e-6)
    assert np.allclose(obs[2 * n : 4 * n].reshape(n, 2), [0.05, -0.1], atol=1e-7)
    assert obs[4 * n] == np.float32(6.5 / 10.0 * 2.0 - 1.0)
    assert obs[4 * n + 1] == np.float32(PAD_WIDTH / 10.0)
    centroid = positions.mean(axis=0)
    assert np.allclose(centroid, [3.0, 5.8])
    positions_only = make_env(obs_mode="positions")
    obs_p, _ = positions_only.reset(seed=0, options={"spawn_x": 3.0, "pad_x": 6.5})
    assert np.array_equal(obs_p, obs[: 2 * n])


def test_velocity_observation_is_clipped_to_the_box(make_env):
    env = make_env()
    obs, _ = env.reset(seed=0, options={"spawn_velocity": (25.0, -30.0)})
    n = NUM_POINTS
    assert env.observation_space.contains(obs)
    assert np.array_equal(obs[2 * n : 4 * n].reshape(n, 2), np.tile([1.0, -1.0], (n, 1)))


def test_braking_onto_the_pad_is_a_success(make_env):
    env = make_env()
    end = run_episode(
        env, braking_action, seed=0, options={"spawn_x": 5.0, "pad_x": 5.0, "spawn_velocity": STILL}
    )
    info = end["info"]
    assert set(info) == INFO_KEYS
    assert end["terminated"] and not end["truncated"], end
    assert info["is_success"] is True
    assert info["touched_down"] is True and info["physics_unstable"] is False
    assert info["impact_speed"] <= 2.0
    assert info["landing_error"] <= PAD_WIDTH / 2
    assert 0.0 < info["peak_strain"] < 0.3
    # The landing bonus 10 * (1 - impact / 6) comes on the last step ...
    assert end["reward"] > 10.0 * (1.0 - info["impact_speed"] / 6.0) - 1.0
    # ... and such an episode clears the registered reward threshold.
    assert end["return"] >= env.spec.reward_threshold


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_braking_with_random_spawn_velocity_lands_gently(make_env, seed):
    end = run_episode(make_env(), braking_action, seed=seed, options={"spawn_x": 5.0, "pad_x": 5.0})
    assert end["info"]["touched_down"]
    assert end["info"]["impact_speed"] <= 2.0  # braking holds the descent at ~0.8 m/s


@pytest.mark.parametrize(("descent", "success"), [(1.5, True), (3.0, False), (4.0, False)])
def test_success_needs_a_touchdown_of_at_most_two_metres_per_second(make_env, descent, success):
    """Held at `descent` m/s down onto the pad: settled on it either way; a success only
    at <= 2 m/s; the last step pays the landing bonus 10 (1 - impact / 6)."""

    def hold(obs):
        vy = centroid_velocity(obs)[1]
        return np.array([0.0, np.clip(1.0 / 1.5 + 0.8 * (-descent - vy), -1, 1)], np.float32)

    env = make_env()
    end = run_episode(
        env, hold, seed=0, options={"spawn_x": 5.0, "pad_x": 5.0, "spawn_velocity": STILL}
    )
    info = end["info"]
    assert end["terminated"] and info["landing_error"] <= PAD_WIDTH / 2
    assert info["impact_speed"] == pytest.approx(descent, abs=0.1)
    assert info["is_success"] is success
    assert end["reward"] == pytest.approx(10.0 * (1.0 - info["impact_speed"] / 6.0), abs=0.2)


def test_free_fall_is_not_a_success(make_env):
    env = make_env()
    end = run_episode(
        env, zero_action, seed=0, options={"spawn_x": 5.0, "pad_x": 5.0, "spawn_velocity": STILL}
    )
    info = end["info"]
    assert end["terminated"] or end["truncated"]
    assert info["is_success"] is False
    assert info["touched_down"] is True
    assert info["impact_speed"] > 5.0  # docstring: about 10 m/s falling freely
    assert end["return"] < env.spec.reward_threshold


def test_landing_off_the_pad_is_penalised(make_env):
    env = make_env()
    end = run_episode(
        env, braking_action, seed=0, options={"spawn_x": 2.0, "pad_x": 8.0, "spawn_velocity": STILL}
    )
    info = end["info"]
    assert end["terminated"], "a gentle landing should settle"
    assert info["is_success"] is False
    assert info["impact_speed"] <= 2.0
    assert info["landing_error"] == pytest.approx(6.0, abs=0.1)
    assert end["reward"] < 0.0  # the off-pad penalty of -5
    assert end["reward"] == pytest.approx(-5.0, abs=0.1)
    assert end["return"] < 0.0


def test_reward_is_shaping_minus_control_cost_and_impact(make_env):
    """Off the terminal step: 10 (phi' - phi) - 0.05 mean(a^2), phi = -distance from the
    centroid to its resting spot on the pad in arena diagonals; at the first touchdown
    also -0.5 per m/s of impact speed."""
    env = make_env()
    env.reset(seed=2)
    task = env.unwrapped.task
    rest_height = 0.1 + task.body_size / 2

    def phi():
        centroid = task.state.positions[0, task.points].mean(axis=0)
        distance = math.hypot(centroid[0] - task.pad_x[0], centroid[1] - rest_height)
        return -min(distance / math.hypot(10.0, 7.5), 1.0)

    assert task.body_size == pytest.approx(1.0)  # the default squishy: radius 0.5 m
    rng = np.random.default_rng(0)
    touched, touchdowns = False, 0
    for _ in range(100):
        before = phi()
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        _, reward, terminated, _, info = env.step(action)
        assert not terminated
        cost = 0.05 * float(np.mean(action.astype(np.float64) ** 2))
        impact = 0.5 * info["impact_speed"] if info["touched_down"] and not touched else 0.0
        touchdowns += impact > 0
        touched = info["touched_down"]
        assert reward == pytest.approx(10.0 * (phi() - before) - cost - impact, abs=1e-12)
    assert touchdowns == 1  # the run covers the touchdown step


def test_points_mode_with_equal_forces_is_centroid_mode(make_env):
    centroid, points = make_env(), make_env(action_mode="points")
    a, _ = centroid.reset(seed=3)
    b, _ = points.reset(seed=3)
    assert np.array_equal(a, b)
    rng = np.random.default_rng(4)
    for _ in range(150):
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        a, ra, ta, *_ = centroid.step(action)
        b, rb, tb, *_ = points.step(np.tile(action, NUM_POINTS))
        assert np.array_equal(a, b)
        assert ra == pytest.approx(rb, abs=1e-12) and ta == tb


def test_full_action_is_one_and_a_half_weights(make_env):
    """Pushing up at full force accelerates the squishy upward at 0.5 g."""
    env = make_env()
    env.reset(seed=0, options={"spawn_x": 5.0, "spawn_velocity": STILL})
    task = env.unwrapped.task
    for _ in range(6):
        env.step(np.array([0.0, 1.0], dtype=np.float32))
    velocity = task.state.velocities[0, task.points].mean(axis=0)
    assert velocity[1] == pytest.approx(0.5 * 9.81 * 6 / 60, rel=1e-6)
    assert velocity[0] == pytest.approx(0.0, abs=1e-12)


def test_episode_truncates_at_500_steps(make_env):
    """Hovering (a full action is 1.5 weights) never lands: TimeLimit ends it at 500."""
    env = make_env()
    end = run_episode(
        env,
        lambda obs: np.array([0.0, 1.0 / 1.5], dtype=np.float32),
        seed=0,
        options={"spawn_velocity": STILL},
    )
    assert end["steps"] == 500 and end["truncated"] and not end["terminated"]
    assert end["info"]["touched_down"] is False


# --- physics instability -----------------------------------------------------------


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_unstable_physics_is_reported_not_raised(make_env, kwargs):
    env = make_env(**kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(5):
        env.step(env.action_space.sample())
    env.unwrapped.task.state.velocities[:] = np.nan
    obs, reward, terminated, truncated, info = env.step(
        np.zeros(env.action_space.shape, np.float32)
    )
    assert terminated is True and truncated is False
    assert info["physics_unstable"] is True and info["is_success"] is False
    assert env.observation_space.contains(obs) and np.isfinite(obs).all()
    assert reward == -5.0
    # A reset starts a clean episode.
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert np.isfinite(env.unwrapped.task.state.positions).all()
    for _ in range(100):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        assert np.isfinite(obs).all() and math.isfinite(reward)
        assert all(math.isfinite(v) for v in info.values())
        assert not info["physics_unstable"]


def test_non_finite_position_is_unstable(make_env):
    env = make_env()
    env.reset(seed=0)
    env.unwrapped.task.state.positions[0, 3] = np.inf
    obs, _, terminated, _, info = env.step(np.zeros(2, np.float32))
    assert terminated and info["physics_unstable"] and env.observation_space.contains(obs)


def _mirrored(env, body: int):
    """`env` reset and stepped once, with `body` then mirrored in place: the same
    points, inside out (the seed demo's defect)."""
    env.reset(seed=0)
    task = env.unwrapped.task
    _, _, terminated, _, info = env.step(np.zeros(2, np.float32))
    assert not terminated and not info["physics_unstable"]
    a, b = task.world.model.body_point_ranges[body]
    x = task.state.positions[0, a:b]
    x[:, 0] = 2.0 * x[:, 0].mean() - x[:, 0]
    return task


@pytest.mark.parametrize(("scene", "body"), [("default", 0), ("boxes", 0), ("boxes", 3)])
def test_a_body_turned_inside_out_is_unstable(make_env, scene, body):
    # The squishy or any other body: a mirrored outline is a world gone wrong either way.
    # The bodies plain: their area floors (and the boxes' shape matching) turn it back.
    env = make_env(scene=plain_bodies(load_scene(scene).spec))
    _mirrored(env, body)
    obs, reward, terminated, _, info = env.step(np.zeros(2, np.float32))
    assert terminated and info["physics_unstable"] and reward == -5.0
    assert env.observation_space.contains(obs)


def test_the_default_floors_turn_a_mirrored_squishy_back(make_env):
    # Every element of the mirrored squishy is inside out, each below its floor: the
    # floors lift them back, and the springs, no longer at a mirrored rest, restore it.
    env = make_env()
    task = _mirrored(env, 0)
    model = task.world.model
    for _ in range(60):  # 1 s
        _, _, terminated, _, info = env.step(np.zeros(2, np.float32))
        assert not terminated and not info["physics_unstable"]
    x = task.state.positions[0]
    rest = signed_area(task.world.layout.initial_positions[model.outline_points])
    assert signed_area(x[model.outline_points]) == pytest.approx(rest, rel=0.02)
    elements = np.array([signed_area(x[t]) for t in model.element_points])
    assert (elements > model.element_area_floors).all()


def test_unstable_world_in_a_vector_env_leaves_the_others_alone(make_vec):
    vec, twin = make_vec(4), make_vec(4)
    vec.reset(seed=0)
    twin.reset(seed=0)
    vec.unwrapped.task.state.velocities[2] = np.nan
    zero = np.zeros((4, 2), dtype=np.float32)
    obs, reward, terminated, _, info = vec.step(zero)
    ref_obs, ref_reward, *_ = twin.step(zero)
    assert terminated.tolist() == [False, False, True, False]
    assert info["physics_unstable"].tolist() == [False, False, True, False]
    assert reward[2] == -5.0
    assert vec.observation_space.contains(obs)
    others = [0, 1, 3]
    assert np.array_equal(obs[others], ref_obs[others])
    assert np.array_equal(reward[others], ref_reward[others])
    obs, reward, terminated, _, info = vec.step(zero)  # NEXT_STEP: world 2 restarts
    assert reward[2] == 0.0 and not terminated[2]
    assert np.isfinite(vec.unwrapped.task.state.positions).all()
    assert vec.observation_space.contains(obs)


# --- starting state ----------------------------------------------------------------


def test_starting_state_ranges(make_env):
    """Spawn x in [1.5, 8.5] m at height 5.8 m, velocity in [-1, 1] x [-1, 0] m/s, pad
    centre in [1.2, 8.8] m: every draw inside, and the draws spread over the range."""
    env = make_env()
    task = env.unwrapped.task
    spawn, velocity, pad, pad_x = [], [], [], []
    for seed in range(300):
        env.reset(seed=seed)
        spawn.append(task.state.positions[0, task.points].mean(axis=0))
        velocity.append(task.state.velocities[0, task.points].mean(axis=0))
        pad.append(task.world.static_polygon(0, task.pad_index).mean(axis=0))
        pad_x.append(float(task.pad_x[0]))
    spawn, velocity, pad = np.array(spawn), np.array(velocity), np.array(pad)
    assert np.allclose(spawn[:, 1], 5.8)
    assert np.allclose(pad[:, 1], 0.05)  # the pad sits on the floor, 0.1 m high
    for values, low, high in (
        (spawn[:, 0], 1.5, 8.5),
        (velocity[:, 0], -1.0, 1.0),
        (velocity[:, 1], -1.0, 0.0),
        (pad[:, 0], 1.2, 8.8),
    ):
        assert values.min() >= low and values.max() <= high
        span = high - low
        assert values.min() < low + 0.05 * span and values.max() > high - 0.05 * span
    assert np.allclose(pad[:, 0], pad_x)  # the pad is where the task thinks it is
    assert not np.allclose(spawn[:, 0], pad[:, 0])  # drawn independently


@pytest.mark.parametrize("num_pegs", [1, 8])
def test_pegs_are_placed_in_their_band(make_env, num_pegs):
    env = make_env(num_pegs=num_pegs)
    task = env.unwrapped.task
    assert len(task.peg_indices) == num_pegs
    centres = []
    for seed in range(100):
        env.reset(seed=seed)
        for index in task.peg_indices:
            centres.append(task.world.static_polygon(0, index).mean(axis=0))
    centres = np.array(centres)
    assert (centres[:, 0] >= 1.0).all() and (centres[:, 0] <= 9.0).all()
    assert (centres[:, 1] >= 1.8).all() and (centres[:, 1] <= 4.2).all()
    assert np.ptp(centres[:, 0]) > 6.0 and np.ptp(centres[:, 1]) > 1.8


def test_wind_is_a_steady_horizontal_force(make_env):
    """Zero action in wind w N: the 1 kg squishy accelerates at w m/s^2 sideways."""
    env = make_env(wind=4.0)
    task = env.unwrapped.task
    winds = []
    for seed in range(50):
        env.reset(seed=seed, options={"spawn_x": 5.0, "spawn_velocity": STILL})
        winds.append(float(task.wind[0]))
    assert max(np.abs(winds)) <= 4.0 and min(winds) < -2.0 and max(winds) > 2.0
    env.reset(seed=0, options={"spawn_x": 5.0, "spawn_velocity": STILL})
    wind = float(task.wind[0])
    for _ in range(6):  # 0.1 s, still in the air
        env.step(np.zeros(2, dtype=np.float32))
    velocity = task.state.velocities[0, task.points].mean(axis=0)
    assert velocity[0] == pytest.approx(wind / task.squishy_mass * 0.1, rel=1e-6)
    assert velocity[1] == pytest.approx(-9.81 * 0.1, rel=1e-6)


@pytest.mark.parametrize(
    "actions", [np.zeros((2, 2)), np.zeros((1, 3)), np.zeros((1, 2), dtype=np.float32)]
)
def test_the_task_refuses_actions_of_another_shape_or_dtype_before_stepping(actions):
    # Its compiled step indexes the actions without bounds checks.
    task = DropTask(1, TaskConfig())
    task.reset(np.ones(1, dtype=bool), [np.random.default_rng(0)], None)
    before = task.state.positions.copy()
    with pytest.raises(ValueError, match=r"actions must be a float64 array of shape \(1, 2\)"):
        task.step(actions)
    assert np.array_equal(task.state.positions, before)


def _bounding_box(points: np.ndarray) -> np.ndarray:
    """(xmin, ymin, xmax, ymax) of `points` (n, 2), m."""
    return np.concatenate([points.min(axis=0), points.max(axis=0)])


def test_the_squishy_and_the_pegs_start_clear_of_the_other_bodies():
    # The bundled "boxes" scene: its first box is the squishy, and three of the other
    # seven start at the spawn height. Before, 4 of 6 resets put it up to 38 cm inside
    # one, and three of them reach down into the pegs' heights.
    task = DropTask(8, TaskConfig(scene="boxes", num_pegs=8))
    assert len(task.spawn_intervals) > 1
    ranges = task.world.model.body_point_ranges
    spawns = []
    for seed in range(5):
        task.reset(
            np.ones(8, dtype=bool), [np.random.default_rng([seed, w]) for w in range(8)], None
        )
        # No point inside a body or a static, no static vertex inside a body.
        np.testing.assert_array_equal(task.world.health(task.state)["max_penetration"], 0.0)
        for w in range(8):
            x = task.state.positions[w]
            squishy = _bounding_box(x[task.points])
            spawns.append(x[task.points, 0].mean())
            for a, b in ranges[1:]:
                other = _bounding_box(x[a:b])
                apart = (squishy[2] < other[0] or other[2] < squishy[0]
                         or squishy[3] < other[1] or other[3] < squishy[1])  # fmt: skip
                assert apart, f"world {w}: the squishy spawned at x = {spawns[-1]:.2f} m in a box"
        task.step(np.zeros((8, 2)))
        np.testing.assert_array_equal(task.world.penetration, 0.0)
    # Uniform over the free ranges: every one of them is used.
    which = np.searchsorted(task.spawn_intervals[:, 0], spawns, side="right") - 1
    assert set(which) == set(range(len(task.spawn_intervals)))


def test_a_scene_with_no_room_to_spawn_is_refused():
    scene = load_scene("default").spec

    def with_wall(center_y: float, height: float) -> dict:
        wall = {"name": "wall", "builder": "rectangle", "center": [5.0, center_y],
                "size": [9.5, height]}  # fmt: skip
        # The squishy's place in the scene clear of the wall (a scene may not start bodies
        # inside each other); the task spawns it at 5.8 m whatever that place.
        squishy = {**scene["bodies"][0], "center": [5.0, 0.6]}
        return {**scene, "bodies": [squishy, wall]}

    with pytest.raises(ValueError, match=r"spawns at height 5\.8 m"):
        DropTask(1, TaskConfig(scene=with_wall(5.8, 0.4)))
    in_the_pegs_way = with_wall(3.0, 3.0)  # 1.5 to 4.5 m high, below the spawn
    DropTask(1, TaskConfig(scene=in_the_pegs_way))  # no pegs, so no problem
    with pytest.raises(ValueError, match=r"pegs go at heights 1\.8 to 4\.2 m"):
        DropTask(1, TaskConfig(scene=in_the_pegs_way, num_pegs=1))


def test_a_body_resting_where_the_pad_and_pegs_could_go_is_accepted():
    # The task adds its pad and pegs to the user's scene at reference spots clear of every
    # static collider (reset moves them), so a body resting on the floor mid-arena, or at
    # a peg's height, is not refused as starting inside one of them.
    scene = load_scene("default").spec
    resting = {"name": "crate", "builder": "rectangle", "center": [5.0, 0.3 + 1e-3],
               "size": [0.6, 0.6]}  # fmt: skip
    floating = {"name": "shelf", "builder": "rectangle", "center": [2.0, 3.0],
                "size": [0.6, 0.2]}  # fmt: skip
    task = DropTask(1, TaskConfig(scene={**scene, "bodies": [*scene["bodies"], resting,
                                                              floating]}, num_pegs=8))  # fmt: skip
    assert task.world.layout.body_names[1:] == ("crate", "shelf")
