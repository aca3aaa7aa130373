"""A proportional displacement loop, u = kp (r − y_m): a controller in a user's own file.

    shaketest sine --controller examples/controllers/p_only.py --plant paper --freq 2

loads it without editing shaketest (docs/control-design.md §7). A plant file sets its gain with
``[controllers.p-only] kp = 500.0``.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

#: the --controller name once loaded, and the plant file's [controllers.p-only] table
NAME = "p-only"
HELP = "proportional displacement loop"
#: no integrators, no observers
STATE_SIZE = 0


@dataclass(frozen=True)
class Gains:
    kp: float = 1000.0  # V/m


def parameter_vector(gains: Gains, plant) -> np.ndarray:
    """The ``cp`` the step reads: [kp] (V/m)."""
    return np.array([gains.kp])


@njit(cache=True, error_model="numpy")
def step(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, dt):
    """Valve command, V: kp times the displacement error (the kernel's valve lead clips it)."""
    return cp[0] * (r0 - ym)


def linear_law(plant, gains, meas, u_prev, r, s):
    """The same law on phasors with friction off (meas = [Y, V, A, P]): analytic FRF, margins."""
    return gains.kp * (r - meas[0])
