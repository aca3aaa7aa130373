"""Frequency-domain spectral matching of a synthesis (docs/qualification-spectra.md, section 3):
Fourier amplitudes scaled by ``target/PSA`` with the phases and the envelope kept, the motion's
peak held at its zero-period aim, and the matching again on the motion fitted to the table until
its TRS lies inside both bounds with a margin.

Why the peak is held: above the rigid frequency a response spectrum is the motion's peak (a
rigid oscillator moves with its base), so a TRS that must sit at ``AIM`` × the RRS's
zero-period acceleration there needs a peak of about that much. Left alone, the random phases
give a peak 1.1-1.25 × that aim, and the matching then keeps the 33 Hz point near the +30 %
bound whatever it does to the Fourier amplitudes. Clipping the excess and spreading the
clipped part over the band (its spectrum is removed from the motion's, within the band) holds
the peak while the matching restores the spectrum.
"""

from __future__ import annotations

import math

import numpy as np

from ..defaults import SYNTHESIS_AIM, TRS_MARGIN
from ..signals.metrics import response_spectrum
from ..signals.trace import Trace
from .compliance import BOUNDS, spectrum_compliance

AIM = SYNTHESIS_AIM  # the geometric centre of the 0.9-1.3 tolerance (shaketest/defaults)
_CONVERGED = 0.05  # inner loop stops when every point is within 5 % of the aim
_PATIENCE = 5  # ... or when its largest error has not improved for this many iterations
_LOW_FLOOR = 1.01  # stroke-bound points are pushed to 1 % above the lower bound less the margin
_LOW_STEP = 1.1  # ... by at most 10 % a pass


def held_peak(spectrum, shape, window, cap):
    """The spectrum of the motion (``irfft(spectrum) · shape``) with its samples beyond
    ``±cap`` (m/s²) clipped, the clipped part taken out within ``window`` (the band's
    weights at the FFT bins); unchanged if the peak is within ``cap``."""
    n = shape.size
    a = np.fft.irfft(spectrum, n) * shape
    excess = a - np.clip(a, -cap, cap)
    if not excess.any():
        return spectrum
    # where it clips, |a| > cap, so the envelope is far from zero there
    return spectrum - np.fft.rfft(excess / np.maximum(shape, 1e-3)) * window


def match(spectrum, shape, fs, freqs, target, damping, iterations, cap=None, window=None):
    """Scale Fourier amplitudes by target/PSA (phases kept), the peak held at ``cap`` (m/s²)
    if given; (best spectrum, iterations).

    Stops when every point is within :data:`_CONVERGED` of the target, or when the largest
    error has not improved for :data:`_PATIENCE` iterations (the update does not converge
    everywhere: it settles at a few per cent), and returns the best spectrum seen.
    """
    n = shape.size
    fb = np.fft.rfftfreq(n, 1 / fs)
    best, best_err, since = spectrum, math.inf, 0
    for count in range(1, iterations + 1):
        if cap is not None:
            spectrum = held_peak(spectrum, shape, window, cap)
        a = np.fft.irfft(spectrum, n) * shape
        ratio = target / response_spectrum(Trace(a, fs, "m/s^2"), freqs, damping).psa
        err = float(np.max(np.abs(np.log(ratio))))
        best, best_err, since = ((spectrum, err, 0) if err < best_err
                                 else (best, best_err, since + 1))
        if err < math.log(1 + _CONVERGED) or since >= _PATIENCE:
            return best, count
        spectrum = spectrum * gain(fb, freqs, ratio)
    return best, iterations


def gain(fb: np.ndarray, freqs: np.ndarray, ratio: np.ndarray) -> np.ndarray:
    """Ratio at the FFT bins: log-log interpolation, held beyond the last point, fading to 1
    over the half octave below the first."""
    g = np.exp(np.interp(np.log(np.maximum(fb, 1e-9)), np.log(freqs), np.log(ratio)))
    below = fb < freqs[0]
    fade = np.clip(np.log(np.maximum(fb[below], 1e-9) / (freqs[0] / math.sqrt(2)))
                   / math.log(math.sqrt(2)), 0, 1)
    g[below] = 1 + (g[below] - 1) * fade
    return g


def _better(judged, best) -> bool:
    """More points within the bounds, or as many and further inside them."""
    return (judged.share_within, judged.margin) >= (best.share_within, best.margin)


def refine(fit_of, spectrum, fb, freqs, target, rrs, passes, hold=None,
           margin: float = TRS_MARGIN):
    """Fit the motion to the table, then re-match on the fitted motion up to ``passes`` times
    until every TRS point lies ``margin`` inside both bounds; (best fit, its compliance,
    passes run), the best by share of points within the bounds, then by margin.

    ``hold(spectrum)`` holds the peak before each fit. If the fit had to raise the high-pass
    corner, points below twice the corner are pushed up only as far as just inside the lower
    bound less the margin, and only on a motion that complies: there the stroke limits them,
    and each push raises the corner.
    """
    hold = hold or (lambda sp: sp)
    fit = fit_of(hold(spectrum))
    judged = spectrum_compliance(fit.acceleration, rrs)
    best = (fit, judged)
    for done in range(passes):
        if judged.margin >= margin:
            return (*best, done)
        ratio = target / response_spectrum(fit.acceleration, freqs, rrs.damping).psa
        if fit.corner_raised:
            # below twice the raised corner the stroke binds: a motion that complies has its
            # points there pushed up only as far as just inside the lower bound less the
            # margin, which costs the least stroke, by at most _LOW_STEP a pass; one that does
            # not is left as it is (the table cannot hold it, and each push raises the corner)
            low = freqs < 2 * fit.band[0]
            floor = _LOW_FLOOR * BOUNDS[0] * (1 + margin)
            enough = ratio[low] * floor * rrs.at(np.clip(freqs[low], *rrs.band)) / target[low]
            step = np.clip(enough, 1.0, _LOW_STEP) if judged.passed else 1.0
            ratio[low] = np.minimum(ratio[low], step)
        spectrum = hold(spectrum * gain(fb, freqs, ratio))
        fit = fit_of(spectrum)
        judged = spectrum_compliance(fit.acceleration, rrs)
        if _better(judged, best[1]):
            best = (fit, judged)
    return (*best, passes)
