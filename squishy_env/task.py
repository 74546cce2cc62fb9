"""The SquishyDrop task, batched: N worlds' observations, rewards and episode ends as
(N,) arrays. The single env and the vector env are both thin layers over `DropTask`.

This module knows the physics only through `World`; it knows nothing of pygame.
"""

from __future__ import annotations

import copy
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from squishy_env.physics.forces import outline_areas
from squishy_env.physics.scene import Scene, load_scene

ACTION_MODES = ("centroid", "points")
OBS_MODES = ("full", "positions")

PAD_WIDTH = 1.6
"""m: width of the landing pad."""
PAD_HEIGHT = 0.1
"""m: height of the pad above the floor."""
PAD_MARGIN = 1.2
"""m: the pad's centre stays this far from the walls."""
SPAWN_HEIGHT = 5.8
"""m: the squishy's centre starts at this height."""
SPAWN_MARGIN = 1.5
"""m: the spawn x stays this far from the walls."""
SPAWN_MAX_SPEED = 1.0
"""m/s: the largest random spawn speed along each axis (downward only in y)."""
FORCE_PER_WEIGHT = 1.5
"""Maximum total action force, in units of the squishy's weight: enough to brake."""
VELOCITY_SCALE = 10.0
"""m/s that map to 1 in the observation (then clipped to [-1, 1])."""
TOUCH_TOLERANCE = 0.03
"""m: a point this close above the floor or pad counts as touching it."""
SETTLE_SPEED = 0.5
"""m/s: the centroid is at rest below this speed..."""
SETTLE_STEPS = 15
"""...held for this many consecutive steps while touching the ground."""
SAFE_IMPACT_SPEED = 2.0
"""m/s: a landing on the pad at or below this touchdown speed is a success."""
MAX_IMPACT_SPEED = 6.0
"""m/s: the landing bonus falls linearly from full at 0 to nothing at this speed."""
SHAPING_SCALE = 10.0
LANDING_BONUS = 10.0
OFF_PAD_PENALTY = -5.0
CONTROL_COST = 0.05
IMPACT_PENALTY = 0.5
"""Reward per m/s of touchdown speed, paid at the touchdown itself (for credit)."""
MAX_TOUCHDOWN_SPEED = 30.0
"""m/s: the impact penalty is capped at this speed, so the reward stays bounded."""
MAX_REPORTED_STRAIN = 10.0
"""Strain reported for a world whose state is no longer finite."""
PEG_SIZE = 0.3
"""m: side of the square (diamond-turned) pegs."""
PEG_HEIGHTS = (1.8, 4.2)
"""m: the range of a peg centre's height."""
REWARD_RANGE = (
    -2.0 * SHAPING_SCALE - CONTROL_COST + OFF_PAD_PENALTY - IMPACT_PENALTY * MAX_TOUCHDOWN_SPEED,
    2.0 * SHAPING_SCALE + LANDING_BONUS,
)
"""Bounds of any one step's reward."""


@dataclass
class TaskConfig:
    """Keyword arguments of SquishyDrop-v0, validated."""

    scene: str | Path | Mapping[str, Any] = "default"
    """Scene name, YAML path or dict; its first body is the squishy, its `arena` the box."""
    action_mode: str = "centroid"
    """"centroid": one (fx, fy) spread over all points; "points": one per point."""
    obs_mode: str = "full"
    """"full": positions, velocities and the pad; "positions": positions only."""
    num_pegs: int = 0
    """Static diamond pegs placed at random between the spawn height and the floor."""
    wind: float = 0.0
    """N: the largest steady horizontal wind force on the squishy (drawn per episode)."""

    def __post_init__(self) -> None:
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {self.obs_mode!r}")
        if isinstance(self.num_pegs, bool) or not isinstance(self.num_pegs, numbers.Integral):
            raise ValueError(f"num_pegs must be an integer, got {self.num_pegs!r}")
        if not 0 <= self.num_pegs <= 8:
            raise ValueError(f"num_pegs must be in [0, 8], got {self.num_pegs}")
        self.num_pegs = int(self.num_pegs)
        if not _is_number(self.wind) or not np.isfinite(self.wind) or self.wind < 0:
            raise ValueError(f"wind must be a finite number >= 0, got {self.wind!r}")
        self.wind = float(self.wind)


