"""Run any scene headless: ``python -m squishy_env.physics SCENE --seconds T``.

SCENE is a YAML path or the name of a bundled scene (``default``). Prints a short
summary; with ``--out run.npz`` saves the trajectory and the scene's body layout.
A bad scene gets a one-line error naming the key, and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from squishy_env.physics.scene import load_scene
from squishy_env.physics.world import World


def run(world: World, seconds: float, record: bool) -> tuple[dict, float]:
    """Step `world` from its initial state for `seconds`; returns (trajectory, wall s)."""
    state = world.initial_state()
    steps = round(seconds / world.dt)
    times = [0.0]
    positions, velocities = [state.positions.copy()], [state.velocities.copy()]
    world.step(state.copy())  # compile (or load from numba's cache) before timing
    start = time.perf_counter()
    for k in range(1, steps + 1):
        world.step(state)
        if record:
            times.append(k * world.dt)
            positions.append(state.positions.copy())
            velocities.append(state.velocities.copy())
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
    return trajectory, wall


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m squishy_env.physics", description=__doc__)
    parser.add_argument("scene", help="scene YAML path, or a bundled scene name such as 'default'")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time, s")
    parser.add_argument("--worlds", type=int, default=1, help="number of worlds in the batch")
    parser.add_argument("--out", type=Path, help="save the trajectory to this .npz file")
    args = parser.parse_args(argv)
    try:
        if args.seconds <= 0:
            raise ValueError(f"--seconds must be > 0, got {args.seconds}")
        world = load_scene(args.scene).build(args.worlds)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    trajectory, wall = run(world, args.seconds, record=args.out is not None)
    print(summary(world, trajectory, wall))
    if args.out is not None:
        save(args.out, world, trajectory)
        print(f"trajectory saved to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
