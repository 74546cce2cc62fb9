"""Headless rendering: frames show the squishy and every other body where the state
says they are, and rendering only reads the state."""

from __future__ import annotations

import os

import numpy as np
import pytest

from squishy_env.render import (
    BODY,
    OTHER_BODIES,
    SKY_BOTTOM,
    SKY_TOP,
    BodyView,
    FrameView,
    Renderer,
    SceneView,
    _lighter,
    body_colour,
    body_views,
)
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


def _fill_mask(frame: np.ndarray, colour, tolerance: int = COLOUR_TOLERANCE) -> np.ndarray:
    return (np.abs(frame.astype(int) - np.array(colour)) <= tolerance).all(axis=2)


def inside_loop(loop: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(rows, cols) bool: the pixels (x = col, y = row) inside the closed loop (k, 2) px."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    inside = np.zeros(shape, dtype=bool)
    for (x1, y1), (x2, y2) in zip(loop, np.roll(loop, -1, axis=0), strict=True):
        if y1 != y2:  # even-odd rule: flip where a ray to the left crosses this edge
            inside ^= ((y1 > rows) != (y2 > rows)) & (
                cols < x1 + (rows - y1) * (x2 - x1) / (y2 - y1)
            )
    return inside


def fill_shares(frame, to_pixel, positions, bodies, colours, tolerance=COLOUR_TOLERANCE):
    """For each body (a `BodyView`) and its fill colour: (the share of the pixels inside
    its outline, projected by `to_pixel`, that have that colour; the share of the
    frame's pixels of that colour that lie outside it)."""
    shares = []
    for body, colour in zip(bodies, colours, strict=True):
        inside = inside_loop(to_pixel(positions[body.outline]), frame.shape[:2])
        coloured = _fill_mask(frame, colour, tolerance)
        shares.append((coloured[inside].mean(), coloured[~inside].sum() / max(coloured.sum(), 1)))
    return shares


MIN_FILL_SHARE = 0.5
"""Of the pixels inside a body's outline, at least this share is its fill colour: the
outline band, springs and point dots take at most 32% of the smallest box (0.45 m)
and 40% of the spoked 0.5 m blob at 75 px/m."""
MAX_STRAY_SHARE = 0.02
"""Of the pixels of a body's fill colour, at most this share lies outside its outline
(each body has a colour of its own)."""


def _scene_colours(env) -> list:
    """The fill colour of each body of the env's scene: the squishy's strain colour,
    then `OTHER_BODIES` in turn."""
    task = env.unwrapped.task
    others = len(task.world.layout.body_names) - 1
    squishy = body_colour(task.episodes.peak_strain[0])
    return [squishy, *(OTHER_BODIES * 2)[:others]]


def _assert_every_body_drawn(frame, env) -> None:
    task, renderer = env.unwrapped.task, env.unwrapped._renderer
    shares = fill_shares(frame, renderer.world_to_pixel, task.state.positions[0],
                         body_views(task.world.model), _scene_colours(env))  # fmt: skip
    names = task.world.layout.body_names
    for name, (inside, stray) in zip(names, shares, strict=True):
        assert inside >= MIN_FILL_SHARE, f"{name}: {inside:.0%} of its pixels in its colour"
        assert stray <= MAX_STRAY_SHARE, f"{name}: {stray:.0%} of its colour outside it"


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


@pytest.mark.parametrize(
    ("render_mode", "scene"),
    [("rgb_array", "default"), ("human", "default"), ("rgb_array", "boxes")],
)
def test_render_does_not_change_state(make_env, render_mode, scene):
    rendered = make_env(render_mode=render_mode, scene=scene)
    plain = make_env(scene=scene)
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


@pytest.mark.parametrize("scene", ["boxes", "balloons"])
def test_every_body_of_the_scene_is_drawn_where_it_is(make_env, scene):
    """Each body is filled in a colour of its own inside its outline, at the start and
    after the bodies have fallen and met (the squishy in its strain colour)."""
    env = make_env(scene=scene, render_mode="rgb_array")
    env.reset(seed=0)
    assert len(env.unwrapped.task.world.layout.body_names) == {"boxes": 8, "balloons": 3}[scene]
    _assert_every_body_drawn(env.render(), env)
    for _ in range(90):  # 1.5 s: everything has landed, the boxes on and against each other
        *_, terminated, truncated, _ = env.step(np.array([0.3, -0.5], dtype=np.float32))
        if terminated or truncated:  # the squishy has landed first: draw the end
            break
    _assert_every_body_drawn(env.render(), env)


def test_balloons_are_drawn_with_a_glint_and_other_bodies_without(make_env):
    env = make_env(scene="balloons", render_mode="rgb_array")
    env.reset(seed=0)
    frame, task = env.render(), env.unwrapped.task
    views = body_views(task.world.model)
    assert [view.balloon for view in views] == [True, True, False]  # two pressure rings, a blob
    renderer = env.unwrapped._renderer
    for view, colour in zip(views, _scene_colours(env), strict=True):
        inside = inside_loop(renderer.world_to_pixel(task.state.positions[0, view.outline]),
                             frame.shape[:2])  # fmt: skip
        glint = _fill_mask(frame, _lighter(colour, 0.7))[inside].sum()
        # the glint: an ellipse 0.42 x 0.26 of the radius (0.4 m and 0.5 m: 60 and 90 px)
        assert (glint > 40) == view.balloon, f"{glint} glint pixels"


def test_the_default_scene_draws_no_other_body(make_env):
    env = make_env(render_mode="rgb_array", num_pegs=2)
    env.reset(seed=0)
    frame = env.render()
    for colour in OTHER_BODIES:
        assert not _fill_mask(frame, colour).any(), colour


def test_the_vector_env_draws_every_body_of_every_world():
    import gymnasium as gym

    envs = gym.make_vec("SquishyDrop-v0", num_envs=2, scene="boxes", render_mode="rgb_array")
    envs.reset(seed=3)
    for _ in range(30):
        envs.step(np.zeros((2, 2), dtype=np.float32))
    frames = envs.render()
    task, renderer = envs.unwrapped.task, envs.unwrapped._renderers[0]
    for world, frame in enumerate(frames):
        squishy = body_colour(task.episodes.peak_strain[world])
        colours = [squishy, *OTHER_BODIES[:7]]
        shares = fill_shares(frame, renderer.world_to_pixel, task.state.positions[world],
                             body_views(task.world.model), colours)  # fmt: skip
        assert all(inside >= MIN_FILL_SHARE for inside, _ in shares), (world, shares)
    assert not np.array_equal(*frames)  # each world's own squishy and pad
    envs.close()


def _two_body_scene(**changes) -> SceneView:
    square = BodyView(outline=np.array([0, 1, 2, 3]), springs=np.array([[0, 2], [1, 3]]))
    triangle = BodyView(outline=np.array([4, 5, 6]), springs=np.zeros((0, 2), dtype=int))
    return SceneView(**{"bounds": (0.0, 0.0, 4.0, 3.0), "bodies": (square, triangle), **changes})


SQUARE_AND_TRIANGLE = np.array(
    [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5], [2.5, 0.5], [3.5, 0.5], [3.0, 1.5]]
)
"""m: the points of `_two_body_scene`."""


