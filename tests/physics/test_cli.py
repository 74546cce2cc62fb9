"""`python -m squishy_env.physics` and the package's import footprint, in fresh processes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from squishy_env.physics import load_scene
from squishy_env.physics.__main__ import main
from squishy_env.physics.scene import bundled_scene_path
from squishy_env.render import OTHER_BODIES, PEG, Renderer, SceneView, body_views
from tests.envs.test_render import MIN_FILL_SHARE, fill_shares
from tests.physics import helpers as H


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "squishy_env.physics", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


@pytest.mark.parametrize("worlds", [1, 3])
def test_cli_runs_the_default_scene_and_saves_a_consistent_trajectory(tmp_path, worlds):
    out = tmp_path / "run.npz"
    result = _cli("default", "--seconds", "1", "--worlds", str(worlds), "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "simulated 1.000 s" in result.stdout
    assert "squishy" in result.stdout
    assert str(out) in result.stdout

    world = load_scene("default").build(worlds)
    steps = round(1.0 / world.dt)
    points = world.model.num_points
    with np.load(out) as data:
        times, positions, velocities = data["times"], data["positions"], data["velocities"]
        assert times.shape == (steps + 1,)
        assert positions.shape == (steps + 1, worlds, points, 2)
        assert velocities.shape == positions.shape
        np.testing.assert_allclose(np.diff(times), world.dt, rtol=1e-9)
        assert times[0] == 0.0
        assert float(data["dt"]) == world.dt
        np.testing.assert_array_equal(data["body_point_ranges"], world.model.body_point_ranges)
        assert data["body_point_ranges"][-1, 1] == points
        np.testing.assert_array_equal(data["outline_points"], world.model.outline_points)
        np.testing.assert_array_equal(data["spring_points"], world.model.spring_points)
        np.testing.assert_array_equal(data["point_masses"], world.model.point_masses)
        assert list(data["body_names"]) == list(world.layout.body_names)
        assert list(data["static_names"]) == list(world.layout.static_names)
        assert data["static_ranges"][-1, 1] == data["static_vertices"].shape[0]
        # The trajectory is the scene's, from its initial state, bit for bit.
        state = world.initial_state()
        np.testing.assert_array_equal(positions[0], state.positions)
        for k in range(1, steps + 1):
            world.step(state)
            if k in (1, steps // 2, steps):
                np.testing.assert_array_equal(positions[k], state.positions)
                np.testing.assert_array_equal(velocities[k], state.velocities)
        # The summary's numbers are the saved ones.
        rim = H.points_of(world, "squishy")
        lowest = positions[-1][:, rim, 1].min()
        assert f"{lowest:.3f} m" in result.stdout


def test_cli_without_out_prints_a_summary_only(tmp_path):
    result = _cli("default", "--seconds", "0.5", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "simulated 0.500 s" in result.stdout
    assert "saved" not in result.stdout
    assert list(tmp_path.iterdir()) == []


def test_cli_runs_a_scene_file(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text(
        "gravity: [0, -9.81]\n"
        "arena: {width: 4, height: 3}\n"
        "bodies:\n"
        "  - {name: a, builder: rectangle, center: [1, 1], size: [0.5, 0.5]}\n"
        "  - {name: b, builder: ring_blob, center: [2.5, 1.5], radius: 0.3, points: 8}\n"
    )
    result = _cli(str(path), "--seconds", "0.5")
    assert result.returncode == 0, result.stderr
    assert "'a'" in result.stdout and "'b'" in result.stdout


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("bodies: [{builder: rectangle, center: [0, 0], mass: -1}]\n", r"bodies[0].mass"),
        ("colour: red\nbodies: [{builder: rectangle, center: [0, 0]}]\n", "'colour'"),
        ("bodies: [{builder: rectangle, center: [0, 0], size: [1, oops]}]\n", "bodies[0].size[1]"),
        ("integrator: leapfrog\nbodies: [{builder: rectangle, center: [0, 0]}]\n", "integrator"),
        ("bodies: [\n", "not valid YAML"),
    ],
    ids=["negative mass", "unknown key", "bad number", "unknown integrator", "bad yaml"],
)
def test_cli_bad_scene_exits_2_with_a_one_line_message(tmp_path, text, key):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    result = _cli(str(path), "--seconds", "0.1")
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert key in lines[0]
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize(
    "args",
    [
        ("nowhere",),
        ("missing.yaml",),
        ("default", "--seconds", "0"),
        ("default", "--seconds", "-1"),
        ("default", "--worlds", "2.5"),
    ],
)
def test_cli_other_bad_arguments_exit_2_without_a_traceback(tmp_path, args):
    result = _cli(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr


ARENA = "gravity: [0, -9.81]\narena: {width: 10, height: 7.5}\n"
BLOB = "builder: ring_blob, center: [5, 3]"


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (f"substeps: 1000000000\nbodies: [{{{BLOB}}}]\n", "substeps: must be <= 4096"),
        (f"dt: 1.0e-300\nbodies: [{{{BLOB}}}]\n", "dt: must be >= 8e-06 s"),
        (f"bodies: [{{{BLOB}, points: 1000000}}]\n", "bodies[0].points: must be <= 127"),
        (f"bodies: [{{{BLOB}, mass: 1{'0' * 400}}}]\n", "bodies[0].mass: must be <= 1e+09"),
        (f"bodies: [{{{BLOB}, radius: 1.0e+300}}]\n", "bodies[0].radius: must be <= 1e+06"),
        (
            "bodies: [{builder: polygon, vertices: " + "[" * 100_000 + "]" * 100_000 + "}]\n",
            "bodies[0].vertices[0][0]",
        ),
        (
            "bodies: [{name: blob, builder: ring_blob, center: [5, 0.33], radius: 1.0}]\n",
            "bodies[0]: 'blob' starts inside static 'floor'",
        ),
        (
            f"bodies: [{{name: a, {BLOB}}}, {{name: b, {BLOB}}}]\n",
            "bodies[1]: 'b' starts inside body 'a'",
        ),
        (f"bodies:\n  - {{{BLOB}, mass: 1, mass: 5}}\n", "line 4: bodies[0]: key 'mass' repeated"),
    ],
    ids=[
        "a billion substeps",
        "dt of 1e-300 s",
        "a million points",
        "400-digit mass",
        "radius of 1e300 m",
        "nested 100000 deep",
        "half inside the floor",
        "same centre",
        "repeated key",
    ],
)
def test_the_runner_refuses_a_bad_scene_before_simulating(tmp_path, capsys, text, key):
    path = tmp_path / "probe.yaml"
    path.write_text(ARENA + text)
    assert main([str(path), "--seconds", "1"]) == 2
    out, err = capsys.readouterr()
    assert out == ""  # nothing simulated
    assert err.count("\n") == 1 and err.startswith("error: ") and key in err, err


BAD_ARGUMENTS = [
    (["--seconds", "nan"], "--seconds: must be finite and > 0, got nan"),
    (["--seconds", "inf"], "--seconds: must be finite and > 0, got inf"),
    (["--seconds", "1e308"], "--seconds: 1e+308 s is more than 1,000,000 steps"),
    (["--seconds", "0.001"], "--seconds: 0.001 s is less than one step"),
    (["--worlds", "0"], "--worlds: must be in [1, 4096], got 0"),
    (["--worlds", "1000000"], "--worlds: must be in [1, 4096], got 1000000"),
    (["--worlds", "2.5"], "argument --worlds: invalid int value: '2.5'"),
    (["--out", "{tmp}/missing/run.npz"], "--out: folder '{tmp}/missing' does not exist"),
    (["--out", "{tmp}/file.txt/run.npz"], "--out: '{tmp}/file.txt' is not a folder"),
    (["--out", "{tmp}/run"], "--out: must name a .npz file, got '{tmp}/run'"),
    (["--out", "{tmp}/folder.npz"], "--out: '{tmp}/folder.npz' is a folder"),
    (
        ["--seconds", "3600", "--worlds", "4096", "--out", "{tmp}/run.npz"],
        "--out: the trajectory would take 659.2 GiB of memory; at most 1 GiB",
    ),
    (["--video", "{tmp}/run.png"], "--video: must name a .gif file, got '{tmp}/run.png'"),
    (["--video", "{tmp}/missing/run.gif"], "--video: folder '{tmp}/missing' does not exist"),
    (["--fps", "10"], "--fps: sets the frame rate of --video; give --video too"),
    (["--video", "{tmp}/run.gif", "--fps", "0"], "--fps: must be > 0 and at most 50 (a frame"),
    (["--video", "{tmp}/run.gif", "--fps", "nan"], "--fps: must be > 0 and at most 50"),
    (["--video", "{tmp}/run.gif", "--fps", "60"], "--fps: must be > 0 and at most 50"),
    (
        ["--seconds", "61", "--video", "{tmp}/run.gif"],
        "--video: 1,831 frames at 30 fps; at most 1,800 (fewer --seconds or a lower --fps)",
    ),
]


@pytest.mark.parametrize(
    ("args", "message"), BAD_ARGUMENTS, ids=[" ".join(args) for args, _ in BAD_ARGUMENTS]
)
def test_the_runner_refuses_bad_arguments_before_simulating(tmp_path, capsys, args, message):
    (tmp_path / "file.txt").write_text("")
    (tmp_path / "folder.npz").mkdir()
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    try:
        code = main(["default", "--seconds", "1", *args])
    except SystemExit as exit:  # argparse's own errors
        code = exit.code
    assert code == 2
    out, err = capsys.readouterr()
    assert out == ""  # nothing simulated
    assert err.startswith("error: " + message.replace("{tmp}", str(tmp_path))), err
    assert err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt", "folder.npz"]


def test_the_runner_refuses_more_worlds_than_memory_allows(tmp_path, capsys):
    pinned = list(range(128))  # nothing to solve for in the stable-substep check: quick
    blobs = ", ".join(
        f"{{name: b{i}, {BLOB.replace('[5, 3]', f'[{2.5 * i}, 3]')}, radius: 1, points: 127, "
        f"pinned: {pinned}}}"
        for i in range(5)
    )
    path = tmp_path / "five.yaml"
    path.write_text(f"gravity: [0, 0]\nbodies: [{blobs}]\n")
    assert main([str(path), "--worlds", "4096"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert (
        err
        == "error: --worlds: 4096 worlds of 640 points are 2,621,440 points; at most 2,097,152\n"
    )


def test_bundled_scene_path_points_at_the_shipped_default():
    assert bundled_scene_path("default").name == "default.yaml"
    assert bundled_scene_path("default").is_file()


def _modules_imported_by(code: str, roots: tuple[str, ...]) -> list[str]:
    """Top-level packages among `roots` that a fresh interpreter has imported after `code`."""
    probe = (
        "import json, sys\n"
        f"{code}\n"
        f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({roots!r}))))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=300
    )
    return json.loads(result.stdout.splitlines()[-1])  # after what `code` printed


_USE_PHYSICS = (
    "import squishy_env.physics\n"
    "from squishy_env.physics import load_scene\n"
    "world = load_scene('default').build(1)\n"
    "world.step(world.initial_state())\n"
    "from squishy_env.physics.__main__ import main\n"  # the runner draws only with --video
    "main(['default', '--seconds', '0.1'])"
)


def test_importing_the_physics_package_imports_no_render_or_training_stack():
    heavy = ("pygame", "PIL", "torch", "stable_baselines3", "tensorboard", "matplotlib")
    assert _modules_imported_by(_USE_PHYSICS, heavy) == []


def test_no_physics_module_imports_gymnasium_or_pygame():
    # `import squishy_env` registers the env, so gymnasium is loaded with the package;
    # what must hold is that the simulator's own code depends on neither.
    import ast
    from pathlib import Path

    import squishy_env.physics

    folder = Path(squishy_env.physics.__file__).parent
    offenders = []
    for path in sorted(folder.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [
                f"{path.name}: {n}" for n in names if n.split(".")[0] in ("gymnasium", "pygame")
            ]
    assert len(list(folder.glob("*.py"))) >= 8
    assert offenders == []


def _gif(path) -> tuple[list[np.ndarray], list[int]]:
    """The frames (H, W, 3) uint8 of the GIF at `path` and their delays, ms."""
    from PIL import Image

    frames, delays = [], []
    with Image.open(path) as gif:
        for k in range(gif.n_frames):
            gif.seek(k)
            frames.append(np.asarray(gif.convert("RGB")))
            delays.append(gif.info["duration"])
    return frames, delays


GIF_COLOUR_TOLERANCE = 8
"""Per channel: the GIF's 256-colour palette gives the fill colours back within 5."""


