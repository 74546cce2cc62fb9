"""What accuracy costs in time: every integrator at 1 to 64 substeps per 1/60 s step.

For each scenario, each integrator (`integrators.INTEGRATORS`) and each substep count
in SUBSTEPS it measures

- the error against a reference: analytic where one exists, else the same scene run
  with RK4 at REFERENCE_SUBSTEPS substeps, whose own convergence is checked against
  RK4 at CHECK_SUBSTEPS (the difference is reported);
- the wall time per simulated second: the median over REPEATS timed runs of the whole
  scenario (a `World.step` loop timed with time.perf_counter, after an untimed warm-up
  step), all in this one process; runs are interleaved round-robin across the
  configurations of a scenario, so a change in background load hits all of them alike;
- whether the run stayed stable (finite, energy not growing; see each scenario).

Scenarios: a single undamped spring oscillator (a 1 kg point on a spring to a pinned
anchor, k = 100 N/m, 100 periods), the same with k raised 100x, free fall of a small
stiff box with a bounce on a floor, and the default SquishyDrop blob
(`load_scene("default")`) dropped and left to settle (10 s), plus the blob launched into
a 10 m/s floor impact. Then the largest stable step of each integrator on the spring
oscillator as k/m grows from 1e2 to 1e6 per kg, beside theory, and what each effect
costs (`effects_cost.py`).

Writes docs/accuracy_cost.md and docs/accuracy_cost.png. Run from the repository root:

    python benchmarks/accuracy_cost.py [--repeats 5] [--out-dir docs]

It takes a few minutes on 2 cores; run it on an otherwise idle machine (it records the
load average in the report).
"""

from __future__ import annotations

import argparse
import copy
import datetime
import math
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import contact_scenarios
import effects_cost
import numba
import numpy as np
from physics_throughput import cpu_name

from squishy_env.physics.forces import outline_areas
from squishy_env.physics.integrators import INTEGRATORS
from squishy_env.physics.model import Layout, point_mass_model
from squishy_env.physics.scene import Scene, load_scene
from squishy_env.physics.state import State
from squishy_env.physics.world import TRAVEL_FRACTION, World, travel_pieces

FRAME = 1.0 / 60.0
"""s: one `World.step` (the env's frame)."""
SUBSTEPS = (1, 2, 4, 8, 16, 32, 64)
BLOB_SUBSTEPS = (1, 2, 4, 8, 10, 12, 16, 32, 64)
"""The blob's counts: SUBSTEPS and, between 8 and 16, where the criterion's cheapest
passing count lies (`criterion_text`)."""
METHODS = ("forward_euler", "semi_implicit_euler", "velocity_verlet", "rk4", "implicit_euler")
REFERENCE_SUBSTEPS = 4096
"""RK4 substeps per frame of the numerical references."""
CHECK_SUBSTEPS = 1024
"""RK4 substeps per frame of the run that checks the references' convergence."""
GRAVITY = 9.81

SPRING_K = 100.0
"""N/m: the single spring oscillator (1 kg, so omega = 10 rad/s)."""
STIFF_K = 100.0 * SPRING_K
SPRING_AMPLITUDE = 0.1
"""m: initial stretch of the oscillator, released at rest."""
PERIODS = 100

BOX = {
    "name": "box", "builder": "rectangle", "center": [0.0, 1.1], "size": [0.2, 0.2],
    "mass": 0.4, "stiffness": 1000.0, "damping": 0.5, "restitution": 0.5, "friction": 0.0,
}  # fmt: skip
"""The bouncing box: 0.2 m, 4 points of 0.1 kg, k / m_point = 1e4 per s^2, its bottom
1 m above the floor."""
BOX_DROP = 1.0
"""m: height of the box's bottom above the floor at the start."""
BOX_RESTITUTION = 0.5
BOUNCE_SECONDS = 2.0

BLOB_SECONDS = 10.0
BLOB_TIMES = (0.5, 1.0, 1.5, 2.0, 3.0)
"""s: when every point of the blob is compared with the reference."""
IMPACT_SPEED = 10.0
"""m/s: floor impact speed of the impact scenario."""
IMPACT_SECONDS = 6.0
"""s: the impact run (the blob bounces for about 4 s after it)."""

BATCH_WORLDS = 16
"""Worlds of the batched blob timing: the PPO config's n_envs."""
BATCH_FRAMES = 120
"""Frames (2 s: the drop and the landing) of each batched blob timing run."""
BATCH_REPEATS = 5
BATCH_WARMUP = 5
"""Untimed steps before the batched timing (the thread pool's first runs are slow)."""

CRITERION_ERROR = 0.01
"""m: the accuracy the env needs (see `criterion_text`)."""
CRITERION_TIMES = (1.0, 1.5)
"""s: the criterion's times: the end of the free fall and just after the first bounce."""
LOOSE_TIMES = (1.0,)
"""s: the looser variant: the end of the free fall only."""

STIFFNESS_PER_MASS = (1e2, 1e3, 1e4, 1e5, 1e6)
"""k/m per kg (1/s^2) of the largest-stable-step study."""
MAX_SEARCHED_STEP = 1.0
"""s: the largest step the stability search tries."""
SMALLEST_SEARCHED = 1e-6
"""Periods: the smallest step the stability search tries."""


def progress(message: str) -> None:
    print(message, flush=True)


# --- models and worlds -------------------------------------------------------------


def spring_world(
    stiffness: float, integrator: str, dt: float, substeps: int, amplitude: float = SPRING_AMPLITUDE
) -> World:
    """A 1 kg point on a spring of rest length 1 m to a pinned anchor at the origin,
    stretched by `amplitude` along x and released at rest; no gravity, no damping."""
    model = point_mass_model(
        [1.0, 1.0], [(0, 1)], [1.0], float(stiffness), 0.0, pinned=[0], restitution_threshold=0.5
    )
    positions = np.array([[0.0, 0.0], [1.0 + amplitude, 0.0]])
    layout = Layout((), (), (), positions, np.zeros_like(positions))
    return World(model, layout, ("springs",), integrator, dt, substeps)


def build_world(spec: dict, num_worlds: int = 1) -> World:
    """The scene's world stepping exactly `spec["substeps"]` substeps, even where they
    are unstable: this benchmark measures what happens at each count. (`Scene.build`
    may raise the count to a stable one.)"""
    return effects_cost.exact_world(spec, num_worlds)


def bounce_spec(integrator: str, substeps: int) -> dict:
    return {
        "dt": FRAME,
        "substeps": substeps,
        "integrator": integrator,
        "gravity": [0.0, -GRAVITY],
        "restitution_threshold": 0.5,
        "bodies": [dict(BOX)],
        "statics": [
            {
                "name": "floor",
                "box": {"center": [0.0, -0.5], "size": [20.0, 1.0]},
                "restitution": BOX_RESTITUTION,
                "friction": 0.0,
            }
        ],
    }


def blob_spec(integrator: str, substeps: int, impact: bool = False) -> dict:
    spec = copy.deepcopy(load_scene("default").spec)
    spec["integrator"] = integrator
    spec["substeps"] = substeps
    if impact:
        # Bottom 0.5 m above the floor, moving down so that it lands at IMPACT_SPEED.
        radius = spec["bodies"][0]["radius"]
        spec["bodies"][0]["center"] = [5.0, radius + 0.5]
        speed = math.sqrt(IMPACT_SPEED**2 - 2 * GRAVITY * 0.5)
        spec["bodies"][0]["velocity"] = [0.0, -speed]
    return spec


def cut_substeps(spec: dict, speed: float) -> str:
    """Where the step cuts the substeps of `spec`'s scene into pieces (F12) for a point
    moving at `speed` m/s: 'n substeps into k pieces' for each count of SUBSTEPS cut."""
    travel = build_world(spec).programs.travel
    fastest = np.array([[0.0, speed]])
    cuts = [(n, travel_pieces(fastest, FRAME / n, travel)) for n in SUBSTEPS]
    return ", ".join(f"{n} into {k}" for n, k in cuts if k > 1) or "none"


