"""The fixed description of a scene, shared by every world of a batch.

`Model` holds the hot arrays the compiled step streams through; `Layout` holds the
cold bookkeeping (names, which points belong to which body) that only Python reads.
Units are SI throughout: metres, kilograms, seconds, newtons.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


class Model(NamedTuple):
    """Arrays that do not change while a world steps. P points, S springs, B bodies,
    E outline entries, T elements, C static colliders, V static vertices."""

    point_inverse_masses: np.ndarray
    """1/kg, shape (P,), float64. 0 marks a pinned point."""
    point_masses: np.ndarray
    """kg, shape (P,), float64. Pinned points keep their mass here (for energy)."""
    spring_points: np.ndarray
    """Point indices (a, b) of each spring, shape (S, 2), int64."""
    spring_rest_lengths: np.ndarray
    """m, shape (S,), float64."""
    spring_stiffness: np.ndarray
    """N/m, shape (S,), float64."""
    spring_damping: np.ndarray
    """N s/m, shape (S,), float64 (along the spring)."""
    body_point_ranges: np.ndarray
    """[start, stop) of each body's points, shape (B, 2), int64."""
    body_outline_ranges: np.ndarray
    """[start, stop) of each body's loop in `outline_points`, shape (B, 2), int64."""
    outline_points: np.ndarray
    """Point indices of every body's boundary loop, counter-clockwise, shape (E,), int64."""
    body_restitution: np.ndarray
    """Coefficient of restitution, non-dimensional, shape (B,), float64."""
    body_friction: np.ndarray
    """Coulomb friction coefficient, non-dimensional, shape (B,), float64."""
    body_gas_constants: np.ndarray
    """nRT of the enclosed gas, N m (pressure x area in 2D), shape (B,); 0 = no gas."""
    body_min_areas: np.ndarray
    """m^2, shape (B,): the area floor of the pressure law, so a crushed body's
    pressure force stays finite."""
    static_vertices: np.ndarray
    """m, shape (V, 2), float64: every static collider's vertices, counter-clockwise."""
    static_ranges: np.ndarray
    """[start, stop) of each collider in `static_vertices`, shape (C, 2), int64."""
    static_boxes: np.ndarray
    """Bounding box (xmin, ymin, xmax, ymax) of each collider, m, shape (C, 4)."""
    static_restitution: np.ndarray
    """Non-dimensional, shape (C,), float64."""
    static_friction: np.ndarray
    """Non-dimensional, shape (C,), float64."""
    gravity: np.ndarray
    """m/s^2, shape (2,), float64."""
    drag: float
    """Linear air drag per point, N s/m: force -drag * velocity."""
    restitution_threshold: float
    """m/s: contacts approaching slower than this do not bounce (resting contact)."""
    # The fields below have defaults so that hand-built models (tests, tools) that do
    # not use shape matching need not name them.
    body_shape_stiffness: np.ndarray = np.zeros(0)
    """N/m, shape (B,): stiffness of each body's shape-matching pull toward its
    best-fit rest shape (0 = none); see `forces.add_shape_matching`."""
    body_area_floors: np.ndarray = np.zeros(0)
    """m^2, shape (B,): the smallest signed outline area the "area_floor" stage lets a
    body reach (0 = no floor); see `contacts.enforce_area_floors`."""
    point_rest_offsets: np.ndarray = np.zeros((0, 2))
    """m, shape (P, 2): each point's rest position relative to its body's rest centre
    of mass (the shape that shape matching restores). Unused where the stiffness is 0."""
    body_rolling_resistance: np.ndarray = np.zeros(0)
    """Non-dimensional, shape (B,): a body resting on static colliders resists turning
    with a torque of up to this times the sum over those contacts of normal force x
    lever arm from its centre of mass (see `contacts.hold_contacts`); 0 = none."""
    element_points: np.ndarray = np.zeros((0, 3), dtype=np.int64)
    """Point indices of each element, three points of one body joined pairwise by
    springs, counter-clockwise at rest, shape (T, 3), int64 (`builders.element_triangles`)."""
    element_area_floors: np.ndarray = np.zeros(0)
    """m^2, shape (T,): the smallest signed area the "area_floor" stage lets an element
    reach (`scene.ELEMENT_AREA_FLOOR` of its rest area); see `contacts.enforce_area_floors`."""

    @property
    def num_points(self) -> int:
        return self.point_inverse_masses.shape[0]

    @property
    def num_bodies(self) -> int:
        return self.body_point_ranges.shape[0]


