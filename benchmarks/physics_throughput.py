"""Throughput of the batched softbody step on the default scene.

Measures point-substeps per second,

    steps * worlds * substeps * points / wall seconds,

for batches of 1, 64 and 256 worlds of ``load_scene("default").build(W)``: one ring
blob (25 points, the scene's substeps per 1/60 s step) in the closed arena.

Timed regime: the blob resting on the floor. Each world starts from the scene's
initial state, its x moved by a different offset (spread over +/-1.5 m, so the worlds
are not exact copies but stay clear of the walls), and is advanced SETTLE_SECONDS of
simulated time untimed. The blob first lands at about 1.0 s and bounces a few times;
from about 5.5 s it lies on the floor in every world, with 1-3 rim points touching it
in every substep, and stays there. So every timed step runs the contact stages on
real contacts (and friction), not just free fall, which is about 7% cheaper. Every
timed block restarts from that settled snapshot, so all repeats do the same work.

For each batch size: the first step is timed on its own (cold for the first batch of
each kernel: numba compiles, or loads its on-disk cache), the settling run warms up,
a short calibration picks N steps per block so that a block lasts about
--seconds-per-block (so N shrinks as W grows), then R blocks of N steps are timed with
time.perf_counter. Reported: median, min and max point-substeps/s over the blocks,
plus world-steps/s and microseconds per `World.step` call (the whole batch), both
from the median block.

Run from the repository root:

    python benchmarks/physics_throughput.py [--worlds 1 64 256] [--repeats 7]
        [--seconds-per-block 0.5] [--markdown]

--markdown prints a table to paste into docs/performance.md, followed by the machine and the
exact command.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import shlex
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from squishy_env.physics.scene import load_scene
from squishy_env.physics.state import State
from squishy_env.physics.world import PARALLEL_MIN_WORLDS, World

SCENE = "default"
SETTLE_SECONDS = 6.0
"""Simulated seconds run untimed before the timed blocks: the blob is at rest on the floor."""
X_SPREAD = 1.5
"""m: world w's blob is moved along x by an offset in [-X_SPREAD, X_SPREAD]."""
CALIBRATION_SECONDS = 0.1
"""Wall seconds of stepping used to estimate the cost of one step."""


@dataclass
class Result:
    """Timings for one batch size."""

    worlds: int
    steps_per_block: int
    first_step_seconds: float
    block_seconds: list[float]
    substeps: int
    points: int
    mean_contacts: float
    """Contacts per world in the last substep of the settled snapshot."""

    def point_substeps_per_second(self, seconds: float) -> float:
        return self.steps_per_block * self.worlds * self.substeps * self.points / seconds

    @property
    def median_seconds(self) -> float:
        return statistics.median(self.block_seconds)

    @property
    def median_rate(self) -> float:
        return self.point_substeps_per_second(self.median_seconds)

    @property
    def min_rate(self) -> float:
        return self.point_substeps_per_second(max(self.block_seconds))

    @property
    def max_rate(self) -> float:
        return self.point_substeps_per_second(min(self.block_seconds))

    @property
    def world_steps_per_second(self) -> float:
        return self.steps_per_block * self.worlds / self.median_seconds

    @property
    def microseconds_per_step(self) -> float:
        return 1e6 * self.median_seconds / self.steps_per_block


def spread_initial_state(world: World) -> State:
    """The scene's initial state with each world's points moved by its own x offset."""
    state = world.initial_state()
    if world.num_worlds > 1:
        offsets = np.linspace(-X_SPREAD, X_SPREAD, world.num_worlds)
        state.positions[:, :, 0] += offsets[:, None]
    return state


def time_steps(world: World, state: State, steps: int) -> float:
    """Wall seconds to advance `state` by `steps` steps."""
    start = time.perf_counter()
    for _ in range(steps):
        world.step(state)
    return time.perf_counter() - start


def steps_for_block(world: World, state: State, block_seconds: float) -> int:
    """Steps that take about `block_seconds`, estimated by stepping a copy of `state`."""
    probe = state.copy()
    steps, elapsed = 1, time_steps(world, probe, 1)
    while elapsed < CALIBRATION_SECONDS:
        more = max(steps, 1)
        elapsed += time_steps(world, probe, more)
        steps += more
    return max(1, math.ceil(block_seconds * steps / elapsed))


