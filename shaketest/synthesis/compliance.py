"""How well a motion's response spectrum (TRS) matches a required one (RRS).

The TRS is :func:`shaketest.signals.metrics.response_spectrum` of the motion at the RRS's damping,
evaluated at fractional-octave points of the judged band, and judged by the one TRS/RRS judge
(:class:`shaketest.signals.spectrum_judge.SpectrumJudgement`): a point complies when
``1 + lo <= TRS/RRS <= 1 + hi`` (AC156's −10 %/+30 %: 0.9 and 1.3). docs/qualification-spectra.md,
section 3.
"""

from __future__ import annotations

import numpy as np

from ..defaults import SPECTRUM_TOLERANCE, SYNTHESIS_TRS_SHARE
from ..signals.metrics import response_spectrum
from ..signals.spectrum_judge import SpectrumJudgement, bounds
from ..signals.trace import Trace
from .rrs import AC156_BAND, POINTS_PER_OCTAVE, RRS, octave_points

#: the bounds of TRS/RRS of the tolerance (−10/+30 %, :data:`shaketest.defaults.
#: SPECTRUM_TOLERANCE`, the acceptance band of every earthquake run): 0.9 and 1.3
BOUNDS = bounds(SPECTRUM_TOLERANCE)
#: Share of points that must comply for the synthesis done-criterion.
REQUIRED_SHARE = SYNTHESIS_TRS_SHARE
#: TRS against RRS at fractional-octave points: the one judge
#: (``per_octave`` 12, the suite's; 6, the 1/6-octave TRS many labs report)
SpectrumCompliance = SpectrumJudgement


def judged_points(rrs: RRS, band=AC156_BAND, per_octave: int = POINTS_PER_OCTAVE) -> np.ndarray:
    """Fractional-octave points of ``band`` that lie within the RRS's own range, Hz."""
    lo, hi = max(band[0], rrs.band[0]), min(band[1], rrs.band[1])
    return octave_points(lo, hi, per_octave)


def spectrum_compliance(acc: Trace, rrs: RRS, band=AC156_BAND,
                        per_octave: int = POINTS_PER_OCTAVE, tolerance=SPECTRUM_TOLERANCE,
                        required_share: float = REQUIRED_SHARE) -> SpectrumCompliance:
    """Judge the response spectrum of ``acc`` (m/s²) against ``rrs`` over ``band`` (Hz),
    ``tolerance`` (below, above) as fractions of the RRS."""
    f = judged_points(rrs, band, per_octave)
    trs = response_spectrum(acc, f, rrs.damping).psa
    return SpectrumCompliance(f, trs, rrs.at(f), rrs.damping, tuple(tolerance), required_share,
                              per_octave)
