"""The one judge of a test response spectrum (TRS) against a required one (RRS).

One convention (docs/acceptance.md, "The acceptance specification"; docs/qualification-spectra.md
§3): the tolerance is written as fractions of the RRS below and above it, ``(lo, hi)`` with
``-1 < lo <= 0 <= hi``, by default −10 %/+30 % (:data:`~shaketest.defaults.SPECTRUM_TOLERANCE`);
its bounds on TRS/RRS are ``1 + lo`` and ``1 + hi`` (0.9 and 1.3), both inclusive, and they are
the acceptance specification's ``trs_rrs_min`` and ``trs_rrs_max``. A point complies when its
ratio lies within the bounds; a spectrum complies when at least ``required_share`` of its points
do (1: every one).

Every TRS/RRS judgement calls this module: a qualification's at 1/12- and 1/6-octave points
(:mod:`shaketest.synthesis.compliance`, :mod:`shaketest.synthesis.verdict`), the
report's check of an earthquake run at its metrics' log-spaced points
(:mod:`shaketest.report.acceptance`), the campaign summary's and the metrics' from the stored
extremes of the ratio (:func:`extremes_comply`), and the NCREE score's share outside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..defaults import SPECTRUM_TOLERANCE
from ..errors import InputError
from .units import G


def check_tolerance(tolerance, option: str = "--tolerance") -> tuple[float, float]:
    """``(lo, hi)`` as floats with ``-1 < lo <= 0 <= hi``.

    Raises
    ------
    InputError
        Naming ``option`` and what a valid band looks like.
    """
    try:
        lo, hi = (float(t) for t in tolerance)
    except (TypeError, ValueError):
        raise InputError(f"{option} {tolerance!r}: give two numbers LO HI, e.g. "
                         f"{option} -0.1 0.3") from None
    if not (-1.0 < lo <= 0.0 <= hi and math.isfinite(hi)):
        raise InputError(f"{option} {lo:g} {hi:g}: need -1 < LO <= 0 <= HI (fractions of "
                         "the reference spectrum, e.g. -0.1 0.3 for −10 %/+30 %)")
    return lo, hi


def bounds(tolerance=SPECTRUM_TOLERANCE) -> tuple[float, float]:
    """The bounds of TRS/RRS of ``tolerance`` (fractions): ``(1 + lo, 1 + hi)``."""
    lo, hi = tolerance
    return 1.0 + lo, 1.0 + hi


def tolerance_of_spec(spec: dict) -> tuple[float, float]:
    """The tolerance (fractions) of an acceptance specification's ``trs_rrs_min`` and
    ``trs_rrs_max`` (:func:`shaketest.signals.criteria.resolve_spec`); ``bounds`` of it gives
    them back exactly."""
    return spec["trs_rrs_min"] - 1.0, spec["trs_rrs_max"] - 1.0


def side(ratio, tolerance=SPECTRUM_TOLERANCE) -> np.ndarray:
    """−1 where TRS/RRS ``ratio`` lies below the lower bound, +1 above the upper, 0 within."""
    r = np.asarray(ratio, dtype=float)
    lower, upper = bounds(tolerance)
    return np.where(r < lower, -1, np.where(r > upper, 1, 0))


def extremes_comply(ratio_min: float, ratio_max: float, tolerance=SPECTRUM_TOLERANCE) -> bool:
    """Whether a spectrum whose ratio spans ``ratio_min`` … ``ratio_max`` complies at every
    point (the stored extremes of a run's metrics)."""
    return not np.any(side([ratio_min, ratio_max], tolerance))


def outside_ranges(f: np.ndarray, sides: np.ndarray) -> str:
    """Runs of consecutive frequencies on the same side, e.g. ``1.00–1.35 Hz low, 15.2 Hz high``.
    """
    parts, i = [], 0
    while i < f.size:
        if sides[i] == 0:
            i += 1
            continue
        j = i
        while j + 1 < f.size and sides[j + 1] == sides[i]:
            j += 1
        where = f"{f[i]:.3g} Hz" if i == j else f"{f[i]:.3g}–{f[j]:.3g} Hz"
        parts.append(f"{where} {'low' if sides[i] < 0 else 'high'}")
        i = j + 1
    return ", ".join(parts)


@dataclass(frozen=True)
class SpectrumJudgement:
    """TRS against RRS at ``frequencies``.

    Parameters
    ----------
    frequencies : ndarray
        Judged oscillator frequencies, Hz.
    trs, rrs : ndarray
        Pseudo-accelerations, m/s²: the test's (achieved) and the required (reference).
    damping : float
        Damping ratio of both.
    tolerance : tuple of float
        (below, above) as fractions of the RRS (module docstring).
    required_share : float
        Share of points that must comply (1: every one).
    per_octave : int or None
        Points per octave of fractional-octave points (12, 6), None for another grid.
    """

    frequencies: np.ndarray
    trs: np.ndarray
    rrs: np.ndarray
    damping: float
    tolerance: tuple = SPECTRUM_TOLERANCE
    required_share: float = 1.0
    per_octave: int | None = None

    @property
    def psa_achieved(self) -> np.ndarray:
        """The TRS under the report's name (an earthquake run's achieved motion), m/s²."""
        return self.trs

    @property
    def psa_reference(self) -> np.ndarray:
        """The RRS under the report's name (the run's reference motion), m/s²."""
        return self.rrs

    @property
    def ratio(self) -> np.ndarray:
        """TRS/RRS at each point."""
        return self.trs / self.rrs

    @property
    def bounds(self) -> tuple[float, float]:
        """(lower, upper) bounds of TRS/RRS: 1 plus the tolerance."""
        return bounds(self.tolerance)

    @property
    def side(self) -> np.ndarray:
        """−1 below the bounds, +1 above them, 0 within, at each point."""
        return side(self.ratio, self.tolerance)

    @property
    def within(self) -> np.ndarray:
        """Whether each point lies within the bounds."""
        return self.side == 0

    @property
    def share_within(self) -> float:
        """Fraction of points within the bounds."""
        return float(np.mean(self.within))

    @property
    def passed(self) -> bool:
        return self.share_within >= self.required_share

    @property
    def margins(self) -> np.ndarray:
        """How far inside the nearer bound each point lies, a fraction of that bound:
        ``min(ratio/lower − 1, 1 − ratio/upper)``; negative outside the bounds."""
        lower, upper = self.bounds
        return np.minimum(self.ratio / lower - 1.0, 1.0 - self.ratio / upper)

    @property
    def margin(self) -> float:
        """The smallest of :attr:`margins`: how far the worst point lies inside the bounds."""
        return float(self.margins.min())

    @property
    def margin_hz(self) -> float:
        """Frequency of the worst point, Hz."""
        return float(self.frequencies[int(np.argmin(self.margins))])

    @property
    def compliant_from(self) -> float | None:
        """Lowest frequency (Hz) from which every point up to the top complies, or None."""
        bad = np.flatnonzero(~self.within)
        if bad.size == 0:
            return float(self.frequencies[0])
        if bad[-1] == self.frequencies.size - 1:
            return None
        return float(self.frequencies[bad[-1] + 1])

    def band_text(self) -> str:
        """The tolerance as text: ``−10 %/+30 %``."""
        lo, hi = self.tolerance
        return f"{100 * lo:+.0f} %/{100 * hi:+.0f} %".replace("-", "−")

    def line(self) -> str:
        """One PASS/FAIL sentence naming the frequencies outside the bounds."""
        f = self.frequencies
        what = f"TRS/RRS ({100 * self.damping:g} %-damped) within {self.band_text()}"
        span = f"{f[0]:g}–{f[-1]:g} Hz"
        sides = self.side
        n = int(np.count_nonzero(sides))
        share = "" if self.required_share >= 1 else (
            f" ({100 * self.share_within:.1f} % within, {100 * self.required_share:g} % "
            "needed)")
        if n == 0:
            return f"PASS: {what} at all {f.size} frequencies, {span}"
        verdict = "PASS" if self.passed else "FAIL"
        return (f"{verdict}: {what} missed at {n} of {f.size} frequencies ({span}){share}: "
                f"{outside_ranges(f, sides)}")

    def as_dict(self) -> dict:
        """JSON-ready summary, units in the keys."""
        return {"band_hz": [float(self.frequencies[0]), float(self.frequencies[-1])],
                "points": int(self.frequencies.size), "damping_ratio": self.damping,
                "tolerance": list(self.tolerance), "bounds": list(self.bounds),
                "share_within": self.share_within, "required_share": self.required_share,
                "passed": self.passed, "ratio_min": float(self.ratio.min()),
                "ratio_max": float(self.ratio.max()),
                "compliant_from_hz": self.compliant_from,
                "per_octave": self.per_octave,
                "margin": self.margin, "margin_at_hz": self.margin_hz,
                "ratio_max_at_hz": float(self.frequencies[int(np.argmax(self.ratio))]),
                "ratio_min_at_hz": float(self.frequencies[int(np.argmin(self.ratio))]),
                "failing_hz": [float(f) for f in self.frequencies[~self.within]],
                "trs_g": (self.trs / G).tolist(), "rrs_g": (self.rrs / G).tolist(),
                "frequencies_hz": self.frequencies.tolist()}