def benchmark(num_worlds: int, repeats: int, block_seconds: float) -> Result:
    """Time `repeats` blocks of steps of `num_worlds` settled worlds of the default scene."""
    world = load_scene(SCENE).build(num_worlds)
    state = spread_initial_state(world)
    start = time.perf_counter()
    world.step(state)  # cold: compiles, or loads numba's cache
    first_step_seconds = time.perf_counter() - start
    settle_steps = round(SETTLE_SECONDS / world.dt)
    for _ in range(settle_steps - 1):
        world.step(state)
    if not state.finite_worlds().all():
        raise RuntimeError(f"non-finite state after settling {num_worlds} worlds")
    mean_contacts = float(world.contacts.counts.mean())
    settled = state.copy()

    steps = steps_for_block(world, settled, block_seconds)
    block_times = []
    for _ in range(repeats):
        np.copyto(state.positions, settled.positions)
        np.copyto(state.velocities, settled.velocities)
        block_times.append(time_steps(world, state, steps))
    if not state.finite_worlds().all():
        raise RuntimeError(f"non-finite state after timing {num_worlds} worlds")
    return Result(
        worlds=num_worlds,
        steps_per_block=steps,
        first_step_seconds=first_step_seconds,
        block_seconds=block_times,
        substeps=world.substeps,
        points=world.model.num_points,
        mean_contacts=mean_contacts,
    )


def cpu_name() -> str:
    """platform.processor(), or the model name from /proc/cpuinfo, or the architecture."""
    name = platform.processor()
    if name and name != platform.machine():
        return name
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()} ({platform.machine()})"
    return name or platform.machine()


def machine_line() -> str:
    return (
        f"{cpu_name()}, {os.cpu_count()} logical CPUs, {numba.get_num_threads()} numba threads, "
        f"{platform.system()}; Python {platform.python_version()}, numba {numba.__version__}, "
        f"numpy {np.__version__}"
    )


def command_line() -> str:
    return shlex.join(["python", *sys.argv])


def regime_line(results: list[Result]) -> str:
    first = results[0]
    contacts = ", ".join(f"W={r.worlds}: {r.mean_contacts:.1f}" for r in results)
    return (
        f"Scene {SCENE!r}: {first.points} points, {first.substeps} substeps per step. Timed: "
        f"blob at rest on the floor after {SETTLE_SECONDS:g} s of simulated time from the "
        f"initial state (x spread over +/-{X_SPREAD:g} m across worlds); each block restarts "
        f"from that snapshot. Floor contacts per world in a substep: {contacts}."
    )


def first_step_line(results: list[Result]) -> str:
    cold = ", ".join(f"W={r.worlds}: {r.first_step_seconds:.3f} s" for r in results)
    return (
        f"First step of each batch, not in the table: {cold}. It is cold (numba compiles, "
        "or loads its on-disk cache) only for the first batch size to use each entry point: "
        f"world._advance for W < {PARALLEL_MIN_WORLDS}, world._advance_in_parallel for "
        f"W >= {PARALLEL_MIN_WORLDS}; later batch sizes reuse the loaded code."
    )


def markdown_report(results: list[Result], repeats: int) -> str:
    lines = [
        "| worlds | median point-substeps/s | min | max | world-steps/s | us/step |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r.worlds} | {r.median_rate:,.0f} | {r.min_rate:,.0f} | {r.max_rate:,.0f} "
            f"| {r.world_steps_per_second:,.0f} | {r.microseconds_per_step:,.1f} |"
        )
    lines += [
        "",
        f"Median, min and max over {repeats} timed blocks; us/step is wall time per "
        "`World.step` call (all worlds together), from the median block.",
        regime_line(results),
        first_step_line(results),
        "",
        f"Machine: {machine_line()}.",
        f"Command: `{command_line()}`",
    ]
    return "\n".join(lines)


def text_report(results: list[Result], repeats: int) -> str:
    lines = [regime_line(results), ""]
    for r in results:
        lines.append(
            f"W={r.worlds:>4}: {r.median_rate:>14,.0f} point-substeps/s median "
            f"(min {r.min_rate:,.0f}, max {r.max_rate:,.0f}; {repeats} blocks of "
            f"{r.steps_per_block} steps, {r.median_seconds:.3f} s median), "
            f"{r.world_steps_per_second:,.0f} world-steps/s, "
            f"{r.microseconds_per_step:,.1f} us/step"
        )
    lines += ["", first_step_line(results), f"Machine: {machine_line()}"]
    lines.append(f"Command: {command_line()}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--worlds", type=int, nargs="+", default=[1, 64, 256], help="batch sizes to time"
    )
    parser.add_argument("--repeats", type=int, default=7, help="timed blocks per batch size")
    parser.add_argument(
        "--seconds-per-block", type=float, default=0.5, help="target wall seconds per block"
    )
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args(argv)
    if any(w < 1 for w in args.worlds):
        parser.error(f"--worlds must all be >= 1, got {args.worlds}")
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    if args.seconds_per_block <= 0:
        parser.error(f"--seconds-per-block must be > 0, got {args.seconds_per_block}")

    results = [benchmark(w, args.repeats, args.seconds_per_block) for w in args.worlds]
    report = markdown_report if args.markdown else text_report
    print(report(results, args.repeats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