def test_a_body_with_a_non_finite_point_is_left_out_and_the_others_drawn():
    renderer = Renderer(_two_body_scene(), "rgb_array", 0)
    views = _two_body_scene().bodies
    positions = SQUARE_AND_TRIANGLE.copy()
    shares = fill_shares(renderer.render(FrameView(positions, (), ())), renderer.world_to_pixel,
                         positions, views, OTHER_BODIES[:2])  # fmt: skip
    assert all(inside >= MIN_FILL_SHARE for inside, _ in shares), shares
    positions[5] = np.nan
    frame = renderer.render(FrameView(positions, (), ()))
    assert fill_shares(frame, renderer.world_to_pixel, positions[:4], views[:1],
                       OTHER_BODIES[:1])[0][0] >= MIN_FILL_SHARE  # fmt: skip
    assert not _fill_mask(frame, OTHER_BODIES[1]).any()


@pytest.mark.parametrize(
    ("changes", "points", "message"),
    [
        ({"bounds": (0.0, 0.0, 0.0, 3.0)}, 7, "scene.bounds must be a finite"),
        ({"bounds": (0.0, 0.0, np.inf, 3.0)}, 7, "scene.bounds must be a finite"),
        ({"bounds": (0.0, 0.0, 4.0)}, 7, "scene.bounds must be a finite"),
        ({"squishy": 2}, 7, "scene.squishy must index one of its 2 bodies, got 2"),
        ({}, 6, "frame.positions has 6 points; the scene's bodies index 7"),
    ],
    ids=["flat", "infinite", "three numbers", "no such squishy", "too few points"],
)
def test_a_bad_view_is_refused_by_name(changes, points, message):
    with pytest.raises(ValueError, match=message):
        Renderer(_two_body_scene(**changes), "rgb_array", 0).render(
            FrameView(SQUARE_AND_TRIANGLE[:points], (), ())
        )
