"""How the simulated table comes to rest after an interlock trip (docs/safety.md).

The controller that was running may be the very thing that failed (gains that made the loop
unstable, an observer that diverged), so a trip takes the valve away from it. The table is then
held by a fallback loop that any table can carry: the friction-free flow feedforward of the
command's velocity and acceleration (the TVC feedforward) plus a soft position loop crossing
over at :data:`FALLBACK_HZ`, well below every valve and oil-column resonance. Its command starts
where the table is, at the velocity it has, brakes at the table's acceleration limit and
returns to the centre with a raised cosine, all within ``Interlocks.ramp_down_seconds``.
"""

from __future__ import annotations

import math

import numpy as np

from ..control import tvc
from ..control.tvc import TVCGains, tvc_kernel_step
from ..defaults import STOP_FALLBACK_HZ, STOP_MOVE_FRACTION

#: crossover of the fallback position loop, Hz
FALLBACK_HZ = STOP_FALLBACK_HZ
#: share of ``ramp_down_seconds`` spent moving; the rest holds the centre while it settles
MOVE_FRACTION = STOP_MOVE_FRACTION


#: the fallback loop's step (the kernel's uniform signature)
fallback_step = tvc_kernel_step


def fallback_gains(plant) -> np.ndarray:
    """TVC parameters of the fallback loop: kd = 2π f A/K_q, no v or a feedback, feedforward."""
    h = plant.controller_hydraulics  # the controller's knowledge, not the truth
    kd = 2 * math.pi * FALLBACK_HZ * h.piston_area / h.flow_gain
    return tvc.parameter_vector(TVCGains(kd=kd, kv=0.0, ka=0.0, feedforward=True), plant)


def braking_time(v0: float, a_max: float, dt: float) -> float:
    """τ of the braking: the table's velocity decays as v0 e^{−t/τ}, starting at the limit
    deceleration |v0|/τ = a_max (never shorter than one data sample ``dt``)."""
    return max(abs(v0) / a_max, dt)


def stop_trajectory(y0: float, v0: float, a_max: float, seconds: float, fs: float,
                    lead: float = 0.0) -> np.ndarray:
    """Displacement command, m, at ``fs`` from (y0, v0) to rest at 0 within ``seconds``.

    y(t) = c(t) [y0 + v0 τ (1 − e^{−t/τ})], with c a raised cosine from 1 to 0 over
    ``MOVE_FRACTION * seconds`` (c(0) = 1, c'(0) = 0, so y(0) = y0 and y'(0) = v0) and
    τ = :func:`braking_time`: the table goes on by at most v0 τ = v0²/a_max before it turns.
    Samples are at t = k/fs + ``lead``, k = 0…n: ``lead`` advances the command by the command
    filter's delay so that the filtered reference starts on the table's own position and
    velocity.
    """
    n = max(2, int(round(seconds * fs)))
    t_move = MOVE_FRACTION * seconds
    t = np.arange(n + 1) / fs + lead
    tau = braking_time(v0, a_max, 1.0 / fs)
    c = np.where(t < t_move, 0.5 * (1 + np.cos(np.pi * np.minimum(t, t_move) / t_move)), 0.0)
    return c * (y0 + v0 * tau * (1 - np.exp(-t / tau)))


def filter_delay(pole_hz: float) -> float:
    """Group delay of the 4th-order command filter ω⁴/(s+ω)⁴ at low frequency, 4/ω, s."""
    return 4.0 / (2 * math.pi * pole_hz)
