"""How well an inverse FIR inverts a forward FRF (docs/theory.md §5).

For one drive and one reference, :func:`inversion_quality` is the in-band error of h * h⁻¹
against the delayed impulse, e(f) = |H·F·e^{j2πfD/fs} − 1|; for a matrix filter,
:func:`identity_error` is the largest element of |H(f) F(f) − I|, the same e(f) when 1 × 1.
The filters are :class:`shaketest.chain.invert.InverseFilter` and
:class:`~shaketest.chain.invert.MatrixInverseFilter`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class InversionQuality:
    """In-band error of h * h⁻¹ against a delayed impulse: e(f) = |H F e^{j2πfD/fs} − 1|.

    ``max_error`` and ``rms_error`` are fractions (0.02 = 2 %); ``worst_frequency_hz`` is where
    the maximum is; ``error`` is e(f) at ``frequency`` (Hz).
    """

    max_error: float
    rms_error: float
    worst_frequency_hz: float
    frequency: np.ndarray
    error: np.ndarray

    def as_dict(self) -> dict:
        return {"max_error": self.max_error, "rms_error": self.rms_error,
                "worst_frequency_hz": self.worst_frequency_hz,
                "n_frequencies": int(self.frequency.size)}


def frequency_response(inverse, frequency: np.ndarray,
                       compensate_delay: bool = True) -> np.ndarray:
    """The FIR's DTFT F(f) = Σ h[k] e^{−j2πfk/fs} at ``frequency`` (Hz), m/(m/s²).

    With ``compensate_delay`` it is multiplied by e^{+j2πfD/fs}, so it compares with H⁻¹.
    """
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import freqz

    f = np.asarray(frequency, dtype=float)
    _, F = freqz(inverse.h_inv, 1.0, worN=f, fs=inverse.fs)
    if compensate_delay:
        F = F * np.exp(2j * np.pi * f * inverse.delay_samples / inverse.fs)
    return F


def inversion_quality(inverse, frequency: np.ndarray, H: np.ndarray,
                      mask: np.ndarray | None = None) -> InversionQuality:
    """In-band error of the FIR against a forward FRF H (drive m → acceleration m/s²).

    e(f) = |H(f) F(f) e^{j2πfD/fs} − 1| is the spectrum of (h * h⁻¹)[n] − δ[n − D] (the
    forward impulse response convolved with the inverse, against the delayed impulse) at the
    frequencies of ``inverse.band`` (and ``mask``, if given).
    """
    f = np.asarray(frequency, dtype=float)
    sel = (f >= inverse.band[0]) & (f <= inverse.band[1])
    if mask is not None:
        sel &= np.asarray(mask, dtype=bool)
    if not sel.any():
        raise InputError("no frequency of the band to evaluate the inverse at")
    F = frequency_response(inverse, f[sel])
    err = np.abs(np.asarray(H)[sel] * F - 1.0)
    i = int(np.argmax(err))
    return InversionQuality(float(err[i]), float(np.sqrt(np.mean(err ** 2))), float(f[sel][i]),
                            f[sel], err)


def matrix_frequency_response(inverse, frequency: np.ndarray,
                              compensate_delay: bool = True) -> np.ndarray:
    """F(f) of every element (f × drives × references), m/(m/s²), delay removed by default."""
    f = np.asarray(frequency, dtype=float)
    F = np.empty((f.size,) + inverse.h.shape[1:], dtype=complex)
    for i in range(inverse.h.shape[1]):
        for o in range(inverse.h.shape[2]):
            F[:, i, o] = frequency_response(inverse.element(i, o), f, compensate_delay)
    return F


def identity_error(inverse, frequency: np.ndarray,
                   H: np.ndarray) -> np.ndarray:
    """max over elements of |H(f) F(f) − I| in the band (f_band,), fractions.

    ``H`` is the forward FRF (f × outputs × inputs) at ``frequency``; H F maps the reference
    to the response, so it should be the identity. For 1×1 this is
    :func:`inversion_quality`'s e(f).
    """
    f = np.asarray(frequency, dtype=float)
    sel = (f >= inverse.band[0]) & (f <= inverse.band[1])
    if not sel.any():
        raise InputError("no frequency of the band to evaluate the inverse at")
    HF = np.asarray(H)[sel] @ matrix_frequency_response(inverse, f[sel])
    return np.max(np.abs(HF - np.eye(HF.shape[1])), axis=(1, 2))
