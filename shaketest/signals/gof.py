"""Goodness-of-fit scores labs and papers compare runs with (docs/acceptance.md, "Scores").

* **Anderson (2004)**, "Quantitative measure of the goodness-of-fit of synthetic seismograms",
  13th World Conference on Earthquake Engineering, Vancouver, paper 243: ten measures, each
  scored 0–10 (10: perfect agreement), averaged; above 8 excellent, 6–8 good, 4–6 fair,
  below 4 poor. A scalar measure is scored ``S(p1, p2) = 10 exp(−((p1 − p2)/min(p1, p2))²)``.
  Computed here on the broadband records only (Anderson also scores narrow pass-bands and
  averages them): C1, C2 the shapes of the normalised Arias and energy integrals,
  ``10 (1 − max|Î1(t) − Î2(t)|)``; C3, C4 their final values; C5–C7 PGA, PGV, PGD; C8 the
  response spectrum and C9 the Fourier amplitude spectrum, ``S`` averaged over frequency;
  C10 the zero-lag cross-correlation, ``10 max(ρ, 0)``.
* **NCREE** (Chen, Kek, Hu and Lai 2018, "Statistical reference values for control performance
  assessment of seismic shake table testing", Earthquakes and Structures 15(6), 595–603): the
  acceleration RMS error ``rms(a − r)/rms(r)``, the share of the spectral accelerations outside
  the tolerance band over the frequencies of interest, and the PGA error ratio
  ``(PGA_a − PGA_r)/PGA_r`` (signed).

Velocities and displacements are trapezoidal integrals of the accelerations as given (the
conditioned reference and the measured table start and end at rest). All inputs SI (m/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..defaults import SPECTRUM_TOLERANCE
from .spectrum_judge import side
from .units import G

#: Anderson's ten measures, in his order (C1 … C10)
ANDERSON_MEASURES = ("arias_duration", "energy_duration", "arias_intensity", "energy_integral",
                     "pga", "pgv", "pgd", "response_spectrum", "fourier_spectrum",
                     "cross_correlation")
#: Anderson's reading of the overall score (lower bounds)
ANDERSON_CLASSES = ((8.0, "excellent"), (6.0, "good"), (4.0, "fair"), (0.0, "poor"))
#: width of the log-spaced bins the Fourier amplitude spectra are averaged over, octaves
FOURIER_BIN_OCTAVES = 1.0 / 6.0


def score(p1: float, p2: float) -> float:
    """Anderson's ``S(p1, p2) = 10 exp(−((p1 − p2)/min(p1, p2))²)`` of two positive values
    (10 when equal; 0 when either is zero and the other not)."""
    p1, p2 = float(p1), float(p2)
    if p1 == p2:
        return 10.0
    low = min(p1, p2)
    if low <= 0:
        return 0.0
    return 10.0 * math.exp(-(((p1 - p2) / low) ** 2))


def _scores(a: np.ndarray, b: np.ndarray) -> float:
    """``S`` averaged over the elements of two positive arrays."""
    return float(np.mean([score(x, y) for x, y in zip(a, b, strict=True)]))


def _integral(x: np.ndarray, dt: float) -> np.ndarray:
    """Running trapezoidal integral, starting at 0."""
    out = np.empty_like(x, dtype=float)
    out[0] = 0.0
    np.cumsum(0.5 * (x[1:] + x[:-1]) * dt, out=out[1:])
    return out


def _shape(c1: np.ndarray, c2: np.ndarray) -> float:
    """``10 (1 − max|Î1 − Î2|)`` of two non-decreasing running integrals."""
    n1, n2 = c1 / c1[-1], c2 / c2[-1]
    return 10.0 * (1.0 - float(np.max(np.abs(n1 - n2))))


def fourier_bins(x: np.ndarray, fs: float, band) -> tuple[np.ndarray, np.ndarray]:
    """(centre frequencies, mean Fourier amplitude) of ``x`` in log-spaced bins of
    :data:`FOURIER_BIN_OCTAVES` over ``band`` (Hz); bins holding no FFT line are dropped."""
    spec = np.abs(np.fft.rfft(x)) / fs
    f = np.fft.rfftfreq(x.size, 1.0 / fs)
    n = max(1, int(math.ceil(math.log2(band[1] / band[0]) / FOURIER_BIN_OCTAVES)))
    edges = np.geomspace(band[0], band[1], n + 1)
    centres, means = [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (f >= lo) & (f < hi)
        if sel.any():
            centres.append(math.sqrt(lo * hi))
            means.append(float(np.mean(spec[sel])))
    return np.asarray(centres), np.asarray(means)


@dataclass(frozen=True)
class AndersonScore:
    """Anderson's ten scores (0–10, :data:`ANDERSON_MEASURES` order) and their mean."""

    scores: dict

    @property
    def overall(self) -> float:
        return float(np.mean(list(self.scores.values())))

    @property
    def rating(self) -> str:
        return next(name for low, name in ANDERSON_CLASSES if self.overall >= low)

    def as_dict(self) -> dict:
        return {"overall": self.overall, "rating": self.rating, "scores": dict(self.scores),
                "reference": "Anderson (2004), 13th WCEE, paper 243 (broadband)"}


