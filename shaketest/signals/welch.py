"""Welch auto- and cross-spectra of several signals from one short-time FFT each.

``scipy.signal.welch(x)`` and ``scipy.signal.csd(x, y)`` each transform their inputs afresh:
the spectra S_ii, S_oo, S_io of one drive and response cost five segmentations and FFTs where
two would do. :class:`Segments` transforms each signal once, with the window, scaling and
segments ``csd`` sets up for its ``ShortTimeFFT`` (all segments in one batched FFT), and forms
the averages from those transforms with the operations ``welch`` and ``csd`` apply (the
one-sided doubling, the mean over segments, the complex cast), so every spectrum is
bit-identical to theirs (tests/test_welch.py). The Hann window with the mean or nothing
removed per segment, what the chain uses, needs no scipy.signal (only scipy.fft); any other
window or detrend is left to scipy's ``ShortTimeFFT``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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
        hop = self.nperseg - self.noverlap
        if self.window != "hann" or self.detrend not in ("constant", False):
            from .scipy_signal import load as load_scipy_signal

            load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
            from scipy.signal import ShortTimeFFT, get_window

            sft = ShortTimeFFT(get_window(self.window, self.nperseg), hop, self.fs,
                               fft_mode="onesided", mfft=self.nperseg, scale_to="psd",
                               phase_shift=None)
            win = sft.win
        else:
            sft, win = None, _density_hann(self.nperseg, float(self.fs))
        object.__setattr__(self, "_sft", sft)
        object.__setattr__(self, "_win", win)
        object.__setattr__(self, "_hop", hop)

    @property
    def frequencies(self) -> np.ndarray:
        """Hz, the spectra's bins."""
        return np.fft.rfftfreq(self.nperseg, 1 / self.fs)

    def transform(self, x: np.ndarray) -> np.ndarray:
        """The short-time FFT of ``x`` (bins × segments), density-scaled, as ``csd`` takes it.

        One-dimensional ``x`` with the mean (or nothing) removed per segment is cut into all its
        segments at once and transformed in one batched FFT; each segment gets the operations
        scipy's segment-by-segment loop applies to it, so the result is the same to the bit.
        """
        x = np.asarray(x)
        n = x.shape[-1]
        count = (n - self.noverlap) // self._hop
        if self._sft is not None or x.ndim != 1 or count < 1:
            if self._sft is None:
                object.__setattr__(self, "_sft", _short_time_fft(self))
            return self._sft.stft_detrend(x, None if self.detrend is False else self.detrend,
                                          p0=0, p1=count, k_offset=self.nperseg // 2)
        from numpy.lib.stride_tricks import sliding_window_view
        from scipy import fft

        frames = sliding_window_view(x, self.nperseg)[::self._hop][:count]
        if self.detrend == "constant":
            frames = frames - np.mean(frames, axis=-1, keepdims=True)
        spectra = fft.rfft(frames * self._win.conj(), n=self.nperseg, axis=-1)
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


@lru_cache(maxsize=32)
def _density_hann(n: int, fs: float) -> np.ndarray:
    """:func:`hann_periodic` with ShortTimeFFT's density scaling, as it computes it (read-only,
    made once per length and rate: every frame's identification uses the same)."""
    win = hann_periodic(n)
    win = win * (1 / np.sqrt(sum(win.real ** 2 + win.imag ** 2) / (1 / fs)))
    win.setflags(write=False)
    return win


def hann_periodic(n: int) -> np.ndarray:
    """``scipy.signal.get_window("hann", n)``: the periodic Hann window, 0.5 − 0.5 cos(2πk/n),
    computed as scipy computes it (a cosine sum over ``n + 1`` points, the last dropped), so
    without importing scipy.signal (1 s and more of a command's start)."""
    if n <= 1:
        return np.ones(n)
    fac = np.linspace(-np.pi, np.pi, n + 1, dtype=np.float64)
    w = np.zeros(n + 1, dtype=np.float64)
    for k, a in enumerate(np.asarray([0.5, 0.5], dtype=np.float64)):
        w += a * np.cos(k * fac)
    return w[:-1]


def _short_time_fft(seg: Segments):
    from .scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import ShortTimeFFT, get_window

    return ShortTimeFFT(get_window(seg.window, seg.nperseg), seg._hop, seg.fs,
                        fft_mode="onesided", mfft=seg.nperseg, scale_to="psd",
                        phase_shift=None)
