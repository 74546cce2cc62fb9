"""The SquishyDrop task, batched: N worlds' observations, rewards and episode ends as
(N,) arrays. The single env and the vector env are both thin layers over `DropTask`.

This module knows the physics only through `World`, and through the private names it is
the one sanctioned caller of outside the physics: the compiled `_advance_world`,
`_step_inputs` and `World._compiled_inputs`, and the packing helpers, so that a task step
is one compiled call. Their rule holds here too: an uncounted view is valid only while
its owner array lives, so it never leaves a compiled call (`_unpacked_task`, too, takes
the token `_in_compiled_code()`, so Python cannot call it). It knows nothing of pygame.
"""

from __future__ import annotations

import copy
import dataclasses
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numba import njit, prange

from squishy_env.physics.contacts import compute_body_boxes
from squishy_env.physics.health import inverted_bodies, world_is_finite
from squishy_env.physics.packing import (
    _array2,
    _array3,
    _make_read_only,
    _pack,
    _restore,
    _scalar,
    _vector,
)
from squishy_env.physics.scene import Scene, load_scene
from squishy_env.physics.state import State
from squishy_env.physics.world import (
    World,
    _advance_world,
    _in_compiled_code,
    _step_inputs,
    _uncounted,
)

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
MAX_PEGS = 8
RESERVED_STATIC_NAMES = frozenset({"pad", *(f"peg{k}" for k in range(MAX_PEGS))})
"""The task's own statics: a scene's statics may not have these names."""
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
        if not 0 <= self.num_pegs <= MAX_PEGS:
            raise ValueError(f"num_pegs must be in [0, {MAX_PEGS}], got {self.num_pegs}")
        self.num_pegs = int(self.num_pegs)
        if not _is_number(self.wind) or not np.isfinite(self.wind) or self.wind < 0:
            raise ValueError(f"wind must be a finite number >= 0, got {self.wind!r}")
        self.wind = float(self.wind)


def task_scene(config: TaskConfig) -> Scene:
    """The user's scene plus the pad and pegs, with the `control` effect added."""
    return drop_scene(load_scene(config.scene), config)


def drop_scene(base: Scene, config: TaskConfig) -> Scene:
    """`base` plus the pad and pegs of `config`, with the `control` effect added; a
    `ValueError` naming a static of `base` that has one of their names (the task finds
    its own by name, and would move the user's in their place)."""
    if base.arena_size is None:
        raise ValueError("scene: SquishyDrop needs a scene with an 'arena'")
    for index, static in enumerate(base.statics):
        if static["name"] in RESERVED_STATIC_NAMES:
            raise ValueError(
                f"scene: statics[{index}] is named {static['name']!r}, a name SquishyDrop "
                "keeps for its own pad and pegs ('pad', 'peg0' to "
                f"'peg{MAX_PEGS - 1}'); rename it"
            )
    spec = copy.deepcopy(base.spec)
    width = base.arena_size[0]
    statics = list(spec.get("statics", []))
    # Reference spots: reset places each world's pad and pegs (so the scene does not check
    # them for overlap with the user's bodies and statics).
    statics.append(
        {
            "name": "pad",
            "box": {"center": [width / 2, PAD_HEIGHT / 2], "size": [PAD_WIDTH, PAD_HEIGHT]},
            "restitution": 0.0,
            "friction": 1.0,
        }
    )
    for k in range(config.num_pegs):
        x = width * (k + 1) / (config.num_pegs + 1)
        box = {"center": [x, 3.0], "size": [PEG_SIZE, PEG_SIZE], "angle": np.pi / 4}
        statics.append({"name": f"peg{k}", "box": box})
    spec["statics"] = statics
    effects = list(spec.get("effects", base.effects))
    spec["effects"] = [*effects, "control"] if "control" not in effects else effects
    if "static_contacts" not in spec["effects"]:
        spec["effects"].append("static_contacts")
    return Scene(spec, placed_statics=RESERVED_STATIC_NAMES)


