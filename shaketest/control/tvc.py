"""Three-variable control (TVC): the usual industrial shaking-table inner loop.

Displacement, velocity and acceleration feedback plus model-based feedforward of the command's
velocity, acceleration and jerk:

    u = k_d (r − y) + k_v (r′ − v) + k_a (r″ − a) + (A/K_q) r′ + (K_c m/(A K_q)) r″
        + (V_t m/(4 β_e A K_q)) r‴

The feedforward inverts the friction-free linear plant (flow = A v + K_c p + V_t/(4β_e) p′ with
p = m a / A), so the loop tracks well where friction is small; it does not compensate friction.
With ``position_filter`` / ``velocity_filter`` > 0 the displacement and velocity fed back are the
complementary estimates ŷ, v̂ of docs/control-design.md §2 (the acceleration stays raw: it damps
the oil column, and any filter there would delay it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import robust
from .jit_cache import configure as _configure_jit_cache
from .robust import FilterCorners

_configure_jit_cache()  # before any @njit: numba picks its cache folder at decoration

STATE_SIZE = robust.STATE_SIZE
CP_FILTER = 7


@dataclass(frozen=True)
class TVCGains:
    kd: float = 2500.0    # V/m, displacement feedback
    kv: float = 2.0       # V·s/m, velocity feedback
    ka: float = 0.02      # V·s²/m, acceleration feedback (damps the oil column)
    feedforward: bool = True
    position_filter: float = 0.0  # Hz, docs/control-design.md §2 (0 = raw sensor)
    velocity_filter: float = 0.0  # Hz


def parameter_vector(gains: TVCGains, plant) -> np.ndarray:
    h = plant.controller_hydraulics
    m = plant.controller_mass
    kq, a = h.flow_gain, h.piston_area
    ff = 1.0 if gains.feedforward else 0.0
    return np.array([gains.kd, gains.kv, gains.ka,
                     ff * a / kq,
                     ff * h.flow_pressure_coeff * m / (a * kq),
                     ff * h.volume * m / (4.0 * h.bulk_modulus * a * kq),
                     h.max_voltage,
                     *FilterCorners(gains.position_filter, gains.velocity_filter).vector()])


@njit(cache=True, error_model="numpy")
def tvc_step(ym, vm, a, r0, r1, r2, r3, cp, cs, dt):
    """Valve command u, V, from measured y, v, a and command derivatives r0..r3 (SI)."""
    y, v, _ = robust.estimate(ym, vm, 0.0, a, cp[CP_FILTER:], 0.0, 0.0, 0.0, cs, dt)
    u = (cp[0] * (r0 - y) + cp[1] * (r1 - v) + cp[2] * (r2 - a)
         + cp[3] * r1 + cp[4] * r2 + cp[5] * r3)
    return min(max(u, -cp[6]), cp[6])


@njit(cache=True, error_model="numpy")
def tvc_kernel_step(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, dt):
    """:func:`tvc_step` in the kernel's uniform signature (``control.step``)."""
    return tvc_step(ym, vm, am, r0, r1, r2, r3, cp, cs, dt)
