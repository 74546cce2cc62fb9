"""A batch of worlds and its step: a list of stages built once from the scene.

One step of `dt` seconds is `substeps` repetitions of

    forces (the scene's force stages) -> integrator -> contacts (the scene's contact stages)

(with implicit Euler, then the contacts' corrections spread through its system); the
contacts that go on touching push back inside the next substep's force evaluations
(`contacts.hold_contacts`), compiled into one call over all worlds. Stages a scene does
not declare are not in the programs at all, so they cost nothing; `World.stages` names
what runs, in order.

The boundary into compiled code: the compiled step indexes without bounds checks and
writes its arrays in place, so `World` checks everything it hands over (the model's
dtypes, shapes and index ranges once, at construction; the state and control at every
`step`), and the model's arrays are read-only once built. Inside the step the arrays
are uncounted views (`_uncounted`, below), and their lifetime rule is: an uncounted
view is valid only while its owner array lives, so it never leaves a compiled call.
`_uncounted`, `_step_inputs` and `World._compiled_inputs` are private for that reason,
and their one sanctioned caller outside this module is the task's compiled step
(`squishy_env.task`), which steps worlds itself. A function that returns uncounted views
takes a token that only compiled code can make (`_in_compiled_code()`), so a call from
Python is refused instead of returning views that can outlive their owner.
"""

from __future__ import annotations

import numbers
from typing import NamedTuple

import numpy as np
from numba import carray, njit, prange, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic, models, overload, register_model

