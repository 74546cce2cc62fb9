"""Scenes: a YAML file (or the same dict) validated into a `Model` and a `World`.

A scene names its bodies, static colliders, timestep, integrator and the effects it
calls for; every key is checked, and a bad one raises a `ValueError` whose message
starts with the key's path (``bodies[0].mass: must be > 0, got -1.0``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from squishy_env.physics import builders
from squishy_env.physics.builders import BodyShape, signed_area
from squishy_env.physics.contacts import CONTACT_STAGES, point_in_polygon
from squishy_env.physics.forces import FORCE_STAGES
from squishy_env.physics.health import MAX_AUTO_SUBSTEPS, stable_substeps
from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.model import Layout, Model
from squishy_env.physics.world import World

DEFAULT_RESTITUTION = 0.2
DEFAULT_FRICTION = 0.5
MIN_POINT_SEPARATION = 1e-6
"""m: two points of one body closer than this are coincident, a config error."""

_COMMON_BODY_KEYS = {
    "name", "builder", "mass", "stiffness", "damping", "restitution", "friction",
    "velocity", "pinned", "shape_stiffness", "area_floor",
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


def _check_keys(where: str, given: Mapping, allowed: set[str]) -> None:
    if not isinstance(given, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {type(given).__name__}")
    unknown = sorted(set(given) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; allowed keys: {sorted(allowed)}")


def _number(where: str, value: Any, *, low: float | None = None, low_open: bool = False,
            high: float | None = None) -> float:  # fmt: skip
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{where}: must be finite, got {value}")
    if low is not None and (value <= low if low_open else value < low):
        raise ValueError(f"{where}: must be {'>' if low_open else '>='} {low:g}, got {value:g}")
    if high is not None and value > high:
        raise ValueError(f"{where}: must be <= {high:g}, got {value:g}")
    return value


def _integer(where: str, value: Any, *, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{where}: must be an integer, got {value!r}")
    if value < low:
        raise ValueError(f"{where}: must be >= {low}, got {value}")
    return value


def _vector(where: str, value: Any) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f"{where}: must be a pair [x, y], got {value!r}")
    return np.array([_number(f"{where}[{i}]", c) for i, c in enumerate(value)])


def _loop(where: str, value: Any) -> np.ndarray:
    """A simple polygon given as [[x, y], ...]; returned counter-clockwise."""
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise ValueError(f"{where}: must list at least 3 vertices [[x, y], ...], got {value!r}")
    loop = np.array([_vector(f"{where}[{i}]", p) for i, p in enumerate(value)])
    _check_outline(where, loop)
    return loop if signed_area(loop) > 0 else loop[::-1].copy()


def _check_outline(where: str, loop: np.ndarray) -> None:
    """Refuse coincident vertices, zero area and self-crossing loops."""
    n = len(loop)
    gaps = np.linalg.norm(loop[:, None, :] - loop[None, :, :], axis=2)
    gaps[np.diag_indices(n)] = np.inf
    if gaps.min() < MIN_POINT_SEPARATION:
        i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
        raise ValueError(f"{where}: vertices {i} and {j} coincide")
    scale = np.ptp(loop, axis=0).max()
    if abs(signed_area(loop)) < 1e-9 * scale * scale:
        raise ValueError(f"{where}: outline has zero area (collinear vertices)")
    for a in range(n):
        for b in range(a + 2, n):
            if a == 0 and b == n - 1:
                continue  # neighbours through the wrap-around
            if _segments_cross(loop[a], loop[(a + 1) % n], loop[b], loop[(b + 1) % n]):
                raise ValueError(f"{where}: outline crosses itself (edges {a} and {b})")


def _check_points(where: str, shape: BodyShape) -> None:
    """Refuse coincident points anywhere in a body (not only on its outline) and
    springs of zero rest length: neither has a direction to push along."""
    points = shape.points
    gaps = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    gaps[np.diag_indices(len(points))] = np.inf
    if gaps.min() < MIN_POINT_SEPARATION:
        i, j = sorted(np.unravel_index(np.argmin(gaps), gaps.shape))
        raise ValueError(f"{where}: points {i} and {j} coincide (closer than "
                         f"{MIN_POINT_SEPARATION:g} m)")  # fmt: skip
    if len(shape.springs):
        lengths = np.linalg.norm(points[shape.springs[:, 1]] - points[shape.springs[:, 0]], axis=1)
        if lengths.min() < MIN_POINT_SEPARATION:
            a, b = shape.springs[np.argmin(lengths)]
            raise ValueError(f"{where}: spring between points {a} and {b} has zero length")


def _segments_cross(p1, p2, q1, q2) -> bool:
    """True if the two segments cross at a single interior point."""

    def orient(a, b, c) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return d1 * d2 < 0 and d3 * d4 < 0


def _polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """True if the interiors of two simple counter-clockwise polygons intersect
    (touching along edges or at vertices is fine)."""
    for i in range(len(a)):
        for j in range(len(b)):
            if _segments_cross(a[i], a[(i + 1) % len(a)], b[j], b[(j + 1) % len(b)]):
                return True
    # No edges cross: the interiors meet only if some point just inside one polygon,
    # next to its boundary, lies inside the other (this covers nesting, identical
    # polygons and polygons that share part of an edge).
    return any(point_in_polygon(*p, b, len(b)) for p in _points_just_inside(a)) or any(
        point_in_polygon(*p, a, len(a)) for p in _points_just_inside(b)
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


# --- bodies and colliders --------------------------------------------------------


def _build_shape(where: str, spec: Mapping) -> BodyShape:
    builder = spec["builder"]
    if builder == "rectangle":
        size = _vector(f"{where}.size", spec.get("size", [1.0, 1.0]))
        if (size <= 0).any():
            raise ValueError(f"{where}.size: both sides must be > 0, got {size.tolist()}")
        angle = _number(f"{where}.angle", spec.get("angle", 0.0))
        return builders.rectangle(_vector(f"{where}.center", spec["center"]), size, angle)
    if builder in ("ring_blob", "pressure_ring"):
        radius = _number(f"{where}.radius", spec.get("radius", 0.5), low=0.0, low_open=True)
        points = _integer(f"{where}.points", spec.get("points", 24), low=3)
        center = _vector(f"{where}.center", spec["center"])
        build = builders.ring_blob if builder == "ring_blob" else builders.pressure_ring
        return build(center, radius, points)
    return builders.polygon(_loop(f"{where}.vertices", spec["vertices"]))


def _body(where: str, spec: Mapping, index: int) -> dict:
    if not isinstance(spec, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {type(spec).__name__}")
    builder = spec.get("builder")
    if not isinstance(builder, str) or builder not in _BUILDER_KEYS:
        allowed = sorted(_BUILDER_KEYS)
        raise ValueError(f"{where}.builder: must be one of {allowed}, got {builder!r}")
    _check_keys(where, spec, _COMMON_BODY_KEYS | _BUILDER_KEYS[builder])
    required = {"polygon": "vertices"}.get(builder, "center")
    if required not in spec:
        raise ValueError(f"{where}.{required}: required for builder {builder!r}")
    shape = _build_shape(where, spec)
    _check_outline(f"{where} outline", shape.points[shape.outline])
    _check_points(where, shape)
    mass = _number(f"{where}.mass", spec.get("mass", 1.0), low=0.0, low_open=True)
    pinned = spec.get("pinned", [])
    if not isinstance(pinned, list) or any(
        isinstance(p, bool) or not isinstance(p, int) or not 0 <= p < len(shape.points)
        for p in pinned
    ):
        raise ValueError(
            f"{where}.pinned: must list point indices in [0, {len(shape.points)}), got {pinned!r}"
        )
    gas, min_area = 0.0, 0.0
    if builder == "pressure_ring":
        pressure = _number(f"{where}.pressure", spec.get("pressure", 50.0), low=0.0, low_open=True)
        fraction = _number(
            f"{where}.min_area_fraction", spec.get("min_area_fraction", 0.05),
            low=0.0, low_open=True, high=1.0,
        )  # fmt: skip
        rest_area = signed_area(shape.points[shape.outline])
        gas, min_area = pressure * rest_area, fraction * rest_area
    return {
        "name": str(spec.get("name", f"body{index}")),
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
        "area_floor": _number(f"{where}.area_floor", spec.get("area_floor", 0.0), low=0.0, high=0.9)
        * signed_area(shape.points[shape.outline]),
        "gas": gas,
        "min_area": min_area,
    }


def _box_loop(where: str, spec: Any) -> np.ndarray:
    _check_keys(where, spec, {"center", "size", "angle"})
    if "center" not in spec or "size" not in spec:
        raise ValueError(f"{where}: needs 'center' and 'size'")
    size = _vector(f"{where}.size", spec["size"])
    if (size <= 0).any():
        raise ValueError(f"{where}.size: both sides must be > 0, got {size.tolist()}")
    angle = _number(f"{where}.angle", spec.get("angle", 0.0))
    return builders.rectangle(_vector(f"{where}.center", spec["center"]), size, angle).points


def _static(where: str, spec: Mapping, index: int) -> dict:
    _check_keys(where, spec, _STATIC_KEYS)
    if ("box" in spec) == ("polygon" in spec):
        raise ValueError(f"{where}: give exactly one of 'box' or 'polygon'")
    loop = _box_loop(f"{where}.box", spec["box"]) if "box" in spec else None
    if loop is None:
        loop = _loop(f"{where}.polygon", spec["polygon"])
    return {
        "name": str(spec.get("name", f"static{index}")),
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
    width = _number("arena.width", spec.get("width", 10.0), low=0.0, low_open=True)
    height = _number("arena.height", spec.get("height", 7.5), low=0.0, low_open=True)
    wall = _number("arena.wall_thickness", spec.get("wall_thickness", 1.0), low=0.0, low_open=True)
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
    """A validated scene. Build worlds from it with `build(num_worlds)`."""

    def __init__(self, spec: Mapping[str, Any]) -> None:
        _check_keys("scene", spec, _SCENE_KEYS)
        self.spec = dict(spec)
        self.dt = _number("dt", spec.get("dt", 1.0 / 60.0), low=0.0, low_open=True)
        self.requested_substeps = _integer("substeps", spec.get("substeps", 8), low=1)
        """The substeps the scene asked for."""
        self.auto_substeps = spec.get("auto_substeps", True)
        if not isinstance(self.auto_substeps, bool):
            raise ValueError(f"auto_substeps: must be true or false, got {self.auto_substeps!r}")
        self.integrator = spec.get("integrator", "semi_implicit_euler")
        if not isinstance(self.integrator, str) or self.integrator not in INTEGRATORS:
            raise ValueError(
                f"integrator: unknown integrator {self.integrator!r}; "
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
        self.bodies = [_body(f"bodies[{i}]", b, i) for i, b in enumerate(bodies)]
        statics = spec.get("statics", [])
        if not isinstance(statics, list):
            raise ValueError("statics: must be a list of static colliders")
        static_specs = [(f"statics[{i}]", s) for i, s in enumerate(statics)]
        self.arena_size: tuple[float, float] | None = None
        """(width, height) in m of the scene's arena, if it has one."""
        if "arena" in spec:
            self.arena_size, walls = arena_statics(spec["arena"])
            static_specs += [(f"arena.{s['name']}", s) for s in walls]
        self.statics = [_static(where, s, i) for i, (where, s) in enumerate(static_specs)]
        for i, a in enumerate(self.statics):
            for b in self.statics[i + 1 :]:
                if _polygons_overlap(a["loop"], b["loop"]):
                    raise ValueError(
                        f"statics: colliders {a['name']!r} and {b['name']!r} overlap; "
                        "static colliders may touch but not overlap"
                    )
        names = [b["name"] for b in self.bodies]
        if len(set(names)) != len(names):
            raise ValueError(f"bodies: names must be unique, got {names}")
        self.effects = self._effects(spec.get("effects"))
        self.substeps = self._stable_substeps()
        """The substeps a step runs: the requested ones, or more if `auto_substeps`
        found them unstable for the scene's stiffest mode (see `health.py`)."""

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
            body_area_floors=np.array([b["area_floor"] for b in self.bodies]),
            point_rest_offsets=np.concatenate(rest_offsets),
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