def clear_spawn_intervals(
    offsets: np.ndarray, others: np.ndarray, width: float, margin: float = SPAWN_MARGIN
) -> np.ndarray:
    """The spawn x (m) at which the squishy, its points at `offsets` (P, 2) m from
    (x, SPAWN_HEIGHT), is clear of every other body's starting box (`others`, rows
    (xmin, ymin, xmax, ymax) m), at least `margin` m from the walls of an arena `width`
    m wide: disjoint [low, high] ranges, shape (k, 2), in order. A scene whose bodies
    start in the squishy's way everywhere is refused (it would start every episode with
    the bodies inside each other)."""
    left, right = offsets[:, 0].min(), offsets[:, 0].max()
    bottom, top = SPAWN_HEIGHT + offsets[:, 1].min(), SPAWN_HEIGHT + offsets[:, 1].max()
    free = [(margin, width - margin)]
    for xmin, ymin, xmax, ymax in others:
        if ymax < bottom or ymin > top:
            continue
        blocked_low, blocked_high = xmin - right, xmax - left
        free = [
            piece
            for low, high in free
            for piece in ((low, min(high, blocked_low)), (max(low, blocked_high), high))
            if piece[0] < piece[1]
        ]
    if not free:
        raise ValueError(
            f"scene: the squishy spawns at height {SPAWN_HEIGHT} m, and the other bodies' "
            "starting places leave it no room there; move them clear of that height"
        )
    return np.array(free)


def spawn_x_at(u: float, intervals: np.ndarray) -> float:
    """The spawn x (m) a distance `u` (m) into the free `intervals` (k, 2) laid end to
    end: a uniform u over their total length gives a uniform x over them."""
    for low, high in intervals:
        if u <= high - low:
            return low + u
        u -= high - low
    return intervals[-1, 1]


