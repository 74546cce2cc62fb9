"""The checks every stability scenario makes, in one place.

`Run` steps a scene and, after every step, asserts that every value is finite, that
no body has turned inside out (each outline's signed area keeps its sign), and
records the energy balance: total mechanical energy (kinetic + gravity + springs +
pressure + shape matching, `World.energy`) minus the work the control forces did
(sum of F . dx per step) must never grow, by more than a small tolerance, above its
lowest value so far (so it is checked against every earlier moment, not only the
start: a body that pumps energy after losing most of it in an impact is caught).
At the end, `assert_at_rest_and_clean` checks that no outline point is
inside a static collider or another body deeper than 1% of the smallest body, and
that no outline crosses itself.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from squishy_env.physics.forces import outline_areas
from squishy_env.physics.scene import Scene, outline_crossing
from squishy_env.physics.state import State
from squishy_env.physics.world import World

G = 9.81
REST_SPEED = 0.2
"""m/s: a body whose centre of mass is slower than this is at rest."""
PENETRATION_FRACTION = 0.01
"""At rest, no point may be inside anything deeper than this fraction of body size."""
ENERGY_TOLERANCE = 0.01
"""Energy may exceed E0 + control work by at most this fraction of the energy scale
(`Run.energy_scale`): the contact skin, positional corrections and the integrator's
bounded energy error, never a growth."""


def blob(name, center, radius=0.5, points=24, **keys) -> dict:
    """The default squishy's body (ring blob, 1 kg, k = 600 N/m, c = 1.5 N s/m)."""
    body = {"name": name, "builder": "ring_blob", "center": list(center), "radius": radius,
            "points": points, "mass": 1.0, "stiffness": 600.0, "damping": 1.5,
            "restitution": 0.3, "friction": 0.6}  # fmt: skip
    return {**body, **keys}


def box(name, center, size, **keys) -> dict:
    body = {"name": name, "builder": "rectangle", "center": list(center), "size": list(size)}
    return {**body, **keys}


def slab(name, center, size, **keys) -> dict:
    """A static box collider."""
    return {"name": name, "box": {"center": list(center), "size": list(size)}, **keys}


def scene(bodies, **keys) -> dict:
    """The default scene's settings (1/60 s, 8 substeps, symplectic Euler, gravity, the
    10 m x 7.5 m arena) around `bodies`; `keys` override."""
    spec = {
        "dt": 1.0 / 60.0,
        "substeps": 8,
        "integrator": "semi_implicit_euler",
        "gravity": [0.0, -G],
        "arena": {"width": 10.0, "height": 7.5, "restitution": 0.2, "friction": 0.6},
        "bodies": list(bodies),
    }
    spec.update(keys)
    return {k: v for k, v in spec.items() if v is not None}


def simple(loop: np.ndarray) -> bool:
    """Whether the closed loop (n, 2) does not cross itself."""
    return outline_crossing(loop) is None


