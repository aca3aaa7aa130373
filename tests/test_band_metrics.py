"""Band metrics against closed forms and scipy's periodogram; the drive update's noise weight
and convergence stop against their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from shaketest.chain.update import STALL_FRACTION, noise_weight, stop_reason
from shaketest.signals.band_metrics import (
    OOB_NOISE_FACTOR,
    OOB_REFERENCE_FRACTION,
    band_limited,
    band_metrics,
    band_rms,
    noise_in_band,
    out_of_band_threshold,
)
from shaketest.signals.metrics import compute_metrics
from shaketest.signals.trace import Trace
from shaketest.signals.units import G

FS = 1000.0
T = 20.0  # s: a whole number of periods of every sine below


def _t():
    return np.arange(int(T * FS)) / FS


def _reference():
    """Three in-band sines (1, 3.5, 12 Hz) of amplitudes 1, 0.5, 0.25 m/s²."""
    t = _t()
    return (np.sin(2 * np.pi * t) + 0.5 * np.sin(2 * np.pi * 3.5 * t + 0.3)
            + 0.25 * np.sin(2 * np.pi * 12 * t + 1.1))


def test_out_of_band_sine_closed_form():
    """A 60 Hz sine of amplitude A added to the reference: out-of-band RMS A/√2, in band
    nothing changes (error 0, correlation 1)."""
    r = _reference()
    amp = 0.05
    a = r + amp * np.sin(2 * np.pi * 60 * _t())
    m = band_metrics(r, a, FS, (0.25, 20.0))
    assert m.out_of_band_error == pytest.approx(amp / math.sqrt(2), rel=1e-9)
    assert m.inband_rms_error == pytest.approx(0.0, abs=1e-12)
    assert m.inband_correlation == pytest.approx(1.0, abs=1e-12)
    assert m.high_band_rms == pytest.approx(amp / math.sqrt(2), rel=1e-9)


def test_inband_error_closed_form():
    """A 10 % gain error on one in-band sine: in-band error = 0.1·A₁/rms(r), nothing out of
    band."""
    t = _t()
    r = _reference()
    a = r + 0.1 * np.sin(2 * np.pi * t)
    rms_r = math.sqrt((1 + 0.25 + 0.0625) / 2)
    m = band_metrics(r, a, FS, (0.25, 20.0))
    assert m.inband_rms_error == pytest.approx(0.1 / math.sqrt(2) / rms_r, rel=1e-9)
    assert m.out_of_band_error == pytest.approx(0.0, abs=1e-12)
    assert m.inband_correlation == pytest.approx(np.corrcoef(r, a)[0, 1], rel=1e-12)


def test_band_rms_matches_scipy_periodogram():
    """Parseval: the band RMS is the periodogram's (boxcar) power integrated over the band."""
    x = np.random.default_rng(1).standard_normal(int(T * FS))
    f, p = signal.periodogram(x, fs=FS, window="boxcar", detrend=False, scaling="density")
    for lo, hi in ((0.25, 20.0), (50.0, 500.0), (20.0001, None)):
        sel = (f >= lo) & (f <= (np.inf if hi is None else hi))
        assert band_rms(x, FS, lo, hi) == pytest.approx(math.sqrt(np.sum(p[sel]) * f[1]),
                                                        rel=1e-9)


def test_band_limited_is_zero_phase():
    """A masked in-band sine is returned unchanged (no delay), an out-of-band one removed."""
    t = _t()
    x = np.sin(2 * np.pi * 5 * t + 0.4)
    y = np.sin(2 * np.pi * 80 * t)
    np.testing.assert_allclose(band_limited(x + y, FS, 0.25, 20.0), x, atol=1e-10)


def test_white_noise_in_band_matches_its_share():
    """White noise of σ: the 50–500 Hz RMS is σ·√(450/500) (to the estimator's scatter)."""
    sigma = 0.01
    n = sigma * np.random.default_rng(2).standard_normal(200_000)
    expected = noise_in_band(sigma, FS, 50.0, 500.0)
    assert expected == pytest.approx(sigma * math.sqrt(0.9))
    assert band_rms(n, FS, 50.0, 500.0) == pytest.approx(expected, rel=0.01)


def test_threshold_is_the_larger_of_noise_and_reference():
    assert out_of_band_threshold(0.01, 2.0) == pytest.approx(OOB_REFERENCE_FRACTION * 2.0)
    assert out_of_band_threshold(0.01, 0.1) == pytest.approx(OOB_NOISE_FACTOR * 0.01)


def test_compute_metrics_fails_out_of_band_even_with_good_spectrum():
    """A 150 Hz ring at 5 % of the reference RMS: response spectrum untouched, but FAIL."""
    r = _reference()
    rms_r = math.sqrt(np.mean(r * r))
    a = r + 0.05 * math.sqrt(2) * rms_r * np.sin(2 * np.pi * 150 * _t())
    m = compute_metrics(Trace(r, FS, "m/s^2"), Trace(a, FS, "m/s^2"),
                        acceleration_noise=0.001)
    assert 0.97 < m.trs_rrs_min and m.trs_rrs_max < 1.03
    assert m.bands.out_of_band_error == pytest.approx(0.05 * rms_r, rel=1e-9)
    assert not m.passed
    d = m.as_dict()
    assert d["out_of_band_passed"] is False
    assert d["out_of_band_threshold_g"] == pytest.approx(0.02 * rms_r / G)
    ok = compute_metrics(Trace(r, FS, "m/s^2"), Trace(r, FS, "m/s^2"), acceleration_noise=0.001)
    assert ok.passed and ok.as_dict()["out_of_band_passed"] is True


def test_high_band_noise_ratio():
    sigma = 0.01
    r = _reference()
    a = r + sigma * np.random.default_rng(3).standard_normal(r.size)
    m = band_metrics(r, a, FS, (0.25, 20.0), sigma)
    assert m.high_band_noise_ratio == pytest.approx(1.0, abs=0.03)
    assert band_metrics(r, a, FS, (0.25, 20.0), 0.0).high_band_noise_ratio is None


# ---------------------------------------------------------------- the drive update


def test_noise_weight_is_one_without_declared_noise():
    spec = np.fft.rfft(_reference())
    np.testing.assert_array_equal(noise_weight(spec, 1 / T, spec.size, 0.0), 1.0)


def test_noise_weight_follows_the_snr():
    """Pure noise: weight near 0 (the error is not fed back); a strong sine: weight 1."""
    sigma = 0.01
    n = int(T * FS)
    noise = sigma * np.random.default_rng(4).standard_normal(n)
    w = noise_weight(np.fft.rfft(noise), 1 / T, n, sigma)
    assert np.mean(w) < 0.15
    sine = 10 * sigma * np.sin(2 * np.pi * 5 * _t())
    spec = np.fft.rfft(noise + sine)
    w = noise_weight(spec, 1 / T, n, sigma)
    assert w[int(5 * T)] == pytest.approx(1.0, abs=1e-3)


def test_stop_reasons():
    assert stop_reason([], None, 5) is None
    assert stop_reason([0.1, 0.05], None, 5) is None
    assert stop_reason([0.1, 0.05], 0.06, 5).startswith("converged")
    stalled = 0.05 * (1 - STALL_FRACTION / 2)
    assert stop_reason([0.1, 0.05, stalled], None, 5) is None  # one pass is not a trend
    assert stop_reason([0.1, 0.05, stalled, stalled], None, 5).startswith("stalled")
    assert stop_reason([0.1, 0.05, 0.04], None, 3).startswith("done")
