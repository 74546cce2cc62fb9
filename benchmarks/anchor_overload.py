"""An anchor on our one strict xfail of `tests/stability`: a load a blob cannot carry.

`test_08_crushed.test_a_blob_under_a_load_it_cannot_carry` drops a 100 kg box onto the
default squishy's ring blob (its 25 points and springs, plus shape matching at 6000 N/m)
between two walls 1.1 m apart, and asks that the blob be crushed flat under the load,
not squeezed up past it, with no energy gained. This runs the same case in pymunk 7
(Chipmunk2D, the rigid-body engine the env's speed table compares with): the blob's
points as circles of radius `--radius` joined by the same damped springs (pymunk has no
shape matching: this is a spring body, as JellyPhysics builds one), the load a rigid
100 kg box, the same walls, floor, frictions, step and substeps; pymunk's default 10
solver iterations (`--iterations`); each shape's friction is the square root of ours, since pymunk
multiplies two shapes' frictions where we take their geometric mean. It prints what the
test checks, measured the same way (mechanical energy: kinetic, gravitational and the
springs'; its largest rise above an earlier value)::

    python benchmarks/anchor_overload.py [--radius 0.02] [--seconds 25] [--iterations 10]

Needs pymunk (`pip install pymunk`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from squishy_env.physics import load_scene
from squishy_env.physics.forces import loop_area
from squishy_env.physics.scene import DEFAULT_FRICTION

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the case is the test's own
from tests.stability.test_08_crushed import SHAPE_STIFFNESS, SLOT, blob_under_a_box

LOAD_MASS = 100.0
"""kg: the load of the xfail."""


def run_pymunk(radius: float, seconds: float, iterations: int) -> dict[str, float]:
    import pymunk

    spec = blob_under_a_box(LOAD_MASS, SHAPE_STIFFNESS)
    built = load_scene(spec)
    model, layout = built.model()
    world = built.build(1)
    blob, load_index = layout.body_index("squishy"), layout.body_index("load")
    squishy = slice(*model.body_point_ranges[blob])
    outline = model.outline_points[slice(*model.body_outline_ranges[blob])]
    space = pymunk.Space()
    space.gravity = tuple(model.gravity)
    space.iterations = iterations
    arena = spec["arena"]
    floor = pymunk.Segment(space.static_body, (-1.0, 0.0), (arena["width"] + 1.0, 0.0), 0.0)
    floor.friction = np.sqrt(arena["friction"])
    space.add(floor)
    for wall in SLOT:
        (cx, cy), (w, h) = wall["box"]["center"], wall["box"]["size"]
        corners = [(cx - w / 2, cy - h / 2), (cx + w / 2, cy - h / 2),
                   (cx + w / 2, cy + h / 2), (cx - w / 2, cy + h / 2)]  # fmt: skip
        shape = pymunk.Poly(space.static_body, corners)
        shape.friction = np.sqrt(wall.get("friction", DEFAULT_FRICTION))
        space.add(shape)
    points = []
    for p in range(squishy.start, squishy.stop):
        mass = float(model.point_masses[p])
        body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0, radius))
        body.position = tuple(layout.initial_positions[p])
        shape = pymunk.Circle(body, radius)
        shape.friction = np.sqrt(model.body_friction[blob])
        shape.filter = pymunk.ShapeFilter(group=1)  # the blob's own points do not collide
        space.add(body, shape)
        points.append(body)
    springs = []
    properties = (model.spring_rest_lengths, model.spring_stiffness, model.spring_damping)
    for (a, b), rest, k, c in zip(model.spring_points, *properties, strict=True):
        if squishy.start <= a < squishy.stop:
            spring = pymunk.DampedSpring(points[a], points[b], (0, 0), (0, 0), rest, k, c)
            space.add(spring)
            springs.append((points[a], points[b], rest, k))
    load_spec = spec["bodies"][load_index]
    size = tuple(load_spec["size"])
    load = pymunk.Body(LOAD_MASS, pymunk.moment_for_box(LOAD_MASS, size))
    load.position = tuple(load_spec["center"])
    load_shape = pymunk.Poly.create_box(load, size)
    load_shape.friction = np.sqrt(model.body_friction[load_index])
    space.add(load, load_shape)
    g = -model.gravity[1]

    def energy() -> float:
        total = 0.0
        for body in [*points, load]:
            total += 0.5 * body.mass * body.velocity.length_squared
            total += 0.5 * body.moment * body.angular_velocity**2 + body.mass * g * body.position.y
        for a, b, rest, k in springs:
            total += 0.5 * k * ((a.position - b.position).length - rest) ** 2
        return total

    h = world.substep
    lowest = energy()
    excess = 0.0
    for _ in range(round(seconds / world.dt) * world.substeps):
        space.step(h)
        e = energy()
        excess = max(excess, e - lowest)
        lowest = min(lowest, e)
    xy = np.array([tuple(b.position) for b in points])
    ring = outline - squishy.start
    area_ratio = loop_area(xy, ring) / loop_area(layout.initial_positions[squishy], ring)
    load_bottom = min((load.local_to_world(v)).y for v in load_shape.get_vertices())
    inside_load = sum(load_shape.point_query(tuple(p)).distance < 0 for p in xy)
    return {
        "load bottom (m)": load_bottom,
        "blob top above the load's bottom (m)": float(xy[:, 1].max() - load_bottom),
        "blob points inside the load": float(inside_load),
        "blob points below the floor": float((xy[:, 1] < 0.0).sum()),
        "blob area / rest area": float(area_ratio),
        "largest energy rise (J)": excess,
        "blob speed (m/s)": float(np.mean([b.velocity.length for b in points])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--radius", type=float, default=0.02, help="m: a point's circle")
    parser.add_argument("--seconds", type=float, default=25.0)
    parser.add_argument("--iterations", type=int, default=10, help="pymunk's solver's")
    args = parser.parse_args()
    for name, value in run_pymunk(args.radius, args.seconds, args.iterations).items():
        print(f"{name}: {value:.4g}")


if __name__ == "__main__":
    main()