class Run:
    """A scene stepped with the per-step checks of the module docstring."""

    def __init__(
        self,
        spec: dict,
        num_worlds: int = 1,
        state: State | None = None,
        check_inversion: bool = True,
    ) -> None:
        self.scene = Scene(spec)
        self.world: World = self.scene.build(num_worlds)
        self.state = self.world.initial_state() if state is None else state
        self.check_inversion = check_inversion
        self.model = self.world.model
        rest = self.world.layout.initial_positions
        self.outlines = [self.model.outline_points[a:b] for a, b in self.model.body_outline_ranges]
        self.body_sizes = np.array([np.ptp(rest[o], axis=0).max() for o in self.outlines])
        self.rest_areas = outline_areas(rest[None], self.model)[0]
        self.signs = np.sign(outline_areas(self.state.positions, self.model))
        energy = self.world.energy(self.state)
        self.e0 = energy["total"].copy()
        self.elastic0 = float((energy["springs"] + energy["shape"]).max())
        self.ke0 = float(energy["kinetic"].max())
        self.work = np.zeros(num_worlds)
        """J, (worlds,): work done by the control forces so far."""
        self.abs_work = np.zeros(num_worlds)
        """J, (worlds,): the same step by step in absolute value."""
        self.lowest = self.e0.copy()
        """J, (worlds,): the lowest energy-minus-control-work so far."""
        self.max_excess = np.zeros(num_worlds)
        """J, (worlds,): the most that energy-minus-work rose above its lowest so far."""
        self.steps = 0

    @property
    def energy_scale(self) -> float:
        """J: the scene's energy scale: initial kinetic and elastic energy, plus the
        weight of every body lifted by its own size, plus the control work done (step
        by step in absolute value)."""
        m = self.model
        weight = 0.0
        for (a, b), size in zip(m.body_point_ranges, self.body_sizes, strict=True):
            weight += m.point_masses[a:b].sum() * np.linalg.norm(m.gravity) * size
        return float(self.ke0 + self.elastic0 + weight + self.abs_work.max())

    def step(self, control: np.ndarray | None = None) -> None:
        before = self.state.positions.copy() if control is not None else None
        self.world.step(self.state, control)
        self.steps += 1
        x = self.state.positions
        assert np.isfinite(x).all() and np.isfinite(self.state.velocities).all(), (
            f"step {self.steps}: non-finite state"
        )
        if self.check_inversion:
            signs = np.sign(outline_areas(x, self.model))
            assert (signs == self.signs).all(), (
                f"step {self.steps}: bodies {np.argwhere(signs != self.signs)[:, 1].tolist()} "
                "turned inside out"
            )
        if control is not None:
            work = np.einsum("wpi,wpi->w", control, x - before)
            self.work += work
            self.abs_work += np.abs(work)
        balance = self.world.energy(self.state)["total"] - self.work
        self.lowest = np.minimum(self.lowest, balance)
        self.max_excess = np.maximum(self.max_excess, balance - self.lowest)

    def run(self, steps: int, control: Callable[[int], np.ndarray] | None = None) -> None:
        for k in range(steps):
            self.step(None if control is None else control(k))

    def body_speeds(self) -> np.ndarray:
        """m/s, (worlds, B): speed of each body's centre of mass."""
        m = self.model
        out = np.empty((self.world.num_worlds, m.num_bodies))
        for body, (a, b) in enumerate(m.body_point_ranges):
            mass = m.point_masses[a:b]
            v = np.einsum("p,wpi->wi", mass, self.state.velocities[:, a:b]) / mass.sum()
            out[:, body] = np.linalg.norm(v, axis=1)
        return out

    def run_until_rest(
        self,
        max_steps: int,
        speed: float = REST_SPEED,
        hold: int = 30,
        control: np.ndarray | None = None,
    ) -> int:
        """Step (with `control` held, if given) until every body's centre of mass has
        been slower than `speed` (m/s) for `hold` steps in a row, at most `max_steps`
        steps; returns the steps taken."""
        calm = 0
        for k in range(max_steps):
            self.step(control)
            calm = calm + 1 if self.body_speeds().max() < speed else 0
            if calm >= hold:
                return k + 1
        return max_steps

    # --- the end-of-run checks ---------------------------------------------------------

    def assert_energy_bounded(self, tolerance: float = ENERGY_TOLERANCE) -> None:
        bound = tolerance * self.energy_scale + 1e-9  # + rounding, for scenes at 0 J
        assert self.max_excess.max() <= bound, (
            f"energy grew by {self.max_excess.max():.4g} J above an earlier value (control "
            f"work counted; allowed {bound:.4g} J)"
        )

    def penetration(self) -> np.ndarray:
        """m, (worlds,): the deepest any outline point is inside anything."""
        return self.world.health(self.state)["max_penetration"]

    def assert_at_rest_and_clean(self, max_speed: float | None = REST_SPEED) -> None:
        """No deep penetration, no inverted body, every outline simple; and, unless
        `max_speed` is None, every body's centre of mass slower than it (m/s): at rest.
        (Single points of a loaded soft contact keep a velocity noise of the order of
        their contact acceleration times the substep, with no motion to show for it.)"""
        health = self.world.health(self.state)
        assert health["finite"].all()
        assert (health["inverted_bodies"] == 0).all(), "a body is inverted"
        limit = PENETRATION_FRACTION * self.body_sizes.min()
        deepest = health["max_penetration"].max()
        assert deepest < limit, f"a point is {deepest:.4g} m inside (limit {limit:.4g} m)"
        for w in range(self.world.num_worlds):
            for body, outline in enumerate(self.outlines):
                assert simple(self.state.positions[w, outline]), (
                    f"world {w}: the outline of {self.world.layout.body_names[body]!r} "
                    "crosses itself"
                )
        if max_speed is not None:
            speed = self.body_speeds().max()
            assert speed < max_speed, f"not at rest: a body moves at {speed:.3g} m/s"

    def centroid(self, name: str) -> np.ndarray:
        """m, (worlds, 2): mass centre of body `name`."""
        a, b = self.model.body_point_ranges[self.world.layout.body_index(name)]
        m = self.model.point_masses[a:b]
        return np.einsum("p,wpi->wi", m, self.state.positions[:, a:b]) / m.sum()

    def area_ratio(self, name: str) -> np.ndarray:
        """(worlds,): body `name`'s outline area over its rest area."""
        body = self.world.layout.body_index(name)
        return outline_areas(self.state.positions, self.model)[:, body] / self.rest_areas[body]

    def points_inside(self, name: str, target: str) -> int:
        """How many of body `name`'s outline points lie inside body `target` (world 0)."""
        from squishy_env.physics.contacts import point_in_polygon

        x = self.state.positions[0]
        loop = np.ascontiguousarray(x[self.outlines[self.world.layout.body_index(target)]])
        points = self.outlines[self.world.layout.body_index(name)]
        return sum(point_in_polygon(x[p, 0], x[p, 1], loop, len(loop)) for p in points)
