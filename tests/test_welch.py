"""One short-time FFT per signal gives scipy's own Welch spectra, to the bit (signals/welch.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from shaketest.signals.welch import Segments


@pytest.mark.parametrize("n, nperseg, noverlap, detrend", [
    (60000, 8192, 4096, "constant"), (5000, 1024, 512, "constant"), (4097, 512, 128, False),
    (3000, 3000, 0, "linear"), (999, 256, 200, "constant")])
def test_auto_and_cross_spectra_are_welch_and_csd_bit_for_bit(n, nperseg, noverlap, detrend):
    rng = np.random.default_rng(n)
    x = rng.standard_normal(n)
    y = np.convolve(x, [0.3, -1.2, 0.8], mode="same") + 0.1 * rng.standard_normal(n) + 2.0
    kw = dict(fs=1000.0, window="hann", nperseg=nperseg, noverlap=noverlap, detrend=detrend)
    seg = Segments(1000.0, nperseg, noverlap, "hann", detrend)
    sx, sy = seg.transform(x), seg.transform(y)
    f, pxx = signal.welch(x, **kw)
    _, pyy = signal.welch(y, **kw)
    _, pxy = signal.csd(x, y, **kw)
    assert np.array_equal(seg.frequencies, f)
    assert np.array_equal(seg.auto(sx), pxx) and np.array_equal(seg.auto(sy), pyy)
    assert np.array_equal(seg.cross(sx, sy), pxy)
    assert seg.cross(sx, sy).dtype == pxy.dtype and seg.auto(sx).dtype == pxx.dtype


@pytest.mark.parametrize("n", [1, 2, 7, 256, 1000, 8192])
def test_the_hann_window_is_scipys_to_the_bit(n):
    from shaketest.signals.welch import hann_periodic

    assert np.array_equal(hann_periodic(n), signal.get_window("hann", n))


def test_other_windows_are_scipys_short_time_fft():
    rng = np.random.default_rng(3)
    x, y = rng.standard_normal(4000), rng.standard_normal(4000)
    seg = Segments(500.0, 512, 256, "hamming", "constant")
    kw = dict(fs=500.0, window="hamming", nperseg=512, noverlap=256)
    assert np.array_equal(seg.cross(seg.transform(x), seg.transform(y)),
                          signal.csd(x, y, **kw)[1])
    assert np.array_equal(seg.frequencies, signal.csd(x, y, **kw)[0])
