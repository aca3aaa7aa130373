"""How long a qualification motion shakes: the strong-motion envelope of a synthesis, designed
so that the motion's significant duration D5-95 reaches the required strong motion, and the
durations a reviewer checks (docs/qualification-spectra.md, "Duration rules").

The strong motion is the significant duration D5-95 (Trifunac and Brady 1975: the time between
5 % and 95 % of the Arias intensity), measured on the motion itself, not read off the envelope
that shaped it; the bracketed duration (Bolt 1973: first to last exceedance of a threshold,
0.05 g by default) is reported beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..defaults import BRACKETED_THRESHOLD_G, STRONG_MOTION_MARGIN_S
from ..errors import InputError
from ..signals.intensity import bracketed_duration, intensity_measures
from ..signals.trace import Trace
from ..signals.units import G

#: AC156 duration rules (IEEE 693 asks for the same 20 s of strong motion): total and
#: strong-motion duration, s.
MIN_TOTAL_S, MIN_STRONG_S = 30.0, 20.0
_GRID_HZ = 100.0  # samples per second of the envelope whose D5-95 is solved for


@dataclass(frozen=True)
class Envelope:
    """Strong-motion envelope: quadratic rise, plateau of 1, exponential decay (s).

    ``e(t) = (t/t_r)²`` for ``t < t_r``, 1 for ``t_r <= t <= t_r + t_s``, then
    ``exp(-4 (t - t_r - t_s)/t_d)`` (down to 1.8 % at the end).
    """

    rise: float
    strong: float
    decay: float

    @property
    def total(self) -> float:
        return self.rise + self.strong + self.decay

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        up = np.clip(t / self.rise, 0, 1) ** 2 if self.rise > 0 else np.ones_like(t)
        late = np.clip(t - self.rise - self.strong, 0, None)
        down = np.exp(-4 * late / self.decay) if self.decay > 0 else (late == 0) * 1.0
        return up * down

    @property
    def d5_95(self) -> float:
        """D5-95 of a stationary motion shaped by this envelope, s (of ``e(t)²``)."""
        t = np.arange(int(round(self.total * _GRID_HZ)) + 1) / _GRID_HZ
        return d5_95_of(Trace(self(t), _GRID_HZ, "m/s^2"))


def _shape(duration: float, plateau: float) -> Envelope:
    """The envelope of ``duration`` s with a ``plateau`` s plateau: 30 % of the rest to rise."""
    rest = duration - plateau
    return Envelope(0.3 * rest, plateau, 0.7 * rest)


def envelope_for(duration: float, strong: float,
                 margin: float = STRONG_MOTION_MARGIN_S) -> Envelope:
    """The envelope of ``duration`` s whose D5-95 is ``strong + margin`` s (its plateau solved
    for by bisection), so that the motion it shapes has at least ``strong`` s of strong motion;
    the flat envelope (all plateau) if the margin does not fit in ``duration``.

    Raises
    ------
    InputError
        A duration or strong motion that is not positive, or a strong motion the duration
        cannot hold (a flat envelope's D5-95 is 90 % of its length).
    """
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration: {duration:g} s must be positive")
    if not (math.isfinite(strong) and 0 < strong <= duration):
        raise InputError(f"--strong: {strong:g} s must be positive and at most the "
                         f"{duration:g} s --duration")
    aim, flat = strong + margin, _shape(duration, duration)
    if flat.d5_95 < aim:
        if flat.d5_95 < strong:
            raise InputError(f"--strong: a D5-95 of {strong:g} s needs a --duration of at "
                             f"least {strong / 0.9:.1f} s, got {duration:g} s")
        return flat  # short of the margin, not of the rule: the longest plateau there is
    lo, hi = 0.0, duration
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _shape(duration, mid).d5_95 < aim else (lo, mid)
    return _shape(duration, hi)


def d5_95_of(acc: Trace) -> float:
    """Significant duration D5-95 of an acceleration, s."""
    return float(intensity_measures(acc).significant_duration)


@dataclass(frozen=True)
class DurationCheck:
    """A motion's durations against the rules (s): the strong motion is its D5-95.

    ``plateau`` is the designed envelope's plateau (None for a seed record, which keeps its
    own shape); ``bracketed`` the bracketed duration at ``bracketed_threshold`` (m/s²),
    reported, not judged.
    """

    total: float
    d5_95: float
    bracketed: float
    bracketed_threshold: float = BRACKETED_THRESHOLD_G * G
    plateau: float | None = None
    required_total: float = MIN_TOTAL_S
    required_strong: float = MIN_STRONG_S

    @property
    def strong(self) -> float:
        """The strong-motion duration judged: D5-95, s."""
        return self.d5_95

    @property
    def strong_measure(self) -> str:
        return "D5-95"

    @property
    def total_passed(self) -> bool:
        return self.total >= self.required_total

    @property
    def strong_passed(self) -> bool:
        return self.d5_95 >= self.required_strong

    @property
    def passed(self) -> bool:
        return self.total_passed and self.strong_passed

    def as_dict(self) -> dict:
        return {"total_s": self.total, "strong_motion_s": self.d5_95,
                "strong_motion_measure": self.strong_measure, "d5_95_s": self.d5_95,
                "bracketed_s": self.bracketed,
                "bracketed_threshold_g": self.bracketed_threshold / G,
                "envelope_plateau_s": self.plateau,
                "required_total_s": self.required_total,
                "required_strong_motion_s": self.required_strong, "passed": self.passed}


def durations_of(acc: Trace, total: float | None = None, plateau: float | None = None,
                 required_total: float = MIN_TOTAL_S,
                 required_strong: float = MIN_STRONG_S) -> DurationCheck:
    """The durations of an acceleration (m/s²); ``total`` defaults to its length, s."""
    threshold = BRACKETED_THRESHOLD_G * G
    return DurationCheck(acc.duration if total is None else total, d5_95_of(acc),
                         bracketed_duration(acc, threshold), threshold, plateau,
                         required_total, required_strong)
