"""A batch of worlds and its step: a list of stages built once from the scene.

One step of `dt` seconds is `substeps` repetitions of

    forces (the scene's force stages) -> integrator -> contacts (the scene's contact stages)

(with implicit Euler, then the contacts' corrections spread through its system),
compiled into one call over all worlds. Stages a scene does not declare are not in the
programs at all, so they cost nothing; `World.stages` names what runs, in order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import carray, njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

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
from squishy_env.physics.integrators import (
    IMPLICIT_EULER,
    POSITIONS_BEFORE_CONTACTS,
    SCRATCH_SLOTS,
    integrate,
    integrator_code,
    spread_contact_corrections,
)
from squishy_env.physics.model import Layout, Model
from squishy_env.physics.packing import array2, array3, array4, pack, scalar, vector
from squishy_env.physics.state import State

PARALLEL_MIN_WORLDS = 4
"""Below this many worlds the thread pool costs more than it saves."""


# --- arrays without reference counts -------------------------------------------------
# numba updates the reference count of every array a compiled function receives, on
# entry and on exit, with an atomic instruction. The step's stages are many small
# functions taking the 24 arrays of `Model`, so those updates were more than half of
# a step's time (and, on shared arrays, made both threads contend). Inside a step the
# arrays are therefore uncounted views: the same memory, without a reference count;
# `World` and `State` own the arrays and outlive the call. A call that neither numba
# nor LLVM inlines still pays for every array it is passed (about 150 ns for the 24 of
# `Model`, measured in a compiled loop), so the dispatching stages of every substep
# (the integrator switch, the default integrators, the force and contact programs)
# and the static-contact and area-floor stages are inlined into the step, and
# friction takes only the inverse masses. (Inlining the body-contact stage as well
# made the two-body scenes slower.)


@intrinsic
def _address_as_pointer(typingctx, address):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(address), codegen


@njit(cache=True)
def uncounted(a: np.ndarray) -> np.ndarray:
    """A view of the C-contiguous array `a` that numba does not reference-count."""
    if not a.flags.c_contiguous:
        raise ValueError("the step's arrays must be C-contiguous")
    return carray(_address_as_pointer(a.ctypes.data), a.shape, a.dtype)


@njit(cache=True)
def all_finite(a: np.ndarray) -> bool:
    """Whether every entry of `a` is finite: compiled, as NumPy's call overhead on the
    step's small arrays is several times the check itself."""
    return np.isfinite(a).all()


class Programs(NamedTuple):
    """What one substep runs: codes from FORCE_STAGES, INTEGRATORS and CONTACT_STAGES."""

    forces: np.ndarray
    integrator: int
    contacts: np.ndarray
    travel: float
    """m: in a scene with contacts, the most a point may move in one piece of a substep
    (TRAVEL_FRACTION of the smallest body's size; see `travel_pieces`)."""


TRAVEL_FRACTION = 0.05
"""In a scene with contacts no point moves more than this fraction of the smallest
body's size per (piece of a) substep."""

MAX_TRAVEL_PIECES = 64
"""At most this many pieces per substep (a point at 100 m/s in a 1/30 s substep moves
3.3 m: a 0.5 m body's tenth in 64 pieces)."""


def smallest_body_size(m: Model) -> float:
    """m: twice the smallest body's largest rest offset from its centre (inf with no
    bodies)."""
    q = m.point_rest_offsets
    sizes = [2.0 * np.sqrt((q[a:b, 0] * q[a:b, 0] + q[a:b, 1] * q[a:b, 1]).max(initial=0.0))
             for a, b in m.body_point_ranges]  # fmt: skip
    return min(sizes, default=np.inf)


@njit(cache=True, inline="always")
def travel_pieces(v: np.ndarray, h: float, travel: float) -> int:
    """Pieces a substep of h s is cut into so that no point, at its speed in v (P, 2),
    moves more than `travel` m in one piece."""
    fastest2 = 0.0
    for p in range(v.shape[0]):
        fastest2 = max(fastest2, v[p, 0] * v[p, 0] + v[p, 1] * v[p, 1])
    pieces = np.sqrt(fastest2) * h / travel
    if not pieces > 1.0:  # also a NaN speed, or no bodies (travel inf)
        return 1
    if not pieces < MAX_TRAVEL_PIECES:
        return MAX_TRAVEL_PIECES
    return int(np.ceil(pieces))


@njit(cache=True, inline="always")
def copy_points(destination: np.ndarray, source: np.ndarray) -> None:
    """destination[:] = source for (P, 2) arrays, written as a loop: numba's slice
    assignment costs about five times as much on arrays this small."""
    for p in range(source.shape[0]):
        destination[p, 0] = source[p, 0]
        destination[p, 1] = source[p, 1]


