"""Statistical independence of the components of a multi-axis motion (docs/acceptance.md,
"Independent components").

Two figures per pair of translation axes, as qualification practice for simultaneous
multi-axis tests asks of the motions (IEEE 344 and AC156: the components statistically
independent):

- the **correlation**: the zero-lag Pearson coefficient ρ of the two acceleration histories
  over the whole record, judged as |ρ| (``defaults.ACCEPT_AXES_CORRELATION``, 0.3);
- the **coherence**: the magnitude-squared coherence γ²(f) = |G_ab|²/(G_aa G_bb) of the two
  (Welch estimates, Hann segments of ``INDEPENDENCE_SEGMENT_S``, half overlapping), averaged
  over the band where the motion is judged (``defaults.ACCEPT_AXES_COHERENCE``, 0.5). The
  band's mean is judged, not its largest value: with K averaged segments two independent
  noises scatter to γ² ≈ 1/K at each frequency and their largest value over a few hundred
  frequencies exceeds 0.5 often enough to make the figure a lottery (the largest is reported
  beside it).

For ``b = α a + n`` with ``a`` and ``n`` independent white noises of variances σ_a², σ_n²,
ρ = α σ_a / √(α² σ_a² + σ_n²) and γ² = ρ² at every frequency (tested against these).
Inputs in SI (m/s²) or any one unit: both figures are scale-free.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..defaults import (
    ACCEPT_AXES_COHERENCE,
    ACCEPT_AXES_CORRELATION,
    INDEPENDENCE_MIN_SEGMENTS,
    INDEPENDENCE_SEGMENT_S,
    SPECTRUM_BAND_HZ,
)
from ..errors import InputError


@dataclass(frozen=True)
class PairIndependence:
    """The correlation and coherence of one pair of components.

    Parameters
    ----------
    axes : tuple of str
        The two axes (or record names).
    correlation : float
        Zero-lag Pearson coefficient ρ, −1..1.
    coherence : float
        Mean magnitude-squared coherence over ``band_hz``, 0..1.
    coherence_max : float
        Its largest value in the band (shown, not judged).
    band_hz : tuple of float
        The band the coherence is averaged over, Hz.
    """

    axes: tuple
    correlation: float
    coherence: float
    coherence_max: float
    band_hz: tuple

    @property
    def name(self) -> str:
        return "-".join(self.axes)

    def independent(self, max_correlation: float = ACCEPT_AXES_CORRELATION,
                    max_coherence: float = ACCEPT_AXES_COHERENCE) -> bool:
        """|ρ| and the mean coherence within their bounds (both inclusive)."""
        return abs(self.correlation) <= max_correlation and self.coherence <= max_coherence

    def text(self) -> str:
        lo, hi = self.band_hz
        return (f"{self.axes[0]}/{self.axes[1]}: correlation {self.correlation:+.3f}, "
                f"coherence {self.coherence:.3f} (mean over {lo:g}-{hi:g} Hz)")

    def as_dict(self) -> dict:
        return {"axes": list(self.axes), "correlation": self.correlation,
                "coherence_mean": self.coherence, "coherence_max": self.coherence_max,
                "band_hz": list(self.band_hz)}


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Zero-lag Pearson correlation coefficient of two equally long histories (0 when one is
    constant: it carries no motion to correlate)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise InputError(f"correlation: histories of {a.size} and {b.size} samples; put them "
                         "on one time base first")
    a, b = a - a.mean(), b - b.mean()
    den = math.sqrt(float(np.dot(a, a)) * float(np.dot(b, b)))
    return float(np.dot(a, b) / den) if den > 0 else 0.0


def segment_length(npts: int, fs: float, segment_s: float = INDEPENDENCE_SEGMENT_S) -> int:
    """Samples per Welch segment: ``segment_s`` long, shortened so that a short record still
    gives :data:`~shaketest.defaults.INDEPENDENCE_MIN_SEGMENTS` half-overlapping segments."""
    fit = 2 * npts // (INDEPENDENCE_MIN_SEGMENTS + 1)
    return max(8, min(int(round(segment_s * fs)), fit))


def coherence(a: np.ndarray, b: np.ndarray, fs: float, band=SPECTRUM_BAND_HZ,
              segment_s: float = INDEPENDENCE_SEGMENT_S) -> tuple[float, float]:
    """(mean, largest) magnitude-squared coherence of ``a`` and ``b`` over ``band`` (Hz),
    Welch with Hann segments (:func:`segment_length`), half overlapping; (0, 0) when one of
    them is constant."""
    from .scipy_signal import load

    a, b = np.asarray(a, float), np.asarray(b, float)
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return 0.0, 0.0
    n = segment_length(a.size, fs, segment_s)
    f, c = load().coherence(a, b, fs=fs, window="hann", nperseg=n, noverlap=n // 2)
    lo, hi = band
    sel = (f >= lo) & (f <= min(hi, fs / 2))
    if not sel.any():
        raise InputError(f"coherence: no frequency of a {n}-sample segment at {fs:g} Hz lies "
                         f"in {lo:g}-{hi:g} Hz; give a longer motion or a wider band")
    return float(np.mean(c[sel])), float(np.max(c[sel]))


def pair_independence(a: np.ndarray, b: np.ndarray, fs: float, axes: tuple,
                      band=SPECTRUM_BAND_HZ,
                      segment_s: float = INDEPENDENCE_SEGMENT_S) -> PairIndependence:
    """The correlation and coherence of one pair (module doc)."""
    mean, top = coherence(a, b, fs, band, segment_s)
    return PairIndependence(tuple(axes), correlation(a, b), mean, top,
                            (float(band[0]), float(band[1])))


def pairs_independence(columns: dict, fs: float, band=SPECTRUM_BAND_HZ,
                       segment_s: float = INDEPENDENCE_SEGMENT_S) -> list[PairIndependence]:
    """Every pair of ``columns`` (axis -> history, one time base), in their order."""
    return [pair_independence(columns[p], columns[q], fs, (p, q), band, segment_s)
            for p, q in itertools.combinations(columns, 2)]


def dependence_warnings(pairs, what: str = "components",
                        max_correlation: float = ACCEPT_AXES_CORRELATION,
                        max_coherence: float = ACCEPT_AXES_COHERENCE) -> list[str]:
    """One line per pair that is not independent, naming it and its figures."""
    out = []
    for p in pairs:
        if not p.independent(max_correlation, max_coherence):
            out.append(f"{what} {p.text()}: not statistically independent (needs |correlation| "
                       f"<= {max_correlation:g} and coherence <= {max_coherence:g}); a "
                       "simultaneous multi-axis test asks for independent components")
    return out
