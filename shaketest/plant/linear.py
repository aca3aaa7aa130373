"""Analytic frequency responses of the friction-free table, for validating the simulator.

With friction off the plant of Eq. 6 is linear:

    G(s) = Y/U = A_p K_q G_v(s) L(s) / [(M(s) s² + B_p s)(V_t s/(4β_e) + K_ce) + A_p² s]

(G_v the valve dynamics, L the controller's valve lead, M(s) the apparent mass: m for a rigid
payload, m_t + m_s (c_s s + k_s)/(m_s s² + c_s s + k_s) with an SDOF specimen). The drive d
passes the 4th-order command filter F(s) = ω_f⁴/(s + ω_f)⁴. The kernel feeds the filter the
command at the end of each control interval (half a control sample early: e^{+sT/2} outside the
loop) and holds u over the interval (half a sample late: e^{−sT/2} inside the loop, plus T with
the computation delay).

Every control law is linear here (friction off), so :func:`control_law` evaluates it on
phasors: u = C(s)·[y, v, a, p, u_prev] + C_r(s)·r, and the loop closes by superposition
(docs/control-design.md §4): U = law(0, R) / (1 − law(G, 0)); the loop gain broken at the
valve command is L(s) = −law(G, 0), whose margins :func:`loop_margins` reports.
"""

from __future__ import annotations

import math

import numpy as np

from ..control import registry
from ..errors import InputError
from .model import PlantParams
from .valve_lead import LEAD_RATIO, lead_response


def apparent_mass(plant: PlantParams, s: np.ndarray) -> np.ndarray:
    """M(s) = F/(s² Y), kg: the payload's force per table acceleration (complex for a specimen)."""
    pl = plant.payload
    if pl.type == "rigid":
        return np.full_like(s, pl.mass)
    if plant.hysteresis is not None:  # the storeys at small amplitude (docs/theory.md §8.5)
        from .shear_building import elastic_apparent_mass

        return pl.table_mass + elastic_apparent_mass(plant, s)
    wn = 2 * math.pi * pl.specimen_frequency
    k, c = pl.specimen_mass * wn**2, 2 * pl.specimen_damping * pl.specimen_mass * wn
    return pl.table_mass + pl.specimen_mass * (c * s + k) / (pl.specimen_mass * s**2 + c * s + k)


def _plant_tf(plant: PlantParams, s: np.ndarray) -> np.ndarray:
    h = plant.hydraulics
    m = apparent_mass(plant, s)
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
    if plant.model_valve is not None:
        g = g * lead_response(tau, plant.model_valve, s)
    elif tau > 0:
        g = g * (tau * s + 1) / (tau / LEAD_RATIO * s + 1)
    delay = 0.5 + (1.0 if plant.sensors.computation_delay else 0.0)
    return g * np.exp(-s * delay / plant.timing.control_rate)


def command_filter_tf(plant: PlantParams, s: np.ndarray) -> np.ndarray:
    """F(s) = ω_f⁴/(s + ω_f)⁴, the data-rate linear interpolation (sinc²) and the T/2 advance."""
    w = 2 * math.pi * plant.timing.reference_filter
    f = s.imag / (2 * math.pi)
    advance = np.exp(0.5 * s / plant.timing.control_rate)
    return (w / (s + w)) ** 4 * np.sinc(f / plant.timing.data_rate) ** 2 * advance


def _plant_response(plant: PlantParams, s: np.ndarray) -> np.ndarray:
    """Measured [Y, V, A, P] per valve command U (noise-free sensors), shape (4, len(s))."""
    h = plant.hydraulics
    y = _plant_tf(plant, s)
    p = (apparent_mass(plant, s) * s**2 + h.viscous_damping * s) * y / h.piston_area
    return np.array([y, s * y, s**2 * y, p])


def control_law(plant: PlantParams, controller: str, meas, u_prev, r, s) -> np.ndarray:
    """The friction-free control law on phasors: U from measured [Y, V, A, P], the previous
    sample's U and the filtered command R (m); linear, so it is zero when all inputs are.

    The law is the controller's ``linear_law`` (:mod:`shaketest.control.registry`; the
    shipped ones are in :mod:`shaketest.control.linear_laws`).

    Raises
    ------
    InputError
        For an unknown controller or one without an analytic law.
    """
    entry = registry.get(controller)
    law = entry.code().linear_law
    if law is None:
        raise InputError(f"controller {controller}: no analytic linear law (its registry "
                         f"entry has linear_law=None)")
    return law(plant, plant.gains[controller], meas, u_prev, r, s)


def loop_gain(plant: PlantParams, controller: str, f_hz) -> np.ndarray:
    """L(jω) = −C(s)·G(s), the friction-free loop broken at the valve command (docs §4)."""
    s = 2j * math.pi * np.asarray(f_hz, dtype=float)
    delay = np.exp(-s / plant.timing.control_rate)
    return -control_law(plant, controller, _plant_response(plant, s), delay, 0 * s, s)


def loop_margins(plant: PlantParams, controller: str, f_hz=None) -> dict:
    """Gain margin (dB), phase margin (°), modulus margin min|1 + L| and their frequencies.

    The phase margin is the smallest over the gain crossovers, the gain margin is read at the
    −180° crossing of largest |L|. A negative phase or gain margin means an unstable loop; the
    modulus margin alone does not tell (docs/control-design.md §4).
    """
    f = np.geomspace(0.05, 0.5 * plant.timing.control_rate, 20000) if f_hz is None else f_hz
    lg = loop_gain(plant, controller, f)
    mag, ph = np.abs(lg), np.unwrap(np.angle(lg))
    out = {"modulus_margin": float(np.min(np.abs(1 + lg))),
           "modulus_margin_hz": float(f[np.argmin(np.abs(1 + lg))])}
    cross = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    pms = [(math.degrees((ph[i] % (2 * math.pi)) - math.pi), f[i]) for i in cross]
    if pms:
        pm, fpm = min(pms, key=lambda t: abs(t[0]))
        out.update(phase_margin_deg=pm, crossover_hz=float(fpm))
    turns = np.nonzero(np.diff(np.floor((ph + math.pi) / (2 * math.pi))))[0]
    if turns.size:
        i = turns[np.argmax(mag[turns])]
        out.update(gain_margin_db=float(-20 * np.log10(mag[i])), phase_crossover_hz=float(f[i]))
    return out


def closed_loop_frf(plant: PlantParams, controller: str, f_hz) -> np.ndarray:
    """Analytic FRF from drive (m) to table acceleration (m/s²) of the friction-free loop.

    Parameters
    ----------
    plant : PlantParams
        Must have friction disabled (e.g. the ``linear`` preset); a rigid payload or an SDOF
        specimen, the controllers' filters and load observer as the preset sets them.
    controller : str
        A registered controller with a linear law (:mod:`shaketest.control.registry`).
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
    g = _plant_response(plant, s)
    delay = np.exp(-s / plant.timing.control_rate)
    u_ref = control_law(plant, controller, 0 * g, 0 * s, np.ones_like(s), s)
    u = u_ref / (1 - control_law(plant, controller, g, delay, 0 * s, s))
    return s**2 * g[0] * u * command_filter_tf(plant, s)
