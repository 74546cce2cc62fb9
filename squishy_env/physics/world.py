"""A batch of worlds and its step: a list of stages built once from the scene.

One step of `dt` seconds is `substeps` repetitions of

    forces (the scene's force stages) -> integrator -> contacts (the scene's contact stages)

compiled into one call over all worlds. Stages a scene does not declare are not in the
programs at all, so they cost nothing; `World.stages` names what runs, in order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from squishy_env.physics.contacts import (
    CONTACT_STAGES,
    ContactBuffers,
    contact_buffers,
    resolve_contacts,
)
from squishy_env.physics.forces import FORCE_STAGES
from squishy_env.physics.health import (
    energies,
    health_figures,
    world_is_finite,
    world_penetration,
)
from squishy_env.physics.integrators import SCRATCH_SLOTS, integrate, integrator_code
from squishy_env.physics.model import Layout, Model
from squishy_env.physics.state import State

PARALLEL_MIN_WORLDS = 4
"""Below this many worlds the thread pool costs more than it saves."""


class Programs(NamedTuple):
    """What one substep runs: codes from FORCE_STAGES, INTEGRATORS and CONTACT_STAGES."""

    forces: np.ndarray
    integrator: int
    contacts: np.ndarray


@njit(cache=True)
def advance_world(w, programs, substeps, h, x, v, control, m, work) -> None:
    """Advance world `w` by `substeps` substeps of `h` seconds."""
    for _ in range(substeps):
        work.substep_start_positions[w][:] = x[w]
        work.substep_start_velocities[w][:] = v[w]
        integrate(
            programs.integrator,
            programs.forces,
            x[w],
            v[w],
            control[w],
            m,
            work.forces[w],
            work.scratch[w],
            h,
        )
        work.contact_counts[w] = resolve_contacts(
            programs.contacts,
            x[w],
            work.substep_start_positions[w],
            v[w],
            work.substep_start_velocities[w],
            m,
            work.static_vertices[w],
            work.static_boxes[w],
            work.loops[w],
            work.start_loops[w],
            work.body_boxes[w],
            work.contact_ints[w],
            work.contact_floats[w],
            h,
        )
    # Health after the step, for free (no second call from Python).
    depth = 0.0
    if world_is_finite(x[w], v[w]):
        depth = world_penetration(
            x[w],
            m,
            work.static_vertices[w],
            work.static_boxes[w],
            work.loops[w],
            work.body_boxes[w],
        )
    work.penetration[w] = depth


@njit(cache=True)
def advance_serial(programs, substeps, h, x, v, control, m, work) -> None:
    for w in range(x.shape[0]):
        advance_world(w, programs, substeps, h, x, v, control, m, work)


@njit(cache=True, parallel=True)
def advance_parallel(programs, substeps, h, x, v, control, m, work) -> None:
    # Worlds are independent, so each thread's arithmetic is exactly the serial one's.
    for w in prange(x.shape[0]):
        advance_world(w, programs, substeps, h, x, v, control, m, work)


class Workspace(NamedTuple):
    """Per-world arrays the step reads and writes besides the state."""

    forces: np.ndarray
    """N, (worlds, points, 2): the force buffer."""
    scratch: np.ndarray
    """(worlds, SCRATCH_SLOTS, points, 2): integrator work space."""
    substep_start_positions: np.ndarray
    """m, (worlds, points, 2): positions before the substep, for continuous detection."""
    substep_start_velocities: np.ndarray
    """m/s, (worlds, points, 2): velocities before the substep, for restitution."""
    static_vertices: np.ndarray
    """m, (worlds, V, 2): each world's placement of the static colliders."""
    static_boxes: np.ndarray
    """m, (worlds, C, 4): their bounding boxes."""
    # The contact stages' arrays, flat here because numba's parallel loop does not
    # take nested tuples; see `ContactBuffers` for their meaning.
    loops: np.ndarray
    start_loops: np.ndarray
    body_boxes: np.ndarray
    contact_ints: np.ndarray
    contact_floats: np.ndarray
    contact_counts: np.ndarray
    penetration: np.ndarray
    """m, (worlds,): `health.world_penetration` after the last step."""


