"""The verification sines: a few low-level sines on the table against the twin's (docs/
commissioning.md §6.2).

At each frequency f of COMMISSION_SINE_HZ the table plays a sine of displacement amplitude X
with the designed backstepping settings; the twin (TABLE.toml's own plant: the fitted
hydraulics, valve, masses, specimen and the identified friction) plays the same drive on the
simulator. X is the largest amplitude whose peaks stay within COMMISSION_SINE_FRACTION of the
declared envelope:

    X = q · min(x_max, v_max/ω, a_max/ω², F_max/(|m_t + m_s T_s(jω)| ω²), a_s,max/(|T_s(jω)| ω²))

with the fitted masses and specimen (a_s,max the specimen's acceleration limit). The table's
acceleration is locked in at f over whole cycles of the steady part; its phasor over the
command's (−ω² X) is the measured amplitude ratio and phase, the twin's the predicted ones;
the twin without its friction is played too, to show what the identified friction adds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..backends.interface import play_drive
from ..backends.sim import SimBackend
from ..defaults import COMMISSION_SINE_FRACTION, COMMISSION_SINE_HZ, COMMISSION_SINE_S
from ..safety.specimen import SpecimenLimits
from ..signals.trace import Trace
from .fit import transmissibility
from .probe import RAMP_S, scalar


def sine_amplitude(f_hz: float, limits, payload, specimen_limits=None,
                   fraction: float = COMMISSION_SINE_FRACTION) -> float:
    """X, m: the sine's displacement amplitude at ``f_hz`` within ``fraction`` of the limits."""
    w = 2 * math.pi * f_hz
    bounds = [scalar(limits.stroke), scalar(limits.velocity) / w,
              scalar(limits.acceleration) / w**2]
    mass, tr = payload.total_mass, 1.0
    if payload.type == "sdof":
        tr = complex(transmissibility(1j * w, payload.specimen_frequency,
                                      payload.specimen_damping))
        mass = abs(payload.mass - payload.specimen_mass + payload.specimen_mass * tr)
        lim = specimen_limits or SpecimenLimits()
        bounds.append(lim.acceleration / (abs(tr) * w**2))
    bounds.append(scalar(limits.force) / (mass * w**2))
    return fraction * min(bounds)


def sine_drive(f_hz: float, amplitude: float, fs: float,
               seconds: float = COMMISSION_SINE_S) -> Trace:
    """The sine, m, with cosine ramps of RAMP_S at either end (a whole number of cycles)."""
    n = int(round(max(seconds, 2 * RAMP_S + 2.0 / f_hz) * fs))
    t = np.arange(n) / fs
    m = int(RAMP_S * fs)
    env = np.ones(n)
    ramp = 0.5 * (1 - np.cos(np.pi * np.arange(m) / m))
    env[:m], env[n - m:] = ramp, ramp[::-1]
    return Trace(amplitude * env * np.sin(2 * math.pi * f_hz * t), fs, "m", f"sine {f_hz:g} Hz")


def lock_in(x: np.ndarray, fs: float, f_hz: float) -> complex:
    """Phasor of x at f over the whole cycles of the middle half of the drive's steady part
    (x ≈ Re(X e^{jωt}))."""
    n, m = x.size, int(RAMP_S * fs)
    cycle = fs / f_hz
    start = m + (n - 2 * m) // 4
    length = int(math.floor((n - 2 * m) / 2 / cycle) * cycle)
    t = np.arange(start, start + length) / fs
    w = 2 * math.pi * f_hz
    basis = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    coef = np.linalg.lstsq(basis, x[start:start + length], rcond=None)[0]
    return complex(coef[0], coef[1])


def _responses(backend, drives) -> list:
    with backend:
        return [play_drive(backend, d).channels["acceleration"] for d in drives]


def verify_sines(table, twin, controller: str, seed: int,
                 freqs=COMMISSION_SINE_HZ) -> list[dict]:
    """Play the sines on ``table`` (an unopened backend with the designed settings) and on the
    twin; per frequency the amplitude X, the measured and predicted acceleration ratio over the
    command and phase, and their ratio and difference. ``table`` trips propagate."""
    info = table.describe()
    drives = [sine_drive(f, sine_amplitude(f, info.limits, twin.payload, info.specimen_limits),
                         info.fs) for f in freqs]
    measured = _responses(table, drives)
    predicted = _responses(SimBackend(twin, controller, seed), drives)
    # the same twin without its friction: what the identified friction adds to the prediction
    bare = dataclasses.replace(twin, friction=dataclasses.replace(twin.friction, enabled=False))
    frictionless = _responses(SimBackend(bare, controller, seed), drives)
    rows = []
    for f, d, a_t, a_p, a_0 in zip(freqs, drives, measured, predicted, frictionless,
                                   strict=True):
        w = 2 * math.pi * f
        command = -(w**2) * lock_in(d.data, info.fs, f)
        h_t, h_p = lock_in(a_t, info.fs, f) / command, lock_in(a_p, info.fs, f) / command
        h_0 = lock_in(a_0, info.fs, f) / command
        rows.append({"frequency_hz": f, "amplitude_m": float(np.max(np.abs(d.data))),
                     "measured_ratio": abs(h_t), "measured_phase_deg": _deg(h_t),
                     "predicted_ratio": abs(h_p), "predicted_phase_deg": _deg(h_p),
                     "ratio_to_prediction": abs(h_t) / abs(h_p),
                     "phase_difference_deg": _deg(h_t / h_p),
                     "ratio_to_frictionless_prediction": abs(h_t) / abs(h_0)})
    return rows


def _deg(z: complex) -> float:
    return math.degrees(math.atan2(z.imag, z.real))
