"""A record shaped into a drive for one band: the signal steps of conditioning.

:func:`prepare` is steps 1–2 of :mod:`shaketest.chain.conditioning` (mean removed, ends
tapered, resampled); :func:`design_band` steps 3–6 for one pass band (padded zero-phase
band-pass, baseline correction, integration to displacement, quiet padding dropped, ramps,
scaled to the PGA). Choosing the band and checking the drive against the table stay in
:mod:`shaketest.chain.conditioning`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..errors import InputError
from ..signals.integration import baseline_correct, cosine_taper, leapfrog_integral
from ..signals.trace import Trace

QUIET = 1e-3  # fraction of the peak below which padding is dropped


@dataclass(frozen=True)
class BandDesign:
    """The drive for one band: acceleration (m/s²), velocity (m/s), displacement (m)."""

    a: np.ndarray
    v: np.ndarray
    d: np.ndarray
    scale: float
    correction: float  # peak of the baseline correction, fraction of the PGA
    offset: int  # output sample at which the record's first sample sits


def prepare(record: Trace, fs_out: float, ramp_s: float) -> np.ndarray:
    """Mean removed, cosine-tapered ends, resampled to ``fs_out`` (m/s²)."""
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import resample_poly

    x = record.data - np.mean(record.data)
    x = x * cosine_taper(x.size, int(round(ramp_s * record.fs)))
    ratio = Fraction(fs_out / record.fs).limit_denominator(1000)
    if abs(ratio.numerator / ratio.denominator * record.fs - fs_out) > 1e-6 * fs_out:
        raise InputError(f"fs_out: {fs_out:g} Hz is not a simple ratio of the record's "
                         f"{record.fs:g} Hz")
    if ratio == 1:
        return x
    return resample_poly(x, ratio.numerator, ratio.denominator)


def padded_bandpass(x: np.ndarray, fs: float, band, order: int) -> tuple[np.ndarray, int]:
    """Zero-padded zero-phase Butterworth band-pass: (output with padding kept, pad/side).

    Starts with ``0.75 n / f_lo`` s of zeros per side and doubles it until the output's outer
    samples are below 1e-4 of its peak, so no filter transient is cut off.
    """
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import butter, sosfiltfilt

    sos = butter(order, band, btype="bandpass", fs=fs, output="sos")
    npad = int(math.ceil(0.75 * order / band[0] * fs))
    for _ in range(4):
        y = sosfiltfilt(sos, np.pad(x, npad), padtype=None)
        edge = max(np.max(np.abs(y[:10])), np.max(np.abs(y[-10:])))
        if edge <= 1e-4 * np.max(np.abs(y)):
            break
        npad *= 2
    return y, npad


def design_band(base: np.ndarray, fs: float, band, pga: float, order: int,
            ramp_s: float) -> BandDesign:
    """Steps 3–6 of :mod:`shaketest.chain.conditioning`'s docstring for one band."""
    dt = 1.0 / fs
    a, npad = padded_bandpass(base, fs, band, order)
    a, correction = baseline_correct(a, dt)
    d, _ = leapfrog_integral(a, dt)
    loud = np.flatnonzero((np.abs(d) > QUIET * np.max(np.abs(d)))
                          | (np.abs(a) > QUIET * np.max(np.abs(a))))
    nramp = max(2, int(round(ramp_s * fs)))
    i0 = max(0, loud[0] - nramp)
    i1 = min(d.size, loud[-1] + 1 + nramp)
    d = d[i0:i1] * cosine_taper(i1 - i0, nramp)
    d = np.pad(d, nramp)
    a = np.zeros_like(d)
    a[1:-1] = (d[2:] - 2 * d[1:-1] + d[:-2]) / dt**2
    scale = pga / np.max(np.abs(a))
    d *= scale
    a *= scale
    v = np.gradient(d, dt)
    return BandDesign(a, v, d, float(scale), correction, npad - i0 + nramp)
