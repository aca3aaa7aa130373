"""Metrics against hand-computed values; the response spectrum against closed-form SDOF cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from shaketest.errors import InputError
from shaketest.signals.intensity import intensity_measures
from shaketest.signals.metrics import (
    compute_metrics,
    response_spectrum,
    sdof_displacement,
    welch_psd,
)
from shaketest.signals.trace import Trace
from shaketest.signals.units import G

FS = 200.0
T = 20.0  # s: whole periods of every sine below


def _acc(x, fs=FS):
    return Trace(x, fs, "m/s^2", "acceleration")


def _sine(f=2.0, amp=1.0, phase=0.0):
    t = np.arange(int(T * FS)) / FS
    return amp * np.sin(2 * np.pi * f * t + phase)


# ---------------------------------------------------------------- figures of merit


def test_scaled_copy():
    r = _sine()
    m = compute_metrics(_acc(r), _acc(1.1 * r))
    assert m.peak_error == pytest.approx(0.1)
    assert m.rms_error == pytest.approx(0.1)
    assert m.correlation == pytest.approx(1.0)
    assert m.trs_rrs_min == pytest.approx(1.1) and m.trs_rrs_max == pytest.approx(1.1)
    # PSD of 1.1 r is 1.21 times that of r: deviation 0.21 x the in-band peak (scipy's Welch)
    f, p = signal.welch(r / G, fs=FS, window="hann", nperseg=2048)
    band = (f >= 0.25) & (f <= 20)
    assert m.psd_deviation == pytest.approx(0.21 * p[band].max(), rel=1e-9)


def test_offset_and_quadrature_by_hand():
    r = _sine()  # peak 1, rms 1/sqrt(2)
    m = compute_metrics(_acc(r), _acc(r + 0.1))
    assert m.peak_error == pytest.approx(0.1, abs=1e-9)
    assert m.rms_error == pytest.approx(0.1 * np.sqrt(2))
    assert m.correlation == pytest.approx(1.0)
    q = compute_metrics(_acc(r), _acc(_sine(phase=np.pi / 2)))
    # sin - cos = sqrt(2) sin(x - pi/4): rms 1, over rms(sin) = 1/sqrt(2)
    assert q.rms_error == pytest.approx(np.sqrt(2))
    assert q.correlation == pytest.approx(0.0, abs=1e-9)
    assert q.peak_error == pytest.approx(0.0, abs=1e-9)


def test_identical_signals_and_dict():
    r = _sine() + 0.3 * _sine(7.0)
    m = compute_metrics(_acc(r), _acc(r))
    assert m.peak_error == m.rms_error == m.psd_deviation == 0.0
    assert m.trs_rrs_min == m.trs_rrs_max == 1.0
    assert m.displacement_peak_error is None
    d = m.as_dict()
    assert set(d) >= {"peak_error_fraction", "rms_error_fraction", "correlation",
                      "psd_deviation_g2_per_hz", "trs_rrs_ratio_min", "trs_rrs_ratio_max"}


def test_displacement_peak_error():
    r = _sine()
    d_ref = Trace(0.02 * r, FS, "m")
    d_ach = Trace(0.019 * r, FS, "m")
    m = compute_metrics(_acc(r), _acc(r), reference_displacement=d_ref,
                        achieved_displacement=d_ach)
    assert m.displacement_peak_error == pytest.approx(0.05)


def test_psd_deviation_only_counts_the_band():
    r = _sine(2.0)
    a = r + 0.5 * _sine(40.0)  # outside 0.25-20 Hz
    m = compute_metrics(_acc(r), _acc(a))
    assert m.psd_deviation < 1e-6 * welch_psd(_acc(r))[1].max()
    wide = compute_metrics(_acc(r), _acc(a), band=(0.25, 50.0))
    assert wide.psd_deviation > 1e-3


@pytest.mark.parametrize("other, fragment", [
    (Trace(_sine(), 100.0, "m/s^2"), "Hz"),
    (Trace(_sine()[:-1], FS, "m/s^2"), "samples"),
    (Trace(_sine(), FS, "m"), r"expected 'm/s\^2'"),
])
def test_mismatched_traces_are_refused(other, fragment):
    with pytest.raises(InputError, match=fragment):
        compute_metrics(_acc(_sine()), other)


def test_zero_reference_is_refused():
    with pytest.raises(InputError, match="identically zero"):
        compute_metrics(_acc(np.zeros(100)), _acc(np.ones(100)))


# ---------------------------------------------------------------- response spectrum


@pytest.mark.parametrize("f, zeta, dt", [(3.0, 0.05, 0.01), (15.0, 0.02, 0.02), (1.0, 0.0, 0.1)])
def test_ramp_response_matches_closed_form(f, zeta, dt):
    """a_g = c t is piecewise linear, so the recurrence must be exact at any step."""
    c = 2.0
    t = np.arange(0, 5, dt)
    u = sdof_displacement(Trace(c * t, 1 / dt, "m/s^2"), f, zeta)
    w = 2 * np.pi * f
    wd = w * np.sqrt(1 - zeta**2)
    c1 = -2 * zeta * c / w**3
    c2 = (c / w**2 + zeta * w * c1) / wd
    exact = -c / w**2 * (t - 2 * zeta / w) + np.exp(-zeta * w * t) * (
        c1 * np.cos(wd * t) + c2 * np.sin(wd * t))
    np.testing.assert_allclose(u, exact, atol=1e-10 * np.max(np.abs(exact)))


def test_harmonic_steady_state_amplitude():
    f, fe, zeta, amp = 2.0, 3.0, 0.05, 1.5
    fs = 1000.0
    t = np.arange(int(40 * fs)) / fs
    u = sdof_displacement(Trace(amp * np.sin(2 * np.pi * fe * t), fs, "m/s^2"), f, zeta)
    w, we = 2 * np.pi * f, 2 * np.pi * fe
    steady = amp / np.sqrt((w**2 - we**2) ** 2 + (2 * zeta * w * we) ** 2)
    assert np.max(np.abs(u[t > 30])) == pytest.approx(steady, rel=1e-4)


def test_matches_lsim_on_random_input():
    x = np.random.default_rng(1).standard_normal(400)
    x[0] = 0.0  # lsim starts from rest at the first sample
    acc = Trace(x, 100.0, "m/s^2")
    w = 2 * np.pi * 5.0
    _, y, _ = signal.lsim(signal.lti([-1.0], [1.0, 2 * 0.05 * w, w * w]), x, acc.time)
    np.testing.assert_allclose(sdof_displacement(acc, 5.0, 0.05), y, atol=1e-9 * np.abs(y).max())


def test_rigid_oscillator_psa_is_pga():
    acc = _acc(_sine(1.0, amp=2.0), fs=FS)
    rs = response_spectrum(acc, [60.0], damping=0.05)
    assert rs.psa[0] == pytest.approx(2.0, rel=1e-3)


# ---------------------------------------------------------------- intensity measures


def test_intensity_of_a_sine():
    f, amp, fs = 1.0, 3.0, 1000.0
    n = int(10 * fs) + 1
    t = np.arange(n) / fs
    im = intensity_measures(Trace(amp * np.sin(2 * np.pi * f * t), fs, "m/s^2"))
    w = 2 * np.pi * f
    assert im.pga == pytest.approx(amp, rel=1e-6)
    assert im.pgv == pytest.approx(2 * amp / w, rel=1e-5)  # v = A/w (1 - cos wt)
    assert im.pgd == pytest.approx(amp * t[-1] / w, rel=1e-3)  # d = A/w (t - sin(wt)/w)
    assert im.arias_intensity == pytest.approx(np.pi / (2 * G) * amp**2 * t[-1] / 2, rel=1e-5)
    assert im.t5 == pytest.approx(0.5, abs=0.1) and im.t95 == pytest.approx(9.5, abs=0.1)
    assert im.significant_duration == pytest.approx(9.0, abs=0.1)


@pytest.mark.parametrize("fs, n", [(100.0, 5372), (1000.0, 20000)])
def test_the_compiled_response_spectrum_is_bit_identical_to_lfilter_per_oscillator(fs, n):
    """All oscillators run together (signals/sdof_peaks.py) give exactly the peaks of
    sdof_displacement's lfilter, oscillator by oscillator."""
    rng = np.random.default_rng(7)
    acc = Trace(np.cumsum(rng.standard_normal(n)) * 0.01 + rng.standard_normal(n), fs,
                "m/s^2")
    f = np.geomspace(0.1, 0.45 * fs, 83)
    want = np.array([(2 * np.pi * fi) ** 2 * np.max(np.abs(sdof_displacement(acc, fi, 0.05)))
                     for fi in f])
    assert np.array_equal(response_spectrum(acc, f, 0.05).psa, want)
    # a non-finite record keeps the per-oscillator path (and its NaN peaks)
    bad = acc.with_data(np.where(np.arange(n) == n // 2, np.nan, acc.data))
    assert np.all(np.isnan(response_spectrum(bad, f[:3]).psa))


@pytest.mark.parametrize("n", [5372, 20000, 3000])
def test_welch_psd_is_scipys_welch_to_the_bit(n):
    x = np.random.default_rng(n).standard_normal(n)
    f, p = welch_psd(_acc(x, 100.0))
    nperseg = min(int(2 ** round(np.log2(8.0 * 100.0))), n)
    want_f, want_p = signal.welch(x / G, fs=100.0, window="hann", nperseg=nperseg)
    assert np.array_equal(f, want_f) and np.array_equal(p, want_p)