def test_video_draws_every_body_of_a_scene_at_its_time(tmp_path, capsys):
    out = tmp_path / "boxes.gif"
    assert main(["boxes", "--seconds", "1", "--video", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert f"video of world 0: 31 frames at 30 fps, 400 x 300 px, saved to {out}" in stdout
    frames, delays = _gif(out)
    # Steps of 1/60 s are shorter than a GIF frame can be: every other step, 0 to 1 s.
    assert len(frames) == 31 and all(frame.shape == (300, 400, 3) for frame in frames)
    starts = np.cumsum([0, *delays])  # ms
    assert np.abs(starts - np.arange(32) * 1000 / 30).max() <= 5
    # The first frame is the scene's initial state: every box in a colour of its own.
    world = load_scene("boxes").build(1)
    view = SceneView((0.0, 0.0, 10.0, 7.5), body_views(world.model))
    to_pixel = Renderer(view, "rgb_array", 0, (400, 300)).world_to_pixel  # the GIF's size
    shares = fill_shares(frames[0], to_pixel, world.layout.initial_positions, view.bodies,
                         OTHER_BODIES, GIF_COLOUR_TOLERANCE)  # fmt: skip
    assert len(shares) == 8
    assert all(inside >= MIN_FILL_SHARE for inside, _ in shares), shares
    assert not np.array_equal(frames[0], frames[-1])  # they fell


def test_video_of_a_scene_without_an_arena_is_fitted_to_it(tmp_path, capsys):
    """dt 0.025 s: a frame every step by default; --fps 10 takes every fourth."""
    scene = tmp_path / "open.yaml"
    scene.write_text(
        "dt: 0.025\ngravity: [0, -9.81]\n"
        "statics: [{name: ground, box: {center: [0, -0.5], size: [6, 1]}}]\n"
        "bodies:\n"
        "  - {name: a, builder: rectangle, center: [-2, 0.5], size: [0.5, 0.5]}\n"
        "  - {name: b, builder: pressure_ring, center: [1, 0.6], radius: 0.4, points: 16,"
        " pressure: 40}\n"
    )
    for extra, count, fps in (([], 21, 40), (["--fps", "10"], 6, 10)):
        out = tmp_path / f"open{fps}.gif"
        assert main([str(scene), "--seconds", "0.5", "--video", str(out), *extra]) == 0
        assert f"{count} frames at {fps} fps" in capsys.readouterr().out
        frames, delays = _gif(out)
        assert len(frames) == count
        starts = np.cumsum([0, *delays])  # ms
        assert np.abs(starts - np.arange(count + 1) * 1000 / fps).max() <= 5
    _, cols = np.nonzero(_fill_mask_gif(frames[0], PEG))
    # The ground, the widest thing, spans the frame but for the margin (2.5% a side).
    assert cols.min() > 0 and cols.max() < 399 and cols.max() - cols.min() > 0.9 * 400
    for colour in OTHER_BODIES[:2]:
        assert _fill_mask_gif(frames[0], colour).sum() > 100, colour


def _fill_mask_gif(frame: np.ndarray, colour) -> np.ndarray:
    return (np.abs(frame.astype(int) - np.array(colour)) <= GIF_COLOUR_TOLERANCE).all(axis=2)


@pytest.mark.parametrize(
    ("missing", "message"),
    [
        (("pygame",), "--video: drawing needs pygame-ce (the render extra: pip install"),
        (("PIL", "PIL.Image"), "--video: writing a GIF needs Pillow (the render extra"),
    ],
)
def test_video_without_the_render_extra_is_one_error_before_simulating(
    tmp_path, capsys, monkeypatch, missing, message
):
    for name in missing:
        monkeypatch.setitem(sys.modules, name, None)  # `import name` now fails
    assert main(["default", "--seconds", "1", "--video", str(tmp_path / "run.gif")]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(f"error: {message}") and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []
