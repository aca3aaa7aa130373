"""Welch auto- and cross-spectra of several signals from one short-time FFT each.

``scipy.signal.welch(x)`` and ``scipy.signal.csd(x, y)`` each transform their inputs afresh:
the spectra S_ii, S_oo, S_io of one drive and response cost five segmentations and FFTs where
two would do. :class:`Segments` transforms each signal once (scipy's own ``ShortTimeFFT``, set
up exactly as ``csd`` sets it up) and forms the averages from those transforms with the
operations ``welch`` and ``csd`` apply (the one-sided doubling, the mean over segments, the
complex cast), so every spectrum is bit-identical to theirs (tests/test_welch.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segments:
    """How a record of ``npts`` samples at ``fs`` (Hz) is cut and windowed, as ``welch`` and
    ``csd`` do with the same keywords (one-sided, density scaling, mean average)."""

    fs: float
    nperseg: int
    noverlap: int
    window: str = "hann"
    detrend: str | bool = "constant"

    def __post_init__(self):
        from scipy.signal import ShortTimeFFT, get_window

        win = get_window(self.window, self.nperseg)
        sft = ShortTimeFFT(win, self.nperseg - self.noverlap, self.fs, fft_mode="onesided",
                           mfft=self.nperseg, scale_to="psd", phase_shift=None)
        object.__setattr__(self, "_sft", sft)

    @property
    def frequencies(self) -> np.ndarray:
        """Hz, the spectra's bins."""
        return self._sft.f

    def transform(self, x: np.ndarray) -> np.ndarray:
        """The short-time FFT of ``x`` (bins × segments), density-scaled, as ``csd`` takes it.

        One-dimensional ``x`` with the mean (or nothing) removed per segment is cut into all its
        segments at once and transformed in one batched FFT; each segment gets the operations
        scipy's segment-by-segment loop applies to it, so the result is the same to the bit.
        """
        x = np.asarray(x)
        n = x.shape[-1]
        count = (n - self.noverlap) // self._sft.hop
        if x.ndim != 1 or self.detrend not in ("constant", False) or count < 1:
            return self._sft.stft_detrend(x, None if self.detrend is False else self.detrend,
                                          p0=0, p1=count, k_offset=self.nperseg // 2)
        from numpy.lib.stride_tricks import sliding_window_view
        from scipy import fft

        frames = sliding_window_view(x, self.nperseg)[::self._sft.hop][:count]
        if self.detrend == "constant":
            frames = frames - np.mean(frames, axis=-1, keepdims=True)
        spectra = fft.rfft(frames * self._sft.win.conj(), n=self.nperseg, axis=-1)
        return np.ascontiguousarray(spectra.T)

    def auto(self, sx: np.ndarray) -> np.ndarray:
        """``welch(x)`` from ``sx = transform(x)``: the PSD, units²/Hz."""
        return self._average(sx.real ** 2 + sx.imag ** 2).astype(complex).real

    def cross(self, sx: np.ndarray, sy: np.ndarray) -> np.ndarray:
        """``csd(x, y)`` = <X* Y> from ``sx = transform(x)``, ``sy = transform(y)``."""
        return self._average(sy * sx.conj()).astype(complex)

    def _average(self, p: np.ndarray) -> np.ndarray:
        p[1:-1 if self.nperseg % 2 == 0 else None] *= 2  # one-sided: both halves' power
        return p.mean(axis=-1) if p.shape[-1] > 1 else p.reshape(p.shape[:-1])
