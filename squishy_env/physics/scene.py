"""Scenes: a YAML file (or the same dict) validated into a `Model` and a `World`.

A scene names its bodies, static colliders, timestep, integrator and the effects it
calls for; every key is checked, and a bad one raises a `ValueError` whose message
starts with the key's path (``bodies[0].mass: must be >= 1e-09, got -1``). Every
quantity has a range the simulator can represent and step (the limits below, and
docs/reliability.md), and bodies may touch each other and the static colliders but
not start inside them.
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Collection, Mapping
from decimal import Decimal
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from squishy_env.physics import builders
from squishy_env.physics.builders import BodyShape, element_triangles, signed_area
from squishy_env.physics.contacts import CONTACT_STAGES
from squishy_env.physics.forces import FORCE_STAGES
from squishy_env.physics.health import MAX_AUTO_SUBSTEPS, stable_substeps
from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.model import Layout, Model
from squishy_env.physics.world import World

DEFAULT_RESTITUTION = 0.2
DEFAULT_FRICTION = 0.5
DEFAULT_ROLLING_RESISTANCE = 0.05
DEFAULT_AREA_FLOOR = 0.1
"""Fraction of a body's rest area below which its outline is pushed back out (effect
`area_floor`) unless the scene sets another: a guard on every body, so that a crushed
one never turns inside out (the mirror image of a body satisfies all its springs); at
a tenth of the rest area it never acts on a body its scene does not crush."""
ELEMENT_AREA_FLOOR = 0.01
"""Fraction of each element's rest area (`builders.element_triangles`) below which it is
pushed back out, on every body with an area floor: a guard against folding (an element
inside out), not a stiffness, so it is just above zero: at the body's own fraction
(0.3 for the protected blob of tests/stability/test_09) its overlapping elements fought
the forces that fold it and gained 2e4 J."""
MIN_POINT_SEPARATION = 1e-6
"""m: two points of one body closer than this are coincident, a config error."""

# --- limits: what the simulator can represent and step -----------------------------

MAX_LENGTH = 1e6
"""m: the largest |coordinate| (of a centre or vertex) and size (a side, a radius, the
arena): float64 positions there still resolve 1e-10 m, 10^4 times finer than
MIN_POINT_SEPARATION."""
MAX_MAGNITUDE = 1e9
"""The largest |value| of every other quantity: mass (kg), stiffness and shape
stiffness (N/m), damping (N s/m), pressure, drag, friction, speed (m/s), gravity
(m/s^2), angle (rad); mass, pressure and min_area_fraction are at least MIN_MAGNITUDE.
Then what the step and the stable-substep check compute from them (k / m per point
under 1e23 s^-2, forces k L, energies m v^2) stays far inside float64's range (1e308):
nothing overflows to inf, and the eigensolver converges."""
MIN_MAGNITUDE = 1.0 / MAX_MAGNITUDE
MAX_SUBSTEPS = MAX_AUTO_SUBSTEPS
"""Substeps per step, asked for or raised to by `auto_substeps`."""
MIN_SUBSTEP = 1e-6
"""s: the shortest substep (dt / substeps): at MAX_LENGTH from the origin a point at
1 mm/s still moves 1e-9 m (8 float64 steps) in one; shorter substeps freeze slow motion,
and a run of a few seconds would take millions of steps."""
MAX_DT = 1.0
"""s: the longest step: 60 of the bundled scenes' frames, at which their softest body
already needs over 400 substeps to be stable."""
MAX_BODY_POINTS = 128
"""Points of one body (a ring blob's hub included), and vertices of a static polygon:
the stable-substep check finds each body's stiffest mode with a dense eigensolver,
O(n^3): on one core 0.03 s at 128 points, 0.1 s at 256, 5 s at 1024 (OpenBLAS's threads
on an oversubscribed machine can make it 20 times slower), and a polygon joins every
pair of its vertices by a spring (8,128 springs at 128)."""
MAX_SCENE_POINTS = 2048
"""Points of all bodies together (16 bodies of MAX_BODY_POINTS): memory and time per
world, and the body contacts test outline points against outlines, up to
O(points^2) per substep."""
MAX_COLLIDERS = 256
"""Bodies, and static colliders: the checks (and the step's broadphase) go pair by pair."""
MAX_POINT_SUBSTEPS = 1 << 22
"""Points times substeps, the cost of a step: 4,194,304 point-substeps take 0.1 to 0.4 s
per world on this project's machine (10M to 30M point-substeps/s)."""
MAX_YAML_DEPTH = 32
"""`read_yaml` refuses nesting deeper than this (PyYAML would recurse until a
RecursionError); a scene needs 5 levels."""

_COMMON_BODY_KEYS = {
    "name", "builder", "mass", "stiffness", "damping", "restitution", "friction",
    "velocity", "pinned", "shape_stiffness", "area_floor", "rolling_resistance",
}  # fmt: skip
_BUILDER_KEYS = {
    "rectangle": {"center", "size", "angle"},
    "ring_blob": {"center", "radius", "points"},
    "pressure_ring": {"center", "radius", "points", "pressure", "min_area_fraction"},
    "polygon": {"vertices"},
}
_SCENE_KEYS = {
    "dt", "substeps", "auto_substeps", "integrator", "gravity", "drag",
    "restitution_threshold", "effects", "arena", "bodies", "statics",
}  # fmt: skip
_ARENA_KEYS = {"width", "height", "wall_thickness", "restitution", "friction"}
_STATIC_KEYS = {"name", "box", "polygon", "restitution", "friction"}


# --- small validators: each takes the key's path for its message -------------------

_short_repr = reprlib.Repr()
_short_repr.maxlevel, _short_repr.maxstring, _short_repr.maxother = 3, 40, 40


def _shown(value: Any) -> str:
    """`value` for an error message: shortened, whatever its nesting or length."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**15:
        return f"{Decimal(value):.3e}"  # repr would print (or refuse) every digit
    return _short_repr.repr(value)


def _check_keys(where: str, given: Mapping, allowed: set[str]) -> None:
    if not isinstance(given, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {type(given).__name__}")
    unknown = sorted(set(given) - allowed, key=_shown)
    if unknown:
        raise ValueError(
            f"{where}: unknown key {_shown(unknown[0])}; allowed keys: {sorted(allowed)}"
        )


def _number(where: str, value: Any, *, low: float = -MAX_MAGNITUDE, low_open: bool = False,
            high: float = MAX_MAGNITUDE) -> float:  # fmt: skip
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: must be a number, got {_shown(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{where}: must be finite, got {value}")
    # Compared before converting: an int too large for a float is out of range, not an
    # OverflowError.
    if value < low or (low_open and value == low):
        raise ValueError(f"{where}: must be {'>' if low_open else '>='} {low:g}, got "
                         f"{_figure(value)}")  # fmt: skip
    if value > high:
        raise ValueError(f"{where}: must be <= {high:g}, got {_figure(value)}")
    return float(value)


def _figure(value: float) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value) if abs(value) < 10**15 else _shown(value)


def _integer(where: str, value: Any, *, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{where}: must be an integer, got {_shown(value)}")
    if value < low:
        raise ValueError(f"{where}: must be >= {low}, got {_figure(value)}")
    if value > high:
        raise ValueError(f"{where}: must be <= {high}, got {_figure(value)}")
    return value


def _vector(where: str, value: Any, limit: float = MAX_MAGNITUDE) -> np.ndarray:
    """A pair [x, y], each within [-limit, limit]."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f"{where}: must be a pair [x, y], got {_shown(value)}")
    return np.array(
        [_number(f"{where}[{i}]", c, low=-limit, high=limit) for i, c in enumerate(value)]
    )


def _name(where: str, spec: Mapping, default: str) -> str:
    name = spec.get("name", default)
    if not isinstance(name, str):
        raise ValueError(f"{where}.name: must be a string, got {_shown(name)}")
    return name


def _loop(where: str, value: Any) -> np.ndarray:
    """A simple polygon given as [[x, y], ...]; returned counter-clockwise."""
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise ValueError(
            f"{where}: must list at least 3 vertices [[x, y], ...], got {_shown(value)}"
        )
    if len(value) > MAX_BODY_POINTS:
        raise ValueError(f"{where}: must list at most {MAX_BODY_POINTS} vertices, got {len(value)}")
    loop = np.array([_vector(f"{where}[{i}]", p, MAX_LENGTH) for i, p in enumerate(value)])
    _check_outline(where, loop)
    return loop if signed_area(loop) > 0 else loop[::-1].copy()


def _closest_pair(points: np.ndarray) -> tuple[int, int, float]:
    """(i, j, distance) of the two closest of `points` (n, 2), i < j."""
    gaps = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    gaps[np.tril_indices(len(points))] = np.inf
    i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
    return int(i), int(j), float(gaps[i, j])


def _check_outline(where: str, loop: np.ndarray) -> None:
    """Refuse coincident vertices, zero area and self-crossing loops."""
    i, j, gap = _closest_pair(loop)
    if gap < MIN_POINT_SEPARATION:
        raise ValueError(f"{where}: vertices {i} and {j} coincide")
    scale = np.ptp(loop, axis=0).max()
    if abs(signed_area(loop)) < 1e-9 * scale * scale:
        raise ValueError(f"{where}: outline has zero area (collinear vertices)")
    crossing = outline_crossing(loop)
    if crossing is not None:
        raise ValueError(f"{where}: outline crosses itself (edges {crossing[0]} and "
                         f"{crossing[1]})")  # fmt: skip


def _check_points(where: str, shape: BodyShape) -> None:
    """Refuse coincident points anywhere in a body (not only on its outline) and
    springs of zero rest length: neither has a direction to push along."""
    points = shape.points
    i, j, gap = _closest_pair(points)
    if gap < MIN_POINT_SEPARATION:
        raise ValueError(f"{where}: points {i} and {j} coincide (closer than "
                         f"{MIN_POINT_SEPARATION:g} m)")  # fmt: skip
    if len(shape.springs):
        lengths = np.linalg.norm(points[shape.springs[:, 1]] - points[shape.springs[:, 0]], axis=1)
        if lengths.min() < MIN_POINT_SEPARATION:
            a, b = shape.springs[np.argmin(lengths)]
            raise ValueError(f"{where}: spring between points {a} and {b} has zero length")


# --- polygons: crossing edges, points inside, overlap (vectorised over edge pairs) ----


def _edge_crossings(a: np.ndarray, b: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
    """Bool (n, m): whether edge i of the closed loop `a` (n, 2), from a[i] to a[i + 1],
    and edge j of the closed loop `b` (m, 2) cross at a single point inside both, with
    every endpoint more than `tolerance` m off the other edge's line."""

    def sides(loop: np.ndarray, points: np.ndarray) -> np.ndarray:
        """m, (edges of loop, points): signed distance of each point left of each edge."""
        edges = np.roll(loop, -1, axis=0) - loop
        offsets = points[None, :, :] - loop[:, None, :]
        across = edges[:, None, 0] * offsets[..., 1] - edges[:, None, 1] * offsets[..., 0]
        return across / np.linalg.norm(edges, axis=1)[:, None]

    def straddle(first: np.ndarray, second: np.ndarray) -> np.ndarray:
        return ((first > tolerance) & (second < -tolerance)) | (
            (first < -tolerance) & (second > tolerance)
        )

    a_next, b_next = np.roll(a, -1, axis=0), np.roll(b, -1, axis=0)
    b_across_a = straddle(sides(a, b), sides(a, b_next))
    a_across_b = straddle(sides(b, a), sides(b, a_next)).T
    return b_across_a & a_across_b


def outline_crossing(loop: np.ndarray) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of non-neighbouring edges of the closed loop (n, 2)
    that cross each other, or None if the loop is simple."""
    n = len(loop)
    crossings = np.triu(_edge_crossings(loop, loop), k=2)
    crossings[0, n - 1] = False  # neighbours through the wrap-around
    found = np.argwhere(crossings)
    return (int(found[0, 0]), int(found[0, 1])) if len(found) else None


def _points_inside(points: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Bool (P,): whether each of `points` (P, 2) is inside the closed loop (k, 2) (even-odd
    rule, as `contacts.point_in_polygon`)."""
    x, y = points[:, None, 0], points[:, None, 1]
    x0, y0 = loop[None, :, 0], loop[None, :, 1]
    x1, y1 = np.roll(loop, -1, axis=0)[None, :, 0], np.roll(loop, -1, axis=0)[None, :, 1]
    spans = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        meet = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (spans & (x < meet)).sum(axis=1) % 2 == 1


def _polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """True if the interiors of two simple counter-clockwise polygons intersect deeper
    than float rounding (touching along edges or at vertices is fine)."""
    scale = max(np.abs(a).max(), np.abs(b).max(), np.ptp(a, axis=0).max(), np.ptp(b, axis=0).max())
    if _edge_crossings(a, b, tolerance=1e-12 * scale).any():
        return True
    # No edges cross: the interiors meet only if some point just inside one polygon,
    # next to its boundary, lies inside the other (this covers nesting, identical
    # polygons and polygons that share part of an edge).
    return bool(
        _points_inside(_points_just_inside(a), b).any()
        or _points_inside(_points_just_inside(b), a).any()
    )


def _points_just_inside(loop: np.ndarray) -> np.ndarray:
    """Points a hair inside a counter-clockwise loop: by each edge's middle and each
    vertex, (2k, 2)."""
    edges = np.roll(loop, -1, axis=0) - loop
    inward = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
    inward /= np.linalg.norm(inward, axis=1, keepdims=True)
    hair = 1e-6 * np.ptp(loop, axis=0).max()
    by_edges = loop + 0.5 * edges + hair * inward
    # At a vertex, step into the corner along the sum of its two edges' inward normals.
    corner = inward + np.roll(inward, 1, axis=0)
    corner /= np.maximum(np.linalg.norm(corner, axis=1, keepdims=True), 1e-300)
    by_vertices = loop + hair * corner
    return np.vstack([by_edges, by_vertices])


def _overlapping_pairs(loops: list[np.ndarray]) -> list[tuple[int, int]]:
    """The pairs (i, j), i < j, of `loops` whose interiors overlap, in order."""
    if not loops:
        return []
    boxes = np.array([[*loop.min(axis=0), *loop.max(axis=0)] for loop in loops])
    low, high = boxes[:, None, :2], boxes[None, :, 2:]
    meet = np.triu(((low < high) & (boxes[None, :, :2] < boxes[:, None, 2:])).all(axis=2), k=1)
    return [(i, j) for i, j in np.argwhere(meet) if _polygons_overlap(loops[i], loops[j])]


# --- bodies and colliders --------------------------------------------------------


def _rectangle(where: str, spec: Mapping, default_size: Any = None) -> BodyShape:
    """The rectangle of a body or static box spec (its center, size and angle)."""
    size = _vector(f"{where}.size", spec.get("size", default_size), MAX_LENGTH)
    if (size <= 0).any():
        raise ValueError(f"{where}.size: both sides must be > 0, got {size.tolist()}")
    angle = _number(f"{where}.angle", spec.get("angle", 0.0))
    return builders.rectangle(_vector(f"{where}.center", spec["center"], MAX_LENGTH), size, angle)


def _build_shape(where: str, spec: Mapping) -> BodyShape:
    builder = spec["builder"]
    if builder == "rectangle":
        return _rectangle(where, spec, [1.0, 1.0])
    if builder in ("ring_blob", "pressure_ring"):
        radius = _number(
            f"{where}.radius", spec.get("radius", 0.5), low=0.0, low_open=True, high=MAX_LENGTH
        )
        hub = 1 if builder == "ring_blob" else 0
        points = _integer(
            f"{where}.points", spec.get("points", 24), low=3, high=MAX_BODY_POINTS - hub
        )
        center = _vector(f"{where}.center", spec["center"], MAX_LENGTH)
        build = builders.ring_blob if builder == "ring_blob" else builders.pressure_ring
        return build(center, radius, points)
    return builders.polygon(_loop(f"{where}.vertices", spec["vertices"]))


def _body(where: str, spec: Mapping, index: int) -> dict:
    if not isinstance(spec, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {type(spec).__name__}")
    builder = spec.get("builder")
    if not isinstance(builder, str) or builder not in _BUILDER_KEYS:
        allowed = sorted(_BUILDER_KEYS)
        raise ValueError(f"{where}.builder: must be one of {allowed}, got {_shown(builder)}")
    _check_keys(where, spec, _COMMON_BODY_KEYS | _BUILDER_KEYS[builder])
    required = {"polygon": "vertices"}.get(builder, "center")
    if required not in spec:
        raise ValueError(f"{where}.{required}: required for builder {builder!r}")
    shape = _build_shape(where, spec)
    _check_outline(f"{where} outline", shape.points[shape.outline])
    _check_points(where, shape)
    mass = _number(f"{where}.mass", spec.get("mass", 1.0), low=MIN_MAGNITUDE)
    pinned = spec.get("pinned", [])
    if not isinstance(pinned, list) or any(
        isinstance(p, bool) or not isinstance(p, int) or not 0 <= p < len(shape.points)
        for p in pinned
    ):
        raise ValueError(
            f"{where}.pinned: must list point indices in [0, {len(shape.points)}), "
            f"got {_shown(pinned)}"
        )
    gas, min_area = 0.0, 0.0
    if builder == "pressure_ring":
        pressure = _number(f"{where}.pressure", spec.get("pressure", 50.0), low=MIN_MAGNITUDE)
        fraction = _number(
            f"{where}.min_area_fraction", spec.get("min_area_fraction", 0.05),
            low=MIN_MAGNITUDE, high=1.0,
        )  # fmt: skip
        rest_area = signed_area(shape.points[shape.outline])
        gas, min_area = pressure * rest_area, fraction * rest_area
    return {
        "name": _name(where, spec, f"body{index}"),
        "builder": builder,
        "shape": shape,
        "point_mass": mass / len(shape.points),
        "stiffness": _number(f"{where}.stiffness", spec.get("stiffness", 500.0), low=0.0),
        "damping": _number(f"{where}.damping", spec.get("damping", 2.0), low=0.0),
        "restitution": _number(
            f"{where}.restitution", spec.get("restitution", DEFAULT_RESTITUTION), low=0.0, high=1.0
        ),
        "friction": _number(f"{where}.friction", spec.get("friction", DEFAULT_FRICTION), low=0.0),
        "velocity": _vector(f"{where}.velocity", spec.get("velocity", [0.0, 0.0])),
        "pinned": pinned,
        "shape_stiffness": _number(
            f"{where}.shape_stiffness", spec.get("shape_stiffness", 0.0), low=0.0
        ),
        "area_floor": _number(
            f"{where}.area_floor", spec.get("area_floor", DEFAULT_AREA_FLOOR), low=0.0, high=0.9
        ),
        "rolling_resistance": _number(
            f"{where}.rolling_resistance",
            spec.get("rolling_resistance", DEFAULT_ROLLING_RESISTANCE),
            low=0.0,
        ),
        "gas": gas,
        "min_area": min_area,
    }


def _box_loop(where: str, spec: Any) -> np.ndarray:
    _check_keys(where, spec, {"center", "size", "angle"})
    if "center" not in spec or "size" not in spec:
        raise ValueError(f"{where}: needs 'center' and 'size'")
    return _rectangle(where, spec).points


def _static(where: str, spec: Mapping, index: int) -> dict:
    _check_keys(where, spec, _STATIC_KEYS)
    if ("box" in spec) == ("polygon" in spec):
        raise ValueError(f"{where}: give exactly one of 'box' or 'polygon'")
    loop = _box_loop(f"{where}.box", spec["box"]) if "box" in spec else None
    if loop is None:
        loop = _loop(f"{where}.polygon", spec["polygon"])
    return {
        "name": _name(where, spec, f"static{index}"),
        "loop": loop,
        "restitution": _number(
            f"{where}.restitution", spec.get("restitution", DEFAULT_RESTITUTION), low=0.0, high=1.0
        ),
        "friction": _number(f"{where}.friction", spec.get("friction", DEFAULT_FRICTION), low=0.0),
    }


def arena_statics(spec: Mapping) -> tuple[tuple[float, float], list[dict]]:
    """The (width, height) in m of a closed box [0, width] x [0, height], and its
    floor, ceiling and walls as static collider specs that touch at the corners but
    do not overlap."""
    _check_keys("arena", spec, _ARENA_KEYS)
    width, height, wall = (
        _number(f"arena.{key}", spec.get(key, default), low=0.0, low_open=True, high=MAX_LENGTH)
        for key, default in (("width", 10.0), ("height", 7.5), ("wall_thickness", 1.0))
    )
    material = {k: spec[k] for k in ("restitution", "friction") if k in spec}
    boxes = {
        "floor": ([width / 2, -wall / 2], [width + 2 * wall, wall]),
        "ceiling": ([width / 2, height + wall / 2], [width + 2 * wall, wall]),
        "left_wall": ([-wall / 2, height / 2], [wall, height]),
        "right_wall": ([width + wall / 2, height / 2], [wall, height]),
    }
    return (width, height), [
        {"name": name, "box": {"center": c, "size": s}, **material}
        for name, (c, s) in boxes.items()
    ]


# --- the scene ---------------------------------------------------------------------


class Scene:
    """A validated scene. Build worlds from it with `build(num_worlds)`.

    `placed_statics` names static colliders that their user places in each world before
    it steps (`World.place_static`, as SquishyDrop does its pad and pegs): where the spec
    puts them is only a reference for their shape, so they are not checked for overlap.
    """

    def __init__(self, spec: Mapping[str, Any], placed_statics: Collection[str] = ()) -> None:
        _check_keys("scene", spec, _SCENE_KEYS)
        self.spec = dict(spec)
        self.placed_statics = frozenset(placed_statics)
        self.requested_substeps = _integer(
            "substeps", spec.get("substeps", 8), low=1, high=MAX_SUBSTEPS
        )
        """The substeps the scene asked for."""
        self.dt = _number("dt", spec.get("dt", 1.0 / 60.0), low=0.0, low_open=True, high=MAX_DT)
        if self.dt / self.requested_substeps < MIN_SUBSTEP:
            shortest = self.requested_substeps * MIN_SUBSTEP
            raise ValueError(
                f"dt: must be >= {shortest:g} s ({self.requested_substeps} substeps of at least "
                f"{MIN_SUBSTEP:g} s), got {self.dt:g}"
            )
        self.auto_substeps = spec.get("auto_substeps", True)
        if not isinstance(self.auto_substeps, bool):
            raise ValueError(
                f"auto_substeps: must be true or false, got {_shown(self.auto_substeps)}"
            )
        self.integrator = spec.get("integrator", "semi_implicit_euler")
        if not isinstance(self.integrator, str) or self.integrator not in INTEGRATORS:
            raise ValueError(
                f"integrator: unknown integrator {_shown(self.integrator)}; "
                f"valid integrators: {sorted(INTEGRATORS)}"
            )
        self.gravity = _vector("gravity", spec.get("gravity", [0.0, -9.81]))
        self.drag = _number("drag", spec.get("drag", 0.0), low=0.0)
        self.restitution_threshold = _number(
            "restitution_threshold", spec.get("restitution_threshold", 0.5), low=0.0
        )
        bodies = spec.get("bodies", [])
        if not isinstance(bodies, list) or not bodies:
            raise ValueError("bodies: must be a non-empty list of bodies")
        if len(bodies) > MAX_COLLIDERS:
            raise ValueError(f"bodies: must list at most {MAX_COLLIDERS} bodies, got {len(bodies)}")
        self.bodies = [_body(f"bodies[{i}]", b, i) for i, b in enumerate(bodies)]
        self.num_points = sum(len(b["shape"].points) for b in self.bodies)
        """Points of all bodies."""
        if self.num_points > MAX_SCENE_POINTS:
            raise ValueError(
                f"bodies: must have at most {MAX_SCENE_POINTS} points in all, got {self.num_points}"
            )
        names = [b["name"] for b in self.bodies]
        if len(set(names)) != len(names):
            raise ValueError(f"bodies: names must be unique, got {_shown(names)}")
        statics = spec.get("statics", [])
        if not isinstance(statics, list):
            raise ValueError("statics: must be a list of static colliders")
        if len(statics) > MAX_COLLIDERS:
            raise ValueError(
                f"statics: must list at most {MAX_COLLIDERS} static colliders, got {len(statics)}"
            )
        static_specs = [(f"statics[{i}]", s) for i, s in enumerate(statics)]
        self.arena_size: tuple[float, float] | None = None
        """(width, height) in m of the scene's arena, if it has one."""
        if "arena" in spec:
            self.arena_size, walls = arena_statics(spec["arena"])
            static_specs += [(f"arena.{s['name']}", s) for s in walls]
        self.statics = [_static(where, s, i) for i, (where, s) in enumerate(static_specs)]
        self._check_overlaps()
        self.effects = self._effects(spec.get("effects"))
        self._check_cost(self.requested_substeps)
        self.substeps = self._stable_substeps()
        """The substeps a step runs: the requested ones, or more if `auto_substeps`
        found them unstable for the scene's stiffest mode (see `health.py`)."""
        self._check_cost(self.substeps)

    def _check_cost(self, substeps: int) -> None:
        """Refuse a step of more than MAX_POINT_SUBSTEPS point-substeps."""
        if substeps * self.num_points > MAX_POINT_SUBSTEPS:
            raise ValueError(
                f"substeps: {substeps} substeps of {self.num_points} points are "
                f"{substeps * self.num_points:,} point-substeps per step; at most "
                f"{MAX_POINT_SUBSTEPS:,} (fewer points, or fewer or longer substeps)"
            )

    def _check_overlaps(self) -> None:
        """Refuse static colliders that overlap each other, and bodies that start inside
        a static collider or another body (touching is fine)."""
        outlines = [b["shape"].points[b["shape"].outline] for b in self.bodies]
        loops = [s["loop"] for s in self.statics] + outlines
        statics = len(self.statics)
        placed = {i for i, s in enumerate(self.statics) if s["name"] in self.placed_statics}
        pairs = [pair for pair in _overlapping_pairs(loops) if not placed & set(pair)]
        # Report overlapping statics first: they are the scene's frame.
        for i, j in sorted(pairs, key=lambda pair: pair[1] >= statics):
            if j < statics:
                a, b = self.statics[i]["name"], self.statics[j]["name"]
                raise ValueError(
                    f"statics: colliders {a!r} and {b!r} overlap; "
                    "static colliders may touch but not overlap"
                )
            body = self.bodies[j - statics]["name"]
            if i < statics:
                raise ValueError(
                    f"bodies[{j - statics}]: {body!r} starts inside static "
                    f"{self.statics[i]['name']!r}; bodies may touch static colliders but not "
                    "overlap them"
                )
            raise ValueError(
                f"bodies[{j - statics}]: {body!r} starts inside body "
                f"{self.bodies[i - statics]['name']!r}; bodies may touch but not overlap"
            )

    def _stable_substeps(self) -> int:
        """`requested_substeps`, raised to the fewest that are stable when
        `auto_substeps` is on; a `ValueError` saying what is needed when it is off."""
        model, layout = self.model()
        needed, report = stable_substeps(
            model, layout, self.effects, self.integrator, self.dt, self.requested_substeps
        )
        if needed == self.requested_substeps:
            return needed
        if needed > MAX_AUTO_SUBSTEPS:
            raise ValueError(
                f"substeps: {report}; no substep count up to {MAX_AUTO_SUBSTEPS} is stable "
                "with this integrator: use integrator 'implicit_euler' or softer springs"
            )
        if self.dt / needed < MIN_SUBSTEP:
            raise ValueError(
                f"substeps: {report}; it needs substeps >= {needed}, a substep shorter than "
                f"{MIN_SUBSTEP:g} s: use integrator 'implicit_euler' or softer springs"
            )
        if not self.auto_substeps:
            h = self.dt / needed
            raise ValueError(
                f"substeps: {report}; it needs substeps >= {needed} (a substep of at most "
                f"{h:.3g} s), a stiff integrator ('implicit_euler'), or auto_substeps: true"
            )
        return needed

    def _effects(self, declared: Any) -> tuple[str, ...]:
        """The effects the scene calls for; inferred from its contents when not declared."""
        present = {
            "gravity": bool(np.any(self.gravity != 0.0)),
            "springs": any(len(b["shape"].springs) for b in self.bodies),
            "pressure": any(b["gas"] > 0 for b in self.bodies),
            "shape_matching": any(b["shape_stiffness"] > 0 for b in self.bodies),
            "drag": self.drag > 0,
            "control": False,
            "area_floor": any(b["area_floor"] > 0 for b in self.bodies),
            "static_contacts": bool(self.statics),
            "body_contacts": len(self.bodies) > 1,
        }
        present["friction"] = (present["static_contacts"] or present["body_contacts"]) and any(
            b["friction"] > 0 for b in self.bodies
        )
        if declared is None:
            return tuple(name for name, used in present.items() if used)
        valid = [*FORCE_STAGES, *CONTACT_STAGES]
        if not isinstance(declared, list) or not all(isinstance(e, str) for e in declared):
            raise ValueError(f"effects: must be a list of effect names from {valid}")
        for name in declared:
            if name not in valid:
                raise ValueError(f"effects: unknown effect {name!r}; valid effects: {valid}")
        needs = {
            "pressure": ("pressure", "no body is a pressure_ring"),
            "shape_matching": ("shape_matching", "no body has a shape_stiffness > 0"),
            "area_floor": ("area_floor", "no body has an area_floor > 0"),
            "drag": ("drag", "drag is 0"),
            "static_contacts": ("static_contacts", "the scene has no static colliders"),
            "body_contacts": ("body_contacts", "the scene has only one body"),
        }
        for name, (key, reason) in needs.items():
            if name in declared and not present[key]:
                raise ValueError(f"effects: {name!r} is declared but {reason}")
        if "friction" in declared and not {"static_contacts", "body_contacts"} & set(declared):
            raise ValueError("effects: 'friction' needs 'static_contacts' or 'body_contacts'")
        return tuple(dict.fromkeys(declared))

    def model(self) -> tuple[Model, Layout]:
        """The fixed arrays and bookkeeping of this scene."""
        positions, velocities, inv_masses, masses = [], [], [], []
        springs, rest, stiffness, damping = [], [], [], []
        rest_offsets = []
        point_ranges, outline_ranges, outline = [], [], []
        area_floors, elements, element_floors = [], [], []
        offset = 0
        for body in self.bodies:
            shape: BodyShape = body["shape"]
            n = len(shape.points)
            positions.append(shape.points)
            rest_offsets.append(shape.points - shape.points.mean(axis=0))
            body_velocities = np.tile(body["velocity"], (n, 1))
            inverse = np.full(n, 1.0 / body["point_mass"])
            inverse[body["pinned"]] = 0.0
            body_velocities[body["pinned"]] = 0.0
            velocities.append(body_velocities)
            inv_masses.append(inverse)
            masses.append(np.full(n, body["point_mass"]))
            springs.append(shape.springs + offset)
            a, b = shape.points[shape.springs[:, 0]], shape.points[shape.springs[:, 1]]
            rest.append(np.linalg.norm(b - a, axis=1))
            stiffness.append(np.full(len(shape.springs), body["stiffness"]))
            damping.append(np.full(len(shape.springs), body["damping"]))
            point_ranges.append((offset, offset + n))
            outline_ranges.append((len(outline), len(outline) + len(shape.outline)))
            outline.extend(shape.outline + offset)
            area_floors.append(body["area_floor"] * signed_area(shape.points[shape.outline]))
            if body["area_floor"] > 0:
                triangles = element_triangles(shape)
                elements.append(triangles + offset)
                element_floors.extend(
                    ELEMENT_AREA_FLOOR * signed_area(shape.points[t]) for t in triangles
                )
            offset += n
        loops = [s["loop"] for s in self.statics]
        bounds = np.cumsum([0] + [len(loop) for loop in loops])
        model = Model(
            point_inverse_masses=np.concatenate(inv_masses),
            point_masses=np.concatenate(masses),
            spring_points=np.concatenate(springs).astype(np.int64).reshape(-1, 2),
            spring_rest_lengths=np.concatenate(rest),
            spring_stiffness=np.concatenate(stiffness),
            spring_damping=np.concatenate(damping),
            body_point_ranges=np.array(point_ranges, dtype=np.int64),
            body_outline_ranges=np.array(outline_ranges, dtype=np.int64),
            outline_points=np.array(outline, dtype=np.int64),
            body_restitution=np.array([b["restitution"] for b in self.bodies]),
            body_friction=np.array([b["friction"] for b in self.bodies]),
            body_gas_constants=np.array([b["gas"] for b in self.bodies]),
            body_min_areas=np.array([b["min_area"] for b in self.bodies]),
            static_vertices=np.concatenate(loops) if loops else np.zeros((0, 2)),
            static_ranges=np.stack([bounds[:-1], bounds[1:]], axis=1).astype(np.int64),
            static_boxes=np.array(
                [[*loop.min(axis=0), *loop.max(axis=0)] for loop in loops]
            ).reshape(-1, 4),
            static_restitution=np.array([s["restitution"] for s in self.statics]),
            static_friction=np.array([s["friction"] for s in self.statics]),
            gravity=self.gravity.copy(),
            drag=self.drag,
            restitution_threshold=self.restitution_threshold,
            body_shape_stiffness=np.array([b["shape_stiffness"] for b in self.bodies]),
            body_area_floors=np.array(area_floors),
            point_rest_offsets=np.concatenate(rest_offsets),
            body_rolling_resistance=np.array([b["rolling_resistance"] for b in self.bodies]),
            element_points=np.concatenate([np.zeros((0, 3), dtype=np.int64), *elements]),
            element_area_floors=np.array(element_floors, dtype=np.float64),
        )
        layout = Layout(
            body_names=tuple(b["name"] for b in self.bodies),
            body_builders=tuple(b["builder"] for b in self.bodies),
            static_names=tuple(s["name"] for s in self.statics),
            initial_positions=np.concatenate(positions),
            initial_velocities=np.concatenate(velocities),
        )
        return model, layout

    def build(self, num_worlds: int = 1) -> World:
        """A `World` of `num_worlds` copies of this scene."""
        model, layout = self.model()
        return World(
            model, layout, self.effects, self.integrator, self.dt, self.substeps, num_worlds
        )


def bundled_scene_path(name: str) -> Path:
    """Path of a scene shipped with the package (`configs/scenes/NAME.yaml`)."""
    folder = resources.files("squishy_env.scenes")
    available = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))
    if name not in available:
        raise ValueError(f"no bundled scene {name!r}; bundled scenes: {available}")
    return Path(str(folder / f"{name}.yaml"))


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a repeated key in a mapping (PyYAML keeps the last),
    nesting deeper than MAX_YAML_DEPTH (PyYAML recurses until a RecursionError) and an
    integer too long for Python to convert; each with its line and where it is."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.key_path: list[str] = []
        """Where the node being composed is: ["bodies", "[0]", ".mass"]."""

    def refusal(self, line: int, problem: str) -> ValueError:
        where = "".join(self.key_path).lstrip(".")
        return ValueError(
            f"line {line}: {where}: {problem}" if where else f"line {line}: {problem}"
        )

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        if isinstance(index, yaml.ScalarNode):  # a mapping's value, under its key
            self.key_path.append(f".{index.value}")
        else:  # a list item, a mapping's key, or the document
            self.key_path.append(f"[{index}]" if isinstance(index, int) else "")
        try:
            if len(self.key_path) > MAX_YAML_DEPTH:
                line = self.peek_event().start_mark.line + 1
                raise self.refusal(line, f"nested more than {MAX_YAML_DEPTH} levels deep")
            return super().compose_node(parent, index)
        finally:
            self.key_path.pop()

    def compose_mapping_node(self, anchor: str | None) -> yaml.MappingNode:
        node = super().compose_mapping_node(anchor)
        first_lines: dict[tuple[str, str], int] = {}
        for key, _ in node.value:
            if not isinstance(key, yaml.ScalarNode):
                continue
            line, identity = key.start_mark.line + 1, (key.tag, key.value)
            if identity in first_lines:
                first = first_lines[identity]
                raise self.refusal(
                    line, f"key {_shown(key.value)} repeated (first on line {first})"
                )
            first_lines[identity] = line
        return node

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        try:
            return super().construct_yaml_int(node)
        except ValueError:  # longer than sys.get_int_max_str_digits()
            raise ValueError(
                f"line {node.start_mark.line + 1}: an integer of {len(node.value)} digits"
            ) from None


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _StrictLoader.construct_yaml_int)


def read_yaml(path: str | Path) -> Any:
    """The document in the YAML file at `path`, read by a safe loader that also refuses
    repeated keys and nesting deeper than MAX_YAML_DEPTH. Every problem (no such file,
    not UTF-8 text, not valid YAML, a refused document) is a one-line `ValueError`
    starting with the path."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: cannot be read as UTF-8 text ({error})") from None
    loader = _StrictLoader(text)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML ({error})".replace("\n", " ")) from None
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    finally:
        loader.dispose()


def load_scene(source: str | Path | Mapping[str, Any]) -> Scene:
    """A `Scene` from a dict, a YAML path (read by `read_yaml`), or the name of a
    bundled scene."""
    if isinstance(source, Mapping):
        return Scene(source)
    path = Path(source)
    if not path.suffix and not path.exists():
        path = bundled_scene_path(str(source))
    spec = read_yaml(path)
    if not isinstance(spec, Mapping):
        raise ValueError(f"{path}: a scene file must hold a mapping of keys")
    return Scene(spec)


RECOVERY_EFFECTS = {"shape_stiffness": "shape_matching", "area_floor": "area_floor"}
"""The body keys of the recovery effects, and the effect each one calls for."""


def plain_bodies(spec: Mapping[str, Any]) -> dict[str, Any]:
    """The scene `spec` with every body made plain: no shape matching and no area floor,
    not even the default one (`DEFAULT_AREA_FLOOR`), and those effects taken from a
    declared `effects` list, so that only its springs (and gas) hold its shape. For
    comparing what the recovery effects buy a scene (docs/stability.md)."""
    plain = dict(spec)
    plain["bodies"] = [
        {**{k: v for k, v in body.items() if k not in RECOVERY_EFFECTS}, "area_floor": 0.0}
        for body in spec["bodies"]
    ]
    if "effects" in spec:
        recovery = set(RECOVERY_EFFECTS.values())
        plain["effects"] = [name for name in spec["effects"] if name not in recovery]
    return plain
