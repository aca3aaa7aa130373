"""Ground-motion intensity measures of one acceleration record: PGA, PGV, PGD, Arias
intensity, the significant duration D5–95 and the bracketed duration.

Inputs are :class:`~shaketest.signals.trace.Trace` objects in SI (acceleration m/s²); outputs
carry their units in their names (``as_dict()`` keys).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .trace import Trace
from .units import G


@dataclass(frozen=True)
class IntensityMeasures:
    """Ground-motion intensity measures of one acceleration record.

    Parameters
    ----------
    pga : float
        Peak ground acceleration, m/s².
    pgv : float
        Peak ground velocity, m/s.
    pgd : float
        Peak ground displacement, m.
    duration : float
        Record length, s.
    arias_intensity : float
        ``Ia = π / (2 g) ∫ a² dt``, m/s.
    t5, t95 : float
        Times at which 5 % and 95 % of ``Ia`` has built up, s.
    """

    pga: float
    pgv: float
    pgd: float
    duration: float
    arias_intensity: float
    t5: float
    t95: float

    @property
    def significant_duration(self) -> float:
        """D5–95 = t95 − t5, s."""
        return self.t95 - self.t5

    def as_dict(self) -> dict:
        return {"pga_g": self.pga / G, "pgv_m_per_s": self.pgv, "pgd_mm": self.pgd * 1e3,
                "duration_s": self.duration, "arias_intensity_m_per_s": self.arias_intensity,
                "significant_duration_5_95_s": self.significant_duration,
                "t5_s": self.t5, "t95_s": self.t95}


def intensity_measures(acc: Trace) -> IntensityMeasures:
    """PGA, PGV, PGD, Arias intensity and D5–95 of an acceleration record (m/s²).

    Velocity and displacement are trapezoidal integrals of the record as given (PEER records are
    already processed; no filter or baseline correction here). Arias intensity
    ``Ia = π/(2g) ∫ a² dt`` (m/s) by the trapezoid rule; ``t5``/``t95`` are where the running
    integral first reaches 5 % and 95 % of its final value (linear interpolation).
    """
    from scipy.integrate import cumulative_trapezoid

    a, dt = acc.data, acc.dt
    v = cumulative_trapezoid(a, dx=dt, initial=0.0)
    d = cumulative_trapezoid(v, dx=dt, initial=0.0)
    husid = np.pi / (2 * G) * cumulative_trapezoid(a * a, dx=dt, initial=0.0)
    ia = float(husid[-1])
    t5, t95 = (_crossing(husid, q * ia, dt) for q in (0.05, 0.95))
    return IntensityMeasures(float(np.max(np.abs(a))), float(np.max(np.abs(v))),
                             float(np.max(np.abs(d))), acc.duration, ia, t5, t95)


def bracketed_duration(acc: Trace, threshold: float) -> float:
    """Bracketed duration (Bolt 1973), s: from the first to the last sample at which
    ``|a| >= threshold`` (m/s²), linearly interpolated at both ends; 0 if never reached."""
    a = np.abs(np.asarray(acc.data, dtype=float))
    over = np.flatnonzero(a >= threshold)
    if over.size == 0:
        return 0.0
    first, last = int(over[0]), int(over[-1])
    t0 = first * acc.dt
    if first > 0:  # where |a| rises through the threshold before the first exceedance
        t0 -= (a[first] - threshold) / (a[first] - a[first - 1]) * acc.dt
    t1 = last * acc.dt
    if last < a.size - 1:  # where |a| falls back below the threshold after the last exceedance
        t1 += (a[last] - threshold) / (a[last] - a[last + 1]) * acc.dt
    return float(t1 - t0)


def _crossing(x: np.ndarray, level: float, dt: float) -> float:
    """Time (s) where non-decreasing ``x`` first reaches ``level``, linearly interpolated."""
    i = int(np.searchsorted(x, level, side="left"))
    if i == 0 or x[i] == x[i - 1]:
        return i * dt
    return (i - 1 + (level - x[i - 1]) / (x[i] - x[i - 1])) * dt