def point_mass_model(
    masses: Sequence[float],
    springs: Sequence[tuple[int, int]] = (),
    rest_lengths: Sequence[float] = (),
    stiffness: float = 0.0,
    damping: float = 0.0,
    pinned: Sequence[int] = (),
    restitution_threshold: float = 0.0,
) -> Model:
    """Free point masses (kg) and springs (N/m, N s/m, rest lengths m) with no bodies,
    colliders or gravity: the small models of the stable-step check, the benchmarks and
    the tests (the scene format insists on outlines of >= 3 points; the compiled code
    does not). Pinned points get zero inverse mass."""
    masses = np.asarray(masses, dtype=np.float64)
    inverse = 1.0 / masses
    inverse[list(pinned)] = 0.0
    springs = np.asarray(springs, dtype=np.int64).reshape(-1, 2)
    count = springs.shape[0]
    none = np.zeros((0, 2), dtype=np.int64)
    return Model(
        point_inverse_masses=inverse,
        point_masses=masses.copy(),
        spring_points=np.ascontiguousarray(springs),
        spring_rest_lengths=np.asarray(rest_lengths, dtype=np.float64).reshape(count),
        spring_stiffness=np.full(count, float(stiffness)),
        spring_damping=np.full(count, float(damping)),
        body_point_ranges=none,
        body_outline_ranges=none.copy(),
        outline_points=np.zeros(0, dtype=np.int64),
        body_restitution=np.zeros(0),
        body_friction=np.zeros(0),
        body_gas_constants=np.zeros(0),
        body_min_areas=np.zeros(0),
        static_vertices=np.zeros((0, 2)),
        static_ranges=none.copy(),
        static_boxes=np.zeros((0, 4)),
        static_restitution=np.zeros(0),
        static_friction=np.zeros(0),
        gravity=np.zeros(2),
        drag=0.0,
        restitution_threshold=float(restitution_threshold),
        point_rest_offsets=np.zeros((masses.shape[0], 2)),
        body_rolling_resistance=np.zeros(0),
    )


_INDEX_FIELDS = {"spring_points", "body_point_ranges", "body_outline_ranges", "outline_points",
                 "static_ranges", "element_points"}  # fmt: skip
"""The int64 fields of `Model`; every other array field is float64."""
_SHAPES = {
    "point_inverse_masses": ("P",),
    "point_masses": ("P",),
    "spring_points": ("S", 2),
    "spring_rest_lengths": ("S",),
    "spring_stiffness": ("S",),
    "spring_damping": ("S",),
    "body_point_ranges": ("B", 2),
    "body_outline_ranges": ("B", 2),
    "outline_points": ("E",),
    "body_restitution": ("B",),
    "body_friction": ("B",),
    "body_gas_constants": ("B",),
    "body_min_areas": ("B",),
    "static_vertices": ("V", 2),
    "static_ranges": ("C", 2),
    "static_boxes": ("C", 4),
    "static_restitution": ("C",),
    "static_friction": ("C",),
    "gravity": (2,),
    "body_shape_stiffness": ("B",),
    "body_area_floors": ("B",),
    "point_rest_offsets": ("P", 2),
    "body_rolling_resistance": ("B",),
    "element_points": ("T", 3),
    "element_area_floors": ("T",),
}
"""The shape of each array field of `Model`, in the sizes its docstring names."""
_MAY_BE_EMPTY = {"body_shape_stiffness", "body_area_floors", "point_rest_offsets",
                 "body_rolling_resistance"}  # fmt: skip