def task_scene(config: TaskConfig) -> Scene:
    """The user's scene plus the pad and pegs, with the `control` effect added."""
    base = load_scene(config.scene)
    if base.arena_size is None:
        raise ValueError("scene: SquishyDrop needs a scene with an 'arena'")
    spec = copy.deepcopy(base.spec)
    width = base.arena_size[0]
    statics = list(spec.get("statics", []))
    statics.append(
        {
            "name": "pad",
            "box": {"center": [width / 2, PAD_HEIGHT / 2], "size": [PAD_WIDTH, PAD_HEIGHT]},
            "restitution": 0.0,
            "friction": 1.0,
        }
    )
    for k in range(config.num_pegs):
        # Reference placement in a row; reset moves each world's pegs to random spots.
        x = width * (k + 1) / (config.num_pegs + 1)
        box = {"center": [x, 3.0], "size": [PEG_SIZE, PEG_SIZE], "angle": np.pi / 4}
        statics.append({"name": f"peg{k}", "box": box})
    spec["statics"] = statics
    effects = list(spec.get("effects", base.effects))
    spec["effects"] = [*effects, "control"] if "control" not in effects else effects
    if "static_contacts" not in spec["effects"]:
        spec["effects"].append("static_contacts")
    return Scene(spec)


class DropTask:
    """N worlds of the SquishyDrop task.

    All randomness comes from the generators passed to `reset`, one per world, so a
    world's episode depends only on its own generator.
    """

    def __init__(self, num_worlds: int, config: TaskConfig) -> None:
        self.config = config
        self.scene = task_scene(config)
        self.world = self.scene.build(num_worlds)
        self.state = self.world.initial_state()
        model, layout = self.world.model, self.world.layout
        self.num_worlds = num_worlds
        start, stop = model.body_point_ranges[0]
        self.points = slice(int(start), int(stop))
        self.num_points = int(stop - start)
        self.arena = np.array(self.scene.arena_size, dtype=np.float64)
        """m: (width, height) of the arena."""
        self.pad_index = layout.static_names.index("pad")
        self.peg_indices = [layout.static_names.index(f"peg{k}") for k in range(config.num_pegs)]
        self.squishy_mass = float(model.point_masses[self.points].sum())
        self.max_force = FORCE_PER_WEIGHT * self.squishy_mass * float(np.linalg.norm(model.gravity))
        """N: total force of a full action."""
        self.body_size = float(np.ptp(layout.initial_positions[self.points], axis=0).max())
        self.spawn_offset = layout.initial_positions[self.points] - layout.initial_positions[
            self.points
        ].mean(axis=0)
        # Springs of the squishy, for the strain figure.
        springs = (model.spring_points[:, 0] >= start) & (model.spring_points[:, 0] < stop)
        self.spring_points = model.spring_points[springs]
        self.spring_rest_lengths = model.spring_rest_lengths[springs]
        self.action_dim = 2 if config.action_mode == "centroid" else 2 * self.num_points
        self.obs_dim = 2 * self.num_points + (
            0 if config.obs_mode == "positions" else 2 * self.num_points + 2
        )
        self.control = np.zeros((num_worlds, model.num_points, 2))
        self.pad_x = np.zeros(num_worlds)
        self.wind = np.zeros(num_worlds)
        self.potential = np.zeros(num_worlds)
        self.touched_down = np.zeros(num_worlds, dtype=bool)
        self.impact_speed = np.zeros(num_worlds)
        self.settled_steps = np.zeros(num_worlds, dtype=np.int64)
        self.peak_strain = np.zeros(num_worlds)
        self.centroid_velocity = np.zeros((num_worlds, 2))

    # --- reset ---------------------------------------------------------------------

    def reset(
        self, mask: np.ndarray, rngs: Sequence[np.random.Generator], options: Mapping | None
    ) -> None:
        """Start new episodes in the worlds where `mask` is True, each drawing from its
        own generator. `options` may fix "spawn_x" (m), "spawn_velocity" ((vx, vy) m/s)
        and "pad_x" (m) for every reset world."""
        fixed = _reset_options(options, self.arena[0])
        for w in np.flatnonzero(mask):
            rng = rngs[w]
            # Draw everything, fixed or not, so an option does not shift later draws.
            spawn_x = rng.uniform(SPAWN_MARGIN, self.arena[0] - SPAWN_MARGIN)
            velocity = SPAWN_MAX_SPEED * np.array([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 0.0)])
            pad_x = rng.uniform(PAD_MARGIN, self.arena[0] - PAD_MARGIN)
            wind = rng.uniform(-1.0, 1.0) * self.config.wind
            pegs = [self._peg_position(rng) for _ in self.peg_indices]
            spawn_x = fixed.get("spawn_x", spawn_x)
            velocity = fixed.get("spawn_velocity", velocity)
            pad_x = fixed.get("pad_x", pad_x)
            self.state.positions[w] = self.world.layout.initial_positions
            self.state.velocities[w] = self.world.layout.initial_velocities
            self.state.positions[w, self.points] = self.spawn_offset + np.array(
                [spawn_x, SPAWN_HEIGHT]
            )
            self.state.velocities[w, self.points] = velocity
            self.world.place_static(w, self.pad_index, (pad_x, PAD_HEIGHT / 2))
            for index, position in zip(self.peg_indices, pegs, strict=True):
                self.world.place_static(w, index, position)
            self.pad_x[w] = pad_x
            self.wind[w] = wind
        self.touched_down[mask] = False
        self.impact_speed[mask] = 0.0
        self.settled_steps[mask] = 0
        self.peak_strain[mask] = 0.0
        self.centroid_velocity[mask] = self.state.velocities[mask][:, self.points].mean(axis=1)
        self.potential[mask] = self._potential()[mask]

    def _peg_position(self, rng: np.random.Generator) -> tuple[float, float]:
        return (
            rng.uniform(1.0, self.arena[0] - 1.0),
            rng.uniform(*PEG_HEIGHTS),
        )

    # --- step ----------------------------------------------------------------------

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Apply `actions` (N, action_dim), clipped to [-1, 1], and advance one step.

        Returns reward (N,) float64, terminated (N,) bool, and the info arrays (N,).
        """
        actions = np.clip(actions, -1.0, 1.0)
        per_point = self.max_force / self.num_points
        forces = self.control[:, self.points]
        if self.config.action_mode == "centroid":
            forces[:] = actions[:, None, :] * per_point
        else:
            forces[:] = actions.reshape(self.num_worlds, self.num_points, 2) * per_point
        forces[:, :, 0] += (self.wind / self.num_points)[:, None]
        self.control[:, self.points] = forces
        previous_velocity = self.centroid_velocity.copy()
        self.world.step(self.state, self.control)

        unstable = ~self.state.finite_worlds() | self._inverted()
        positions = self.state.positions[:, self.points]
        self.centroid_velocity = self.state.velocities[:, self.points].mean(axis=1)
        touching = self._touching(positions)
        first_touch = touching & ~self.touched_down
        self.impact_speed[first_touch] = np.linalg.norm(previous_velocity[first_touch], axis=1)
        self.touched_down |= touching
        resting = touching & (np.linalg.norm(self.centroid_velocity, axis=1) < SETTLE_SPEED)
        self.settled_steps = np.where(resting, self.settled_steps + 1, 0)
        settled = self.settled_steps >= SETTLE_STEPS
        self.peak_strain = np.maximum(self.peak_strain, self._strain(positions))

        potential = self._potential()
        reward = SHAPING_SCALE * (potential - self.potential)
        reward -= CONTROL_COST * np.mean(actions**2, axis=1)
        self.potential = potential
        on_pad = self.on_pad()
        bonus = LANDING_BONUS * np.clip(1.0 - self.impact_speed / MAX_IMPACT_SPEED, 0.0, 1.0)
        reward += np.where(settled, np.where(on_pad, bonus, OFF_PAD_PENALTY), 0.0)
        touchdown_speed = np.minimum(self.impact_speed, MAX_TOUCHDOWN_SPEED)
        reward -= np.where(first_touch, IMPACT_PENALTY * touchdown_speed, 0.0)
        reward = np.where(unstable, OFF_PAD_PENALTY, reward)
        return reward, settled | unstable, self.infos(settled, unstable)

    def infos(self, settled: np.ndarray, unstable: np.ndarray) -> dict[str, np.ndarray]:
        """Per-world figures of the episode so far, (N,) each."""
        return {
            "is_success": self.success(settled) & ~unstable,
            "landing_error": np.nan_to_num(self.landing_error(), nan=self.arena[0]),
            "impact_speed": self.impact_speed.copy(),
            "touched_down": self.touched_down.copy(),
            "peak_strain": self.peak_strain.copy(),
            "physics_unstable": unstable,
        }

    # --- observation and figures ---------------------------------------------------

    def observe(self) -> np.ndarray:
        """Float32 (N, obs_dim), every entry in [-1, 1] (non-finite entries become 0)."""
        positions = self.state.positions[:, self.points] / self.arena * 2.0 - 1.0
        parts = [positions.reshape(self.num_worlds, -1)]
        if self.config.obs_mode == "full":
            velocities = self.state.velocities[:, self.points] / VELOCITY_SCALE
            pad = np.stack(
                [
                    self.pad_x / self.arena[0] * 2.0 - 1.0,
                    np.full(self.num_worlds, PAD_WIDTH / self.arena[0]),
                ],
                axis=1,
            )
            parts += [velocities.reshape(self.num_worlds, -1), pad]
        obs = np.concatenate(parts, axis=1)
        return np.clip(np.nan_to_num(obs, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0).astype(
            np.float32
        )

    def action_forces(self) -> np.ndarray:
        """(N, 2): the last action's net force on the squishy, as a fraction of the full
        force per axis (wind excluded)."""
        total = self.control[:, self.points].sum(axis=1)
        total[:, 0] -= self.wind
        return total / self.max_force

    def centroids(self) -> np.ndarray:
        """m, (N, 2)."""
        return self.state.positions[:, self.points].mean(axis=1)

    def on_pad(self) -> np.ndarray:
        """(N,) bool: the centroid is over the pad."""
        return np.abs(self.centroids()[:, 0] - self.pad_x) <= PAD_WIDTH / 2

    def landing_error(self) -> np.ndarray:
        """m, (N,): horizontal distance of the centroid from the pad's centre."""
        return np.abs(self.centroids()[:, 0] - self.pad_x)

    def success(self, settled: np.ndarray) -> np.ndarray:
        return settled & self.on_pad() & (self.impact_speed <= SAFE_IMPACT_SPEED)

    def _potential(self) -> np.ndarray:
        """Minus the distance from the centroid to its resting spot on the pad, in
        arena diagonals: shaping by its difference leaves the optimal policy alone."""
        target = np.stack(
            [self.pad_x, np.full(self.num_worlds, PAD_HEIGHT + self.body_size / 2)], axis=1
        )
        distance = np.linalg.norm(np.nan_to_num(self.centroids()) - target, axis=1)
        return -np.minimum(distance / np.linalg.norm(self.arena), 1.0)

    def _touching(self, positions: np.ndarray) -> np.ndarray:
        over_pad = np.abs(positions[:, :, 0] - self.pad_x[:, None]) <= PAD_WIDTH / 2
        ground = np.where(over_pad, PAD_HEIGHT, 0.0)
        return (positions[:, :, 1] - ground <= TOUCH_TOLERANCE).any(axis=1)

    def _strain(self, positions: np.ndarray) -> np.ndarray:
        offset = self.points.start
        a = positions[:, self.spring_points[:, 0] - offset]
        b = positions[:, self.spring_points[:, 1] - offset]
        lengths = np.linalg.norm(b - a, axis=2)
        strain = np.abs(lengths / self.spring_rest_lengths - 1.0).max(axis=1)
        return np.nan_to_num(strain, nan=MAX_REPORTED_STRAIN, posinf=MAX_REPORTED_STRAIN)

    def _inverted(self) -> np.ndarray:
        return outline_areas(self.state.positions, self.world.model)[:, 0] <= 0.0


