"""Friction inside the commissioning (docs/commissioning.md §3.3).

The table's friction is identified by the constant-velocity and pre-sliding runs of
``friction identify`` (shaketest/friction/), with the force formed from the commissioned
piston area, moving mass and specimen, never from what the table declares. The identified
model then takes the friction out of Newton's equation: the bristle deflection ẑ(t) that the
measured velocity gives through it (it needs only σ0, F_c, F_s, v_s) makes the bristle force
σ0 ẑ, subtracted from the actuator force before the spectra are formed, and the bristle rate
dẑ/dt, whose cross-spectrum Ż is one more column of the fit, so that the masses are fitted to

    A P − σ0 Ẑ = [m_t + m_s T_s(s)] Acc + σ1 Ż + c V + k V/s

σ1 (the bristle damping) fitted with them and c carrying σ2 and what the model misses. The
linearised friction of §3.1 alone could not do that: at the commissioning's low levels the
friction's equivalent damping and stiffness change by a decade across the band (pre-sliding
at the small motions of the broadband drive, sliding at the specimen drive's), and a constant
(c, k) traded with the specimen's mass.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..plant.model import Friction
from .probe import Measurements, cross_spectra


def lugre_force(velocity: np.ndarray, fs: float, friction: Friction,
                bristle_rate: bool = False) -> np.ndarray:
    """F_f(t) of the LuGre model driven by a measured velocity, N (docs/friction-
    identification.md §1); with ``bristle_rate`` the bristles' dz/dt instead, m/s.

    Over each sample interval the velocity is held, so the bristle equation
    dz/dt = v − σ0 |v| z / g(v) is linear in z and is stepped exactly:
    z ← z_ss + (z − z_ss) e^{−σ0|v|Δt/g(v)}, z_ss = g(v) sgn(v)/σ0 (stable for any σ0).
    F_f = σ0 z + σ1 Δz/Δt + σ2 v.
    """
    dt = 1.0 / fs
    s0, s1, s2 = friction.sigma0, friction.sigma1, friction.sigma2
    fc, fs_, vs = friction.coulomb, friction.static, friction.stribeck_velocity
    out = np.empty(len(velocity))
    z = 0.0
    for i, v in enumerate(np.asarray(velocity, dtype=float).tolist()):
        g = fc + (fs_ - fc) * math.exp(-(v / vs) ** 2)
        rate = s0 * abs(v) / g * dt
        if rate > 1e-12:
            zss = math.copysign(g / s0, v)
            zn = zss + (z - zss) * math.exp(-rate)
        else:
            zn = z + v * dt
        out[i] = (zn - z) / dt if bristle_rate else s0 * zn + s1 * (zn - z) / dt + s2 * v
        z = zn
    return out


def friction_corrected(m: Measurements, friction: Friction, area: float) -> Measurements:
    """The measurements with the pressure channel's spectra replaced by those of
    p − σ0 ẑ/A, and the bristle rate's ż as a channel ``bristle_rate`` (ẑ from the measured
    velocity through the identified model, :func:`lugre_force`): Newton's equation with the
    identified bristle force taken out, and a column for their damping σ1 ż, fitted with the
    masses (its z needs only σ0, F_c, F_s, v_s; σ1 and σ2 are the least certain of the
    identified values, and σ2 v is Newton's c V)."""
    if not friction.enabled:
        return m
    bristles = dataclasses.replace(friction, sigma1=0.0, sigma2=0.0)
    out = []
    for rec in m.records:
        force = lugre_force(rec["velocity"], m.fs, bristles)
        channels = {"pressure": rec["pressure"] - force / area,
                    "bristle_rate": lugre_force(rec["velocity"], m.fs, bristles, True)}
        _, spectra, coh = cross_spectra(rec["drive"], channels, m.fs, rec["segment"])
        out.append((spectra, coh))
    (sp, coh), (low_sp, low_coh) = out
    return dataclasses.replace(
        m, spectra={**m.spectra, **sp}, coherence={**m.coherence, **coh},
        low_spectra={**m.low_spectra, **low_sp}, low_coherence={**m.low_coherence, **low_coh})