class DropTask:
    """N worlds of the SquishyDrop task.

    All randomness comes from the generators passed to `reset`, one per world, so a
    world's episode depends only on its own generator.
    """

    def __init__(self, num_worlds: int, config: TaskConfig) -> None:
        self.config = config
        base = load_scene(config.scene)
        scene_spec = copy.deepcopy(base.spec)
        self._copy_arguments = (num_worlds, dataclasses.replace(config, scene=scene_spec))
        """What a copy is built from (`__reduce__`): the scene as its dict, so that a copy
        does not read a scene file again (it may have changed, or be on another machine)."""
        self.scene = drop_scene(base, config)
        self._world = self.scene.build(num_worlds)
        self._state = self._world.initial_state()
        self._positions, self._velocities = self._state.positions, self._state.velocities
        """The arrays `_state` held when last checked: a step checks them again only if
        a user has put others in their place (see `_state_arrays`)."""
        model, layout = self._world.model, self._world.layout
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
        starting_boxes = np.empty((model.num_bodies, 4))
        compute_body_boxes(layout.initial_positions, model, starting_boxes)
        self.other_boxes = starting_boxes[1:]
        """m, (B - 1, 4): (xmin, ymin, xmax, ymax) of every other body's starting place."""
        self.spawn_intervals = clear_spawn_intervals(
            self.spawn_offset, self.other_boxes, float(self.arena[0])
        )
        """m, (k, 2): the ranges of spawn x where the squishy starts clear of every other
        body's starting place."""
        self.spawn_room = float(np.sum(self.spawn_intervals[:, 1] - self.spawn_intervals[:, 0]))
        self._fixed_spawn_intervals = clear_spawn_intervals(
            self.spawn_offset, self.other_boxes, float(self.arena[0]), SPAWN_MARGIN / 2
        )
        """m, (k, 2): where a `spawn_x` reset option may put the squishy: clear of the
        other bodies, and as near the walls as the option's range allows."""
        if config.num_pegs and not self._peg_fits_somewhere():
            raise ValueError(
                "scene: pegs go at heights 1.8 to 4.2 m, and the other bodies' starting "
                "places leave no room for one there; move them clear of those heights"
            )
        # Springs of the squishy, for the strain figure.
        springs = (model.spring_points[:, 0] >= start) & (model.spring_points[:, 0] < stop)
        self.spring_points = model.spring_points[springs]
        self.spring_rest_lengths = model.spring_rest_lengths[springs]
        self.action_dim = 2 if config.action_mode == "centroid" else 2 * self.num_points
        self.obs_dim = 2 * self.num_points + (
            0 if config.obs_mode == "positions" else 2 * self.num_points + 2
        )
        squishy = Squishy(
            start=int(start),
            stop=int(stop),
            spring_points=self.spring_points,
            spring_rest_lengths=self.spring_rest_lengths,
            rest_height=PAD_HEIGHT + self.body_size / 2,
            arena_diagonal=float(np.linalg.norm(self.arena)),
        )
        episodes = Episodes(
            reward=np.zeros(num_worlds),
            settled=np.zeros(num_worlds, dtype=np.bool_),
            unstable=np.zeros(num_worlds, dtype=np.bool_),
            touched_down=np.zeros(num_worlds, dtype=np.bool_),
            impact_speed=np.zeros(num_worlds),
            settled_steps=np.zeros(num_worlds, dtype=np.int64),
            peak_strain=np.zeros(num_worlds),
            potential=np.zeros(num_worlds),
            centroid_velocity=np.zeros((num_worlds, 2)),
            centroid=np.zeros((num_worlds, 2)),
            landing_error=np.zeros(num_worlds),
            success=np.zeros(num_worlds, dtype=np.bool_),
        )
        drive = Drive(
            control=np.zeros((num_worlds, model.num_points, 2)),
            actions=np.zeros((num_worlds, self.action_dim)),
            pad_x=np.zeros(num_worlds),
            wind=np.zeros(num_worlds),
            arena=self.arena,
            max_force=self.max_force,
        )
        # The compiled kernels take these as packed buffers (see `step_worlds`); the
        # fields here are views of them.
        (self.squishy, self.episodes, drive), packed = _pack(squishy, episodes, drive)
        _make_read_only(self.squishy)  # point indices the compiled step trusts
        self._task_buffers = tuple(packed)
        self._world_inputs = self._world._compiled_inputs
        self.control, self.pad_x, self.wind = drive.control, drive.pad_x, drive.wind
        self.arena = drive.arena
        self._actions = drive.actions
        """The last step's actions, clipped to [-1, 1]."""
        self._observations = np.zeros((num_worlds, self.obs_dim), dtype=np.float32)
        self._full_observation = config.obs_mode == "full"
        self._step_worlds = step_worlds_in_parallel if self._world.parallel else step_worlds
        e = self.episodes
        self._figures = (
            ("is_success", e.success),
            ("landing_error", e.landing_error),
            ("impact_speed", e.impact_speed),
            ("touched_down", e.touched_down),
            ("peak_strain", e.peak_strain),
            ("physics_unstable", e.unstable),
            ("max_penetration", self._world.penetration),
        )
        """The info figures and the (N,) arrays the compiled step writes them to, built
        once: the single env reads them every step."""

    @property
    def world(self) -> World:
        """The batch of worlds the task steps (its own: not replaceable)."""
        return self._world

    @property
    def state(self) -> State:
        """Positions and velocities of every world, (N, P, 2). Not replaceable; write
        into its arrays, or give it other arrays of the same shape, dtype and layout
        (checked at the next step or reset)."""
        return self._state

    def _state_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """`state`'s positions and velocities, checked for the compiled code (in full
        only if they are not the arrays last checked; `ValueError` if unfit)."""
        state = self._state
        if state.positions is not self._positions or state.velocities is not self._velocities:
            self._world.check_state(state)
            self._positions, self._velocities = state.positions, state.velocities
        return self._positions, self._velocities

    def __reduce__(self) -> tuple:
        # Rebuilt through the constructor, so that the named tuples are views of the
        # new packed buffers (a plain deep copy copies views and buffers apart, and the
        # copy's step would write where its Python side never reads), then given this
        # task's contents (`__setstate__`).
        positions, velocities = self._state_arrays()
        contents = {
            "config": self.config,
            "positions": positions,
            "velocities": velocities,
            "world": self._world_inputs[2],
            "task": self._task_buffers,
            "observations": self._observations,
        }
        return DropTask, self._copy_arguments, contents

    def __setstate__(self, contents: dict[str, Any]) -> None:
        """Take the contents of a task built from the same arguments: its config, state,
        world (static placements and work arrays), episodes, drive and observations."""
        self.config = contents["config"]
        self._positions[...] = contents["positions"]
        self._velocities[...] = contents["velocities"]
        _restore(self._world_inputs[2], contents["world"])
        _restore(self._task_buffers, contents["task"])
        self._observations[...] = contents["observations"]

    # --- reset ---------------------------------------------------------------------

    def reset(
        self, mask: np.ndarray, rngs: Sequence[np.random.Generator], options: Mapping | None
    ) -> None:
        """Start new episodes in the worlds where `mask` (N,) is True, each drawing from
        its own generator. `options` may fix "spawn_x" (m; clear of the other bodies'
        starting places), "spawn_velocity" ((vx, vy) m/s) and "pad_x" (m) for every
        reset world."""
        mask = np.asarray(mask)
        if mask.dtype != np.bool_ or mask.shape != (self.num_worlds,):
            raise ValueError(f"mask must be a bool array of shape ({self.num_worlds},), got "
                             f"{mask.dtype} {mask.shape}")  # fmt: skip
        fixed = _reset_options(options, self.arena[0])
        if "spawn_x" in fixed:
            self._check_spawn_is_clear(fixed["spawn_x"])
        positions, velocities = self._state_arrays()
        for w in np.flatnonzero(mask):
            rng = rngs[w]
            # Draw everything, fixed or not, so an option does not shift later draws.
            spawn_x = spawn_x_at(rng.uniform(0.0, self.spawn_room), self.spawn_intervals)
            velocity = SPAWN_MAX_SPEED * np.array([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 0.0)])
            pad_x = rng.uniform(PAD_MARGIN, self.arena[0] - PAD_MARGIN)
            wind = rng.uniform(-1.0, 1.0) * self.config.wind
            pegs = [self._peg_position(rng) for _ in self.peg_indices]
            spawn_x = fixed.get("spawn_x", spawn_x)
            velocity = fixed.get("spawn_velocity", velocity)
            pad_x = fixed.get("pad_x", pad_x)
            positions[w] = self._world.layout.initial_positions
            velocities[w] = self._world.layout.initial_velocities
            positions[w, self.points] = self.spawn_offset + np.array([spawn_x, SPAWN_HEIGHT])
            velocities[w, self.points] = velocity
            self._world.place_static(w, self.pad_index, (pad_x, PAD_HEIGHT / 2))
            for index, position in zip(self.peg_indices, pegs, strict=True):
                self._world.place_static(w, index, position)
            self.pad_x[w] = pad_x
            self.wind[w] = wind
        start_episodes(positions, velocities, mask, self._task_buffers)

    def _check_spawn_is_clear(self, spawn_x: float) -> None:
        """`ValueError` if the squishy, spawned at `spawn_x` (m), would start inside
        another body's starting place (where reset puts every other body)."""
        if not any(low <= spawn_x <= high for low, high in self._fixed_spawn_intervals):
            clear = ", ".join(
                f"[{low:.3g}, {high:.3g}]" for low, high in self._fixed_spawn_intervals
            )
            raise ValueError(
                f"reset option 'spawn_x' {spawn_x:g} m starts the squishy inside another "
                f"body of the scene; clear spawn x: {clear} m"
            )

    def _peg_position(self, rng: np.random.Generator) -> tuple[float, float]:
        """A uniform place for a peg, clear of the other bodies' starting places (drawn
        again where it is not: a scene with the squishy alone draws once)."""
        while True:
            x, y = rng.uniform(1.0, self.arena[0] - 1.0), rng.uniform(*PEG_HEIGHTS)
            if self._peg_is_clear(x, y):
                return x, y

    def _peg_is_clear(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Whether a peg centred at (x, y) (m; arrays that broadcast) is clear of every
        other body's starting box, in their broadcast shape."""
        reach = PEG_SIZE / np.sqrt(2.0)  # half the width and height of the diamond
        x, y, b = np.asarray(x)[..., None], np.asarray(y)[..., None], self.other_boxes
        clear = (x + reach < b[:, 0]) | (b[:, 2] < x - reach)
        return (clear | (y + reach < b[:, 1]) | (b[:, 3] < y - reach)).all(axis=-1)

    def _peg_fits_somewhere(self) -> bool:
        """Whether some place on a 1 cm grid of the pegs' range is clear (so that
        `_peg_position` ends)."""
        x = np.arange(1.0, self.arena[0] - 1.0, 0.01)
        y = np.arange(PEG_HEIGHTS[0], PEG_HEIGHTS[1], 0.01)
        return bool(self._peg_is_clear(x[:, None], y[None, :]).any())

    # --- step ----------------------------------------------------------------------

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Apply `actions` (N, action_dim), clipped to [-1, 1], and advance one step, in
        one compiled call (`step_worlds`); `ValueError`, with nothing stepped, for actions
        of another shape or dtype or not finite.

        Returns the observations (N, obs_dim) float32, reward (N,) float64 and
        terminated (N,) bool; the step's figures are in `infos()` / `info(world)`.
        """
        if actions.shape != self._actions.shape or actions.dtype != np.float64:
            raise ValueError(
                f"actions must be a float64 array of shape {self._actions.shape}, got "
                f"{actions.dtype} {actions.shape}"
            )
        positions, velocities = self._state_arrays()
        if not self._step_worlds(actions, positions, velocities, self._task_buffers,
                                 self._world_inputs, self._full_observation,
                                 self._observations):  # fmt: skip
            raise ValueError(f"actions must be finite, got {actions}")
        e = self.episodes
        return self._observations.copy(), e.reward.copy(), e.settled | e.unstable

    def infos(self) -> dict[str, np.ndarray]:
        """Per-world figures of the episode so far, (N,) arrays (copies)."""
        return {key: value.copy() for key, value in self._figures}

    def info(self, world: int) -> dict[str, Any]:
        """The same figures for world `world` alone, as Python numbers."""
        return {key: value.item(world) for key, value in self._figures}

    # --- observation and figures ---------------------------------------------------

    def observe(self) -> np.ndarray:
        """Float32 (N, obs_dim), every entry in [-1, 1] (non-finite entries become 0)."""
        positions, velocities = self._state_arrays()
        write_observations(positions, velocities, self._task_buffers, self._full_observation,
                           self._observations)  # fmt: skip
        return self._observations.copy()

    def action_forces(self) -> np.ndarray:
        """(N, 2): the last action's net force on the squishy, as a fraction of the full
        force per axis (wind excluded)."""
        total = self.control[:, self.points].sum(axis=1)
        total[:, 0] -= self.wind
        return total / self.max_force


# --- the compiled judge of a step ---------------------------------------------------


class Squishy(NamedTuple):
    """Where the squishy is in the model, for the compiled task kernels."""

    start: int
    """First point index of the squishy."""
    stop: int
    """One past its last point index."""
    spring_points: np.ndarray
    """Its springs' point indices, (s, 2) int64."""
    spring_rest_lengths: np.ndarray
    """m, (s,)."""
    rest_height: float
    """m: centroid height when resting on the pad."""
    arena_diagonal: float
    """m."""


class Episodes(NamedTuple):
    """Per-world episode state and the last step's verdict, (N,) arrays."""

    reward: np.ndarray
    settled: np.ndarray
    """At rest on the ground for SETTLE_STEPS steps."""
    unstable: np.ndarray
    """The physics state is non-finite or a body (the squishy or another) is inside out."""
    touched_down: np.ndarray
    impact_speed: np.ndarray
    """m/s: the centroid's speed just before the first touchdown."""
    settled_steps: np.ndarray
    peak_strain: np.ndarray
    """Largest relative spring stretch of the episode."""
    potential: np.ndarray
    """The shaping potential phi of the current state."""
    centroid_velocity: np.ndarray
    """m/s, (N, 2)."""
    centroid: np.ndarray
    """m, (N, 2)."""
    landing_error: np.ndarray
    """m: horizontal distance of the centroid (its last finite place) from the pad's
    centre."""
    success: np.ndarray
    """Settled this step on the pad after a touchdown of at most SAFE_IMPACT_SPEED."""


class Drive(NamedTuple):
    """What the task applies to its worlds, for the compiled kernels."""

    control: np.ndarray
    """N, (N, P, 2): the force on every point of every world this step."""
    actions: np.ndarray
    """(N, action_dim): the last actions, clipped to [-1, 1]."""
    pad_x: np.ndarray
    """m, (N,): the pad's centre in each world."""
    wind: np.ndarray
    """N, (N,): the steady horizontal wind force of each world's episode."""
    arena: np.ndarray
    """m, (2,): width and height of the arena."""
    max_force: float
    """N: total force of a full action."""


SQUISHY_ROW = 0
"""The task packs its Squishy, Episodes and Drive in that order (`packing._pack`): the
table row of each one's first field."""
EPISODES_ROW = SQUISHY_ROW + len(Squishy._fields)
DRIVE_ROW = EPISODES_ROW + len(Episodes._fields)


@njit(cache=True, inline="always")
def _unpacked_task(buffers, token):
    """(Squishy, Episodes, Drive) from the task's packed buffers (a plain tuple), every
    array an uncounted view of them (tests check that each field comes back unchanged);
    `token` is `_in_compiled_code()` (from Python, numba refuses the call)."""
    floats, ints = _uncounted(buffers[0], token), _uncounted(buffers[1], token)
    flags = _uncounted(buffers[2], token)
    table, s, e, d = buffers[3], SQUISHY_ROW, EPISODES_ROW, DRIVE_ROW
    squishy = Squishy(
        _scalar(ints, table, s),  # start
        _scalar(ints, table, s + 1),  # stop
        _array2(ints, table, s + 2),  # spring_points
        _vector(floats, table, s + 3),  # spring_rest_lengths
        _scalar(floats, table, s + 4),  # rest_height
        _scalar(floats, table, s + 5),  # arena_diagonal
    )
    episodes = Episodes(
        _vector(floats, table, e),  # reward
        _vector(flags, table, e + 1),  # settled
        _vector(flags, table, e + 2),  # unstable
        _vector(flags, table, e + 3),  # touched_down
        _vector(floats, table, e + 4),  # impact_speed
        _vector(ints, table, e + 5),  # settled_steps
        _vector(floats, table, e + 6),  # peak_strain
        _vector(floats, table, e + 7),  # potential
        _array2(floats, table, e + 8),  # centroid_velocity
        _array2(floats, table, e + 9),  # centroid
        _vector(floats, table, e + 10),  # landing_error
        _vector(flags, table, e + 11),  # success
    )
    drive = Drive(
        _array3(floats, table, d),  # control
        _array2(floats, table, d + 1),  # actions
        _vector(floats, table, d + 2),  # pad_x
        _vector(floats, table, d + 3),  # wind
        _vector(floats, table, d + 4),  # arena
        _scalar(floats, table, d + 5),  # max_force
    )
    return squishy, episodes, drive


@njit(cache=True)
def measure(positions, velocities, w, squishy: Squishy, pad_x):
    """(centroid x, y, velocity x, y, touching, strain, finite) of world w."""
    cx = cy = vx = vy = 0.0
    finite = world_is_finite(positions[w], velocities[w])
    touching = False
    for p in range(squishy.start, squishy.stop):
        x, y = positions[w, p, 0], positions[w, p, 1]
        cx += x
        cy += y
        vx += velocities[w, p, 0]
        vy += velocities[w, p, 1]
        ground = PAD_HEIGHT if abs(x - pad_x) <= PAD_WIDTH / 2 else 0.0
        touching |= y - ground <= TOUCH_TOLERANCE
    n = squishy.stop - squishy.start
    strain = 0.0
    for s in range(squishy.spring_points.shape[0]):
        a, b = squishy.spring_points[s, 0], squishy.spring_points[s, 1]
        dx = positions[w, b, 0] - positions[w, a, 0]
        dy = positions[w, b, 1] - positions[w, a, 1]
        strain = max(strain, abs(np.sqrt(dx * dx + dy * dy) / squishy.spring_rest_lengths[s] - 1))
    if not finite:
        strain = MAX_REPORTED_STRAIN
    return cx / n, cy / n, vx / n, vy / n, touching, strain, finite


@njit(cache=True)
def potential(cx: float, cy: float, pad_x: float, squishy: Squishy) -> float:
    """Minus the distance from the centroid to its resting spot on the pad, in arena
    diagonals: shaping by its difference leaves the optimal policy alone."""
    distance = np.sqrt((cx - pad_x) ** 2 + (cy - squishy.rest_height) ** 2)
    return -min(distance / squishy.arena_diagonal, 1.0)


@njit(cache=True)
def start_episodes(positions, velocities, mask, task_buffers) -> None:
    """Fresh episode state for the worlds where `mask` is True."""
    squishy, e, drive = _unpacked_task(task_buffers, _in_compiled_code())
    pad_x = drive.pad_x
    for w in range(positions.shape[0]):
        if not mask[w]:
            continue
        cx, cy, vx, vy, _, _, _ = measure(positions, velocities, w, squishy, pad_x[w])
        e.touched_down[w] = e.settled[w] = e.unstable[w] = False
        e.impact_speed[w] = e.peak_strain[w] = e.reward[w] = 0.0
        e.settled_steps[w] = 0
        e.centroid[w, 0], e.centroid[w, 1] = cx, cy
        e.centroid_velocity[w, 0], e.centroid_velocity[w, 1] = vx, vy
        e.potential[w] = potential(cx, cy, pad_x[w], squishy)
        e.landing_error[w] = abs(cx - pad_x[w])
        e.success[w] = False


@njit(cache=True)
def step_worlds(actions, positions, velocities, task_buffers, world_inputs, full,
                observations) -> bool:  # fmt: skip
    """One task step of every world, one after another, in one compiled call
    (`step_world` says what a step is); False, with nothing changed, if some action is
    not finite. `world_inputs` is the world's `_compiled_inputs`.

    One call, with packed buffers (`packing`), since a call from Python costs about
    75 ns per array it is passed: as four calls taking their named tuples' arrays one
    by one, the stages unboxed about 70 arrays per step.
    """
    if not np.isfinite(actions).all():
        return False
    inputs = _task_step_inputs(task_buffers, world_inputs)
    for w in range(positions.shape[0]):
        step_world(w, actions, positions, velocities, *inputs, full, observations)
    return True


@njit(cache=True)
def step_worlds_in_parallel(actions, positions, velocities, task_buffers, world_inputs, full,
                            observations) -> bool:  # fmt: skip
    """`step_worlds` with the worlds split over numba's threads. (A separate entry
    point, so that the single env does not wait for the parallel loop to compile; and
    the parallel loop is here, not in the physics: numba's cache crashes a cached
    caller of a parallel function from another module, numba issue 8578.)"""
    if not np.isfinite(actions).all():
        return False
    inputs = _task_step_inputs(task_buffers, world_inputs)
    _step_each_in_parallel(actions, positions, velocities, *inputs, full, observations)
    return True


@njit(cache=True, inline="always")
def _task_step_inputs(task_buffers, world_inputs):
    """(Squishy, Episodes, Drive, Programs, substeps, h, Model, Workspace): what
    `step_world` takes from the packed buffers of the task and of its world."""
    token = _in_compiled_code()
    squishy, e, drive = _unpacked_task(task_buffers, token)
    substeps, h, buffers = world_inputs
    programs, m, work = _step_inputs(buffers, token)
    return squishy, e, drive, programs, substeps, h, m, work


@njit(cache=True, parallel=True)
def _step_each_in_parallel(actions, positions, velocities, squishy, e, drive, programs,
                           substeps, h, m, work, full, observations) -> None:  # fmt: skip
    # Worlds are independent, so each thread's arithmetic is exactly the serial one's.
    # (Tuples come one by one: a parallel loop takes no nested tuple.) prange's index is
    # unsigned: as int64 it calls the serial loop's `step_world`, not a second compile.
    for w in prange(positions.shape[0]):
        step_world(np.int64(w), actions, positions, velocities, squishy, e, drive, programs,
                   substeps, h, m, work, full, observations)  # fmt: skip


@njit(cache=True)
def step_world(w, actions, positions, velocities, squishy, e, drive, programs, substeps, h, m,
               work, full, observations) -> None:  # fmt: skip
    """One task step of world `w`, the stages in order: forces from the actions ->
    physics -> judge the step (reward, episode end) -> observe."""
    write_control(w, actions, squishy, drive)
    _advance_world(w, programs, substeps, h, positions, velocities, drive.control, m, work)
    judge_step(w, positions, velocities, drive.actions, squishy, drive.pad_x, e, m)
    observe_world(w, positions, velocities, squishy, drive, full, observations)


@njit(cache=True)
def judge_step(w, positions, velocities, actions, squishy, pad_x, e, m) -> None:
    """After the physics step: update world `w`'s episode state and write its reward.

    The reward, in one place: 10 (phi' - phi) - 0.05 mean(a^2); at the first touchdown
    -0.5 per m/s of impact speed; on settling +10 max(0, 1 - impact / 6 m/s) on the pad
    or -5 off it; -5 instead of all that when the physics is unstable.
    """
    cx, cy, vx, vy, touching, strain, finite = measure(positions, velocities, w, squishy, pad_x[w])
    # Any body inside out, the squishy or another: the world's physics is no longer sound.
    e.unstable[w] = not finite or inverted_bodies(positions[w], m) > 0
    if e.unstable[w]:
        e.reward[w] = OFF_PAD_PENALTY
        e.settled[w] = e.success[w] = False
        e.peak_strain[w] = max(e.peak_strain[w], strain)
        return
    first_touch = touching and not e.touched_down[w]
    if first_touch:
        e.impact_speed[w] = np.sqrt(e.centroid_velocity[w, 0] ** 2 + e.centroid_velocity[w, 1] ** 2)
        e.touched_down[w] = True
    resting = touching and np.sqrt(vx * vx + vy * vy) < SETTLE_SPEED
    e.settled_steps[w] = e.settled_steps[w] + 1 if resting else 0
    e.settled[w] = e.settled_steps[w] >= SETTLE_STEPS
    e.peak_strain[w] = max(e.peak_strain[w], strain)
    e.centroid[w, 0], e.centroid[w, 1] = cx, cy
    e.centroid_velocity[w, 0], e.centroid_velocity[w, 1] = vx, vy

    phi = potential(cx, cy, pad_x[w], squishy)
    reward = SHAPING_SCALE * (phi - e.potential[w])
    e.potential[w] = phi
    effort = 0.0
    for a in range(actions.shape[1]):
        effort += actions[w, a] ** 2
    reward -= CONTROL_COST * effort / actions.shape[1]
    if first_touch:
        reward -= IMPACT_PENALTY * min(e.impact_speed[w], MAX_TOUCHDOWN_SPEED)
    e.landing_error[w] = abs(cx - pad_x[w])
    on_pad = e.landing_error[w] <= PAD_WIDTH / 2
    e.success[w] = e.settled[w] and on_pad and e.impact_speed[w] <= SAFE_IMPACT_SPEED
    if e.settled[w]:
        if on_pad:
            reward += LANDING_BONUS * min(max(1.0 - e.impact_speed[w] / MAX_IMPACT_SPEED, 0.0), 1.0)
        else:
            reward += OFF_PAD_PENALTY
    e.reward[w] = reward


@njit(cache=True)
def write_control(w, actions, squishy, drive) -> None:
    """World `w`'s control forces, N, into `drive.control` (N, P, 2) from `actions`
    clipped to [-1, 1] (written to `drive.actions`): (N, 2), one force shared by the
    squishy's points, or (N, 2 n), one per point; each point gets its share of
    `drive.max_force` (N) per axis, plus its share of the wind."""
    clipped, control = drive.actions, drive.control
    for a in range(actions.shape[1]):
        clipped[w, a] = _bounded(actions[w, a])
    n = squishy.stop - squishy.start
    per_point = drive.max_force / n
    shared = actions.shape[1] == 2
    for k in range(n):
        a = 0 if shared else 2 * k
        control[w, squishy.start + k, 0] = clipped[w, a] * per_point + drive.wind[w] / n
        control[w, squishy.start + k, 1] = clipped[w, a + 1] * per_point


@njit(cache=True)
def write_observations(positions, velocities, task_buffers, full, out) -> None:
    """The observation of every world into `out` (N, obs_dim) float32 (`observe_world`)."""
    squishy, _, drive = _unpacked_task(task_buffers, _in_compiled_code())
    for w in range(positions.shape[0]):
        observe_world(w, positions, velocities, squishy, drive, full, out)


@njit(cache=True)
def observe_world(w, positions, velocities, squishy, drive, full, out) -> None:
    """World `w`'s observation into `out[w]` (obs_dim,) float32: positions scaled to
    [-1, 1] over the arena, then (if `full`) velocities / VELOCITY_SCALE and the pad's
    x and width; clipped to [-1, 1], non-finite values as 0 (or +-1 for infinities)."""
    pad_x, arena = drive.pad_x, drive.arena
    k = 0
    for p in range(squishy.start, squishy.stop):
        for d in range(2):
            out[w, k] = _bounded(positions[w, p, d] / arena[d] * 2.0 - 1.0)
            k += 1
    if full:
        for p in range(squishy.start, squishy.stop):
            for d in range(2):
                out[w, k] = _bounded(velocities[w, p, d] / VELOCITY_SCALE)
                k += 1
        out[w, k] = _bounded(pad_x[w] / arena[0] * 2.0 - 1.0)
        out[w, k + 1] = PAD_WIDTH / arena[0]


@njit(cache=True)
def _bounded(value: float) -> float:
    """`value` clipped to [-1, 1]; NaN as 0."""
    if np.isnan(value):
        return 0.0
    return min(1.0, max(-1.0, value))


def _is_number(value: Any) -> bool:
    """A real number (NumPy scalars included), but not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _reset_options(options: Mapping | None, width: float) -> dict[str, Any]:
    """The validated `reset` options that fix part of the starting state."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(
            "reset options must be a dict (keys spawn_x, spawn_velocity, pad_x) or None, got "
            f"{type(options).__name__} {options!r:.80}"
        )
    options = {k: v for k, v in (options or {}).items() if k != "reset_mask"}
    unknown = sorted(set(options) - {"spawn_x", "spawn_velocity", "pad_x"}, key=repr)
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
