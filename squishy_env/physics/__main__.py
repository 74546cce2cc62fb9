"""Run any scene headless: ``python -m squishy_env.physics SCENE --seconds T``.

SCENE is a YAML path or the name of a bundled scene (``default``). Prints a short
summary; with ``--out run.npz`` saves the trajectory and the scene's body layout; with
``--video run.gif`` draws world 0 (every body and static; needs the ``render`` extra,
imported only then). A bad scene or argument gets a one-line error naming it, and exit
status 2, before anything is simulated.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import NoReturn

import numpy as np

from squishy_env.physics.scene import Scene, load_scene
from squishy_env.physics.world import World

MAX_WORLDS = 4096
"""--worlds: at most this many."""
MAX_WORLD_POINTS = 1 << 21
"""--worlds times the scene's points: at most this many, about 1.5 GiB of state and work
arrays (0.75 kB a point in the largest scene, 4 kB in the default one)."""
MAX_STEPS = 1_000_000
"""A run's steps, --seconds / dt: 4.6 hours of the bundled scenes' 1/60 s steps."""
MAX_TRAJECTORY_BYTES = 1 << 30
"""--out keeps every step's positions and velocities in memory until it saves them:
at most 1 GiB of them."""
MAX_VIDEO_FRAMES = 1800
"""--video: at most this many frames (just under a minute at 30 fps). The GIF writer
holds every frame until it has written them: 1,798 frames of the boxes scene peaked at
495 MB resident (about 160 kB a frame) and took 58 s."""
VIDEO_SIZE = (800, 600)
"""px: --video draws frames this size (the env's) and writes them scaled by VIDEO_SCALE."""
VIDEO_SCALE = 0.5


def run(
    world: World, steps: int, record: bool, frame_stride: int = 0
) -> tuple[dict, list[np.ndarray], float]:
    """Step `world` from its initial state `steps` times; returns (trajectory, the
    positions (P, 2) m of world 0 at every `frame_stride`-th step from step 0 (none if
    0), wall s)."""
    state = world.initial_state()
    times = [0.0]
    positions, velocities = [state.positions.copy()], [state.velocities.copy()]
    frames = [state.positions[0].copy()] if frame_stride else []
    world.step(state.copy())  # compile (or load from numba's cache) before timing
    start = time.perf_counter()
    for k in range(1, steps + 1):
        world.step(state)
        if record:
            times.append(k * world.dt)
            positions.append(state.positions.copy())
            velocities.append(state.velocities.copy())
        if frame_stride and k % frame_stride == 0:
            frames.append(state.positions[0].copy())
    wall = time.perf_counter() - start
    if not record:
        times.append(steps * world.dt)
        positions.append(state.positions)
        velocities.append(state.velocities)
    trajectory = {
        "times": np.array(times),
        "positions": np.stack(positions),
        "velocities": np.stack(velocities),
    }
    return trajectory, frames, wall


def summary(world: World, trajectory: dict, wall: float) -> str:
    final = trajectory["positions"][-1]
    steps = round(trajectory["times"][-1] / world.dt)
    rate = steps * world.num_worlds / max(wall, 1e-12)
    lines = [
        f"simulated {trajectory['times'][-1]:.3f} s in {steps} steps of {world.dt:.5f} s "
        f"({world.substeps} substeps, {world.integrator}) for {world.num_worlds} world(s)",
        f"stages per substep: {' -> '.join(world.stages)}",
        f"speed: {rate:,.0f} world-steps/s, "
        f"{rate * world.substeps * world.model.num_points:,.0f} point-substeps/s",
        f"all values finite: {bool(np.isfinite(final).all())}",
    ]
    for b, name in enumerate(world.layout.body_names):
        start, stop = world.model.body_point_ranges[b]
        cx, cy = final[0, start:stop].mean(axis=0)
        lowest = final[:, start:stop, 1].min()
        lines.append(
            f"body {name!r}: final centroid (world 0) = ({cx:.3f}, {cy:.3f}) m, "
            f"lowest point (all worlds) {lowest:.3f} m"
        )
    return "\n".join(lines)


def save(path: Path, world: World, trajectory: dict) -> None:
    m = world.model
    np.savez_compressed(
        path,
        **trajectory,
        dt=world.dt,
        body_names=np.array(world.layout.body_names),
        body_point_ranges=m.body_point_ranges,
        body_outline_ranges=m.body_outline_ranges,
        outline_points=m.outline_points,
        spring_points=m.spring_points,
        point_masses=m.point_masses,
        static_names=np.array(world.layout.static_names),
        static_vertices=m.static_vertices,
        static_ranges=m.static_ranges,
    )


def write_video(
    path: Path, world: World, scene: Scene, frames: list[np.ndarray], frame_seconds: float
) -> int:
    """Draw `frames` (world 0's positions (P, 2) m, `frame_seconds` s apart) with the
    env's renderer to the GIF `path`: the arena, or without one a view fitted to the
    statics and every frame's points; returns the frame count."""
    from squishy_env.render import (
        FrameView,
        Renderer,
        SceneView,
        body_views,
        fitted_bounds,
        save_gif,
    )

    statics = tuple(world.static_polygon(0, c) for c in range(len(world.layout.static_names)))
    if scene.arena_size is not None:
        bounds = (0.0, 0.0, *map(float, scene.arena_size))
    else:
        bounds = fitted_bounds(np.concatenate([*statics, *frames]))
    renderer = Renderer(SceneView(bounds, body_views(world.model)), "rgb_array", 0, VIDEO_SIZE)
    try:
        images = (
            renderer.render(FrameView(positions, statics, world.layout.static_names))
            for positions in frames
        )
        return save_gif(images, path, frame_seconds, VIDEO_SCALE)
    finally:
        renderer.close()


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        """A bad command line is one line too (argparse would print its usage first)."""
        print(f"error: {message}", file=sys.stderr)
        sys.exit(2)


def check_writable(option: str, path: Path, suffix: str) -> None:
    """Refuse a file `path` (given as `option`) that could not be written, or whose name
    does not end in `suffix`, before simulating."""
    if path.suffix != suffix:
        raise ValueError(f"{option}: must name a {suffix} file, got {str(path)!r}")
    folder = path.parent
    if not folder.exists():
        raise ValueError(f"{option}: folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        raise ValueError(f"{option}: {str(folder)!r} is not a folder")
    if path.is_dir():
        raise ValueError(f"{option}: {str(path)!r} is a folder")
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ValueError(f"{option}: {str(path)!r} is not writable")


def check_video(path: Path) -> None:
    """Refuse a --video that could not be written or drawn (no pygame-ce or Pillow)."""
    check_writable("--video", path, ".gif")
    from squishy_env.render import check_gif_support

    try:
        check_gif_support()
    except ImportError as error:
        raise ValueError(f"--video: {error}") from None


def frame_stride(scene: Scene, fps: float | None, steps: int) -> int:
    """Steps per --video frame: the fewest that last a GIF frame
    (`render.GIF_SHORTEST_FRAME`: every step of 1/50 s or longer), or more, those
    nearest 1 / `fps` s; refused if `fps` asks for more than a frame a step or 50 fps,
    or the video for more than MAX_VIDEO_FRAMES frames."""
    from squishy_env.render import GIF_SHORTEST_FRAME

    stride = max(1, math.ceil(GIF_SHORTEST_FRAME / scene.dt - 1e-9))
    fastest = min(1.0 / GIF_SHORTEST_FRAME, 1.0 / scene.dt)
    if fps is not None:
        if not (math.isfinite(fps) and 0 < fps <= fastest * (1 + 1e-9)):
            raise ValueError(
                f"--fps: must be > 0 and at most {fastest:g} (a frame a step of "
                f"{scene.dt:.4g} s, and at most {1 / GIF_SHORTEST_FRAME:g}, the fastest a GIF "
                f"plays), got {fps}"
            )
        stride = max(stride, round(1.0 / (fps * scene.dt)))
    frames = steps // stride + 1
    if frames > MAX_VIDEO_FRAMES:
        raise ValueError(
            f"--video: {frames:,} frames at {1 / (stride * scene.dt):.4g} fps; at most "
            f"{MAX_VIDEO_FRAMES:,} (fewer --seconds or a lower --fps)"
        )
    return stride


def check_run(scene: Scene, seconds: float, worlds: int, record: bool) -> int:
    """The steps `seconds` take in `scene`; refused beyond MAX_STEPS, or if `worlds`
    worlds take more than MAX_WORLD_POINTS or recording them more than
    MAX_TRAJECTORY_BYTES."""
    if worlds * scene.num_points > MAX_WORLD_POINTS:
        raise ValueError(
            f"--worlds: {worlds} worlds of {scene.num_points} points are "
            f"{worlds * scene.num_points:,} points; at most {MAX_WORLD_POINTS:,}"
        )
    if not math.isfinite(seconds) or seconds <= 0:
        raise ValueError(f"--seconds: must be finite and > 0, got {seconds}")
    if seconds / scene.dt > MAX_STEPS:
        raise ValueError(
            f"--seconds: {seconds:g} s is more than {MAX_STEPS:,} steps of {scene.dt:.4g} s, "
            "the most a run takes"
        )
    steps = round(seconds / scene.dt)
    if steps < 1:
        raise ValueError(f"--seconds: {seconds:g} s is less than one step ({scene.dt:.4g} s)")
    size = (steps + 1) * worlds * scene.num_points * 2 * 2 * 8  # positions and velocities
    if record and size > MAX_TRAJECTORY_BYTES:
        raise ValueError(
            f"--out: the trajectory would take {size / 2**30:,.1f} GiB of memory; at most "
            f"{MAX_TRAJECTORY_BYTES / 2**30:g} GiB (fewer --seconds or --worlds)"
        )
    return steps


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="python -m squishy_env.physics", description=__doc__)
    parser.add_argument("scene", help="scene YAML path, or a bundled scene name such as 'default'")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time, s")
    parser.add_argument(
        "--worlds", type=int, default=1, help=f"number of worlds in the batch (1 to {MAX_WORLDS})"
    )
    parser.add_argument("--out", type=Path, help="save the trajectory to this .npz file")
    parser.add_argument(
        "--video", type=Path, help="draw world 0 (every body and static) to this .gif file"
    )
    parser.add_argument(
        "--fps",
        type=float,
        help="--video frames per second (default: every step, or as many as a GIF plays: 50)",
    )
    args = parser.parse_args(argv)
    try:
        if not 1 <= args.worlds <= MAX_WORLDS:
            raise ValueError(f"--worlds: must be in [1, {MAX_WORLDS}], got {args.worlds}")
        if args.fps is not None and args.video is None:
            raise ValueError("--fps: sets the frame rate of --video; give --video too")
        if args.out is not None:
            check_writable("--out", args.out, ".npz")
        if args.video is not None:
            check_video(args.video)
        scene = load_scene(args.scene)
        steps = check_run(scene, args.seconds, args.worlds, record=args.out is not None)
        stride = frame_stride(scene, args.fps, steps) if args.video is not None else 0
        world = scene.build(args.worlds)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    trajectory, frames, wall = run(world, steps, record=args.out is not None, frame_stride=stride)
    print(summary(world, trajectory, wall))
    if args.out is not None:
        try:
            save(args.out, world, trajectory)
        except OSError as error:  # checked before, but the disk can fill up meanwhile
            print(f"error: --out: {error}", file=sys.stderr)
            return 2
        print(f"trajectory saved to {args.out}")
    if args.video is not None:
        try:
            count = write_video(args.video, world, scene, frames, stride * world.dt)
        except OSError as error:
            print(f"error: --video: {error}", file=sys.stderr)
            return 2
        print(
            f"video of world 0: {count} frames at {1 / (stride * world.dt):.4g} fps, "
            f"{round(VIDEO_SIZE[0] * VIDEO_SCALE)} x {round(VIDEO_SIZE[1] * VIDEO_SCALE)} px, "
            f"saved to {args.video}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
