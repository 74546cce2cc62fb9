"""The env's edges: steps out of order, reset options of the wrong kind, a spawn inside a
body, and a scene's static with a name the task keeps for itself (docs/reliability.md,
"Env edges")."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

from squishy_env.physics import load_scene
from squishy_env.task import DropTask, TaskConfig
from tests.envs.conftest import ENV_ID

DOWN = np.array([0.0, -1.0], dtype=np.float32)


@pytest.mark.parametrize("unwrapped", [False, True], ids=["gym.make", "unwrapped"])
def test_a_step_after_termination_needs_a_reset(make_env, unwrapped):
    # Before: the ended episode went on paying reward.
    env = make_env()
    env = env.unwrapped if unwrapped else env
    env.reset(seed=0)
    terminated = False
    for _ in range(500):
        *_, terminated, truncated, _ = env.step(DOWN)
        if terminated or truncated:
            break
    assert terminated
    with pytest.raises(ResetNeeded, match=r"call reset\(\)"):
        env.step(DOWN)
    env.reset()
    env.step(DOWN)  # a new episode steps again


def test_the_unwrapped_env_needs_a_reset_before_its_first_step(make_env):
    with pytest.raises(ResetNeeded, match=r"call reset\(\)"):
        make_env().unwrapped.step(DOWN)


def test_the_vector_env_needs_a_reset_before_its_first_step(make_vec):
    # Before: it stepped worlds that no reset had set up (pad at the reference place).
    envs = make_vec(2)
    with pytest.raises(ResetNeeded, match=r"call reset\(\) before step\(\)"):
        envs.step(np.zeros((2, 2), dtype=np.float32))
    envs.reset(seed=0)
    envs.step(np.zeros((2, 2), dtype=np.float32))


@pytest.mark.parametrize(("options", "named"), [([1, 2], "list [1, 2]"), ("pad_x", "str 'pad_x'")])
def test_reset_options_that_are_not_a_dict_are_refused_by_type(make_env, make_vec, options, named):
    # Before: AttributeError ('list' object has no attribute 'items').
    for env in (make_env(), make_vec(2)):
        with pytest.raises(
            ValueError, match=f"reset options must be a dict.*got {re.escape(named)}"
        ):
            env.reset(seed=0, options=options)


def test_reset_options_with_keys_of_mixed_types_are_refused_by_name(make_env):
    with pytest.raises(ValueError, match="unknown reset option"):
        make_env().reset(seed=0, options={1: 2.0, "spin": 3.0})


def test_a_fixed_spawn_inside_another_body_is_refused():
    # Before: the squishy started inside one of the boxes scene's other boxes.
    task = DropTask(2, TaskConfig(scene="boxes"))
    clear = task.spawn_intervals  # where random spawns go
    gaps = np.stack([clear[:-1, 1], clear[1:, 0]], axis=1)
    assert len(gaps), "the boxes scene has bodies at the spawn height"
    rngs = [np.random.default_rng(k) for k in range(2)]
    everyone = np.ones(2, dtype=bool)
    for low, high in gaps:
        with pytest.raises(ValueError, match=r"'spawn_x' .* inside another body"):
            task.reset(everyone, rngs, {"spawn_x": (low + high) / 2})
    for spawn_x in clear.ravel():  # the ends of the clear ranges are fine
        task.reset(everyone, rngs, {"spawn_x": spawn_x})
        np.testing.assert_array_equal(task.world.health(task.state)["max_penetration"], 0.0)


@pytest.mark.parametrize("name", ["pad", "peg0", "peg7"])
def test_a_scene_static_with_a_name_the_task_keeps_is_refused(name):
    # Before: the task moved the user's static "pad" about, and not its own.
    spec = load_scene("default").spec
    shelf = {"name": name, "box": {"center": [2.0, 3.0], "size": [1.0, 0.2]}}
    with pytest.raises(ValueError, match=rf"statics\[0\] is named '{name}'.*rename it"):
        gym.make(ENV_ID, scene={**spec, "statics": [shelf]})
