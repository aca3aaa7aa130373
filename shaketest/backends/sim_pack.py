"""The simulated table's inputs packed in the compiled kernel's layouts: the plant's
parameters (``kernel.P_*``), the exact discretisation of the command filter, and the
interlocks' thresholds and ringing filters (``kernel.IL_*``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..plant import kernel as K
from ..plant import shear_building
from ..plant.model import PlantParams
from ..plant.valve_lead import lead_coefficients
from ..safety.interlocks import DETECTORS, Interlocks, ringing_filter

VALVE_KINDS = {"ideal": K.VALVE_IDEAL, "first-order": K.VALVE_FIRST,
               "second-order": K.VALVE_SECOND}


def plant_vector(plant: PlantParams) -> np.ndarray:
    """Pack a :class:`PlantParams` into the kernel's parameter layout (``kernel.P_*``)."""
    h, f, pl, s = plant.hydraulics, plant.friction, plant.payload, plant.sensors
    pp = np.zeros(K.N_PLANT_PARAMS)
    pp[K.P_AREA] = h.piston_area
    pp[K.P_KQ] = h.flow_gain
    pp[K.P_STIFF] = 4.0 * h.bulk_modulus / h.volume
    pp[K.P_KCE] = h.flow_pressure_coeff + h.leakage
    pp[K.P_BP] = h.viscous_damping
    pp[K.P_UMAX] = h.max_voltage
    pp[K.P_VALVE] = VALVE_KINDS[plant.valve.model]
    wv = 2 * math.pi * plant.valve.bandwidth
    pp[K.P_WV] = wv
    pp[K.P_ZV] = plant.valve.damping
    pp[K.P_FRICTION] = 1.0 if f.enabled else 0.0
    pp[K.P_S0], pp[K.P_S1], pp[K.P_S2] = f.sigma0, f.sigma1, f.sigma2
    pp[K.P_FC], pp[K.P_FS], pp[K.P_VS] = f.coulomb, f.static, f.stribeck_velocity
    if pl.type == "sdof":
        wn = 2 * math.pi * pl.specimen_frequency
        pp[K.P_SDOF] = 1.0
        pp[K.P_MASS] = pl.table_mass
        pp[K.P_MS] = pl.specimen_mass
        pp[K.P_KS] = pl.specimen_mass * wn**2
        pp[K.P_CS] = 2 * pl.specimen_damping * pl.specimen_mass * wn
    else:
        pp[K.P_MASS] = pl.mass
        pp[K.P_MS] = 1.0
    pp[K.P_INV_MASS], pp[K.P_INV_MS] = 1.0 / pp[K.P_MASS], 1.0 / pp[K.P_MS]
    pp[K.P_NY], pp[K.P_NV] = s.displacement_noise, s.velocity_noise
    pp[K.P_NP], pp[K.P_NA] = s.pressure_noise, s.acceleration_noise
    pp[K.P_DELAY] = 1.0 if s.computation_delay else 0.0
    (pp[K.P_LEAD_B0], pp[K.P_LEAD_B1], pp[K.P_LEAD_B2], pp[K.P_LEAD_A1],
     pp[K.P_LEAD_A2]) = lead_coefficients(plant.model_valve_lag, plant.model_valve,
                                          1.0 / plant.timing.control_rate)
    if plant.hysteresis is not None:  # the storeys replace the linear spring
        pp[K.P_SDOF] = K.SPECIMEN_HYSTERETIC
        pp = shear_building.pack(pp, plant)
    return pp


def command_filter(pole_hz: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of the critically damped 4th-order command filter.

    ω⁴/(s+ω)⁴ from the drive d to y*, with states (y*, y*′, y*″, y*‴) so the backstepping law
    gets the command's derivatives (docs/theory.md §3.3.3 needs y* up to y*‴).
    """
    ad, bd = _command_filter(float(pole_hz), float(dt))
    return ad.copy(), bd.copy()


@lru_cache(maxsize=16)
def _command_filter(pole_hz: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`command_filter`, once per pole and step (a run makes a backend per pass)."""
    from scipy.linalg import expm

    w = 2 * math.pi * pole_hz
    a = np.zeros((5, 5))
    a[0, 1] = a[1, 2] = a[2, 3] = 1.0
    a[3, :4] = [-w**4, -4 * w**3, -6 * w**2, -4 * w]
    a[3, 4] = w**4
    m = expm(a * dt)
    return np.ascontiguousarray(m[:4, :4]), np.ascontiguousarray(m[:4, 4])


def interlock_vector(il: Interlocks, dt: float, storey_drift: float = math.inf) -> np.ndarray:
    """Pack thresholds and the ringing detector's filters into the kernel's ``IL_*`` layout.

    The ringing detector's filters are :func:`~shaketest.safety.interlocks.ringing_filter` at the
    control rate ``1/dt``; ``storey_drift`` is the storey-drift threshold, m (inf: none).
    """
    v = np.zeros(K.N_IL)
    v[:K.N_DETECTORS] = [getattr(il, name) for name in DETECTORS]
    b, a, alpha = ringing_filter(il, 1.0 / dt)
    v[K.IL_DT] = dt
    v[K.IL_B0], v[K.IL_B1], v[K.IL_B2] = b
    v[K.IL_A1], v[K.IL_A2] = a[1], a[2]
    v[K.IL_ALPHA] = alpha
    v[K.IL_HF_SQUARED] = il.high_frequency_acceleration**2
    v[K.IL_DRIFT] = storey_drift
    return v