"""The fields with defaults: empty in a model without shape matching, area floors or
rolling resistance."""
_SIZED_BY = {"P": "point_inverse_masses", "S": "spring_points", "B": "body_point_ranges",
             "E": "outline_points", "C": "static_ranges", "V": "static_vertices",
             "T": "element_points"}  # fmt: skip


def check_model(model: Model, layout: Layout) -> None:
    """`ValueError` naming the first field of `model` or `layout` whose type, dtype,
    shape or index range would let the compiled step read or write outside its arrays
    (a hand-built model; a scene's are right by construction). Physical values (masses,
    stiffness) are not checked here: the scene validates those."""
    for name in ("drag", "restitution_threshold"):
        value = getattr(model, name)
        if not isinstance(value, numbers.Real) or isinstance(value, bool):
            raise ValueError(f"model.{name} must be a number, got {value!r}")
    for name in _SHAPES:
        array = getattr(model, name)
        dtype = np.dtype(np.int64 if name in _INDEX_FIELDS else np.float64)
        if not isinstance(array, np.ndarray) or array.dtype != dtype or array.ndim == 0:
            got = f"{array.dtype} {array.shape}" if isinstance(array, np.ndarray) else array
            raise ValueError(f"model.{name} must be a {dtype} array, got {got!r}")
    sizes = {size: getattr(model, name).shape[0] for size, name in _SIZED_BY.items()}
    for name, symbols in _SHAPES.items():
        shape = tuple(sizes.get(size, size) for size in symbols)
        allowed = [shape, (0, *shape[1:])] if name in _MAY_BE_EMPTY else [shape]
        if getattr(model, name).shape not in allowed:
            raise ValueError(
                f"model.{name} must have shape {' or '.join(map(str, allowed))} (sizes "
                f"{sizes}), got {getattr(model, name).shape}"
            )
    points = sizes["P"]
    for name in ("spring_points", "outline_points", "element_points"):
        indices = getattr(model, name)
        if indices.size and not (indices.min() >= 0 and indices.max() < points):
            raise ValueError(
                f"model.{name}: point indices must be in [0, {points}), got "
                f"{indices.min()} to {indices.max()}"
            )
    # The contact stages walk outlines and colliders as closed loops of >= 3 vertices.
    ranges = (("body_point_ranges", points, 0), ("body_outline_ranges", sizes["E"], 3),
              ("static_ranges", sizes["V"], 3))  # fmt: skip
    for name, end, fewest in ranges:
        for row, (start, stop) in enumerate(getattr(model, name)):
            if not 0 <= start <= start + fewest <= stop <= end:
                raise ValueError(
                    f"model.{name}[{row}] must be [start, stop) with start >= 0, stop <= "
                    f"{end} and at least {fewest} entries, got [{start}, {stop})"
                )
    if not len(model.point_rest_offsets) and np.any(model.body_shape_stiffness != 0.0):
        raise ValueError("model.point_rest_offsets: shape matching needs them, shape (P, 2)")
    for name, want in (("initial_positions", (points, 2)), ("initial_velocities", (points, 2)),
                       ("body_names", (sizes["B"],)), ("static_names", (sizes["C"],))):  # fmt: skip
        if np.shape(getattr(layout, name)) != want:
            raise ValueError(
                f"layout.{name} must have shape {want}, got {np.shape(getattr(layout, name))}"
            )


@dataclass(frozen=True)
class Layout:
    """Cold bookkeeping about a model's bodies and colliders (read by Python only)."""

    body_names: tuple[str, ...]
    body_builders: tuple[str, ...]
    static_names: tuple[str, ...]
    initial_positions: np.ndarray
    """m, shape (P, 2): the positions a fresh world starts from."""
    initial_velocities: np.ndarray
    """m/s, shape (P, 2)."""

    def body_index(self, name: str) -> int:
        """Index of the body called `name`; `ValueError` naming the known ones."""
        try:
            return self.body_names.index(name)
        except ValueError:
            raise ValueError(
                f"no body named {name!r}; bodies are {list(self.body_names)}"
            ) from None
