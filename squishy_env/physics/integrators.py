"""Time integrators, one signature for all, picked by name in the scene.

An integrator advances one world by one substep `h` (s):

    integrator(force_program, x, v, control, m, f, scratch, h)

`x`, `v` (P, 2) are updated in place; `f` (P, 2) and `scratch` (K, P, 2) are work
buffers; forces come from `accumulate_forces(force_program, ...)`, as many times as
the method needs. Contacts are not the integrator's business: the contact stages run
after it, the same whatever the integrator.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from squishy_env.physics.forces import accumulate_forces
from squishy_env.physics.model import Model

SEMI_IMPLICIT_EULER = 0
INTEGRATORS = {"semi_implicit_euler": SEMI_IMPLICIT_EULER}
SCRATCH_SLOTS = 1
"""Number of (P, 2) scratch buffers the most demanding integrator needs."""


def integrator_code(name: str) -> int:
    """The code of integrator `name`; `ValueError` listing the valid names."""
    if name not in INTEGRATORS:
        raise ValueError(f"unknown integrator {name!r}; valid integrators: {sorted(INTEGRATORS)}")
    return INTEGRATORS[name]


@njit(cache=True)
def semi_implicit_euler(
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
) -> None:
    """Symplectic Euler, the article's method: v += a h, then x += v h (new v)."""
    accumulate_forces(program, x, v, control, f, m)
    for p in range(x.shape[0]):
        w = m.point_inverse_masses[p]
        v[p, 0] += f[p, 0] * w * h
        v[p, 1] += f[p, 1] * w * h
        x[p, 0] += v[p, 0] * h
        x[p, 1] += v[p, 1] * h


@njit(cache=True)
def integrate(
    integrator: int,
    program: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    control: np.ndarray,
    m: Model,
    f: np.ndarray,
    scratch: np.ndarray,
    h: float,
) -> None:
    """Run integrator number `integrator` (a value of `INTEGRATORS`)."""
    if integrator == SEMI_IMPLICIT_EULER:
        semi_implicit_euler(program, x, v, control, m, f, scratch, h)