def landing_speed(spec: dict) -> float:
    """m/s: the speed at which the lowest point of `spec`'s scene, released at rest,
    reaches height 0 (the floor's top in the bounce and blob scenes)."""
    drop = build_world(spec).initial_state().positions[0, :, 1].min()
    return math.sqrt(2.0 * GRAVITY * drop)


def mechanical_energy(world: World, positions: np.ndarray, velocities: np.ndarray) -> float:
    """Kinetic + spring + gravitational energy of world 0, J (positions (P, 2))."""
    m = world.model
    kinetic = 0.5 * float(m.point_masses @ (velocities**2).sum(axis=1))
    a, b = m.spring_points[:, 0], m.spring_points[:, 1]
    stretch = np.linalg.norm(positions[b] - positions[a], axis=1) - m.spring_rest_lengths
    elastic = 0.5 * float(m.spring_stiffness @ stretch**2)
    potential = -float(m.point_masses @ (positions @ m.gravity))
    return kinetic + elastic + potential


@dataclass
class Trajectory:
    positions: np.ndarray
    """m, (frames + 1, P, 2) of world 0."""
    velocities: np.ndarray
    finite: bool

    @property
    def frames(self) -> int:
        return self.positions.shape[0] - 1


def record(world: World, frames: int, state: State | None = None) -> Trajectory:
    """Run `frames` steps from the initial state, keeping every frame."""
    state = world.initial_state() if state is None else state
    positions = np.full((frames + 1, *state.positions.shape[1:]), np.nan)
    velocities = np.full_like(positions, np.nan)
    positions[0], velocities[0] = state.positions[0], state.velocities[0]
    finite = True
    with np.errstate(all="ignore"):
        for k in range(1, frames + 1):
            world.step(state)
            positions[k], velocities[k] = state.positions[0], state.velocities[0]
            if not (np.isfinite(state.positions).all() and np.isfinite(state.velocities).all()):
                finite = False
                break
    return Trajectory(positions, velocities, finite)


def time_runs(
    worlds: dict,
    frames: int,
    repeats: int,
    where: str,
    warmup: int = 1,
    starts: dict | None = None,
) -> dict[object, float]:
    """Median wall seconds per simulated second of `frames` steps of each world, over
    `repeats` rounds (round-robin over the worlds); `warmup` untimed steps each first.
    Each run starts from `starts[key]` if given, else from the world's initial state."""
    starts = dict(starts or {})
    for key, world in worlds.items():
        starts.setdefault(key, world.initial_state())
        scratch = starts[key].copy()
        with np.errstate(all="ignore"):
            for _ in range(warmup):
                world.step(scratch)
    seconds: dict[object, list[float]] = {key: [] for key in worlds}
    for r in range(repeats):
        for key, world in worlds.items():
            state = starts[key].copy()
            with np.errstate(all="ignore"):
                begin = time.perf_counter()
                for _ in range(frames):
                    world.step(state)
                seconds[key].append(time.perf_counter() - begin)
        progress(f"  {where}: timing round {r + 1}/{repeats}")
    simulated = frames * FRAME
    return {key: statistics.median(s) / simulated for key, s in seconds.items()}


# --- scenario: the contact solver ----------------------------------------------------

CONTACT_SETTLE, CONTACT_WATCH = 20.0, 60.0
"""s: the resting blob settles, then is watched (as `tests/physics/test_resting_contacts`)."""


def contact_rows(repeats: int) -> list[dict]:
    """Per integrator at the default scene's substeps: the held contacts' accuracy (the
    default blob alone on the floor once settled: its largest kinetic energy per kg and
    fastest drift; a box inside the friction cone of a 20 degree slope: its drift; one
    outside it at 40 degrees: its acceleration against Coulomb's) and their cost (wall
    time per simulated second of the blob at rest, against the same blob floating
    without gravity, where nothing touches)."""
    rows, worlds, starts = [], {}, {}
    for method in contact_scenarios.INTEGRATORS:
        rest = contact_scenarios.watch(
            contact_scenarios.alone_on_the_floor(method), CONTACT_SETTLE, CONTACT_WATCH
        )
        creep, _ = contact_scenarios.on_the_slope(20.0, 0.6, method)
        _, sliding = contact_scenarios.on_the_slope(40.0, 0.3, method)
        slide_error = sliding / contact_scenarios.coulomb(40.0, 0.3) - 1.0
        rows.append({"method": method, "kinetic": rest["kinetic"], "drift": rest["drift"],
                     "creep": creep, "slide_error": slide_error})  # fmt: skip
        resting = build_world(contact_scenarios.alone_on_the_floor(method))
        state = resting.initial_state()
        for _ in range(round(CONTACT_SETTLE / FRAME)):
            resting.step(state)
        starts[(method, "rest")] = state
        floating = copy.deepcopy(contact_scenarios.alone_on_the_floor(method))
        floating["gravity"] = [0.0, 0.0]
        floating["bodies"][0]["center"] = [5.0, 3.0]
        worlds[(method, "rest")], worlds[(method, "float")] = resting, build_world(floating)
    seconds = time_runs(worlds, 60, repeats, "contacts", starts=starts)
    for row in rows:
        row["rest_cost"] = seconds[(row["method"], "rest")]
        row["float_cost"] = seconds[(row["method"], "float")]
    return rows


def contact_table(rows: list[dict]) -> list[str]:
    lines = [
        "| integrator | at rest: largest KE (J/kg) | at rest: fastest drift (mm/s) "
        "| slope 20 deg, mu 0.6: drift (mm/s) | slope 40 deg, mu 0.3: acceleration "
        "against Coulomb | wall ms / sim s at rest | floating | rest / floating |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['method']} | {r['kinetic']:.1e} | {1e3 * r['drift']:.4f} "
            f"| {1e3 * r['creep']:+.4f} | {100 * r['slide_error']:+.3f}% "
            f"| {1e3 * r['rest_cost']:.2f} | {1e3 * r['float_cost']:.2f} "
            f"| {r['rest_cost'] / r['float_cost']:.2f} |"
        )
    return lines


# --- theory: one step of each method on a damped linear oscillator -------------------


def step_matrix(method: str, omega: float, zeta: float, h: float) -> np.ndarray:
    """The 2x2 map (r, u) -> (r', u') of one substep of `method` on
    r'' = -omega^2 r - 2 zeta omega u, written out independently of the simulator."""

    def accel(r, u):
        return -(omega**2) * r - 2 * zeta * omega * u

    def one(r, u):
        if method == "forward_euler":
            return r + h * u, u + h * accel(r, u)
        if method == "semi_implicit_euler":
            u2 = u + h * accel(r, u)
            return r + h * u2, u2
        if method == "velocity_verlet":
            half = u + 0.5 * h * accel(r, u)
            r2 = r + h * half
            return r2, half + 0.5 * h * accel(r2, half)
        if method == "rk4":
            y = np.array([r, u])

            def f(y):
                return np.array([y[1], accel(y[0], y[1])])

            k1 = f(y)
            k2 = f(y + 0.5 * h * k1)
            k3 = f(y + 0.5 * h * k2)
            k4 = f(y + h * k3)
            y2 = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            return y2[0], y2[1]
        if method == "implicit_euler":
            # (1 + 2 zeta omega h + omega^2 h^2) du = h (a(r, u) - h omega^2 u)
            du = (
                h * (accel(r, u) - h * omega**2 * u) / (1 + 2 * zeta * omega * h + (omega * h) ** 2)
            )
            u2 = u + du
            return r + h * u2, u2
        raise ValueError(method)

    return np.array([one(1.0, 0.0), one(0.0, 1.0)]).T


def spectral_radius(method: str, omega: float, zeta: float, h: float) -> float:
    return float(np.abs(np.linalg.eigvals(step_matrix(method, omega, zeta, h))).max())


def theory_largest_step(method: str, omega: float, zeta: float = 0.0) -> float:
    """Largest h with spectral radius <= 1 (+1e-12), by bisection; inf if every
    h <= 1e3 / omega is stable, 0 if none >= 1e-9 / omega is."""
    lo, hi = 1e-9 / omega, 1e3 / omega
    tol = 1e-12
    if spectral_radius(method, omega, zeta, hi) <= 1 + tol:
        return math.inf
    if spectral_radius(method, omega, zeta, lo) > 1 + tol:
        return 0.0
    for _ in range(100):
        mid = math.sqrt(lo * hi)
        if spectral_radius(method, omega, zeta, mid) <= 1 + tol:
            lo = mid
        else:
            hi = mid
    return lo


