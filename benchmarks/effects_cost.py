"""What each effect costs: the step time of scenes that add one effect at a time.

All scenes hold the same two squishies (a ring blob and a pressure balloon, 42 points)
dropped towards a floor, a pad and three pegs; only the `effects:` list (and, for the
first rows, which static colliders exist) changes:

    gravity -> + springs -> + floor contact -> + pad and pegs -> + body contacts
            -> + pressure -> + friction -> + shape matching -> + area floor

(the last two are the recovery effects of docs/stability.md, on the ring blob: shape
stiffness 2000 N/m, an area floor of 0.3 of its rest area)

plus "undeclared" rows: scenes that contain every collider, both bodies, the balloon's
gas and the blob's shape stiffness and area floor, but declare only the effects of an
earlier row. A stage a scene does not declare is not in its program at all, so those
rows should cost the same as the rows they copy, within the timing noise; the table
shows the difference and the noise.

Timing: semi-implicit Euler, 8 substeps per 1/60 s step. The timed regime is the
same for every scene: a snapshot of the full scene (every effect) 2 s after the drop,
both bodies down on the pad and floor, touching each other and the colliders. A block
restarts RESTARTS times from that snapshot and runs SNAPSHOT_STEPS steps each time
(0.1 s: too short for an effect's absence to change the configuration much, so every
scene times the same geometry; a block of whole drops would not, since e.g. a balloon
without pressure crumples and then costs more in body contacts). The scenes are timed
round-robin, one block each per round, so a change in background load hits every scene
alike. Reported: median microseconds per `World.step` over the rounds, and the spread
(max - min) / median; for 1 world (the serial kernel, which includes the fixed cost of
a `World.step` call) and per world for a batch of BATCH worlds (the parallel kernel).

Run from the repository root:

    python benchmarks/effects_cost.py [--repeats 9]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np

from squishy_env.physics.scene import Scene
from squishy_env.physics.state import State
from squishy_env.physics.world import World

SNAPSHOT_SECONDS = 2.0
"""Simulated seconds of the full scene before the snapshot that every block starts from."""
SNAPSHOT_STEPS = 6
"""Steps per restart from the snapshot (0.1 s)."""
RESTARTS = 60
"""Restarts from the snapshot per timed block."""
BATCH = 64
"""Worlds in the batched column."""

FLOOR = {"name": "floor", "box": {"center": [3.0, -0.5], "size": [8.0, 1.0]}}
PAD = {"name": "pad", "box": {"center": [3.0, 0.05], "size": [1.6, 0.1]}}
PEGS = [
    {"name": f"peg{k}", "box": {"center": c, "size": [0.3, 0.3], "angle": 0.785398}}
    for k, c in enumerate([[1.2, 1.0], [4.8, 1.0], [3.9, 0.6]])
]
BODIES = [
    {
        "name": "squishy", "builder": "ring_blob", "center": [2.6, 1.0], "radius": 0.5,
        "points": 24, "mass": 1.0, "stiffness": 600.0, "damping": 1.5, "friction": 0.6,
        "restitution": 0.3, "shape_stiffness": 2000.0, "area_floor": 0.3,
    },
    {
        "name": "balloon", "builder": "pressure_ring", "center": [3.0, 2.4], "radius": 0.45,
        "points": 16, "mass": 0.5, "stiffness": 300.0, "damping": 1.0, "pressure": 60.0,
        "friction": 0.6, "restitution": 0.3,
    },
]  # fmt: skip


@dataclass(frozen=True)
class Case:
    label: str
    statics: tuple[dict, ...]
    effects: tuple[str, ...]
    copies: str | None = None
    """For an "undeclared" row: the label of the row with the same effects."""


LADDER = [
    Case("no effects (the integrator alone)", (), ()),
    Case("gravity", (), ("gravity",)),
    Case("+ springs", (), ("gravity", "springs")),
    Case("+ floor contact", (FLOOR,), ("gravity", "springs", "static_contacts")),
    Case("+ pad and pegs", (FLOOR, PAD, *PEGS), ("gravity", "springs", "static_contacts")),
    Case(
        "+ body contacts",
        (FLOOR, PAD, *PEGS),
        ("gravity", "springs", "static_contacts", "body_contacts"),
    ),
    Case(
        "+ pressure",
        (FLOOR, PAD, *PEGS),
        ("gravity", "springs", "pressure", "static_contacts", "body_contacts"),
    ),
    Case(
        "+ friction",
        (FLOOR, PAD, *PEGS),
        ("gravity", "springs", "pressure", "static_contacts", "body_contacts", "friction"),
    ),
    Case(
        "+ shape matching",
        (FLOOR, PAD, *PEGS),
        ("gravity", "springs", "pressure", "shape_matching", "static_contacts",
         "body_contacts", "friction"),
    ),
    Case(
        "+ area floor",
        (FLOOR, PAD, *PEGS),
        ("gravity", "springs", "pressure", "shape_matching", "area_floor", "static_contacts",
         "body_contacts", "friction"),
    ),
]  # fmt: skip
UNDECLARED = [
    Case("all colliders present, only gravity declared", (FLOOR, PAD, *PEGS), ("gravity",),
         copies="gravity"),
    Case("all colliders present, gravity + springs declared", (FLOOR, PAD, *PEGS),
         ("gravity", "springs"), copies="+ springs"),
    Case("all colliders present, no friction declared", (FLOOR, PAD, *PEGS),
         ("gravity", "springs", "pressure", "static_contacts", "body_contacts"),
         copies="+ pressure"),
    Case("all present, no shape matching or area floor declared", (FLOOR, PAD, *PEGS),
         ("gravity", "springs", "pressure", "static_contacts", "body_contacts", "friction"),
         copies="+ friction"),
]  # fmt: skip


def build(
    case: Case, num_worlds: int = 1, integrator: str = "semi_implicit_euler", substeps: int = 8
) -> World:
    spec = {
        "dt": 1.0 / 60.0,
        "substeps": substeps,
        "integrator": integrator,
        "gravity": [0.0, -9.81],
        "bodies": [dict(b) for b in BODIES],
        "statics": [dict(s) for s in case.statics],
        "effects": list(case.effects),
    }
    return exact_world(spec, num_worlds)


def exact_world(spec: dict, num_worlds: int = 1) -> World:
    """A `World` of the scene `spec` that steps exactly `spec["substeps"]` substeps
    (built from the scene's model, so no automatic change of the substep count)."""
    scene = Scene(spec)
    model, layout = scene.model()
    return World(
        model, layout, scene.effects, scene.integrator, scene.dt, int(spec["substeps"]),
        num_worlds,
    )  # fmt: skip


def snapshot() -> State:
    """The full scene (last LADDER row) SNAPSHOT_SECONDS after the drop, one world."""
    world = build(LADDER[-1])
    state = world.initial_state()
    for _ in range(round(SNAPSHOT_SECONDS / world.dt)):
        world.step(state)
    return state


@dataclass
class Timing:
    case: Case
    world: World
    start: State
    seconds: list[float]

    @property
    def microseconds_per_step(self) -> float:
        """Median wall microseconds per `World.step` (all worlds together)."""
        return 1e6 * statistics.median(self.seconds) / (RESTARTS * SNAPSHOT_STEPS)

    @property
    def spread(self) -> float:
        """(max - min) / median of the block times."""
        return (max(self.seconds) - min(self.seconds)) / statistics.median(self.seconds)


def time_block(t: Timing) -> float:
    """Wall seconds of RESTARTS runs of SNAPSHOT_STEPS steps from the snapshot."""
    state = t.start.copy()
    elapsed = 0.0
    for _ in range(RESTARTS):
        np.copyto(state.positions, t.start.positions)
        np.copyto(state.velocities, t.start.velocities)
        begin = time.perf_counter()
        for _ in range(SNAPSHOT_STEPS):
            t.world.step(state)
        elapsed += time.perf_counter() - begin
    if not state.finite_worlds().all():
        raise RuntimeError(f"non-finite state in the effects benchmark ({t.case.label})")
    return elapsed


CHECK_SUBSTEPS = (1, 64)
"""Substep counts of the check that an undeclared stage's cost does not grow with the
substeps (a cost per `World.step` call is not a stage that runs)."""


def measure(
    repeats: int, progress=print
) -> tuple[list[Timing], list[Timing], dict[int, tuple[Timing, Timing]]]:
    """Time every case of LADDER and UNDECLARED, round-robin, `repeats` rounds, for
    1 world and for BATCH worlds, and the gravity-only pair (nothing else present /
    everything present) at each of CHECK_SUBSTEPS; returns (single, batched, check)."""
    start = snapshot()

    def timing(case: Case, num_worlds: int, substeps: int = 8) -> Timing:
        world = build(case, num_worlds, substeps=substeps)
        tiled = State(
            np.tile(start.positions, (num_worlds, 1, 1)),
            np.tile(start.velocities, (num_worlds, 1, 1)),
        )
        world.step(tiled.copy())  # compile or load the cache: not timed
        return Timing(case, world, tiled, [])

    single = [timing(case, 1) for case in [*LADDER, *UNDECLARED]]
    batched = [timing(case, BATCH) for case in [*LADDER, *UNDECLARED]]
    check = {n: (timing(LADDER[1], 1, n), timing(UNDECLARED[0], 1, n)) for n in CHECK_SUBSTEPS}
    everything = [*single, *batched, *(t for pair in check.values() for t in pair)]
    for r in range(repeats):
        for t in everything:
            t.seconds.append(time_block(t))
        progress(f"  effects: round {r + 1}/{repeats} done")
    return single, batched, check


def markdown_tables(
    single: list[Timing], batched: list[Timing], check: dict[int, tuple[Timing, Timing]]
) -> str:
    """The ladder table, the undeclared-effects table and the per-call check."""
    per_world = {t.case.label: t.microseconds_per_step / BATCH for t in batched}
    spread_batched = {t.case.label: t.spread for t in batched}
    by_label = {t.case.label: t for t in single}
    lines = [
        f"| scene | stages per substep | 1 world: us / step | spread | added by this effect "
        f"| {BATCH} worlds: us / step / world | spread | added |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    previous = None
    for t in single:
        if t.case.copies is not None:
            continue
        label = t.case.label
        added = added_batched = ""
        if previous is not None:
            added = f"{t.microseconds_per_step - by_label[previous].microseconds_per_step:+.1f}"
            added_batched = f"{per_world[label] - per_world[previous]:+.2f}"
        lines.append(
            f"| {label} | {' -> '.join(t.world.stages)} | {t.microseconds_per_step:.1f} "
            f"| {100 * t.spread:.0f} % | {added} | {per_world[label]:.2f} "
            f"| {100 * spread_batched[label]:.0f} % | {added_batched} |"
        )
        previous = label
    lines += [
        "",
        "Undeclared effects: the same stages, with every collider, both bodies, the",
        "balloon's gas and the blob's shape stiffness and area floor present in the scene",
        "but not declared in `effects:`; noise is the larger of the two rows' spreads.",
        "",
        "| scene | stages per substep | 1 world: us / step | same stages, nothing else present "
        f"| difference | noise | {BATCH} worlds: difference per world | noise |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for t in single:
        if t.case.copies is None:
            continue
        base = by_label[t.case.copies]
        difference = t.microseconds_per_step - base.microseconds_per_step
        noise = max(t.spread, base.spread)
        batch_difference = per_world[t.case.label] - per_world[base.case.label]
        batch_noise = max(spread_batched[t.case.label], spread_batched[base.case.label])
        lines.append(
            f"| {t.case.label} | {' -> '.join(t.world.stages)} | {t.microseconds_per_step:.1f} "
            f"| {base.microseconds_per_step:.1f} ({base.case.label}) "
            f"| {difference:+.1f} us ({100 * difference / base.microseconds_per_step:+.1f} %) "
            f"| {100 * noise:.0f} % "
            f"| {batch_difference:+.2f} us "
            f"({100 * batch_difference / per_world[base.case.label]:+.1f} %) "
            f"| {100 * batch_noise:.0f} % |"
        )
    lines += [
        "",
        "Does an undeclared effect cost per substep (a stage that runs) or per call? The",
        "gravity-only pair (nothing else present / every collider, both bodies and the gas",
        "present) at 1 and 64 substeps per step, 1 world:",
        "",
        "| substeps | nothing else present: us / step | everything present: us / step "
        "| difference | noise |",
        "|---:|---:|---:|---:|---:|",
    ]
    differences = {}
    for n, (bare, present) in check.items():
        difference = present.microseconds_per_step - bare.microseconds_per_step
        differences[n] = difference
        lines.append(
            f"| {n} | {bare.microseconds_per_step:.1f} | {present.microseconds_per_step:.1f} "
            f"| {difference:+.1f} us | {100 * max(bare.spread, present.spread):.0f} % |"
        )
    few, many = min(check), max(check)
    per_substep = (differences[many] - differences[few]) / (many - few)
    lines += [
        "",
        f"From {few} to {many} substeps the difference changes by {per_substep:+.3f} us per "
        "substep: "
        + (
            "it does not grow with the substeps, so no undeclared stage runs; what remains "
            "is a fixed cost per `World.step` call that depends on what the scene contains "
            "(the arrays of its colliders), not on any stage."
            if abs(per_substep) < 0.02
            else "it grows with the substeps: something runs per substep that the "
            "undeclared effect's presence costs."
        ),
    ]
    return "\n".join(lines)


def description(repeats: int) -> str:
    points = build(LADDER[0]).model.num_points
    return (
        f"Two squishies ({points} points: a 25-point ring blob and a 16-point pressure "
        "balloon above it), a floor, a 1.6 m pad and three diamond pegs. Semi-implicit "
        f"Euler, 8 substeps per 1/60 s step. Every block restarts {RESTARTS} times from "
        f"one snapshot (the full scene {SNAPSHOT_SECONDS:g} s after the drop: both bodies "
        f"down, in contact) and runs {SNAPSHOT_STEPS} steps each time; median of {repeats} "
        "round-robin blocks; spread = (max - min) / median over the blocks. The 1-world "
        "column includes the fixed cost of a `World.step` call (the 'no effects' row); "
        f"the {BATCH}-world column uses numba's thread pool."
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=9, help="timed rounds")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    single, batched, check = measure(args.repeats)
    print(description(args.repeats))
    print()
    print(markdown_tables(single, batched, check))
    return 0


if __name__ == "__main__":
    sys.exit(main())