class World:
    """`num_worlds` copies of one scene, stepped together.

    Args:
        model: the fixed arrays (see `Model`).
        layout: names and initial configuration of the bodies.
        effects: the effects to simulate, names from FORCE_STAGES and CONTACT_STAGES.
        integrator: a name from `integrators.INTEGRATORS`.
        dt: seconds per `step`.
        substeps: integrator substeps per `step` (each of dt / substeps seconds).
        num_worlds: batch size.
    """

    def __init__(
        self,
        model: Model,
        layout: Layout,
        effects: tuple[str, ...],
        integrator: str,
        dt: float,
        substeps: int,
        num_worlds: int = 1,
    ) -> None:
        unknown = [e for e in effects if e not in FORCE_STAGES and e not in CONTACT_STAGES]
        if unknown:
            valid = sorted([*FORCE_STAGES, *CONTACT_STAGES])
            raise ValueError(f"unknown effects {unknown}; valid effects: {valid}")
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be >= 1, got {num_worlds}")
        self.model = model
        self.layout = layout
        self.integrator = integrator
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.num_worlds = int(num_worlds)
        force_names = [e for e in FORCE_STAGES if e in effects]
        contact_names = [e for e in CONTACT_STAGES if e in effects]
        self.programs = Programs(
            forces=np.array([FORCE_STAGES[e] for e in force_names], dtype=np.int64),
            integrator=integrator_code(integrator),
            contacts=np.array([CONTACT_STAGES[e] for e in contact_names], dtype=np.int64),
        )
        self.stages: tuple[str, ...] = (*force_names, integrator, *contact_names)
        """The stages one substep runs, in order."""
        shape = (num_worlds, model.num_points, 2)
        self._zero_control = np.zeros(shape)
        contacts = contact_buffers(model, num_worlds)
        self.work = Workspace(
            forces=np.zeros(shape),
            scratch=np.zeros((num_worlds, SCRATCH_SLOTS, model.num_points, 2)),
            substep_start_positions=np.zeros(shape),
            substep_start_velocities=np.zeros(shape),
            static_vertices=np.tile(model.static_vertices, (num_worlds, 1, 1)),
            static_boxes=np.tile(model.static_boxes, (num_worlds, 1, 1)),
            loops=contacts.loops,
            start_loops=contacts.start_loops,
            body_boxes=contacts.body_boxes,
            contact_ints=contacts.ints,
            contact_floats=contacts.floats,
            contact_counts=contacts.counts,
            penetration=np.zeros(num_worlds),
        )
        self._advance = advance_parallel if num_worlds >= PARALLEL_MIN_WORLDS else advance_serial

    @property
    def contacts(self) -> ContactBuffers:
        """The last substep's contacts per world (read-only for callers)."""
        w = self.work
        return ContactBuffers(
            w.loops, w.start_loops, w.body_boxes, w.contact_ints, w.contact_floats,
            w.contact_counts,
        )  # fmt: skip

    def static_polygon(self, world: int, collider: int) -> np.ndarray:
        """m, (k, 2): collider number `collider` as placed in world `world`."""
        start, stop = self.model.static_ranges[collider]
        return self.work.static_vertices[world, start:stop]

    def place_static(self, world: int, collider: int, center: tuple[float, float]) -> None:
        """Move static collider `collider` of world `world` so that the mean of its
        vertices is at `center` (m). Its shape is the scene's; only the place changes."""
        start, stop = self.model.static_ranges[collider]
        reference = self.model.static_vertices[start:stop]
        placed = reference - reference.mean(axis=0) + np.asarray(center, dtype=np.float64)
        self.work.static_vertices[world, start:stop] = placed
        self.work.static_boxes[world, collider] = (*placed.min(axis=0), *placed.max(axis=0))

    @property
    def substep(self) -> float:
        """Seconds per integrator substep."""
        return self.dt / self.substeps

    def initial_state(self) -> State:
        """Every world at the scene's initial positions and velocities."""
        tile = (self.num_worlds, 1, 1)
        return State(
            np.tile(self.layout.initial_positions, tile),
            np.tile(self.layout.initial_velocities, tile),
        )

    def health(self, state: State) -> dict[str, np.ndarray]:
        """Health figures of every world, (worlds,) arrays, reported rather than printed:

        - "finite": every position and velocity is finite;
        - "max_penetration": m, the deepest any outline point lies inside a static
          collider or another body (0 for a non-finite world);
        - "inverted_bodies": how many bodies have an outline of signed area <= 0;
        - "unstable": not finite, or some body inverted.
        """
        finite, depth, inverted = health_figures(
            np.ascontiguousarray(state.positions),
            np.ascontiguousarray(state.velocities),
            self.model,
            self.work.static_vertices,
            self.work.static_boxes,
        )
        return {
            "finite": finite,
            "max_penetration": depth,
            "inverted_bodies": inverted,
            "unstable": ~finite | (inverted > 0),
        }

    @property
    def penetration(self) -> np.ndarray:
        """m, (worlds,): the deepest penetration at the end of the last `step` (0 before
        the first step, and for a world whose state is not finite); see `health`."""
        return self.work.penetration

    def energy(self, state: State) -> dict[str, np.ndarray]:
        """Mechanical energy of every world, J, (worlds,) arrays; see `health.energies`."""
        return energies(self.model, self.stages, state.positions, state.velocities)

    def step(self, state: State, control: np.ndarray | None = None) -> None:
        """Advance `state` in place by `dt` seconds.

        control: external force on every point, N, shape (worlds, points, 2), held for
            the whole step; needs the "control" effect. None means no force.
        """
        expected = (self.num_worlds, self.model.num_points, 2)
        if state.positions.shape != expected or state.velocities.shape != expected:
            raise ValueError(
                f"state arrays must have shape {expected}, got positions "
                f"{state.positions.shape} and velocities {state.velocities.shape}"
            )
        if control is None:
            control = self._zero_control
        else:
            if "control" not in self.stages:
                raise ValueError("control given, but the scene does not declare 'control'")
            if control.shape != expected:
                raise ValueError(f"control must have shape {expected}, got {control.shape}")
            if not np.isfinite(control).all():
                raise ValueError("control contains non-finite values")
            control = np.ascontiguousarray(control, dtype=np.float64)
        self._advance(
            self.programs,
            self.substeps,
            self.substep,
            state.positions,
            state.velocities,
            control,
            self.model,
            self.work,
        )