from squishy_env.physics.contacts import (
    CONTACT_STAGES,
    ContactBuffers,
    contact_buffers,
    resolve_contacts,
)
from squishy_env.physics.forces import FORCE_STAGES
from squishy_env.physics.health import (
    CONTACT_OMEGA_H,
    body_modes,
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
from squishy_env.physics.model import Layout, Model, check_model
from squishy_env.physics.packing import (
    Packed,
    _array2,
    _array3,
    _array4,
    _make_read_only,
    _pack,
    _restore,
    _scalar,
    _vector,
)
from squishy_env.physics.state import State, check_state

PARALLEL_MIN_WORLDS = 4
"""Below this many worlds the thread pool costs more than it saves."""


# --- arrays without reference counts -------------------------------------------------
# numba updates the reference count of every array a compiled function receives, on
# entry and on exit, with an atomic instruction. The step's stages are many small
# functions taking the 24 arrays of `Model`, so those updates were more than half of
# a step's time (and, on shared arrays, made both threads contend). Inside a step the
# arrays are therefore uncounted views: the same memory, without a reference count;
# `World` and `State` own the arrays and outlive the call (the lifetime rule in the
# module docstring). A call that neither numba nor LLVM inlines still pays for every
# array it is passed (about 150 ns for the 24 of `Model`, measured in a compiled loop),
# so the dispatching stages of every substep (the integrator switch, the default
# integrators, the force and contact programs) and the static-contact and area-floor
# stages are inlined into the step, and friction takes only the inverse masses.
# (Inlining the body-contact stage as well made the two-body scenes slower.) What makes
# the views (`_step_inputs`, `task._unpacked_task`) is an inline="always" njit function,
# not an inlined overload: numba 0.68 loses writes made in a loop through a named tuple
# that an inlined overload returned (numba issue 10037), and not inlined it cost about
# 0.7 us a call.


@intrinsic
def _address_as_pointer(typingctx, address):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(address), codegen


class _CompiledCode(types.Dummy):
    """The type of `_in_compiled_code()`: no Python object has it (it cannot be boxed)."""


register_model(_CompiledCode)(models.OpaqueModel)


@intrinsic
def _in_compiled_code(typingctx):
    """A token that only compiled code can make (an intrinsic cannot run in Python):
    functions that return uncounted views take it, so Python cannot call them."""

    def codegen(context, builder, signature, args):
        return context.get_dummy_value()

    return _CompiledCode("compiled code")(), codegen


_COMPILED_ONLY = (
    "for compiled code only: an uncounted view is valid only while its owner array lives, "
    "so it must not leave a compiled call"
)


def _uncounted(a: np.ndarray, token) -> np.ndarray:
    """A view of the C-contiguous, writeable array `a` that numba does not
    reference-count, for compiled code (`token` is `_in_compiled_code()`)."""
    raise TypeError(f"_uncounted is {_COMPILED_ONLY}")


@overload(_uncounted)
def _uncounted_compiled(a, token):
    if not isinstance(token, _CompiledCode):
        raise TypingError(f"_uncounted is {_COMPILED_ONLY}")
    if isinstance(a, types.Array) and not a.mutable:
        # carray makes a writeable view: of read-only memory (a memory map opened
        # read-only, an immutable bytes) a write through it crashes or corrupts.
        raise TypingError("_uncounted: no uncounted view of a read-only array")

    def uncounted(a, token):
        if not a.flags.c_contiguous:
            raise ValueError("the step's arrays must be C-contiguous")
        return carray(_address_as_pointer(a.ctypes.data), a.shape, a.dtype)

    return uncounted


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
    """m: in a scene with collisions (body or static contacts), the most a point may move
    in one piece of a substep (TRAVEL_FRACTION of the smallest body's size; see
    `travel_pieces`); inf without: nothing is cut."""
    hold: int
    """1 if the last substep's contacts push back inside the next one's force
    evaluations (`contacts.hold_contacts`), 0 if not (see `World`)."""


TRAVEL_FRACTION = 0.05
"""In a scene with contacts no point moves more than this fraction of the smallest
body's size per (piece of a) substep."""

MAX_TRAVEL_PIECES = 64
"""At most this many pieces per substep (a point at 100 m/s in a 1/30 s substep moves
3.3 m: a 0.5 m body's tenth in 64 pieces)."""


def contact_forces_predict_the_motion(
    model: Model, layout: Layout, effects: tuple[str, ...], integrator: str, h: float
) -> bool:
    """Whether held contacts (`contacts.hold_contacts`), whose forces come from the
    explicit forces, predict a substep of h s: always under the explicit integrators
    (`Scene.build` keeps their omega h <= CONTACT_OMEGA_H), under implicit Euler only at
    such substeps too; beyond them its contacts are the contact stages' alone."""
    if integrator != "implicit_euler":
        return True
    stiffest = max((mode[0] for mode in body_modes(model, layout, effects, integrator)),
                   default=0.0)  # fmt: skip
    return stiffest * h <= CONTACT_OMEGA_H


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
def _advance_world(w, programs, substeps, h, x, v, control, m, work) -> None:
    """Advance world `w` by `substeps` substeps of `h` seconds."""
    token = _in_compiled_code()
    xw, vw = _uncounted(x[w], token), _uncounted(v[w], token)
    fw, controls = _uncounted(work.forces[w], token), _uncounted(control[w], token)
    start_x = _uncounted(work.substep_start_positions[w], token)
    start_v = _uncounted(work.substep_start_velocities[w], token)
    vertices = _uncounted(work.static_vertices[w], token)
    boxes = _uncounted(work.static_boxes[w], token)
    loop, start_loop = _uncounted(work.loops[w], token), _uncounted(work.start_loops[w], token)
    body_boxes, scratch = _uncounted(work.body_boxes[w], token), _uncounted(work.scratch[w], token)
    ints = _uncounted(work.contact_ints[w], token)
    floats = _uncounted(work.contact_floats[w], token)
    forces, contacts = _uncounted(programs.forces, token), _uncounted(programs.contacts, token)
    implicit = programs.integrator == IMPLICIT_EULER
    for _ in range(substeps):
        # A point that travels a large part of a body's size in one substep is found
        # deep inside what it hits; the correction that puts it back stores energy in
        # the springs next to it, more the deeper it went (implicit Euler passes it on
        # through its system linearised at the substep's end), and a bouncy contact
        # returns that energy. So such a substep runs as several shorter ones.
        pieces = 1
        if programs.travel < np.inf:  # a scene with collisions
            pieces = travel_pieces(vw, h, programs.travel)
        piece = h / pieces
        for _ in range(pieces):
            copy_points(start_x, xw)
            copy_points(start_v, vw)
            held = (ints, floats, work.contact_counts[w] * programs.hold, piece)
            integrate(programs.integrator, forces, xw, vw, controls, m, fw, scratch, piece, held)
            if implicit:
                copy_points(scratch[POSITIONS_BEFORE_CONTACTS], xw)
            work.contact_counts[w] = resolve_contacts(
                contacts, xw, start_x, vw, start_v, m, vertices, boxes, loop, start_loop,
                body_boxes, ints, floats, piece, work.contact_counts[w],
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
def _unpacked_model(floats, ints, table) -> Model:
    """`Model` from a world's packed buffers (`World._compiled_inputs`), its arrays
    views of them (tests check that each field comes back unchanged)."""
    return Model(
        _vector(floats, table, MODEL_ROW + 0),  # point_inverse_masses
        _vector(floats, table, MODEL_ROW + 1),  # point_masses
        _array2(ints, table, MODEL_ROW + 2),  # spring_points
        _vector(floats, table, MODEL_ROW + 3),  # spring_rest_lengths
        _vector(floats, table, MODEL_ROW + 4),  # spring_stiffness
        _vector(floats, table, MODEL_ROW + 5),  # spring_damping
        _array2(ints, table, MODEL_ROW + 6),  # body_point_ranges
        _array2(ints, table, MODEL_ROW + 7),  # body_outline_ranges
        _vector(ints, table, MODEL_ROW + 8),  # outline_points
        _vector(floats, table, MODEL_ROW + 9),  # body_restitution
        _vector(floats, table, MODEL_ROW + 10),  # body_friction
        _vector(floats, table, MODEL_ROW + 11),  # body_gas_constants
        _vector(floats, table, MODEL_ROW + 12),  # body_min_areas
        _array2(floats, table, MODEL_ROW + 13),  # static_vertices
        _array2(ints, table, MODEL_ROW + 14),  # static_ranges
        _array2(floats, table, MODEL_ROW + 15),  # static_boxes
        _vector(floats, table, MODEL_ROW + 16),  # static_restitution
        _vector(floats, table, MODEL_ROW + 17),  # static_friction
        _vector(floats, table, MODEL_ROW + 18),  # gravity
        _scalar(floats, table, MODEL_ROW + 19),  # drag
        _scalar(floats, table, MODEL_ROW + 20),  # restitution_threshold
        _vector(floats, table, MODEL_ROW + 21),  # body_shape_stiffness
        _vector(floats, table, MODEL_ROW + 22),  # body_area_floors
        _array2(floats, table, MODEL_ROW + 23),  # point_rest_offsets
        _vector(floats, table, MODEL_ROW + 24),  # body_rolling_resistance
        _array2(ints, table, MODEL_ROW + 25),  # element_points
        _vector(floats, table, MODEL_ROW + 26),  # element_area_floors
    )


@njit(cache=True, inline="always")
def _unpacked_workspace(floats, ints, table) -> Workspace:
    """`Workspace` from a world's packed buffers, as `_unpacked_model`."""
    return Workspace(
        _array3(floats, table, WORK_ROW + 0),  # forces
        _array4(floats, table, WORK_ROW + 1),  # scratch
        _array3(floats, table, WORK_ROW + 2),  # substep_start_positions
        _array3(floats, table, WORK_ROW + 3),  # substep_start_velocities
        _array3(floats, table, WORK_ROW + 4),  # static_vertices
        _array3(floats, table, WORK_ROW + 5),  # static_boxes
        _array3(floats, table, WORK_ROW + 6),  # loops
        _array3(floats, table, WORK_ROW + 7),  # start_loops
        _array3(floats, table, WORK_ROW + 8),  # body_boxes
        _array3(ints, table, WORK_ROW + 9),  # contact_ints
        _array3(floats, table, WORK_ROW + 10),  # contact_floats
        _vector(ints, table, WORK_ROW + 11),  # contact_counts
        _vector(floats, table, WORK_ROW + 12),  # penetration
    )


@njit(cache=True, inline="always")
def _unpacked_programs(floats, ints, table) -> Programs:
    """`Programs` from a world's packed buffers, as `_unpacked_model`."""
    return Programs(
        _vector(ints, table, 0), _scalar(ints, table, 1), _vector(ints, table, 2),
        _scalar(floats, table, 3), _scalar(ints, table, 4),
    )  # fmt: skip


@njit(cache=True, inline="always")
def _step_inputs(buffers, token):
    """(Programs, Model, Workspace) from a world's packed buffers (a plain tuple; see
    `packing`), every array an uncounted view of them; `token` is `_in_compiled_code()`
    (from Python, numba refuses the call with a `TypingError`)."""
    floats, ints = _uncounted(buffers[0], token), _uncounted(buffers[1], token)
    table = buffers[3]
    return (
        _unpacked_programs(floats, ints, table),
        _unpacked_model(floats, ints, table),
        _unpacked_workspace(floats, ints, table),
    )


@njit(cache=True, parallel=True)
def _advance_each_in_parallel(programs, substeps, h, x, v, control, m, work) -> None:
    # Worlds are independent, so each thread's arithmetic is exactly the serial one's.
    # prange's index is unsigned: as int64 it calls the serial loop's `_advance_world`,
    # not a second compile of the whole step (about 90 s cold).
    for w in prange(x.shape[0]):
        _advance_world(np.int64(w), programs, substeps, h, x, v, control, m, work)


@njit(cache=True)
def _advance(x, v, control, inputs) -> None:
    """Advance every world of a batch by one step, one after another: positions `x`
    (m) and velocities `v` (m/s), (worlds, P, 2), in place, under `control` (N, same
    shape). `inputs` is a world's `_compiled_inputs`: (substeps, substep h in s, the
    buffers of its packed `Programs`, `Model` and `Workspace`), see `_step_inputs`.

    `World.step` checks its arguments and calls this or `_advance_in_parallel` (two
    entry points, so that a one-world user does not wait for the parallel loop to
    compile: about 35 s cold). Compiled code of another module that steps worlds
    itself calls `_advance_world` in its own loop instead (the task does): numba's
    on-disk cache crashes a cached function that calls a parallel one from another
    module (numba issue 8578).
    """
    substeps, h, buffers = inputs
    programs, m, work = _step_inputs(buffers, _in_compiled_code())
    for w in range(x.shape[0]):
        _advance_world(w, programs, substeps, h, x, v, control, m, work)


@njit(cache=True)
def _advance_in_parallel(x, v, control, inputs) -> None:
    """`_advance` with the worlds split over numba's threads."""
    substeps, h, buffers = inputs
    programs, m, work = _step_inputs(buffers, _in_compiled_code())
    _advance_each_in_parallel(programs, substeps, h, x, v, control, m, work)


class World:
    """`num_worlds` copies of one scene, stepped together.

    Args:
        model: the fixed arrays (see `Model`); checked (`model.check_model`) and copied,
            and read-only in `World.model`.
        layout: names and initial configuration of the bodies.
        effects: the effects to simulate, names from FORCE_STAGES and CONTACT_STAGES.
        integrator: a name from `integrators.INTEGRATORS`.
        dt: seconds per `step`.
        substeps: integrator substeps per `step` (each of dt / substeps seconds).
        num_worlds: batch size.

    A copy (`copy.deepcopy`, pickling) is a new world of the same scene and contents
    that steps on exactly like this one, independently of it.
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
        for name, value in (("num_worlds", num_worlds), ("substeps", substeps)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not 0.0 < dt < np.inf:
            raise ValueError(f"dt must be a finite number of seconds > 0, got {dt!r}")
        check_model(model, layout)
        self._arguments = (layout, tuple(effects), integrator, dt, substeps, num_worlds)
        """What a copy is built from, with `model` (`__reduce__`)."""
        self.layout = layout
        self.integrator = integrator
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.num_worlds = int(num_worlds)
        h = self.dt / self.substeps
        force_names = [e for e in FORCE_STAGES if e in effects]
        contact_names = [e for e in CONTACT_STAGES if e in effects]
        programs = Programs(
            forces=np.array([FORCE_STAGES[e] for e in force_names], dtype=np.int64),
            integrator=integrator_code(integrator),
            contacts=np.array([CONTACT_STAGES[e] for e in contact_names], dtype=np.int64),
            travel=smallest_body_size(model) * TRAVEL_FRACTION
            if {"body_contacts", "static_contacts"} & set(effects)
            else np.inf,
            hold=int(contact_forces_predict_the_motion(model, layout, effects, integrator, h)),
        )
        self.stages: tuple[str, ...] = (*force_names, integrator, *contact_names)
        """The stages one substep runs, in order."""
        shape = (self.num_worlds, model.num_points, 2)
        self._state_shape = shape
        """(worlds, points, 2): what `step` takes (not from `model`, which a user can
        replace: the compiled step reads the packed copy)."""
        self._zero_control = np.zeros(shape)
        contacts = contact_buffers(model, self.num_worlds)
        workspace = Workspace(
            forces=np.zeros(shape),
            scratch=np.zeros((self.num_worlds, SCRATCH_SLOTS, model.num_points, 2)),
            substep_start_positions=np.zeros(shape),
            substep_start_velocities=np.zeros(shape),
            static_vertices=np.tile(model.static_vertices, (self.num_worlds, 1, 1)),
            static_boxes=np.tile(model.static_boxes, (self.num_worlds, 1, 1)),
            loops=contacts.loops,
            start_loops=contacts.start_loops,
            body_boxes=contacts.body_boxes,
            contact_ints=contacts.ints,
            contact_floats=contacts.floats,
            contact_counts=contacts.counts,
            penetration=np.zeros(self.num_worlds),
        )
        # Programs, Model and Workspace as views of the buffers the step is passed.
        (self.programs, self._model, self.work), self._packed = _pack(programs, model, workspace)
        _make_read_only(self.programs)
        _make_read_only(self._model)
        self._compiled_inputs = (self.substeps, self.substep, tuple(self._packed))
        """What `_advance` takes besides the state and control, for the compiled step
        here and in the task (plain tuples: numba checks a named tuple's type on a slow
        path). Private: see the module docstring."""
        self.parallel = self.num_worlds >= PARALLEL_MIN_WORLDS
        """Whether a step splits the worlds over numba's threads."""
        self._advance_batch = _advance_in_parallel if self.parallel else _advance

    def __reduce__(self) -> tuple:
        # Rebuilt through the constructor, so the named tuples are views of the new
        # buffers again (a plain deep copy copies views and buffers apart), then given
        # this world's contents (`__setstate__`).
        return World, (self._model, *self._arguments), self._packed

    def __setstate__(self, packed: Packed) -> None:
        """Take the contents of the packed buffers of a world built from the same
        arguments (static placements, contact records, penetration, work arrays)."""
        _restore(self._packed, packed)

    @property
    def model(self) -> Model:
        """The fixed arrays the step runs on, read-only (a copy of the model given)."""
        return self._model

    @property
    def contacts(self) -> ContactBuffers:
        """The last substep's contacts per world (read-only for callers)."""
        w = self.work
        return ContactBuffers(
            w.loops, w.start_loops, w.body_boxes, w.contact_ints, w.contact_floats,
            w.contact_counts,
        )  # fmt: skip

    def _collider_range(self, world: int, collider: int) -> tuple[int, int]:
        """[start, stop) of collider `collider` in the static vertices; `ValueError` for
        a world or collider that is not there (a negative index would wrap around)."""
        colliders = len(self._model.static_ranges)
        for name, index, count in (("world", world, self.num_worlds),
                                   ("collider", collider, colliders)):  # fmt: skip
            if not isinstance(index, numbers.Integral) or not 0 <= index < count:
                raise ValueError(f"{name} must be an integer in [0, {count}), got {index!r}")
        start, stop = self.model.static_ranges[collider]
        return int(start), int(stop)

    def static_polygon(self, world: int, collider: int) -> np.ndarray:
        """m, (k, 2): collider number `collider` as placed in world `world`."""
        start, stop = self._collider_range(world, collider)
        return self.work.static_vertices[world, start:stop]

    def place_static(self, world: int, collider: int, center: tuple[float, float]) -> None:
        """Move static collider `collider` of world `world` so that the mean of its
        vertices is at `center` (m, finite). Its shape is the scene's; only the place
        changes."""
        start, stop = self._collider_range(world, collider)
        center = np.asarray(center, dtype=np.float64)
        if center.shape != (2,) or not np.isfinite(center).all():
            raise ValueError(f"center must be a finite (x, y) in m, got {center}")
        reference = self.model.static_vertices[start:stop]
        placed = reference - reference.mean(axis=0) + center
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

    def _readable(self, state: State) -> State:
        """`state` as C-contiguous float64 arrays (copies where needed) of the step's
        shape, for the compiled figures; `ValueError` for another shape."""
        readable = State(
            np.ascontiguousarray(state.positions, dtype=np.float64),
            np.ascontiguousarray(state.velocities, dtype=np.float64),
        )
        check_state(readable, self._state_shape, writeable=False)
        return readable

    def health(self, state: State) -> dict[str, np.ndarray]:
        """Health figures of every world, (worlds,) arrays, reported rather than printed:

        - "finite": every position and velocity is finite;
        - "max_penetration": m, the deepest any outline point or edge midpoint lies
          inside a static collider or another body, or a static corner inside a body
          (`health.world_penetration`; 0 for a non-finite world);
        - "inverted_bodies": how many bodies have an outline of signed area <= 0;
        - "unstable": not finite, or some body inverted.
        """
        state = self._readable(state)
        finite, depth, inverted = health_figures(
            state.positions,
            state.velocities,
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
        state = self._readable(state)
        return energies(self.model, self.stages, state.positions, state.velocities)

    def check_state(self, state: State) -> None:
        """`ValueError` unless `step` can advance `state` in place: writeable C-contiguous
        float64 arrays of shape (worlds, points, 2) that do not share memory."""
        check_state(state, self._state_shape)

    def step(self, state: State, control: np.ndarray | None = None) -> None:
        """Advance `state` in place by `dt` seconds (`ValueError`, with nothing stepped,
        for a state `check_state` refuses or a bad control).

        control: external force on every point, N, shape (worlds, points, 2), held for
            the whole step; needs the "control" effect. None means no force.
        """
        check_state(state, self._state_shape)
        if control is None:
            control = self._zero_control
        else:
            if "control" not in self.stages:
                raise ValueError("control given, but the scene does not declare 'control'")
            control = np.ascontiguousarray(control, dtype=np.float64)
            if control.shape != self._state_shape:
                raise ValueError(
                    f"control must have shape {self._state_shape}, got {control.shape}"
                )
            if not control.flags.writeable:  # the compiled step takes writeable arrays
                control = control.copy()
            if not all_finite(control):
                raise ValueError("control contains non-finite values")
        self._advance_batch(state.positions, state.velocities, control, self._compiled_inputs)
