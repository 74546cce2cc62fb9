"""Do bodies rest, hold on a slope, stack and carry a heavy load? The contact solver's scenes.

Each scenario is a scene built as a user would (`load_scene(dict).build()`), settled,
then watched; the table gives, per scenario and integrator:

- rest: every bundled scene, and the default blob alone on the floor: after `--settle`
  seconds, the largest kinetic energy per kg of any body and the fastest drift of any
  body's centre (m/s, over each second) during the next `--watch` seconds;
- slope: a 0.4 m box (1 kg, 3000 N/m) on a slope: inside the friction cone (20 degrees,
  mu 0.6; 30 degrees, mu 0.8) its drift over 10 s; outside it (40 degrees, mu 0.3) its
  acceleration against Coulomb's g (sin - mu cos);
- stacks: 5 soft boxes (2 kg, 2000 N/m) offset 2 cm per level; 10 stiff boxes (2 kg,
  1e5 N/m) offset at random up to 10% of their width per level; Box2D's pyramid of 15:
  after 10 s, the farthest any box's centre moves from where it settled over `--watch` s;
- mass ratio 1:100: a 100 kg box on a 1 kg blob (shape stiffness 20,000 N/m) in a slot:
  the box's height above the floor and the blob's area, at rest.

    python benchmarks/contact_scenarios.py [--watch 60] [--markdown]

The same script on an older commit gives the "before" column of docs/contacts.md
(a scene key the older code does not know is left out: rolling_resistance).
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from squishy_env.physics import load_scene

INTEGRATORS = ("semi_implicit_euler", "velocity_verlet", "rk4", "implicit_euler")
BOX = 0.6
"""m: side of the stacked boxes."""


def _build(spec: dict[str, Any]):
    try:
        return load_scene(spec).build(1)
    except ValueError as error:  # an older commit without rolling resistance
        if "rolling_resistance" not in str(error):
            raise
        for body in spec["bodies"]:
            body.pop("rolling_resistance", None)
        return load_scene(spec).build(1)


def _body_figures(world, state) -> tuple[np.ndarray, np.ndarray]:
    """(kinetic energy per kg, centre of mass (B, 2)) of every body of world 0."""
    m = world.model
    kinetic, centres = [], []
    for start, stop in m.body_point_ranges:
        mass = m.point_masses[start:stop]
        v = state.velocities[0, start:stop]
        kinetic.append(0.5 * (mass[:, None] * v * v).sum() / mass.sum())
        centres.append((mass[:, None] * state.positions[0, start:stop]).sum(0) / mass.sum())
    return np.array(kinetic), np.array(centres)


def watch(spec: dict[str, Any], settle: float, seconds: float) -> dict[str, float]:
    """Settle for `settle` s, then watch for `seconds`: the largest kinetic energy per
    kg (J/kg), the fastest drift of a centre over a second (m/s), the farthest a centre
    moved from where it settled (m) and the deepest penetration (m)."""
    world = _build(spec)
    state = world.initial_state()
    per_second = round(1.0 / world.dt)
    for _ in range(round(settle / world.dt)):
        world.step(state)
    _, settled = _body_figures(world, state)
    last = settled.copy()
    kinetic = drift = moved = depth = 0.0
    for k in range(round(seconds / world.dt)):
        world.step(state)
        energy, centres = _body_figures(world, state)
        kinetic = max(kinetic, float(energy.max()))
        depth = max(depth, float(world.penetration[0]))
        if (k + 1) % per_second == 0:
            drift = max(drift, float(np.linalg.norm(centres - last, axis=1).max()))
            moved = max(moved, float(np.linalg.norm(centres - settled, axis=1).max()))
            last = centres
    return {"kinetic": kinetic, "drift": drift, "moved": moved, "depth": depth}


def alone_on_the_floor(integrator: str) -> dict[str, Any]:
    spec = copy.deepcopy(load_scene("default").spec)
    spec["integrator"] = integrator
    return spec


def bundled(name: str, integrator: str) -> dict[str, Any]:
    spec = copy.deepcopy(load_scene(name).spec)
    spec["integrator"] = integrator
    return spec


def slope(degrees: float, mu: float, integrator: str) -> tuple[dict[str, Any], np.ndarray]:
    """A box resting on a slab tilted by `degrees`, both of friction `mu`; and the unit
    vector up the slope."""
    angle = np.radians(degrees)
    normal = np.array([-np.sin(angle), np.cos(angle)])
    spec = {
        "dt": 1 / 60, "substeps": 8, "integrator": integrator, "gravity": [0.0, -9.81],
        "statics": [{"name": "slope", "box": {"center": (-0.5 * normal).tolist(),
                                              "size": [20.0, 1.0], "angle": float(angle)},
                     "friction": mu, "restitution": 0.0}],
        "bodies": [{"name": "box", "builder": "rectangle",
                    "center": ((0.2 + 1e-6) * normal).tolist(), "size": [0.4, 0.4],
                    "angle": float(angle), "mass": 1.0, "stiffness": 3000.0, "damping": 5.0,
                    "friction": mu, "restitution": 0.0}],
    }  # fmt: skip
    return spec, np.array([np.cos(angle), np.sin(angle)])


def coulomb(degrees: float, mu: float) -> float:
    """m/s^2: a box's acceleration down a slope of `degrees` with friction `mu`,
    g (sin - mu cos); negative: it holds."""
    angle = np.radians(degrees)
    return float(9.81 * (np.sin(angle) - mu * np.cos(angle)))


def on_the_slope(degrees: float, mu: float, integrator: str) -> tuple[float, float]:
    """(drift m/s over 10 s after 1 s of settling, acceleration m/s^2 down the slope)."""
    spec, up = slope(degrees, mu, integrator)
    world = _build(spec)
    state = world.initial_state()
    for _ in range(60):
        world.step(state)
    start = state.positions[0].mean(axis=0) @ up
    speeds = []
    for _ in range(600):
        world.step(state)
        speeds.append(state.velocities[0].mean(axis=0) @ up)
    drift = (state.positions[0].mean(axis=0) @ up - start) / 10.0
    return float(drift), float(-(speeds[-1] - speeds[0]) / (599 * world.dt))


def box(name: str, x: float, y: float, **material: float) -> dict[str, Any]:
    return {"name": name, "builder": "rectangle", "center": [x, y], "size": [BOX, BOX],
            "mass": 2.0, "friction": 0.6, "restitution": 0.0, **material}  # fmt: skip


SOFT = {"stiffness": 2000.0, "damping": 5.0}
STIFF = {"stiffness": 1e5, "damping": 50.0}
GAP = 1e-4
"""m: between stacked boxes at the start (they settle onto each other)."""
STACK_SETTLE = 10.0
"""s: a stack of soft boxes sways for several seconds after it settles onto itself."""


def stack(offsets: list[float], integrator: str, material: dict) -> dict[str, Any]:
    """Boxes stacked on the floor, level k shifted by offsets[k] from level k - 1."""
    x = 5.0 + np.cumsum(offsets)
    bodies = [box(f"box{k}", float(x[k]), BOX / 2 + k * (BOX + GAP) + GAP, **material)
              for k in range(len(offsets))]  # fmt: skip
    return _stack_scene(bodies, integrator)


def pyramid(rows: int, integrator: str, material: dict) -> dict[str, Any]:
    """Box2D's pyramid sample: rows of rows, rows - 1, ... 1 boxes, 2 cm apart."""
    bodies = [
        box(f"b{r}_{k}", 5.0 + (k - (rows - r - 1) / 2) * (BOX + 0.02),
            BOX / 2 + r * (BOX + GAP) + GAP, **material)
        for r in range(rows) for k in range(rows - r)
    ]  # fmt: skip
    return _stack_scene(bodies, integrator)


