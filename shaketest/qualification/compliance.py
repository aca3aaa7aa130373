"""How well a motion's response spectrum (TRS) matches a required one (RRS).

The TRS is :func:`shaketest.signals.metrics.response_spectrum` of the motion at the RRS's damping,
evaluated at fractional-octave points of the judged band; a point complies when
``lower <= TRS/RRS <= upper`` (AC156's -10 %/+30 %: 0.9 and 1.3). docs/qualification-spectra.md,
section 3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import SPECTRUM_TOLERANCE, SYNTHESIS_TRS_SHARE
from ..signals.metrics import response_spectrum
from ..signals.trace import Trace
from ..signals.units import G
from .rrs import AC156_BAND, POINTS_PER_OCTAVE, RRS, octave_points

#: AC156 tolerance of the TRS about the RRS, as bounds of TRS/RRS (the acceptance band of
#: every earthquake run, :data:`shaketest.defaults.SPECTRUM_TOLERANCE`: −10/+30 %).
TOLERANCE = tuple(1.0 + t for t in SPECTRUM_TOLERANCE)
#: Share of points that must comply for the synthesis done-criterion.
REQUIRED_SHARE = SYNTHESIS_TRS_SHARE


@dataclass(frozen=True)
class SpectrumCompliance:
    """TRS against RRS at fractional-octave points.

    Parameters
    ----------
    frequencies : ndarray
        Judged points, Hz.
    trs, rrs : ndarray
        Pseudo-accelerations, m/s².
    damping : float
        Damping ratio of both.
    tolerance : tuple of float
        (lower, upper) bounds of TRS/RRS.
    required_share : float
        Share of points that must lie within the bounds.
    per_octave : int
        Points per octave (12: the suite's; 6: the 1/6-octave TRS many labs report).
    """

    frequencies: np.ndarray
    trs: np.ndarray
    rrs: np.ndarray
    damping: float
    tolerance: tuple = TOLERANCE
    required_share: float = REQUIRED_SHARE
    per_octave: int = POINTS_PER_OCTAVE

    @property
    def ratio(self) -> np.ndarray:
        """TRS/RRS at each point."""
        return self.trs / self.rrs

    @property
    def within(self) -> np.ndarray:
        """Whether each point lies within the tolerance."""
        lo, hi = self.tolerance
        return (self.ratio >= lo) & (self.ratio <= hi)

    @property
    def share_within(self) -> float:
        """Fraction of points within the tolerance."""
        return float(np.mean(self.within))

    @property
    def passed(self) -> bool:
        return self.share_within >= self.required_share

    @property
    def margins(self) -> np.ndarray:
        """How far inside the nearer bound each point lies, a fraction of that bound:
        ``min(ratio/lower − 1, 1 − ratio/upper)``; negative outside the bounds."""
        lo, hi = self.tolerance
        return np.minimum(self.ratio / lo - 1.0, 1.0 - self.ratio / hi)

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

    def as_dict(self) -> dict:
        """JSON-ready summary, units in the keys."""
        return {"band_hz": [float(self.frequencies[0]), float(self.frequencies[-1])],
                "points": int(self.frequencies.size), "damping_ratio": self.damping,
                "tolerance": list(self.tolerance),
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


def judged_points(rrs: RRS, band=AC156_BAND, per_octave: int = POINTS_PER_OCTAVE) -> np.ndarray:
    """Fractional-octave points of ``band`` that lie within the RRS's own range, Hz."""
    lo, hi = max(band[0], rrs.band[0]), min(band[1], rrs.band[1])
    return octave_points(lo, hi, per_octave)


def spectrum_compliance(acc: Trace, rrs: RRS, band=AC156_BAND,
                        per_octave: int = POINTS_PER_OCTAVE, tolerance=TOLERANCE,
                        required_share: float = REQUIRED_SHARE) -> SpectrumCompliance:
    """Judge the response spectrum of ``acc`` (m/s²) against ``rrs`` over ``band`` (Hz)."""
    f = judged_points(rrs, band, per_octave)
    trs = response_spectrum(acc, f, rrs.damping).psa
    return SpectrumCompliance(f, trs, rrs.at(f), rrs.damping, tuple(tolerance), required_share,
                              per_octave)