@njit(cache=True)
def advance_world(w, programs, substeps, h, x, v, control, m, work) -> None:
    """Advance world `w` by `substeps` substeps of `h` seconds."""
    xw, vw, fw = uncounted(x[w]), uncounted(v[w]), uncounted(work.forces[w])
    start_x = uncounted(work.substep_start_positions[w])
    start_v = uncounted(work.substep_start_velocities[w])
    vertices, boxes = uncounted(work.static_vertices[w]), uncounted(work.static_boxes[w])
    loop, start_loop = uncounted(work.loops[w]), uncounted(work.start_loops[w])
    body_boxes, ints = uncounted(work.body_boxes[w]), uncounted(work.contact_ints[w])
    floats, scratch = uncounted(work.contact_floats[w]), uncounted(work.scratch[w])
    controls = uncounted(control[w])
    forces, contacts = uncounted(programs.forces), uncounted(programs.contacts)
    implicit = programs.integrator == IMPLICIT_EULER
    for _ in range(substeps):
        # A point that travels a large part of a body's size in one substep is found
        # deep inside what it hits; the correction that puts it back stores energy in
        # the springs next to it, more the deeper it went (implicit Euler passes it on
        # through its system linearised at the substep's end), and a bouncy contact
        # returns that energy. So such a substep runs as several shorter ones.
        pieces = 1
        if contacts.shape[0] > 0:
            pieces = travel_pieces(vw, h, programs.travel)
        piece = h / pieces
        for _ in range(pieces):
            copy_points(start_x, xw)
            copy_points(start_v, vw)
            integrate(programs.integrator, forces, xw, vw, controls, m, fw, scratch, piece)
            if implicit:
                copy_points(scratch[POSITIONS_BEFORE_CONTACTS], xw)
            work.contact_counts[w] = resolve_contacts(
                contacts, xw, start_x, vw, start_v, m, vertices, boxes, loop, start_loop,
                body_boxes, ints, floats, piece,
            )  # fmt: skip
            if implicit:
                spread_contact_corrections(forces, xw, vw, m, scratch, piece)
    # Health after the step, for free (no second call from Python).
    depth = 0.0
    if world_is_finite(xw, vw):
        depth = world_penetration(xw, m, vertices, boxes, loop, body_boxes)
    work.penetration[w] = depth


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


MODEL_ROW = len(Programs._fields)
"""A world packs its Programs, Model and Workspace in that order: the table row of
Model's first field, and of Workspace's."""
WORK_ROW = MODEL_ROW + len(Model._fields)


@njit(cache=True, inline="always")
def unpacked_model(floats, ints, table) -> Model:
    """`Model` from a world's packed buffers (`World.compiled_inputs`), its arrays
    views of them (tests check that each field comes back unchanged)."""
    return Model(
        vector(floats, table, MODEL_ROW + 0),  # point_inverse_masses
        vector(floats, table, MODEL_ROW + 1),  # point_masses
        array2(ints, table, MODEL_ROW + 2),  # spring_points
        vector(floats, table, MODEL_ROW + 3),  # spring_rest_lengths
        vector(floats, table, MODEL_ROW + 4),  # spring_stiffness
        vector(floats, table, MODEL_ROW + 5),  # spring_damping
        array2(ints, table, MODEL_ROW + 6),  # body_point_ranges
        array2(ints, table, MODEL_ROW + 7),  # body_outline_ranges
        vector(ints, table, MODEL_ROW + 8),  # outline_points
        vector(floats, table, MODEL_ROW + 9),  # body_restitution
        vector(floats, table, MODEL_ROW + 10),  # body_friction
        vector(floats, table, MODEL_ROW + 11),  # body_gas_constants
        vector(floats, table, MODEL_ROW + 12),  # body_min_areas
        array2(floats, table, MODEL_ROW + 13),  # static_vertices
        array2(ints, table, MODEL_ROW + 14),  # static_ranges
        array2(floats, table, MODEL_ROW + 15),  # static_boxes
        vector(floats, table, MODEL_ROW + 16),  # static_restitution
        vector(floats, table, MODEL_ROW + 17),  # static_friction
        vector(floats, table, MODEL_ROW + 18),  # gravity
        scalar(floats, table, MODEL_ROW + 19),  # drag
        scalar(floats, table, MODEL_ROW + 20),  # restitution_threshold
        vector(floats, table, MODEL_ROW + 21),  # body_shape_stiffness
        vector(floats, table, MODEL_ROW + 22),  # body_area_floors
        array2(floats, table, MODEL_ROW + 23),  # point_rest_offsets
    )


@njit(cache=True, inline="always")
def unpacked_workspace(floats, ints, table) -> Workspace:
    """`Workspace` from a world's packed buffers, as `unpacked_model`."""
    return Workspace(
        array3(floats, table, WORK_ROW + 0),  # forces
        array4(floats, table, WORK_ROW + 1),  # scratch
        array3(floats, table, WORK_ROW + 2),  # substep_start_positions
        array3(floats, table, WORK_ROW + 3),  # substep_start_velocities
        array3(floats, table, WORK_ROW + 4),  # static_vertices
        array3(floats, table, WORK_ROW + 5),  # static_boxes
        array3(floats, table, WORK_ROW + 6),  # loops
        array3(floats, table, WORK_ROW + 7),  # start_loops
        array3(floats, table, WORK_ROW + 8),  # body_boxes
        array3(ints, table, WORK_ROW + 9),  # contact_ints
        array3(floats, table, WORK_ROW + 10),  # contact_floats
        vector(ints, table, WORK_ROW + 11),  # contact_counts
        vector(floats, table, WORK_ROW + 12),  # penetration
    )