def anderson(reference: np.ndarray, achieved: np.ndarray, fs: float, band,
             psa_reference: np.ndarray, psa_achieved: np.ndarray) -> AndersonScore:
    """Anderson's (2004) goodness-of-fit of ``achieved`` against ``reference`` (m/s²).

    Parameters
    ----------
    reference, achieved : ndarray
        Accelerations, m/s², same rate and length.
    fs : float
        Sample rate, Hz.
    band : (float, float)
        Band of the Fourier-spectrum measure, Hz (the reference's band).
    psa_reference, psa_achieved : ndarray
        Response spectra at the same frequencies (e.g. the report's TRS and RRS), m/s².
    """
    r, a, dt = np.asarray(reference, float), np.asarray(achieved, float), 1.0 / fs
    vr, va = _integral(r, dt), _integral(a, dt)
    dr, da = _integral(vr, dt), _integral(va, dt)
    ar, aa = _integral(r * r, dt), _integral(a * a, dt)
    er, ea = _integral(vr * vr, dt), _integral(va * va, dt)
    _, fr = fourier_bins(r, fs, band)
    _, fa = fourier_bins(a, fs, band)
    rho = float(np.corrcoef(r, a)[0, 1]) if np.std(a) > 0 and np.std(r) > 0 else 0.0
    values = (_shape(ar, aa), _shape(er, ea),
              score(math.pi / (2 * G) * ar[-1], math.pi / (2 * G) * aa[-1]),
              score(er[-1], ea[-1]),
              score(np.max(np.abs(r)), np.max(np.abs(a))),
              score(np.max(np.abs(vr)), np.max(np.abs(va))),
              score(np.max(np.abs(dr)), np.max(np.abs(da))),
              _scores(psa_reference, psa_achieved), _scores(fr, fa), 10.0 * max(rho, 0.0))
    return AndersonScore(dict(zip(ANDERSON_MEASURES, values, strict=True)))


@dataclass(frozen=True)
class NcreeScore:
    """The NCREE triple: RMS error, share of Sa outside tolerance, PGA error ratio (fractions).
    """

    rms_error: float
    sa_outside_share: float
    pga_error_ratio: float
    tolerance: tuple

    def as_dict(self) -> dict:
        return {"acceleration_rms_error_fraction": self.rms_error,
                "sa_outside_tolerance_fraction": self.sa_outside_share,
                "pga_error_ratio": self.pga_error_ratio, "tolerance": list(self.tolerance),
                "reference": "Chen, Kek, Hu and Lai (2018), Earthquakes and Structures "
                             "15(6), 595–603"}


def ncree(reference: np.ndarray, achieved: np.ndarray, psa_reference: np.ndarray,
          psa_achieved: np.ndarray, tolerance=SPECTRUM_TOLERANCE) -> NcreeScore:
    """The NCREE triple of ``achieved`` against ``reference`` (m/s²), the Sa share over the
    frequencies the spectra are given at, ``tolerance`` (below, above) as fractions."""
    r, a = np.asarray(reference, float), np.asarray(achieved, float)
    ratio = np.asarray(psa_achieved, float) / np.asarray(psa_reference, float)
    lo, hi = tolerance
    outside = side(ratio, tolerance) != 0
    pr = float(np.max(np.abs(r)))
    return NcreeScore(float(np.sqrt(np.mean((a - r) ** 2)) / np.sqrt(np.mean(r * r))),
                      float(np.mean(outside)), (float(np.max(np.abs(a))) - pr) / pr,
                      (float(lo), float(hi)))
