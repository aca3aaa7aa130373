"""The run-to-run drive update's two judgements: how much of a measured error to believe, and
when to stop iterating (docs/acceptance.md, "Iteration to the noise floor").

Noise-aware correction. The error a pass measures is the table's true error plus the sensor's
noise, ``E_meas = E + N``. Correcting the drive by the whole measured error also "corrects"
the noise: with a perfect inverse and gain β the true error then settles, pass after pass, at
``E[|E|²] = β/(2 − β) · σ_N²`` instead of going to zero, and the measured error at
``2/(2 − β) · σ_N²`` (1.67 σ_N² for β = 0.8). The correction is therefore weighted per
frequency by the Wiener gain

    W(f) = max(0, 1 − S_N(f) / S_meas(f)),

the least-squares estimate of the true error from the measured one, with ``S_meas`` the error's
periodogram smoothed over :data:`shaketest.defaults.UPDATE_SMOOTH_HZ` and ``S_N`` the declared
white sensor noise's (``E|X_k|² = n σ²`` for ``n`` samples of variance σ²). Where the error is
far above the noise ``W = 1`` and nothing changes; where it is down at the noise the drive is
left alone, so the noise is not written into it. With no declared noise ``W = 1`` everywhere.

Convergence stop. After each complete pass the in-band RMS error (:mod:`.band_metrics`) is
compared with the target ``until`` (a fraction) and with the passes before it. The stall stop
needs a trend, not one noisy pass: the iteration ends with a warning once
:data:`shaketest.defaults.STALL_PASSES` consecutive passes each improve on the best before them
by less than :data:`shaketest.defaults.STALL_FRACTION` (the drive update has nothing more to
give; more passes only wear the table). A single pass that comes out a little worse, as sensor
noise makes some passes, does not stop the run, and the run keeps its best pass either way.
"""

from __future__ import annotations

import numpy as np

from ..defaults import STALL_FRACTION, STALL_PASSES, UPDATE_NOISE_MARGIN, UPDATE_SMOOTH_HZ
from ..signals.trace import Trace


def noise_weight(spectrum: np.ndarray, df: float, npts: int, noise_rms: float) -> np.ndarray:
    """Wiener gain ``max(0, 1 − S_N/S_meas)`` per bin of an error's ``rfft`` (see module doc).

    Parameters
    ----------
    spectrum : ndarray
        ``rfft`` of the measured error (``npts`` samples, possibly zero-padded).
    df : float
        Bin spacing of ``spectrum``, Hz.
    npts : int
        Samples of the error before padding.
    noise_rms : float
        Declared sensor noise at the data rate, in the error's units (0: weight 1).
    """
    if noise_rms <= 0:
        return np.ones(spectrum.shape)
    k = max(1, int(round(UPDATE_SMOOTH_HZ / df)))
    power = np.convolve(np.abs(spectrum) ** 2, np.ones(k) / k, mode="same")
    with np.errstate(divide="ignore"):
        return np.clip(1.0 - UPDATE_NOISE_MARGIN * npts * noise_rms**2 / power, 0.0, 1.0)


def stop_reason(errors: list[float], until: float | None, iterations: int,
                stall: bool = True) -> str | None:
    """Why the iteration should stop after the passes whose in-band errors are ``errors``.

    Parameters
    ----------
    errors : list of float
        In-band RMS error of every complete pass, fractions, in order.
    until : float or None
        Target in-band RMS error, fraction (None: no target).
    iterations : int
        Most passes to run.
    stall : bool
        Stop when a pass no longer improves (see module doc).

    Returns
    -------
    str or None
        ``None`` to go on; otherwise a sentence for the record (``"converged: ..."``,
        ``"stalled: ..."`` or ``"done: ..."``).
    """
    if not errors:
        return None
    last = errors[-1]
    if until is not None and last <= until:
        return (f"converged: in-band RMS error {100 * last:.3g} % <= --until "
                f"{100 * until:g} % after pass {len(errors)}")
    if stall and stalled(errors):
        best = min(errors[:-STALL_PASSES])
        return (f"stalled: passes {len(errors) - STALL_PASSES + 1}–{len(errors)} in-band RMS "
                f"errors {', '.join(f'{100 * e:.3g} %' for e in errors[-STALL_PASSES:])} do "
                f"not improve on {100 * best:.3g} % by {100 * STALL_FRACTION:g} %; further "
                "passes would not help")
    if len(errors) >= iterations:
        return f"done: {iterations} passes"
    return None


def stalled(errors: list[float], passes: int = STALL_PASSES) -> bool:
    """True when each of the last ``passes`` in-band errors improves on the best before it by
    less than :data:`shaketest.defaults.STALL_FRACTION` (see module doc)."""
    if len(errors) < passes + 1:
        return False
    for i in range(len(errors) - passes, len(errors)):
        if errors[i] <= (1.0 - STALL_FRACTION) * min(errors[:i]):
            return False
    return True


def double_integral(acc: Trace, band: tuple, noise_rms: float = 0.0) -> Trace:
    """Displacement whose second difference is ``acc`` within ``band`` (m), by FFT.

    X(f) = A(f) w(f) W(f) / D₂(f) with the band taper w of the identification (0 below lo/2)
    and the noise-aware gain W of :func:`shaketest.chain.update.noise_weight` (1 when ``noise_rms``
    is 0), over the zero-padded record so the circular wrap stays in the padding.
    """
    from .identify import band_weight, second_difference_response

    n = acc.npts
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfftfreq(nfft, acc.dt)
    d2 = second_difference_response(f, acc.fs)
    spec = np.fft.rfft(acc.data, nfft)
    w = band_weight(f, band) * noise_weight(spec, f[1], n, noise_rms)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(w > 0, spec * w / d2, 0.0)
    return acc.with_data(np.fft.irfft(x, nfft)[:n], units="m", name="displacement")
