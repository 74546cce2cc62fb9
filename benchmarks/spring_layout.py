"""Would a layout with the worlds innermost make the spring stage cheaper?

    python benchmarks/spring_layout.py [--worlds 256] [--repeats 7]

The spring stage is half of a default substep (docs/profile.md). The step keeps each
world's points together, (worlds, points, 2), and runs `forces.add_spring_forces` once
per world (here `accumulate_forces` with a program of springs alone): one spring at a
time, no vector instructions. This times that stage over a batch of the default blob
against a kernel that holds the same numbers as (points, 2, worlds) and runs each
spring for every world in its inner loop, which LLVM compiles to vector instructions
(4 worlds per instruction with AVX2). Both run on one thread, over the same perturbed
positions and velocities; the forces agree to rounding. Prints the median ns per world
per evaluation of all the blob's springs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from numba import njit

from squishy_env.physics import load_scene
from squishy_env.physics.forces import MIN_SPRING_LENGTH, SPRINGS, accumulate_forces
from squishy_env.physics.model import Model

SPRINGS_ONLY = np.array([SPRINGS], dtype=np.int64)


@njit(cache=True)
def springs_world_by_world(x: np.ndarray, v: np.ndarray, f: np.ndarray, m: Model) -> None:
    """The step's layout and code: the force program of springs alone, per world."""
    for w in range(x.shape[0]):
        accumulate_forces(SPRINGS_ONLY, x[w], v[w], x[w], f[w], m)  # no control read


@njit(cache=True)
def springs_worlds_innermost(x: np.ndarray, v: np.ndarray, f: np.ndarray, m: Model) -> None:
    """The same forces with x, v, f laid out (P, 2, worlds)."""
    f[:] = 0.0
    for s in range(m.spring_points.shape[0]):
        a, b = m.spring_points[s, 0], m.spring_points[s, 1]
        k, rest, c = m.spring_stiffness[s], m.spring_rest_lengths[s], m.spring_damping[s]
        xa, ya, xb, yb = x[a, 0], x[a, 1], x[b, 0], x[b, 1]
        fxa, fya, fxb, fyb = f[a, 0], f[a, 1], f[b, 0], f[b, 1]
        for w in range(x.shape[2]):
            dx, dy = xb[w] - xa[w], yb[w] - ya[w]
            length = np.sqrt(dx * dx + dy * dy)
            # No branch in the vector loop: a spring shorter than MIN_SPRING_LENGTH gets
            # zero tension through `live` instead of being skipped.
            live = 1.0 if length >= MIN_SPRING_LENGTH else 0.0
            inverse = live / max(length, MIN_SPRING_LENGTH)
            nx, ny = dx * inverse, dy * inverse
            closing = (v[b, 0, w] - v[a, 0, w]) * nx + (v[b, 1, w] - v[a, 1, w]) * ny
            tension = k * (length - rest) + c * closing
            fxa[w] += tension * nx
            fya[w] += tension * ny
            fxb[w] -= tension * nx
            fyb[w] -= tension * ny


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--worlds", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--calls", type=int, default=200, help="evaluations per timed block")
    args = parser.parse_args(argv)
    world = load_scene("default").build(1)
    m = world.model
    rng = np.random.default_rng(0)
    rest = world.initial_state().positions
    x = np.repeat(rest, args.worlds, axis=0) + rng.normal(0.0, 0.01, (args.worlds, *rest.shape[1:]))
    v = rng.normal(0.0, 0.1, x.shape)
    f = np.zeros_like(x)
    x_inner, v_inner = (np.ascontiguousarray(a.transpose(1, 2, 0)) for a in (x, v))
    f_inner = np.zeros_like(x_inner)
    springs_world_by_world(x, v, f, m)
    springs_worlds_innermost(x_inner, v_inner, f_inner, m)
    difference = np.abs(f - f_inner.transpose(2, 0, 1)).max() / np.abs(f).max()
    runs = {
        "world by world (the step's layout)": lambda: springs_world_by_world(x, v, f, m),
        "worlds innermost": lambda: springs_worlds_innermost(x_inner, v_inner, f_inner, m),
    }
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(args.repeats):  # alternating blocks: the machine's drift hits both
        for name, run in runs.items():
            start = time.perf_counter()
            for _ in range(args.calls):
                run()
            times[name].append((time.perf_counter() - start) / args.calls / args.worlds * 1e9)
    print(
        f"{m.spring_points.shape[0]} springs, {m.num_points} points, {args.worlds} worlds, "
        f"one thread; largest force difference {difference:.1e} of the largest force"
    )
    medians = {name: statistics.median(t) for name, t in times.items()}
    base = medians["world by world (the step's layout)"]
    for name, ns in medians.items():
        print(f"{name}: {ns:.0f} ns per world per evaluation ({base / ns:.1f}x)")


if __name__ == "__main__":
    main()