def _is_number(value: Any) -> bool:
    """A real number (NumPy scalars included), but not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _reset_options(options: Mapping | None, width: float) -> dict[str, Any]:
    """The validated `reset` options that fix part of the starting state."""
    options = {k: v for k, v in (options or {}).items() if k != "reset_mask"}
    unknown = sorted(set(options) - {"spawn_x", "spawn_velocity", "pad_x"})
    if unknown:
        raise ValueError(
            f"unknown reset option {unknown[0]!r}; allowed: spawn_x, spawn_velocity, pad_x"
        )
    ranges = {"spawn_x": (SPAWN_MARGIN / 2, width - SPAWN_MARGIN / 2),
              "pad_x": (PAD_WIDTH / 2, width - PAD_WIDTH / 2)}  # fmt: skip
    fixed: dict[str, Any] = {}
    for key, (low, high) in ranges.items():
        if key in options:
            value = options[key]
            if not _is_number(value):
                raise ValueError(f"reset option {key!r} must be a number, got {value!r}")
            if not low <= value <= high:
                raise ValueError(
                    f"reset option {key!r} must be in [{low:g}, {high:g}] m, got {value}"
                )
            fixed[key] = float(value)
    if "spawn_velocity" in options:
        velocity = np.asarray(options["spawn_velocity"], dtype=np.float64)
        if velocity.shape != (2,) or not np.isfinite(velocity).all():
            raise ValueError(
                f"reset option 'spawn_velocity' must be a finite (vx, vy) in m/s, "
                f"got {options['spawn_velocity']!r}"
            )
        fixed["spawn_velocity"] = velocity
    return fixed