@njit(cache=True, inline="always")
def unpacked_programs(floats, ints, table) -> Programs:
    """`Programs` from a world's packed buffers, as `unpacked_model`."""
    return Programs(
        vector(ints, table, 0), scalar(ints, table, 1), vector(ints, table, 2),
        scalar(floats, table, 3),
    )  # fmt: skip


@njit(cache=True, inline="always")
def step_inputs(buffers):
    """(Programs, Model, Workspace) from a world's packed buffers (a plain tuple; see
    `packing`), every array an uncounted view of them."""
    floats, ints, table = uncounted(buffers[0]), uncounted(buffers[1]), buffers[3]
    return (
        unpacked_programs(floats, ints, table),
        unpacked_model(floats, ints, table),
        unpacked_workspace(floats, ints, table),
    )


@njit(cache=True, parallel=True)
def _advance_each_in_parallel(programs, substeps, h, x, v, control, m, work) -> None:
    # Worlds are independent, so each thread's arithmetic is exactly the serial one's.
    for w in prange(x.shape[0]):
        advance_world(w, programs, substeps, h, x, v, control, m, work)


@njit(cache=True)
def advance(x, v, control, inputs) -> None:
    """Advance every world of a batch by one step, one after another: positions `x`
    (m) and velocities `v` (m/s), (worlds, P, 2), in place, under `control` (N, same
    shape). `inputs` is a world's `compiled_inputs`: (substeps, substep h in s, the
    buffers of its packed `Programs`, `Model` and `Workspace`), see `step_inputs`.

    `World.step` checks its arguments and calls this or `advance_in_parallel` (two
    entry points, so that a one-world user does not wait for the parallel loop to
    compile: about 35 s cold). Compiled code of another module that steps worlds
    itself calls `advance_world` in its own loop instead (the task does): numba's
    on-disk cache crashes a cached function that calls a parallel one from another
    module (numba issue 8578).
    """
    substeps, h, buffers = inputs
    programs, m, work = step_inputs(buffers)
    for w in range(x.shape[0]):
        advance_world(w, programs, substeps, h, x, v, control, m, work)


@njit(cache=True)
def advance_in_parallel(x, v, control, inputs) -> None:
    """`advance` with the worlds split over numba's threads."""
    substeps, h, buffers = inputs
    programs, m, work = step_inputs(buffers)
    _advance_each_in_parallel(programs, substeps, h, x, v, control, m, work)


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
        self.layout = layout
        self.integrator = integrator
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.num_worlds = int(num_worlds)
        force_names = [e for e in FORCE_STAGES if e in effects]
        contact_names = [e for e in CONTACT_STAGES if e in effects]
        programs = Programs(
            forces=np.array([FORCE_STAGES[e] for e in force_names], dtype=np.int64),
            integrator=integrator_code(integrator),
            contacts=np.array([CONTACT_STAGES[e] for e in contact_names], dtype=np.int64),
            travel=smallest_body_size(model) * TRAVEL_FRACTION,
        )
        self.stages: tuple[str, ...] = (*force_names, integrator, *contact_names)
        """The stages one substep runs, in order."""
        shape = (num_worlds, model.num_points, 2)
        self._zero_control = np.zeros(shape)
        contacts = contact_buffers(model, num_worlds)
        workspace = Workspace(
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
        # Programs, Model and Workspace as views of the buffers the step is passed.
        (self.programs, self.model, self.work), packed = pack(programs, model, workspace)
        self.compiled_inputs = (self.substeps, self.substep, tuple(packed))
        """What `advance` takes besides the state and control, for compiled callers
        (plain tuples: numba checks a named tuple's type on a slow path)."""
        self.parallel = num_worlds >= PARALLEL_MIN_WORLDS
        """Whether a step splits the worlds over numba's threads."""
        self._advance = advance_in_parallel if self.parallel else advance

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
        for name, array in (("positions", state.positions), ("velocities", state.velocities)):
            if array.dtype != np.float64 or not array.flags.c_contiguous:
                raise ValueError(f"state {name} must be a C-contiguous float64 array")
        if control is None:
            control = self._zero_control
        else:
            if "control" not in self.stages:
                raise ValueError("control given, but the scene does not declare 'control'")
            if control.shape != expected:
                raise ValueError(f"control must have shape {expected}, got {control.shape}")
            control = np.ascontiguousarray(control, dtype=np.float64)
            if not all_finite(control):
                raise ValueError("control contains non-finite values")
        self._advance(state.positions, state.velocities, control, self.compiled_inputs)
