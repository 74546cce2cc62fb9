"""Shared helpers of the physics tests: scene dict factories, hand-built models and
the mechanical quantities (momentum, energy) the tests compare against analytic answers.

Scenes are plain dicts, validated by `Scene(spec)` exactly as a YAML file would be.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from squishy_env.physics.model import Layout, Model, point_mass_model
from squishy_env.physics.scene import Scene
from squishy_env.physics.state import State
from squishy_env.physics.world import World

# --- scene dicts -------------------------------------------------------------------


def rectangle(name: str, center, size=(0.4, 0.4), **keys) -> dict:
    """A `rectangle` body spec; extra keys (mass, velocity, friction, ...) pass through."""
    return {
        "name": name,
        "builder": "rectangle",
        "center": list(center),
        "size": list(size),
        **keys,
    }


def polygon(name: str, vertices, **keys) -> dict:
    return {"name": name, "builder": "polygon", "vertices": [list(v) for v in vertices], **keys}


def blob(name: str, center, radius=0.5, points=24, **keys) -> dict:
    return {
        "name": name,
        "builder": "ring_blob",
        "center": list(center),
        "radius": radius,
        "points": points,
        **keys,
    }


def balloon(name: str, center, radius=0.5, points=16, **keys) -> dict:
    return {
        "name": name,
        "builder": "pressure_ring",
        "center": list(center),
        "radius": radius,
        "points": points,
        **keys,
    }


def floor(top: float = 0.0, width: float = 40.0, **keys) -> dict:
    """A static slab whose top face is the line y = `top`, centred on x = 0."""
    return {"name": "floor", "box": {"center": [0.0, top - 0.5], "size": [width, 1.0]}, **keys}


def scene(bodies: Sequence[dict], **keys) -> dict:
    """A scene dict with no gravity and no statics unless `keys` say otherwise."""
    return {"dt": 1.0 / 60.0, "substeps": 8, "gravity": [0.0, 0.0], "bodies": list(bodies), **keys}


def build(spec: dict, num_worlds: int = 1) -> World:
    return Scene(spec).build(num_worlds)


def run(world: World, state: State, steps: int, control: np.ndarray | None = None) -> None:
    for _ in range(steps):
        world.step(state, control)


def points_of(world: World, name: str) -> slice:
    """The slice of the point arrays that belongs to body `name`."""
    start, stop = world.model.body_point_ranges[world.layout.body_index(name)]
    return slice(int(start), int(stop))


def outline_of(world: World, name: str) -> np.ndarray:
    """The point indices of body `name`'s outline loop."""
    start, stop = world.model.body_outline_ranges[world.layout.body_index(name)]
    return world.model.outline_points[start:stop]


def shoelace(loop: np.ndarray) -> float:
    """Signed area of a closed loop (n, 2), m^2, positive if counter-clockwise."""
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


# --- mechanical quantities -----------------------------------------------------------


def momentum(model: Model, velocities: np.ndarray) -> np.ndarray:
    """Total linear momentum, kg m/s, shape (worlds, 2) for velocities (worlds, P, 2)."""
    return np.einsum("p,wpi->wi", model.point_masses, velocities)


def momentum_scale(model: Model, velocities: np.ndarray) -> np.ndarray:
    """Sum of |m v| over points, (worlds,): the yardstick of a relative momentum error."""
    return np.einsum("p,wp->w", model.point_masses, np.linalg.norm(velocities, axis=2))


def kinetic_energy(model: Model, velocities: np.ndarray) -> np.ndarray:
    """J, shape (worlds,)."""
    return 0.5 * np.einsum("p,wp->w", model.point_masses, (velocities**2).sum(axis=2))


def spring_energy(model: Model, positions: np.ndarray) -> np.ndarray:
    """Elastic energy sum k (L - L0)^2 / 2, J, shape (worlds,)."""
    a, b = model.spring_points[:, 0], model.spring_points[:, 1]
    length = np.linalg.norm(positions[:, b] - positions[:, a], axis=2)
    stretch = length - model.spring_rest_lengths
    return 0.5 * (model.spring_stiffness * stretch**2).sum(axis=1)


def centroid(world: World, state: State, name: str) -> np.ndarray:
    """Mass-weighted centre of body `name`, (worlds, 2)."""
    sl = points_of(world, name)
    m = world.model.point_masses[sl]
    return np.einsum("p,wpi->wi", m, state.positions[:, sl]) / m.sum()


def body_velocity(world: World, state: State, name: str) -> np.ndarray:
    """Velocity of body `name`'s centre of mass, (worlds, 2)."""
    sl = points_of(world, name)
    m = world.model.point_masses[sl]
    return np.einsum("p,wpi->wi", m, state.velocities[:, sl]) / m.sum()


# --- models built by hand ------------------------------------------------------------


point_model = point_mass_model


def point_world(
    model: Model,
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    effects: tuple[str, ...] = ("springs",),
    dt: float = 1e-3,
    substeps: int = 1,
    num_worlds: int = 1,
) -> World:
    """A `World` over a hand-built model, starting from `positions` (P, 2)."""
    positions = np.asarray(positions, dtype=np.float64)
    if velocities is None:
        velocities = np.zeros_like(positions)
    layout = Layout(
        body_names=(),
        body_builders=(),
        static_names=(),
        initial_positions=positions,
        initial_velocities=np.asarray(velocities, dtype=np.float64),
    )
    return World(model, layout, effects, "semi_implicit_euler", dt, substeps, num_worlds)
