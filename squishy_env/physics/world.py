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
def advance_world(w, programs, substeps, h, x, v, control, m, forces, scratch, cb) -> None:
    """Advance world `w` by `substeps` substeps of `h` seconds."""
    for _ in range(substeps):
        integrate(
            programs.integrator,
            programs.forces,
            x[w],
            v[w],
            control[w],
            m,
            forces[w],
            scratch[w],
            h,
        )
        cb.counts[w] = resolve_contacts(
            programs.contacts,
            x[w],
            v[w],
            m,
            cb.loops[w],
            cb.body_boxes[w],
            cb.ints[w],
            cb.floats[w],
        )


@njit(cache=True)
def advance_serial(programs, substeps, h, x, v, control, m, forces, scratch, cb) -> None:
    for w in range(x.shape[0]):
        advance_world(w, programs, substeps, h, x, v, control, m, forces, scratch, cb)


@njit(cache=True, parallel=True)
def advance_parallel(programs, substeps, h, x, v, control, m, forces, scratch, cb) -> None:
    # Worlds are independent, so each thread's arithmetic is exactly the serial one's.
    for w in prange(x.shape[0]):
        advance_world(w, programs, substeps, h, x, v, control, m, forces, scratch, cb)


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
        self._forces = np.zeros(shape)
        self._scratch = np.zeros((num_worlds, SCRATCH_SLOTS, model.num_points, 2))
        self._zero_control = np.zeros(shape)
        self.contacts: ContactBuffers = contact_buffers(model, num_worlds)
        """The last substep's contacts per world (read-only for callers)."""
        self._advance = advance_parallel if num_worlds >= PARALLEL_MIN_WORLDS else advance_serial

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
            self._forces,
            self._scratch,
            self.contacts,
        )
