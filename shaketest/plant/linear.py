"""Analytic frequency responses of the friction-free table, for validating the simulator.

With friction off the plant of Eq. 6 is linear:

    G(s) = Y/U = A_p K_q G_v(s) L(s) / [(m s² + B_p s)(V_t s/(4β_e) + K_ce) + A_p² s]

(G_v the valve dynamics, L the controller's valve lead). The drive d passes the 4th-order
command filter F(s) = ω_f⁴/(s + ω_f)⁴. The kernel feeds the filter the command at the end of each
control interval (half a control sample early: e^{+sT/2} outside the loop) and holds u over the
interval (half a sample late: e^{−sT/2} inside the loop, plus T with the computation delay).
"""

from __future__ import annotations

import math

import numpy as np

from ..backends.sim import LEAD_RATIO
from .model import PlantParams


def _plant_tf(plant: PlantParams, s: np.ndarray) -> np.ndarray:
    h = plant.hydraulics
    if plant.payload.type != "rigid":
        raise NotImplementedError("the analytic FRF covers the rigid payload only")
    m = plant.payload.total_mass
    kce = h.flow_pressure_coeff + h.leakage
    den = (m * s**2 + h.viscous_damping * s) * (h.volume * s / (4 * h.bulk_modulus) + kce)
    den = den + h.piston_area**2 * s
    g = h.piston_area * h.flow_gain / den
    wv = 2 * math.pi * plant.valve.bandwidth
    if plant.valve.model == "first-order":
        g = g * wv / (s + wv)
    elif plant.valve.model == "second-order":
        g = g * wv**2 / (s**2 + 2 * plant.valve.damping * wv * s + wv**2)
    tau = plant.model_valve_lag
    if tau > 0:
        g = g * (tau * s + 1) / (tau / LEAD_RATIO * s + 1)
    delay = 0.5 + (1.0 if plant.sensors.computation_delay else 0.0)
    return g * np.exp(-s * delay / plant.timing.control_rate)


def command_filter_tf(plant: PlantParams, s: np.ndarray) -> np.ndarray:
    """F(s) = ω_f⁴/(s + ω_f)⁴, the data-rate linear interpolation (sinc²) and the T/2 advance."""
    w = 2 * math.pi * plant.timing.reference_filter
    f = s.imag / (2 * math.pi)
    advance = np.exp(0.5 * s / plant.timing.control_rate)
    return (w / (s + w)) ** 4 * np.sinc(f / plant.timing.data_rate) ** 2 * advance


def closed_loop_frf(plant: PlantParams, controller: str, f_hz) -> np.ndarray:
    """Analytic FRF from drive (m) to table acceleration (m/s²) of the friction-free loop.

    Parameters
    ----------
    plant : PlantParams
        Must have friction disabled (e.g. the ``linear`` preset) and a rigid payload.
    controller : str
        ``pid``, ``tvc`` or ``backstepping``. With an exact model the backstepping law makes
        y follow the filtered command exactly (ERRATA B.3 with zero friction), so its loop is F(s).
    f_hz : array_like
        Frequencies, Hz.

    Returns
    -------
    ndarray of complex
        H(f) = (j2πf)² Y(f)/D(f), (m/s²)/m.
    """
    if plant.friction.enabled:
        raise ValueError("closed_loop_frf needs a friction-free plant (preset 'linear')")
    s = 2j * math.pi * np.asarray(f_hz, dtype=float)
    g = _plant_tf(plant, s)
    gains = plant.gains[controller]
    if controller == "pid":
        c = gains.kp + gains.ki / s + gains.kd * s
        y = c * g / (1 + c * g)
    elif controller == "tvc":
        h, m = plant.hydraulics, plant.controller_mass
        ff = 1.0 if gains.feedforward else 0.0
        kq, a = h.flow_gain, h.piston_area
        forward = ff * (a / kq * s + h.flow_pressure_coeff * m / (a * kq) * s**2
                        + h.volume * m / (4 * h.bulk_modulus * a * kq) * s**3)
        fb = gains.kd + gains.kv * s + gains.ka * s**2
        y = g * (fb + forward) / (1 + g * fb)
    elif controller == "backstepping":
        y = np.ones_like(s)
    else:
        raise ValueError(f"unknown controller {controller!r}")
    return s**2 * y * command_filter_tf(plant, s)