def _stack_scene(bodies: list[dict], integrator: str) -> dict[str, Any]:
    return {"dt": 1 / 60, "substeps": 8, "integrator": integrator, "gravity": [0.0, -9.81],
            "arena": {"width": 10.0, "height": 12.0, "friction": 0.6, "restitution": 0.0},
            "bodies": bodies}  # fmt: skip


def random_offsets(levels: int, seed: int) -> list[float]:
    """Offsets up to 10% of a box per level, uniformly at random."""
    rng = np.random.default_rng(seed)
    return [0.0, *rng.uniform(-0.1 * BOX, 0.1 * BOX, levels - 1)]


def piston(integrator: str) -> dict[str, Any]:
    """A 100 kg box on a 1 kg blob stiff enough to carry it, in a 1.1 m slot."""
    walls = [
        {"name": name, "box": {"center": [x, 2.0], "size": [0.5, 4.0]}}
        for name, x in (("left", 4.2), ("right", 5.8))
    ]
    return {
        "dt": 1 / 60, "substeps": 8, "integrator": integrator, "gravity": [0.0, -9.81],
        "arena": {"width": 10.0, "height": 7.5}, "statics": walls,
        "bodies": [
            {"name": "blob", "builder": "ring_blob", "center": [5.0, 0.5 + 1e-3],
             "radius": 0.5, "points": 24, "stiffness": 600.0, "damping": 1.5,
             "shape_stiffness": 20000.0},
            {"name": "load", "builder": "rectangle", "center": [5.0, 1.25],
             "size": [1.04, 0.4], "mass": 100.0, "stiffness": 50000.0, "damping": 100.0,
             "friction": 0.1},
        ],
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--settle", type=float, default=20.0, help="s before watching rest")
    parser.add_argument("--watch", type=float, default=60.0, help="s watched")
    parser.add_argument("--write-pyramid", metavar="PATH", help="write the pyramid's scene "
                        "file (for the scene runner's --video) instead of measuring")  # fmt: skip
    args = parser.parse_args(argv)
    if args.write_pyramid:
        Path(args.write_pyramid).write_text(yaml.safe_dump(pyramid(5, INTEGRATORS[0], STIFF)))
        return 0
    print("| scenario | integrator | figure | value |")
    print("|---|---|---|---|")
    for integrator in INTEGRATORS:
        for label, spec in (
            ("default blob alone", alone_on_the_floor(integrator)),
            ("scene boxes", bundled("boxes", integrator)),
            ("scene balloons", bundled("balloons", integrator)),
        ):
            r = watch(spec, args.settle, args.watch)
            figure = f"{r['kinetic']:.1e} J/kg, {r['drift'] * 1e3:.3f} mm/s"
            print(f"| rest: {label} | {integrator} | max KE / kg, max drift | {figure} |",
                  flush=True)  # fmt: skip
        for degrees, mu in ((20, 0.6), (30, 0.8), (40, 0.3)):
            drift, acceleration = on_the_slope(degrees, mu, integrator)
            limit = coulomb(degrees, mu)
            figure = (f"drift {drift * 1e3:+.4f} mm/s" if limit < 0 else
                      f"acceleration {acceleration:.4f} m/s^2 (Coulomb {limit:.4f})")  # fmt: skip
            print(f"| slope {degrees} deg, mu {mu} | {integrator} | | {figure} |", flush=True)
        for label, spec in (
            ("5 soft boxes, +2 cm per level", stack([0.0] + [0.02] * 4, integrator, SOFT)),
            ("10 stiff boxes, random offsets", stack(random_offsets(10, 0), integrator, STIFF)),
            ("pyramid of 15 stiff boxes", pyramid(5, integrator, STIFF)),
        ):
            r = watch(spec, STACK_SETTLE, args.watch)
            print(f"| stack: {label} | {integrator} | farthest move, max KE / kg | "
                  f"{r['moved'] * 1e3:.2f} mm, {r['kinetic']:.1e} J/kg |", flush=True)  # fmt: skip
        world = _build(piston(integrator))
        state = world.initial_state()
        for _ in range(round(10.0 / world.dt)):
            world.step(state)
        load = state.positions[0, world.model.body_point_ranges[1, 0] :][:, 1].min()
        print(f"| 100 kg on 1 kg | {integrator} | load's lowest point after 10 s | "
              f"{load:.3f} m |", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
