"""Headless rendering: frames show the squishy where the state says it is, and
rendering only reads the state."""

from __future__ import annotations

import os

import numpy as np
import pytest

from squishy_env.render import BODY, SKY_BOTTOM, SKY_TOP, body_colour
from tests.envs.conftest import CONFIGS

COLOUR_TOLERANCE = 3
"""Largest per-channel difference (of 255) that still counts as the fill colour."""


def _squishy_pixel(env) -> tuple[int, int]:
    """(row, column) of the squishy's centroid in the frame, via the env's renderer."""
    task = env.unwrapped.task
    centroid = task.state.positions[0, task.points].mean(axis=0)
    x, y = env.unwrapped._renderer.world_to_pixel(centroid)
    return round(y), round(x)


def _close(pixel: np.ndarray, colour) -> bool:
    return int(np.abs(pixel.astype(int) - np.array(colour)).max()) <= COLOUR_TOLERANCE


def _fill_mask(frame: np.ndarray, colour) -> np.ndarray:
    return (np.abs(frame.astype(int) - np.array(colour)) <= COLOUR_TOLERANCE).all(axis=2)


def test_no_display_is_set():
    assert "DISPLAY" not in os.environ
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_rgb_array_frame_format(make_env, kwargs):
    env = make_env(render_mode="rgb_array", **kwargs)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.dtype == np.uint8
    width, height = env.unwrapped._renderer.size
    assert frame.shape == (height, width, 3)
    assert frame.flags["C_CONTIGUOUS"]
    assert frame.std() > 0, "a blank frame"
    # The frame is the caller's own array: scribbling on it changes no later frame.
    frame[:] = 0
    assert env.render().std() > 0


def test_squishy_is_drawn_at_its_centroid_and_moves_with_it(make_env):
    env = make_env(render_mode="rgb_array")
    frames, pixels = {}, {}
    for spawn_x in (2.0, 8.0):
        env.reset(seed=0, options={"spawn_x": spawn_x})
        assert env.unwrapped.task.episodes.peak_strain[0] == 0.0
        frames[spawn_x] = env.render()
        pixels[spawn_x] = _squishy_pixel(env)
    assert body_colour(0.0) == BODY
    scale = env.unwrapped._renderer.scale  # px per m
    for spawn_x, other in ((2.0, 8.0), (8.0, 2.0)):
        frame, (row, col) = frames[spawn_x], pixels[spawn_x]
        assert _close(frame[row, col], BODY), f"{frame[row, col]} at {row, col}, want {BODY}"
        # Where the squishy is in one frame is background in the other.
        background = frames[other][row, col]
        assert not _close(background, BODY)
        assert min(SKY_TOP) - 20 <= background.min() and background.max() <= max(SKY_BOTTOM) + 20
        # The blob of fill colour is centred on the squishy, a disc of about its size.
        rows, cols = np.nonzero(_fill_mask(frame, BODY))
        area_m2 = len(rows) / scale**2
        assert 0.3 < area_m2 < np.pi * 0.5**2, f"fill area {area_m2} m^2 (radius 0.5 m)"
        assert abs(cols.mean() - col) < 3 and abs(rows.mean() - row) < 3
    # spawn_x 2 -> 8 m moves the blob 6 m to the right, not up or down.
    shift = np.array(pixels[8.0]) - np.array(pixels[2.0])
    assert shift[0] == 0 and abs(shift[1] - 6.0 * scale) <= 1
    blob = {x: np.nonzero(_fill_mask(frames[x], BODY))[1].mean() for x in frames}
    assert abs(blob[8.0] - blob[2.0] - 6.0 * scale) < 3


def test_strained_squishy_is_drawn_in_its_strain_colour(make_env):
    """After a hard landing the body is tinted by its peak strain (body_colour)."""
    env = make_env(render_mode="rgb_array")
    env.reset(seed=0, options={"spawn_x": 5.0, "pad_x": 2.0, "spawn_velocity": (0.0, 0.0)})
    task = env.unwrapped.task
    action = np.array([0.0, -1.0], dtype=np.float32)
    while not task.episodes.touched_down[0]:
        env.step(action)
    for _ in range(40):  # let it bounce and settle a little
        env.step(np.zeros(2, dtype=np.float32))
    colour = body_colour(task.episodes.peak_strain[0])
    assert colour != BODY, f"peak strain {task.episodes.peak_strain[0]} should tint the body"
    frame = env.render()
    row, col = _squishy_pixel(env)
    assert _close(frame[row, col], colour), f"{frame[row, col]}, want {colour}"
    assert _fill_mask(frame, colour).sum() > 1000


@pytest.mark.parametrize("render_mode", ["rgb_array", "human"])
def test_render_does_not_change_state(make_env, render_mode):
    rendered = make_env(render_mode=render_mode)
    plain = make_env()
    steps = 60 if render_mode == "rgb_array" else 20  # human mode is paced to 60 fps
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 2)).astype(np.float32)
    rendered.reset(seed=4)
    plain.reset(seed=4)
    task = rendered.unwrapped.task
    for action in actions:
        before = (task.state.positions.copy(), task.state.velocities.copy(),
                  task.control.copy(), task.episodes.peak_strain.copy())  # fmt: skip
        rendered.render()
        episodes = task.episodes
        after = (task.state.positions, task.state.velocities, task.control, episodes.peak_strain)
        for x, y in zip(before, after, strict=True):
            assert np.array_equal(x, y)
        a, b = rendered.step(action), plain.step(action)
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]


def test_human_render_returns_none(make_env):
    env = make_env(render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    env.step(np.zeros(2, dtype=np.float32))
    env.close()
    env.close()  # twice is fine