# --- scenario: the spring oscillators ------------------------------------------------


def energy_grows(energy: np.ndarray) -> bool:
    """Whether an undamped oscillator's sampled energy grows: not finite, or its largest
    value over the last tenth of the samples more than 5 % above its largest over the
    first tenth. (A bounded oscillation of the energy, as symplectic Euler's, does not
    count: its maximum over many periods stays put.)"""
    if not np.isfinite(energy).all():
        return True
    tenth = max(1, len(energy) // 10)
    return bool(energy[-tenth:].max() > 1.05 * energy[:tenth].max())


@dataclass
class Row:
    """One (integrator, substeps) result of a scenario."""

    method: str
    substeps: int
    error: float
    """The scenario's headline error (plotted)."""
    stable: bool
    seconds_per_second: float = math.nan
    """Wall seconds per simulated second."""
    extra: dict = field(default_factory=dict)


def oscillator_rows(stiffness: float, repeats: int, label: str) -> list[Row]:
    omega = math.sqrt(stiffness)
    period = 2 * math.pi / omega
    frames = math.ceil(PERIODS * period / FRAME)
    rows, worlds = [], {}
    for method in METHODS:
        for n in SUBSTEPS:
            world = spring_world(stiffness, method, FRAME, n)
            worlds[(method, n)] = world
            traj = record(world, frames)
            with np.errstate(all="ignore"):
                r = np.abs(traj.positions[:, 1, 0]) - 1.0  # the spring's stretch
            u = traj.velocities[:, 1, 0]
            t = np.arange(traj.frames + 1) * FRAME
            e0 = 0.5 * stiffness * SPRING_AMPLITUDE**2
            with np.errstate(all="ignore"):
                energy = 0.5 * u**2 + 0.5 * stiffness * r**2
                end_error = (
                    math.hypot(
                        r[-1] - SPRING_AMPLITUDE * math.cos(omega * t[-1]),
                        (u[-1] + SPRING_AMPLITUDE * omega * math.sin(omega * t[-1])) / omega,
                    )
                    / SPRING_AMPLITUDE
                )
            finite = traj.finite and bool(np.isfinite(energy).all())
            # Stable: finite, not growing, and never 100x the start (10x the amplitude,
            # 1 m: the point would reach the anchor and leave the linear regime).
            stable = finite and not energy_grows(energy) and float(energy.max()) < 100 * e0
            period_error = math.nan
            if stable:  # (an unstable run soon leaves the linear regime)
                amplitude = np.hypot(r, u / omega)
                keep = amplitude > 1e-6 * SPRING_AMPLITUDE
                if keep.sum() > 2 and t[keep][-1] > 2 * period:
                    phase = np.unwrap(np.arctan2(-u[keep] / omega, r[keep]))
                    slope = np.polyfit(t[keep], phase, 1)[0]
                    period_error = omega / slope - 1
            rows.append(
                Row(
                    method,
                    n,
                    end_error if finite else math.inf,
                    stable,
                    extra={
                        "omega_h": omega * FRAME / n,
                        "period_error": period_error,
                        "energy_drift": energy[-1] / e0 - 1 if finite else math.inf,
                        "energy_excursion": float(np.max(np.abs(energy / e0 - 1)))
                        if finite
                        else math.inf,
                    },
                )
            )
        progress(f"  {label}: {method} recorded")
    cost = time_runs(worlds, frames, repeats, label)
    for row in rows:
        row.seconds_per_second = cost[(row.method, row.substeps)]
    return rows


# --- scenario: free fall and a bounce ------------------------------------------------


def bounce_measures(world: World, traj: Trajectory) -> dict:
    """Pre-bounce error against the analytic parabola, and the bounce height: the
    apex of the box's centroid in its first flight after the impact (from its height
    and speed at the first frame when no point touches the floor and it rises: in
    flight the centroid follows a parabola whatever the springs do), minus half the box."""
    frames = traj.frames
    t = np.arange(frames + 1) * FRAME
    x0 = traj.positions[0]
    impact = math.sqrt(2 * BOX_DROP / GRAVITY)
    before = t < 0.9 * impact  # (a first-order method may land a little early)
    analytic = x0[None, :, :] + np.array([0.0, -0.5 * GRAVITY])[None, None, :] * (
        t[before, None, None] ** 2
    )
    with np.errstate(all="ignore"):
        pre_error = float(np.linalg.norm(traj.positions[before] - analytic, axis=2).max())
    masses = world.model.point_masses
    centroid = np.einsum("p,fpi->fi", masses, traj.positions) / masses.sum()
    cvel = np.einsum("p,fpi->fi", masses, traj.velocities) / masses.sum()
    lowest = traj.positions[:, :, 1].min(axis=1)
    apex = math.nan
    landed = False
    for k in range(frames + 1):
        if not landed:
            landed = t[k] > impact and bool(np.isfinite(lowest[k]))
            continue
        if lowest[k] > 1e-3 and cvel[k, 1] > 0:
            apex = float(centroid[k, 1] + cvel[k, 1] ** 2 / (2 * GRAVITY))
            break
    half = BOX["size"][1] / 2
    return {"pre_bounce_error": pre_error, "bounce_height": apex - half}


def energy_series(world: World, traj: Trajectory) -> np.ndarray:
    with np.errstate(all="ignore"):
        return np.array(
            [
                mechanical_energy(world, traj.positions[k], traj.velocities[k])
                for k in range(traj.frames + 1)
            ]
        )


def energy_stable(energy: np.ndarray, tail_frames: int) -> bool:
    """Finite; no energy gained over the run (the last `tail_frames` below the start);
    and not rising at the end (the last `tail_frames` no higher than the ones before)."""
    if not np.isfinite(energy).all():
        return False
    last = energy[-tail_frames:]
    before = energy[-2 * tail_frames : -tail_frames]
    scale = max(abs(energy[0]), 1e-9)
    return bool(
        last.max() <= energy[0] + 1e-3 * scale and last.max() <= before.max() + 1e-3 * scale
    )


def bounce_rows(repeats: int) -> tuple[list[Row], dict]:
    frames = round(BOUNCE_SECONDS / FRAME)
    reference = {}
    for n in (CHECK_SUBSTEPS, REFERENCE_SUBSTEPS):
        world = build_world(bounce_spec("rk4", n))
        reference[n] = bounce_measures(world, record(world, frames))
    ref_height = reference[REFERENCE_SUBSTEPS]["bounce_height"]
    info = {
        "reference_height": ref_height,
        "reference_check": abs(reference[CHECK_SUBSTEPS]["bounce_height"] - ref_height),
        "rigid_height": BOX_RESTITUTION**2 * BOX_DROP,
    }
    progress("  bounce: reference done")
    rows, worlds = [], {}
    for method in METHODS:
        for n in SUBSTEPS:
            world = build_world(bounce_spec(method, n))
            worlds[(method, n)] = world
            traj = record(world, frames)
            measures = bounce_measures(world, traj)
            energy = energy_series(world, traj)
            stable = traj.finite and energy_stable(energy, round(0.25 / FRAME))
            error = abs(measures["bounce_height"] - ref_height)
            rows.append(
                Row(
                    method,
                    n,
                    error if math.isfinite(error) else math.inf,
                    stable,
                    extra={
                        **measures,
                        "peak_energy": float(np.nanmax(energy) / energy[0])
                        if traj.finite
                        else math.inf,
                    },
                )
            )
        progress(f"  bounce: {method} recorded")
    cost = time_runs(worlds, frames, repeats, "bounce")
    for row in rows:
        row.seconds_per_second = cost[(row.method, row.substeps)]
    return rows, info


# --- scenario: the default blob -------------------------------------------------------


def blob_frames() -> list[int]:
    return [round(t / FRAME) for t in BLOB_TIMES]


def rest_shape(positions: np.ndarray) -> np.ndarray:
    return positions - positions.mean(axis=0)


def blob_health(world: World, traj: Trajectory, tail_seconds: float) -> dict:
    """Stability figures of a blob run: finite, smallest outline area / rest area,
    energy (J) figures, final centroid speed, and the verdict."""
    areas = np.full(traj.frames + 1, np.nan)
    with np.errstate(all="ignore"):
        if traj.finite:
            areas = outline_areas(traj.positions, world.model)[:, 0]
    rest_area = float(outline_areas(traj.positions[:1], world.model)[0, 0])
    energy = energy_series(world, traj)
    masses = world.model.point_masses
    speed = float(np.linalg.norm(masses @ traj.velocities[-1] / masses.sum()))
    min_area = float(np.nanmin(areas) / rest_area) if traj.finite else -math.inf
    stable = (
        traj.finite
        and min_area > 0
        and energy_stable(energy, round(tail_seconds / FRAME))
        and speed < 0.1
    )
    return {
        "finite": traj.finite,
        "min_area": min_area,
        "peak_energy": float(np.nanmax(energy) / energy[0]) if traj.finite else math.inf,
        "final_speed": speed if traj.finite else math.inf,
        "stable": stable,
    }


def blob_rows(repeats: int) -> tuple[list[Row], dict]:
    frames = round(BLOB_SECONDS / FRAME)
    marks = blob_frames()
    started = time.perf_counter()
    refs = {}
    for n in (CHECK_SUBSTEPS, REFERENCE_SUBSTEPS):
        refs[n] = record(build_world(blob_spec("rk4", n)), frames)
        progress(f"  blob: RK4 reference at {n} substeps done")
    ref = refs[REFERENCE_SUBSTEPS]
    check = refs[CHECK_SUBSTEPS]
    info = {
        "reference_seconds": time.perf_counter() - started,
        "check_errors": [
            float(np.linalg.norm(check.positions[k] - ref.positions[k], axis=1).max())
            for k in marks
        ],
        "check_shape": float(
            np.linalg.norm(
                rest_shape(check.positions[-1]) - rest_shape(ref.positions[-1]), axis=1
            ).max()
        ),
    }
    impact_frames = round(IMPACT_SECONDS / FRAME)
    rows, worlds = [], {}
    for method in METHODS:
        for n in BLOB_SUBSTEPS:
            world = build_world(blob_spec(method, n))
            worlds[(method, n)] = world
            traj = record(world, frames)
            health = blob_health(world, traj, 1.0)
            with np.errstate(all="ignore"):
                errors = [
                    float(np.linalg.norm(traj.positions[k] - ref.positions[k], axis=1).max())
                    for k in marks
                ]
                shape = float(
                    np.linalg.norm(
                        rest_shape(traj.positions[-1]) - rest_shape(ref.positions[-1]), axis=1
                    ).max()
                )
            errors = [e if math.isfinite(e) else math.inf for e in errors]
            impact_world = build_world(blob_spec(method, n, impact=True))
            impact = blob_health(impact_world, record(impact_world, impact_frames), 1.0)
            # What the env would run: `Scene.build` raises the substeps it finds unsafe.
            try:
                accepted = Scene(blob_spec(method, n)).substeps == n
            except ValueError:  # no count is stable with this integrator
                accepted = False
            rows.append(
                Row(
                    method,
                    n,
                    max(errors),
                    bool(health["stable"]),
                    extra={
                        "errors": errors,
                        "shape": shape if math.isfinite(shape) else math.inf,
                        "health": health,
                        "impact": impact,
                        "build_accepts": accepted,
                    },
                )
            )
        progress(f"  blob: {method} recorded")
    cost = time_runs(worlds, frames, repeats, "blob")
    batched = {key: build_world(blob_spec(*key), BATCH_WORLDS) for key in worlds}
    batch_cost = time_runs(
        batched, BATCH_FRAMES, BATCH_REPEATS, f"blob x{BATCH_WORLDS}", warmup=BATCH_WARMUP
    )
    for row in rows:
        row.seconds_per_second = cost[(row.method, row.substeps)]
        row.extra["batch_cost"] = batch_cost[(row.method, row.substeps)] / BATCH_WORLDS
    return rows, info


def blob_modes() -> dict:
    """Angular frequencies of the default blob's deformation modes at rest (free, no
    contacts), from K = sum k n n^T over the springs and the uniform point mass."""
    world = load_scene("default").build()
    m = world.model
    x = world.layout.initial_positions
    size = 2 * m.num_points
    stiffness = np.zeros((size, size))
    for s, (a, b) in enumerate(m.spring_points):
        n = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
        block = m.spring_stiffness[s] * np.outer(n, n)
        for i, j, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            stiffness[2 * i : 2 * i + 2, 2 * j : 2 * j + 2] += sign * block
    omega2 = np.linalg.eigvalsh(stiffness / m.point_masses[0])
    omegas = np.sqrt(np.clip(omega2, 0, None))
    deformation = omegas[omegas > 1e-6 * omegas.max()]
    ratio = float(m.spring_damping[0] / m.spring_stiffness[0])
    return {
        "omega_min": float(deformation.min()),
        "omega_max": float(deformation.max()),
        "rigid_modes": int((omegas <= 1e-6 * omegas.max()).sum()),
        "damping_over_stiffness": ratio,
    }


def predicted_min_substeps(method: str, modes: dict) -> float:
    """Smallest substep count per frame at which every deformation mode of the free
    blob is stable (theory: `step_matrix` on each mode with its damping ratio
    zeta = (c / k) omega / 2, stiffness-proportional damping), checked on a grid of
    modes between omega_min and omega_max."""
    ratio = modes["damping_over_stiffness"]
    omegas = np.geomspace(modes["omega_min"], modes["omega_max"], 40)
    largest = min(theory_largest_step(method, w, ratio * w / 2) for w in omegas)
    if largest == 0.0:
        return math.inf
    return math.ceil(FRAME / largest) if math.isfinite(largest) else 1


# --- the largest stable step as stiffness grows --------------------------------------


STABILITY_AMPLITUDE = 1e-6
"""m: initial stretch of the stability study's oscillator: small, so that even a bounded
orbit near the limit (symplectic Euler's amplitude grows as 1 / sqrt(1 - (omega h)^2 / 4))
stays far from the anchor, in the linear regime."""
STABILITY_BLOWUP = 1e6
"""An energy this many times the start's counts as unstable at once (an amplitude
1000x the start's; fast growth would otherwise saturate, the point passing the anchor,
within the first samples)."""


def oscillator_stable(method: str, stiffness: float, h: float) -> bool:
    """Whether PERIODS periods (and at least 4000 substeps) of the spring oscillator at
    step h stay finite with an energy that does not grow (`energy_grows`) and never
    reaches STABILITY_BLOWUP times the start's."""
    omega = math.sqrt(stiffness)
    total = max(4000, math.ceil(PERIODS * 2 * math.pi / omega / h))
    block = max(1, total // 4000)
    world = spring_world(stiffness, method, h * block, block, amplitude=STABILITY_AMPLITUDE)
    state = world.initial_state()
    count = math.ceil(total / block)
    energy = np.empty(count)
    e0 = 0.5 * stiffness * STABILITY_AMPLITUDE**2
    with np.errstate(all="ignore"):
        for k in range(count):
            world.step(state)
            r = abs(state.positions[0, 1, 0]) - 1.0
            u = state.velocities[0, 1, 0]
            energy[k] = 0.5 * u * u + 0.5 * stiffness * r * r
            if not energy[k] < STABILITY_BLOWUP * e0:  # (also catches nan)
                return False
    return not energy_grows(energy)


def largest_stable_steps() -> dict:
    """For each method and k/m: the largest step h (s) found stable by bisection in
    log h between SMALLEST_SEARCHED periods and MAX_SEARCHED_STEP (inf: stable at the
    largest; 0: unstable even at the smallest). Forward Euler is not searched: it
    multiplies the energy by exactly 1 + (omega h)^2 every substep (the tests check
    this), so no step is stable, and a finite-run criterion would only measure the run's
    length, at the cost of millions of substeps per trial."""
    out = {}
    for method in METHODS:
        for k in STIFFNESS_PER_MASS:
            if method == "forward_euler":
                out[(method, k)] = 0.0
                continue
            smallest = SMALLEST_SEARCHED * 2 * math.pi / math.sqrt(k)
            lo, hi = smallest, MAX_SEARCHED_STEP
            if oscillator_stable(method, k, hi):
                out[(method, k)] = math.inf
                continue
            for _ in range(22):
                mid = math.sqrt(lo * hi)
                if oscillator_stable(method, k, mid):
                    lo = mid
                else:
                    hi = mid
            # Checked last: it is the most expensive run (the most substeps).
            out[(method, k)] = lo if lo > smallest or oscillator_stable(method, k, lo) else 0.0
        progress(f"  stability: {method} done")
    return out


# --- the report ----------------------------------------------------------------------


def fmt(value: float, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0:
        return "0"
    return f"{value:.{digits}e}"


def ms(row: Row) -> str:
    return f"{1e3 * row.seconds_per_second:.2f}"


def yes(flag: bool) -> str:
    return "yes" if flag else "**no**"


def pareto(rows: list[Row]) -> list[Row]:
    """Stable rows that no other stable row beats on both error and cost."""
    candidates = sorted(
        (r for r in rows if r.stable and math.isfinite(r.error)),
        key=lambda r: (r.seconds_per_second, r.error),
    )
    front, best = [], math.inf
    for r in candidates:
        if r.error < best:
            front.append(r)
            best = r.error
    return front


def oscillator_table(rows: list[Row]) -> list[str]:
    front = set(map(id, pareto(rows)))
    lines = [
        "| integrator | substeps | omega h | period error | energy drift at end "
        "| max abs(E/E0 - 1) | state error at end | wall ms / sim s | stable | Pareto |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        x = r.extra
        lines.append(
            f"| {r.method} | {r.substeps} | {x['omega_h']:.3g} | {fmt(x['period_error'])} "
            f"| {fmt(x['energy_drift'])} | {fmt(x['energy_excursion'])} | {fmt(r.error)} "
            f"| {ms(r)} | {yes(r.stable)} | {'*' if id(r) in front else ''} |"
        )
    return lines


def bounce_table(rows: list[Row]) -> list[str]:
    front = set(map(id, pareto(rows)))
    lines = [
        "| integrator | substeps | pre-bounce error (m, analytic) | bounce height (m) "
        "| error vs reference (m) | peak E / E0 | wall ms / sim s | stable | Pareto |",
        "|---|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        x = r.extra
        lines.append(
            f"| {r.method} | {r.substeps} | {fmt(x['pre_bounce_error'])} "
            f"| {fmt(x['bounce_height'], 4)} | {fmt(r.error)} | {x['peak_energy']:.3g} "
            f"| {ms(r)} | {yes(r.stable)} | {'*' if id(r) in front else ''} |"
        )
    return lines


def meets(row: Row, times: tuple[float, ...]) -> bool:
    errors = dict(zip(BLOB_TIMES, row.extra["errors"], strict=True))
    return (
        row.stable
        and row.extra["impact"]["stable"]
        and row.extra["build_accepts"]
        and all(errors[t] < CRITERION_ERROR for t in times)
    )


def blob_table(rows: list[Row]) -> list[str]:
    front = set(map(id, pareto(rows)))
    heads = " | ".join(f"error at {t:g} s" for t in BLOB_TIMES)
    lines = [
        f"| integrator | substeps | {heads} | rest shape error | wall ms / sim s "
        f"| {BATCH_WORLDS} worlds: wall ms / sim s / world "
        "| drop stable | 10 m/s impact stable | build accepts | meets criterion "
        "| meets loose | Pareto |",
        "|---|---:|" + "---:|" * len(BLOB_TIMES) + "---:|---:|---:|---|---|---|---|---|---|",
    ]
    for r in rows:
        errors = " | ".join(fmt(e) for e in r.extra["errors"])
        lines.append(
            f"| {r.method} | {r.substeps} | {errors} | {fmt(r.extra['shape'])} | {ms(r)} "
            f"| {1e3 * r.extra['batch_cost']:.2f} "
            f"| {yes(r.stable)} | {yes(r.extra['impact']['stable'])} "
            f"| {yes(r.extra['build_accepts'])} "
            f"| {'yes' if meets(r, CRITERION_TIMES) else ''} "
            f"| {'yes' if meets(r, LOOSE_TIMES) else ''} | {'*' if id(r) in front else ''} |"
        )
    return lines


def health_table(rows: list[Row]) -> list[str]:
    lines = [
        "| integrator | substeps | drop: peak E / E0 | drop: min area / rest | drop: final "
        "speed (m/s) | impact: peak E / E0 | impact: min area / rest | impact: final speed "
        "(m/s) | impact stable |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        d, i = r.extra["health"], r.extra["impact"]
        lines.append(
            f"| {r.method} | {r.substeps} | {d['peak_energy']:.3g} | {d['min_area']:.3g} "
            f"| {d['final_speed']:.2g} | {i['peak_energy']:.3g} | {i['min_area']:.3g} "
            f"| {i['final_speed']:.2g} | {yes(i['stable'])} |"
        )
    return lines


def stability_table(steps: dict, modes: dict, blob: list[Row]) -> list[str]:
    heads = " | ".join(f"k/m = {k:.0e}" for k in STIFFNESS_PER_MASS)
    lines = [
        f"| integrator | {heads} | theory (undamped): largest omega h |",
        "|---|" + "---:|" * len(STIFFNESS_PER_MASS) + "---|",
    ]
    theory_text = {
        "forward_euler": "none: energy x (1 + (omega h)^2) per substep",
        "semi_implicit_euler": "2",
        "velocity_verlet": "2",
        "rk4": "2 sqrt 2 = 2.83",
        "implicit_euler": "unbounded",
    }
    for method in METHODS:
        cells = []
        for k in STIFFNESS_PER_MASS:
            h = steps[(method, k)]
            if math.isinf(h):
                cells.append(f">= {MAX_SEARCHED_STEP:g} s (all tried)")
            elif h == 0:
                cells.append("none (theory)" if method == "forward_euler" else "none")
            else:
                omega_h = h * math.sqrt(k)
                need = math.ceil(FRAME / h)
                cells.append(f"{h:.3g} s (omega h = {omega_h:.3g}; {need} substeps)")
        lines.append(f"| {method} | {' | '.join(cells)} | {theory_text[method]} |")
    lines += [
        "",
        "The same for the default blob: the substeps per 1/60 s frame that keep every "
        "deformation mode of the free blob stable (theory: each mode omega between "
        f"{modes['omega_min']:.3g} and {modes['omega_max']:.3g} rad/s with its damping "
        f"ratio (c/k) omega / 2, c/k = {modes['damping_over_stiffness']:.3g} s), against "
        "the fewest substeps at which the default drop and the 10 m/s impact were stable:",
        "",
        "| integrator | theory: fewest substeps (free blob) | measured: drop stable from "
        "| measured: impact stable from |",
        "|---|---:|---:|---:|",
    ]
    for method in METHODS:
        predicted = predicted_min_substeps(method, modes)
        ok_drop = [r.substeps for r in blob if r.method == method and r.stable]
        ok_impact = [r.substeps for r in blob if r.method == method and r.extra["impact"]["stable"]]
        lines.append(
            f"| {method} | {predicted if math.isfinite(predicted) else 'none'} "
            f"| {min(ok_drop) if ok_drop else 'none'} "
            f"| {min(ok_impact) if ok_impact else 'none'} |"
        )
    return lines


def plot(results: dict, steps: dict, effects_single, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = dict(zip(METHODS, ["C3", "C0", "C2", "C1", "C4"], strict=True))
    fig, axes = plt.subplots(2, 3, figsize=(17, 10.5))
    panels = [
        ("spring", "Spring oscillator (k/m = 1e2): state error after 100 periods / amplitude"),
        ("stiff", "Stiff oscillator (k/m = 1e4): state error after 100 periods / amplitude"),
        ("bounce", "Stiff box: bounce height error vs RK4 reference (m)"),
        ("blob", "Default blob: max point error over 0.5-3 s vs RK4 reference (m)"),
    ]
    for ax, (key, title) in zip(axes.flat[:4], panels, strict=True):
        rows = results[key]
        for method in METHODS:
            mine = [r for r in rows if r.method == method]
            cost = [r.seconds_per_second for r in mine]
            err = [min(max(r.error, 1e-13), 1e2) for r in mine]
            ax.plot(cost, err, "-", color=colours[method], alpha=0.6, label=method)
            for r, c, e in zip(mine, cost, err, strict=True):
                ax.plot(
                    c, e, "o" if r.stable else "x", color=colours[method],
                    markersize=6 if r.stable else 8,
                )  # fmt: skip
                ax.annotate(str(r.substeps), (c, e), fontsize=7, xytext=(3, 3),
                            textcoords="offset points")  # fmt: skip
        front = pareto(rows)
        ax.plot(
            [r.seconds_per_second for r in front], [r.error for r in front], "k--",
            lw=1, label="Pareto front (stable runs)",
        )  # fmt: skip
        ax.plot(
            [r.seconds_per_second for r in front], [r.error for r in front], "o",
            mfc="none", mec="k", markersize=11,
        )  # fmt: skip
        if key == "blob":
            ax.axhline(CRITERION_ERROR, color="grey", lw=0.8, ls=":")
            ax.annotate("1 cm", (ax.get_xlim()[0], CRITERION_ERROR * 1.15), fontsize=8,
                        color="grey")  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall seconds per simulated second (1 world)")
        ax.set_ylabel("error")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=6, fontsize=9,
               title="o stable, x unstable (errors of unstable runs clipped to 100); "
               "point labels: substeps per 1/60 s")  # fmt: skip

    ax = axes.flat[4]
    ks = np.array(STIFFNESS_PER_MASS, dtype=float)
    for method in METHODS:
        if method == "forward_euler":
            continue  # never stable
        h = np.array([steps[(method, k)] for k in STIFFNESS_PER_MASS])
        shown = np.where(np.isinf(h), MAX_SEARCHED_STEP, h)
        ax.plot(ks, shown, "o-", color=colours[method], label=method)
        for k, value in zip(ks, h, strict=True):
            if math.isinf(value):
                ax.annotate("^", (k, MAX_SEARCHED_STEP), color=colours[method], ha="center")
    fine = np.geomspace(ks[0], ks[-1], 50)
    ax.plot(fine, 2 / np.sqrt(fine), "k--", lw=1, label="theory: omega h = 2 (symplectic Euler)")
    ax.plot(fine, 2 * np.sqrt(2) / np.sqrt(fine), "k:", lw=1, label="theory: omega h = 2.83 (RK4)")
    ax.axhline(FRAME, color="grey", lw=0.8)
    ax.annotate("1/60 s", (ks[0], FRAME * 1.1), fontsize=8, color="grey")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("k / m (1/s^2)")
    ax.set_ylabel("largest stable step h (s)")
    ax.set_title(
        f"Largest stable step, undamped spring, {PERIODS} periods\n"
        f"(forward Euler: no stable step, not shown; "
        f"implicit Euler: stable up to {MAX_SEARCHED_STEP:g} s, the search's limit)",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)

    ax = axes.flat[5]
    ladder = [t for t in effects_single if t.case.copies is None]
    undeclared = [t for t in effects_single if t.case.copies is not None]
    labels = [t.case.label for t in ladder] + [f"[undeclared] {t.case.copies}" for t in undeclared]
    values = [t.microseconds_per_step for t in ladder + undeclared]
    spreads = [t.spread * t.microseconds_per_step / 2 for t in ladder + undeclared]
    ypos = np.arange(len(labels))[::-1]
    ax.barh(ypos, values, xerr=spreads, color=["C0"] * len(ladder) + ["C7"] * len(undeclared))
    ax.set_yticks(ypos, labels, fontsize=8)
    ax.set_xlabel("us per World.step (1 world, 8 substeps); bars: +/- half the spread")
    ax.set_title("What each effect costs\n(grey: everything present, only the named "
                 "row's effects declared)", fontsize=9)  # fmt: skip
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def code_state() -> str:
    """The commit, and the files that differ from it (the run measures the working tree)."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        changed = subprocess.run(
            ["git", "status", "--porcelain", "--", "squishy_env", "configs", "benchmarks"],
            capture_output=True, text=True, check=True,
        ).stdout.split("\n")  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    files = sorted(line[3:] for line in changed if line.strip())
    if not files:
        return f"commit {commit}, clean"
    return f"commit {commit} plus uncommitted changes to: {', '.join(files)}"


def load_average() -> str:
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return "unknown"
    return f"{one:.2f} / {five:.2f} / {fifteen:.2f} (1 / 5 / 15 min)"


def criterion_text() -> str:
    return (
        f"**Criterion.** The env needs (1) accuracy: every blob point within "
        f"{100 * CRITERION_ERROR:g} cm of the converged reference at "
        f"{' and '.join(f'{t:g} s' for t in CRITERION_TIMES)}, the end of the default "
        "drop's free fall (it touches the floor at 1.01 s) and just after the first "
        "impact and bounce, where the contact stages' first-order error shows. 1 cm is a "
        "third of the task's 3 cm touch tolerance (`task.TOUCH_TOLERANCE`), so integration "
        "error does not decide whether a point counts as touching the pad, and the "
        "touchdown (which the reward scores) happens where it physically would. (2) "
        f"Stability: the default drop and a {IMPACT_SPEED:g} m/s floor impact (faster "
        "than any touchdown the task rewards) stay finite, never turn the outline inside "
        "out, gain no energy over the run and settle, and (3) `Scene.build` runs it as "
        "asked: its stable-step check (`health.stable_substeps`, which also keeps omega h "
        "<= 1 for explicit integrators because contacts store energy in stiff springs) "
        "does not raise the substeps. Cost: wall time per simulated "
        f"second per world in a batch of {BATCH_WORLDS} worlds (the PPO config's n_envs); "
        "the 1-world figure is given too. The looser variant asks for 1 cm at 1 s only "
        "(free fall: it rewards exactness in flight and ignores the landing)."
    )


def report(
    results: dict,
    infos: dict,
    steps: dict,
    modes: dict,
    effects_text: str,
    runtime: float,
    loads: tuple[str, str],
    repeats: int,
    code: str,
) -> str:
    blob = results["blob"]
    spring_front = ", ".join(f"{r.method} x{r.substeps}" for r in pareto(results["spring"]))
    stiff_front = ", ".join(f"{r.method} x{r.substeps}" for r in pareto(results["stiff"]))
    lines = [
        "# What accuracy costs: integrators, substeps and effects",
        "",
        "Generated by `benchmarks/accuracy_cost.py` (and `benchmarks/effects_cost.py`); "
        "figure: [accuracy_cost.png](accuracy_cost.png).",
        "",
        f"- Machine: {cpu_name()}, {os.cpu_count()} logical CPUs, "
        f"{numba.get_num_threads()} numba threads, {platform.system()} {platform.release()}",
        f"- Python {platform.python_version()}, numba {numba.__version__}, numpy {np.__version__}",
        f"- Date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC",
        f"- Command: `{shlex.join(['python', *sys.argv])}` (from the repository root)",
        f"- Code: {code}",
        f"- Load average at the start: {loads[0]}; at the end: {loads[1]} (the end "
        "figure includes this run's own load: up to 2 threads)",
        f"- Runtime: {runtime:.0f} s. Timings: median of {repeats} round-robin runs of "
        "each scenario, 1 world, after an untimed warm-up step; 'wall ms / sim s' is "
        "wall milliseconds per simulated second (60 `World.step` calls), which includes "
        "the fixed cost of a call (see the effects table's first row); the blob is also "
        f"timed in a batch of {BATCH_WORLDS} worlds (the first {BATCH_FRAMES // 60} s, "
        f"median of {BATCH_REPEATS} after {BATCH_WARMUP} warm-up steps), per world.",
        "",
        "![error against cost](accuracy_cost.png)",
        "",
        "## The integrators",
        "",
        "All share one signature and are picked by name (`integrator:` in a scene); the "
        "held contacts act inside every force evaluation and the contact stages run after "
        "the integrator in every substep, the same for all (docs/contacts.md).",
        "",
        "| integrator | force evaluations / substep | order | undamped oscillator |",
        "|---|---:|---:|---|",
        "| forward_euler | 1 | 1 | energy x (1 + (omega h)^2) per substep: never stable |",
        "| semi_implicit_euler | 1 | 1 | stable iff omega h < 2; energy bounded, "
        "oscillating by about omega h / 2 |",
        "| velocity_verlet | 2 | 2 (1 for the damping term) | stable iff omega h < 2; "
        "energy error (omega h)^2 / 4 |",
        "| rk4 | 4 | 4 | stable iff omega h < 2.83; energy decays by (omega h)^6 / 72 per "
        "substep |",
        "| implicit_euler | 1 + conjugate gradients (<= 50 matrix products) | 1 | always "
        "stable; energy x 1 / (1 + (omega h)^2) per substep |",
        "",
        "Velocity Verlet evaluates a velocity-dependent force (spring damping, drag) at "
        "the half-step velocity in its second kick, so with damping its error has a "
        "first-order term (size gamma h, gamma = damping / mass); "
        "`tests/physics/test_integrator_accuracy.py` measures both orders.",
        "",
        "**Implicit Euler's numerical damping.** Linearised backward Euler multiplies an "
        "undamped mode's energy by 1 / (1 + (omega h)^2) every substep: an artificial "
        "damping ratio of about omega h / 2 for omega h << 1, and a mode with omega h >> 1 "
        "is gone within a substep or two. Its period is too long by (omega h)^2 / 3. The "
        f"default blob's deformation modes span omega = {modes['omega_min']:.3g} to "
        f"{modes['omega_max']:.3g} rad/s; its springs' own damping is stiffness-"
        f"proportional (c/k = {1e3 * modes['damping_over_stiffness']:.3g} ms), a damping "
        "ratio (c/k) omega / 2, so for omega h << 1 the artificial damping is "
        f"h / (c/k) times the physical one on every mode: "
        + ", ".join(
            f"{n} substeps: {FRAME / n / modes['damping_over_stiffness']:.2g}x"
            for n in (1, 2, 4, 8, 16, 64)
        )
        + ". It buys stability at any step (the stiff tests run k/m = 1e6 per kg at "
        "1/60 s with one substep); it costs bounces (energy is lost to the integrator as "
        "well as to restitution: see the blob's errors after the landing) and vibration.",
        "",
        "Contacts run after the integrator, so implicit Euler passes their position "
        "corrections on to the rest of each body through its own system "
        "(`integrators.spread_contact_corrections`): without that, very stiff springs at "
        "large steps (k/m = 1e6 per kg, 1 substep) held the contact stage's push-out in "
        "the springs next to the contact, and the blob came to rest a few cm squashed "
        "with strain energy locked in; now it rests at its own height, within 1 mm.",
        "",
        "**Fast substeps run in pieces.** The bounce and blob scenes have contacts, so "
        "their step cuts a substep in which a point would travel more than "
        f"{TRAVEL_FRACTION:.0%} of the smallest body's size into as many equal pieces as "
        "keep it within that (F12 in docs/stability.md), as it does in every scene users "
        f"build: the box lands at {landing_speed(bounce_spec('rk4', 1)):.1f} m/s (substeps "
        f"cut: {cut_substeps(bounce_spec('rk4', 1), landing_speed(bounce_spec('rk4', 1)))}), "
        f"the blob at {landing_speed(blob_spec('rk4', 1)):.1f} m/s "
        f"({cut_substeps(blob_spec('rk4', 1), landing_speed(blob_spec('rk4', 1)))}; the "
        f"same at its {IMPACT_SPEED:g} m/s impact), so those rows are not fixed steps "
        "around the impact. The pieces keep Verlet and RK4 from gaining energy at the "
        "impact at 2 to 4 substeps; semi-implicit Euler, whose velocity runs half a "
        "substep ahead of its position, gains energy from the changing step where "
        "omega h is above 1 (the box at 2 substeps, which `Scene.build` runs at 4).",
        "",
        f"## Single spring oscillator (k/m = {SPRING_K:g} per kg, omega = "
        f"{math.sqrt(SPRING_K):g} rad/s, {PERIODS} periods)",
        "",
        "A 1 kg point on an undamped spring to a pinned anchor, released at rest 0.1 m "
        "from its rest length; analytic reference. Period error from a straight-line fit "
        "of the unwrapped phase atan2(-u/omega, r) over the run; energy drift E(end)/E0 "
        "- 1; state error |(r, u/omega) - exact| / amplitude at the end. Stable: finite, "
        "the energy not growing (its largest value over the last tenth of the frames at "
        "most 5 % above its largest over the first tenth; a bounded oscillation of the "
        "energy, as symplectic Euler's, is stable) and never 100x the start's. The period "
        "error is given for stable runs only (an unstable one soon leaves the linear "
        "regime: the point passes the anchor).",
        "",
        *oscillator_table(results["spring"]),
        "",
        f"Pareto front: {spring_front}.",
        "",
        f"## Stiff oscillator (k raised 100x: k/m = {STIFF_K:g}, omega = "
        f"{math.sqrt(STIFF_K):g} rad/s, {PERIODS} periods)",
        "",
        *oscillator_table(results["stiff"]),
        "",
        f"Pareto front: {stiff_front}.",
        "",
        "## Free fall with a bounce",
        "",
        "A 0.2 m box of 4 points (0.4 kg, k = 1000 N/m, k/m per point = 1e4 per s^2, "
        "damping 0.5 N s/m, restitution 0.5 against a floor of restitution 0.5, no "
        "friction), its bottom dropped from 1 m. Before the impact the error is against "
        "the analytic parabola (every point falls as x0 - g t^2 / 2). The bounce height "
        "is the apex of the centroid in its first flight (from its height and speed in "
        "flight) minus half the box, against RK4 at "
        f"{REFERENCE_SUBSTEPS} substeps: {infos['bounce']['reference_height']:.5f} m "
        f"(RK4 at {CHECK_SUBSTEPS} substeps differs by "
        f"{infos['bounce']['reference_check']:.2g} m). A rigid body would rise to "
        f"e^2 h0 = {infos['bounce']['rigid_height']:.3g} m; a soft box does not, because "
        "the contact impulse stops only its bottom points and the rest of the impact "
        "goes into its springs, which the damping then takes. Stable: finite, no energy "
        "gained over the run, none gained in its last 0.25 s. Peak E / E0 shows energy "
        "injected by the contacts' positional correction at large steps.",
        "",
        *bounce_table(results["bounce"]),
        "",
        "## The default blob: drop, landing, rest (the headline)",
        "",
        '`load_scene("default")`: the 25-point ring blob dropped from 5.5 m into the '
        f"arena, run for {BLOB_SECONDS:g} s. Errors: the largest distance of any point "
        f"from the same point in the reference, RK4 at {REFERENCE_SUBSTEPS} substeps "
        f"(h = {FRAME / REFERENCE_SUBSTEPS:.3g} s), in m. Reference check, RK4 at "
        f"{CHECK_SUBSTEPS} against {REFERENCE_SUBSTEPS} substeps: "
        + ", ".join(
            f"{fmt(e)} m at {t:g} s"
            for t, e in zip(BLOB_TIMES, infos["blob"]["check_errors"], strict=True)
        )
        + f", rest shape {fmt(infos['blob']['check_shape'])} m (the contact stages make "
        "every method first order after the landing, so the reference's own error is "
        "about a quarter of these differences). Rest shape error: the largest difference "
        f"of (point - centroid) from the reference's at {BLOB_SECONDS:g} s. Drop stable: "
        "finite, outline never inverted, no energy gained over the run or in its last "
        "second, centroid slower than 0.1 m/s at the end. 10 m/s impact: the blob "
        f"launched so that it hits the floor at 10 m/s, {IMPACT_SECONDS:g} s, the same "
        "tests.",
        "",
        *blob_table(blob),
        "",
        "Health of the same runs (energy relative to the start, outline area relative to "
        "the rest area):",
        "",
        *health_table(blob),
        "",
        "## The contact solver: rest, a slope, and its cost",
        "",
        "Held contacts (docs/contacts.md) at the default scene's 8 substeps: the default "
        f"blob alone on the floor, settled {CONTACT_SETTLE:g} s, then watched "
        f"{CONTACT_WATCH:g} s (largest kinetic energy per kg, fastest drift of its centre "
        "over a second); a 0.4 m box on a slope inside the friction cone (its drift over "
        "10 s) and outside it (its acceleration against Coulomb's g (sin - mu cos)); the "
        "cost of a simulated second of the blob at rest (held contacts and contact stages "
        "at work in every substep) against the same blob floating without gravity, where "
        "nothing touches (`benchmarks/contact_scenarios.py` has the stacks and scenes).",
        "",
        *contact_table(results["contacts"]),
        "",
        "## The largest stable step as stiffness grows",
        "",
        f"The undamped spring oscillator at k/m = 1e2 ... 1e6 per kg, {PERIODS} periods; "
        "the largest step h found stable (finite, energy not growing, as above, over "
        f"{PERIODS} periods and at least 4000 substeps, and never {STABILITY_BLOWUP:.0e} "
        f"times the start's; released {STABILITY_AMPLITUDE:g} m from rest length, so even "
        "the large bounded orbits near the limit stay linear) by bisection in log h, and "
        "the substeps per 1/60 s frame that it implies.",
        "",
        *stability_table(steps, modes, blob),
        "",
        "## What each effect costs",
        "",
        effects_text,
        "",
        "## Which integrator when",
        "",
        *summary_lines(results, modes),
    ]
    return "\n".join(lines) + "\n"


def summary_lines(results: dict, modes: dict) -> list[str]:
    blob = results["blob"]
    by_key = {(r.method, r.substeps): r for r in blob}
    default = load_scene("default").spec
    current = by_key[(default["integrator"], default["substeps"])]

    def cost(r: Row) -> float:
        return r.extra["batch_cost"]

    def describe(r: Row) -> str:
        errors = dict(zip(BLOB_TIMES, r.extra["errors"], strict=True))
        return (
            f"{r.method} with {r.substeps} substeps ({1e3 * cost(r):.2f} ms per simulated "
            f"second per world at {BATCH_WORLDS} worlds, {ms(r)} ms for 1 world; error "
            f"{100 * errors[1.0]:.2g} cm at 1 s, {100 * errors[1.5]:.2g} cm at 1.5 s)"
        )

    def verdict(r: Row) -> str:
        if meets(r, CRITERION_TIMES):
            return "it meets the criterion"
        if not (r.stable and r.extra["impact"]["stable"]):
            return "it does not meet the criterion: it is not stable through both tests"
        errors = dict(zip(BLOB_TIMES, r.extra["errors"], strict=True))
        failing = [f"{100 * errors[t]:.3g} cm at {t:g} s" for t in CRITERION_TIMES
                   if errors[t] >= CRITERION_ERROR]  # fmt: skip
        return "it does not meet the criterion: its error is " + " and ".join(failing)

    passing = sorted((r for r in blob if meets(r, CRITERION_TIMES)), key=cost)
    loose = sorted((r for r in blob if meets(r, LOOSE_TIMES)), key=cost)
    lines = [
        "- **semi_implicit_euler** (the article's method): one force evaluation, "
        "symplectic (energy bounded, no drift), first order: in free fall it runs ahead "
        "of the parabola by g h t / 2. The cheapest per substep; needs omega h below "
        "about 2 for the stiffest mode (8 substeps for the default blob).",
        "- **velocity_verlet**: two force evaluations, second order for position-only "
        "forces (exact in free fall), the same stability limit; with damping its error "
        "has a first-order term, and under the held contacts its bounces come off a "
        "little too fast, first order in h (docs/contacts.md). Exact in flight.",
        "- **rk4**: four evaluations, fourth order on smooth motion and a 41 % larger "
        "stability limit; once contacts act it is first order like the rest, so its "
        "extra evaluations buy little in contact-rich scenes. For smooth, contact-free "
        "references.",
        "- **implicit_euler**: for stiff springs at large steps (k/m up to 1e6 per kg at "
        "one substep), at the price of numerical damping (energy x 1/(1 + (omega h)^2) "
        "per substep, h/(c/k) times the blob's own damping): bounces and vibrations die "
        "early, so it is the least accurate after a landing.",
        "- **forward_euler**: a baseline only: it adds energy to every undamped "
        "oscillation and survives the blob only thanks to the springs' damping "
        f"(h < c/k = {1e3 * modes['damping_over_stiffness']:.3g} ms).",
        "",
        criterion_text(),
        "",
        f"The current default is {describe(current)}: {verdict(current)}.",
        "",
    ]
    article = by_key[("semi_implicit_euler", 8)]
    if article is not current:
        lines += [
            f"The article's method at 8 substeps, {describe(article)}: {verdict(article)}; "
            f"the default costs {cost(current) / cost(article):.2f}x as much (batched).",
            "",
        ]
    if passing:
        lines += [
            "Meet the criterion, cheapest first (batched cost): "
            + "; ".join(f"{r.method} x{r.substeps} ({1e3 * cost(r):.2f} ms)" for r in passing[:8])
            + ".",
            "",
            (
                "**Recommendation: the current default**, the cheapest that meets the criterion."
                if passing[0] is current
                else f"**Recommendation: {describe(passing[0])}**, the cheapest that meets the "
                f"criterion: {cost(passing[0]) / cost(current):.2f}x the current default's "
                "batched cost."
            ),
        ]
    else:
        lines.append("No tested configuration meets the criterion.")
    lines.append("")
    if loose:
        lines.append(
            "Under the looser variant (1 cm at 1 s only) the cheapest is "
            + ("the current default" if loose[0] is current else describe(loose[0]))
            + (
                "; then "
                + "; ".join(
                    f"{r.method} x{r.substeps} ({1e3 * cost(r):.2f} ms)" for r in loose[1:5]
                )
                if len(loose) > 1
                else ""
            )
            + "."
        )
    else:
        lines.append("No tested configuration meets the looser variant.")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per configuration")
    parser.add_argument("--out-dir", type=Path, default=Path("docs"), help="output folder")
    parser.add_argument(
        "--code-state",
        help="what code is measured, for the report (default: the git commit and changed files)",
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    if sorted(METHODS) != sorted(INTEGRATORS):
        raise RuntimeError(f"METHODS {METHODS} do not match INTEGRATORS {sorted(INTEGRATORS)}")
    started = time.perf_counter()
    load_start = load_average()
    progress(f"load average: {load_start}")
    results, infos = {}, {}
    scenarios: list[tuple[str, Callable[[], object]]] = [
        ("spring", lambda: oscillator_rows(SPRING_K, args.repeats, "spring")),
        ("stiff", lambda: oscillator_rows(STIFF_K, args.repeats, "stiff")),
        ("bounce", lambda: bounce_rows(args.repeats)),
        ("blob", lambda: blob_rows(args.repeats)),
        ("contacts", lambda: contact_rows(args.repeats)),
    ]
    for name, run in scenarios:
        progress(f"scenario {name} ...")
        out = run()
        if isinstance(out, tuple):
            results[name], infos[name] = out
        else:
            results[name] = out
    progress("largest stable steps ...")
    steps = largest_stable_steps()
    modes = blob_modes()
    progress("effects ...")
    single, batched, check = effects_cost.measure(max(args.repeats, 5), progress)
    effects_text = (
        effects_cost.description(max(args.repeats, 5))
        + "\n\n"
        + effects_cost.markdown_tables(single, batched, check)
    )
    args.out_dir.mkdir(parents=True, exist_ok=True)
    plot(results, steps, single, args.out_dir / "accuracy_cost.png")
    runtime = time.perf_counter() - started
    text = report(
        results, infos, steps, modes, effects_text, runtime, (load_start, load_average()),
        args.repeats, args.code_state or code_state(),
    )  # fmt: skip
    (args.out_dir / "accuracy_cost.md").write_text(text)
    progress(f"wrote {args.out_dir / 'accuracy_cost.md'} and accuracy_cost.png in {runtime:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