def load_scene(source: str | Path | Mapping[str, Any]) -> Scene:
    """A `Scene` from a dict, a YAML path, or the name of a bundled scene."""
    if isinstance(source, Mapping):
        return Scene(source)
    path = Path(source)
    if not path.suffix and not path.exists():
        path = bundled_scene_path(str(source))
    if not path.is_file():
        raise ValueError(f"scene file {str(path)!r} does not exist")
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML ({error})".replace("\n", " ")) from None
    if not isinstance(spec, Mapping):
        raise ValueError(f"{path}: a scene file must hold a mapping of keys")
    return Scene(spec)


RECOVERY_EFFECTS = {"shape_stiffness": "shape_matching", "area_floor": "area_floor"}
"""The body keys of the recovery effects, and the effect each one calls for."""


def plain_bodies(spec: Mapping[str, Any]) -> dict[str, Any]:
    """The scene `spec` with every body made plain: its `RECOVERY_EFFECTS` keys removed
    (and those effects from a declared `effects` list), so that only its springs (and
    gas) hold its shape. For comparing what the recovery effects buy a scene
    (docs/stability.md)."""
    plain = dict(spec)
    plain["bodies"] = [
        {k: v for k, v in body.items() if k not in RECOVERY_EFFECTS} for body in spec["bodies"]
    ]
    if "effects" in spec:
        recovery = set(RECOVERY_EFFECTS.values())
        plain["effects"] = [name for name in spec["effects"] if name not in recovery]
    return plain
