"""PID displacement loop without friction compensation (the paper's comparison controller).

Units (the paper does not state them; these give the velocity constant ~165 1/s and ~61° phase
margin on the paper's table, docs/theory.md §3.1):

* P = 2.5 V/mm  → ``kp = 2500`` V/m
* I = 0.05 V/(mm·s) → ``ki = 50`` V/(m·s)
* D = 0.1 V·ms/mm → ``kd = 0.1`` V·s/m (D read as V·s/mm would leave only ~9° of margin)

The derivative acts on the measured velocity error (r' − v), so a step in the command does not
kick the valve; the integrator stops while the valve is saturated (anti-windup). With
``position_filter`` > 0 the displacement fed back is the complementary estimate ŷ of
docs/control-design.md §2.1 (displacement sensor below the corner, integrated velocity above).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import robust
from .jit_cache import configure as _configure_jit_cache
from .robust import FilterCorners

_configure_jit_cache()  # before any @njit: numba picks its cache folder at decoration

#: [integral of e (m·s)] then the estimator's state (``robust.S_*``)
EST = 1
STATE_SIZE = EST + robust.STATE_SIZE
CP_FILTER = 4


@dataclass(frozen=True)
class PIDGains:
    kp: float = 2500.0   # V/m
    ki: float = 50.0     # V/(m·s)
    kd: float = 0.1      # V·s/m
    position_filter: float = 0.0  # Hz, docs/control-design.md §2.1 (0 = raw sensor)


def parameter_vector(gains: PIDGains, plant) -> np.ndarray:
    """Packed parameters for :func:`pid_step`."""
    corners = FilterCorners(position_filter=gains.position_filter).vector()
    return np.array([gains.kp, gains.ki, gains.kd, plant.controller_hydraulics.max_voltage,
                     *corners])


@njit(cache=True, error_model="numpy")
def pid_step(ym, v, r0, r1, cp, cs, dt):
    """Valve command u, V, from measured y (m), v (m/s) and command r0 (m), r1 (m/s)."""
    kp, ki, kd, umax = cp[0], cp[1], cp[2], cp[3]
    y, _, _ = robust.estimate(ym, v, 0.0, 0.0, cp[CP_FILTER:], 0.0, 0.0, 0.0, cs[EST:], dt)
    e = r0 - y
    u = kp * e + ki * cs[0] + kd * (r1 - v)
    if abs(u) < umax or u * e < 0.0:
        cs[0] += e * dt
    return min(max(u, -umax), umax)


@njit(cache=True, error_model="numpy")
def pid_kernel_step(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, dt):
    """:func:`pid_step` in the kernel's uniform signature (``control.step``)."""
    return pid_step(ym, vm, r0, r1, cp, cs, dt)
