"""Spectra, FRF estimators, coherence, regularisation and merge (paper Eq. 32).

Checked against scipy's own estimators, the exact FRF of a known LTI table (tests/lti_backend.py)
and closed forms; end to end on the simulator's friction-free ``linear`` preset against
:func:`shaketest.plant.linear.closed_loop_frf`.
"""

from dataclasses import replace

import numpy as np
import pytest
from lti_backend import LTIBackend
from scipy import signal

from shaketest.chain.identify import (
    SpectraConfig,
    band_weight,
    coherence,
    cross_spectra,
    default_nperseg,
    identify,
    impedance_from_spectra,
    second_difference,
    second_difference_response,
)
from shaketest.chain.impedance_merge import merge, resample_impedance
from shaketest.chain.pretest import PretestConfig, run_pretest
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

BAND = (0.5, 20.0)


def pretest_on(backend, duration=24.0, band=BAND, seed=1, **kw):
    with backend:
        pt = run_pretest(backend, PretestConfig(band=band, duration=duration, seed=seed, **kw))
    return pt.drive, pt.response.acceleration


@pytest.fixture(scope="module")
def lti():
    b = LTIBackend()
    drive, acc = pretest_on(b)
    return b, drive, acc


def test_spectra_equal_scipy_welch_and_csd(lti):
    _, drive, acc = lti
    sp = cross_spectra(drive, acc, BAND, SpectraConfig(prewhiten=False))
    kw = dict(fs=drive.fs, nperseg=sp.nperseg, noverlap=sp.noverlap)
    assert sp.nperseg == 4096 and sp.noverlap == 2048
    np.testing.assert_array_equal(sp.s_ii, signal.welch(drive.data, **kw)[1])
    np.testing.assert_array_equal(sp.s_oo, signal.welch(acc.data, **kw)[1])
    np.testing.assert_array_equal(sp.s_io, signal.csd(drive.data, acc.data, **kw)[1])
    _, coh = signal.coherence(drive.data, acc.data, **kw)
    np.testing.assert_allclose(coherence(sp), coh, rtol=1e-10, atol=1e-12)
    assert sp.n_segments == len(range(0, drive.npts - sp.nperseg + 1, sp.nperseg - sp.noverlap))


def test_prewhitened_spectra_are_scipy_on_the_second_difference(lti):
    _, drive, acc = lti
    sp = cross_spectra(drive, acc, BAND)
    d2 = second_difference(drive)
    kw = dict(fs=drive.fs, nperseg=sp.nperseg, noverlap=sp.noverlap)
    g = second_difference_response(sp.frequency, drive.fs)
    np.testing.assert_array_equal(sp.s_ii[1:], signal.welch(d2.data, **kw)[1][1:] / g[1:] ** 2)
    np.testing.assert_array_equal(sp.s_io[1:], signal.csd(d2.data, acc.data, **kw)[1][1:] / g[1:])


def test_second_difference_response_is_its_frf():
    fs, f0 = 1000.0, 12.5
    x = Trace(np.cos(2 * np.pi * f0 * np.arange(4000) / fs), fs, "m")
    y = second_difference(x).data[1:-1]
    np.testing.assert_allclose(y, second_difference_response(f0, fs) * x.data[1:-1], atol=1e-6)
    assert second_difference_response(f0, fs) == pytest.approx(-(2 * np.pi * f0) ** 2, rel=2e-3)


def test_h1_matches_the_exact_frf_of_the_lti_table(lti):
    b, drive, acc = lti
    imp = identify(drive, acc, BAND)
    m = imp.in_band()
    ratio = imp.H[m] / b.frf(imp.frequency[m])
    assert np.max(np.abs(np.abs(ratio) - 1)) < 0.01
    assert np.degrees(np.max(np.abs(np.angle(ratio)))) < 0.5
    assert imp.coherence[m].min() > 0.999


def test_without_prewhitening_leakage_spoils_the_low_band(lti):
    """Why prewhitening is the default: the same data, plain Welch, is several % off."""
    b, drive, acc = lti
    plain = identify(drive, acc, BAND, config=SpectraConfig(prewhiten=False))
    m = plain.in_band() & (plain.frequency < 2.0)
    err = np.abs(np.abs(plain.H[m] / b.frf(plain.frequency[m])) - 1)
    assert err.max() > 0.02


def test_prewhitening_does_no_harm_with_a_displacement_white_drive():
    b = LTIBackend()
    drive, acc = pretest_on(b, white="displacement")
    imp = identify(drive, acc, BAND)
    m = imp.in_band()
    assert np.max(np.abs(imp.H[m] / b.frf(imp.frequency[m]) - 1)) < 0.01


def test_inverse_is_eq32_bit_for_bit_and_inverts_h(lti):
    _, drive, acc = lti
    imp = identify(drive, acc, BAND)
    sp = imp.spectra
    m = imp.in_band()
    np.testing.assert_array_equal(imp.H_inv_raw[m], sp.s_ii[m] / sp.s_io[m])
    assert np.all(imp.weight[m] == 1.0)
    np.testing.assert_array_equal(imp.H_inv[m], imp.H_inv_raw[m])
    np.testing.assert_allclose(imp.H_inv[m] * imp.H[m], 1.0, rtol=1e-12)


def test_h2_and_hv_closed_forms_and_noise_bias():
    """Output noise biases H2 up and leaves H1 unbiased; Hv = sqrt(H1 H2) lies between."""
    b = LTIBackend(acceleration_noise=0.5, seed=3)
    drive, acc = pretest_on(b, duration=40.0)
    h1, h2, hv = (identify(drive, acc, BAND, m) for m in ("h1", "h2", "hv"))
    m = h1.in_band()
    np.testing.assert_allclose(np.abs(hv.H[m]) ** 2, np.abs(h1.H[m] * h2.H[m]), rtol=1e-10)
    np.testing.assert_allclose(np.abs(h2.H[m]), np.abs(h1.H[m]) / h1.coherence[m], rtol=1e-10)
    np.testing.assert_allclose(hv.H_inv_raw[m] * hv.H[m], 1.0, rtol=1e-12)
    true = np.abs(b.frf(h1.frequency[m]))
    e1, e2, ev = (np.median(np.abs(h.H[m]) / true) - 1 for h in (h1, h2, hv))
    assert abs(e1) < 0.01 and e2 > 0.01 and 0 < ev < e2


def test_regularisation_taper_and_tikhonov():
    f = np.linspace(0, 50, 501)
    w = band_weight(f, (1.0, 20.0))
    assert np.all(w[f <= 0.5] == 0) and np.all(w[(f >= 1) & (f <= 20)] == 1)
    assert np.all(w[f >= 30] == 0) and np.all(np.diff(w[f <= 1]) >= 0)
    b = LTIBackend(acceleration_noise=0.3, seed=5)
    drive, acc = pretest_on(b)
    imp = identify(drive, acc, BAND, coherence_min=0.9)
    m = imp.in_band()
    low = m & (imp.coherence < 0.9)
    assert low.any(), "test needs some low-coherence frequencies"
    lam = np.abs(imp.H) ** 2 * (0.9 / imp.coherence - 1)
    tikhonov = np.conj(imp.H) / (np.abs(imp.H) ** 2 + lam)
    np.testing.assert_allclose(imp.H_inv[low], tikhonov[low], rtol=1e-10)
    np.testing.assert_array_equal(imp.H_inv[m & ~low], imp.H_inv_raw[m & ~low])
    assert 0 < imp.summary()["fraction_regularized"] < 1


def test_merge_keeps_previous_where_new_coherence_is_low(lti):
    b, drive, acc = lti
    prev = identify(drive, acc, BAND)
    bad = replace(prev, H=prev.H * 2, H_inv_raw=prev.H_inv_raw / 2,
                  coherence=np.where(prev.frequency < 5, 0.2, 0.999))
    out = merge(prev, bad)
    lo = prev.frequency < 5
    np.testing.assert_array_equal(out.H[lo], prev.H[lo])
    np.testing.assert_array_equal(out.H[~lo], bad.H[~lo])
    np.testing.assert_array_equal(out.coherence[lo], prev.coherence[lo])
    half = merge(prev, bad, alpha=0.5)
    np.testing.assert_allclose(half.H[~lo], 1.5 * prev.H[~lo])
    assert out.spectra is None and out.meta["merged_frequencies"] == int((~lo).sum())
    with pytest.raises(InputError):
        merge(prev, bad, alpha=0)
    with pytest.raises(InputError):
        merge(prev, replace(bad, method="h2"))


def test_merge_interpolates_a_coarser_frame_estimate(lti):
    b, drive, acc = lti
    prev = identify(drive, acc, BAND)
    frame = identify(drive.slice(0, 8192), acc.slice(0, 8192), (1.0, 20.0),
                     config=SpectraConfig(nperseg=2048))
    out = merge(prev, frame)
    assert out.frequency.shape == prev.frequency.shape
    m = prev.in_band() & (prev.frequency > 2)
    ratio = out.H[m] / b.frf(prev.frequency[m])
    assert np.max(np.abs(ratio - 1)) < 0.03
    coarse = resample_impedance(frame, prev.frequency)
    np.testing.assert_allclose(coarse.H[m], out.H[m])


def test_bad_input_is_refused():
    fs = 1000.0
    x = Trace(np.random.default_rng(0).standard_normal(20000), fs, "m", "drive")
    y = x.with_data(x.data * 2, units="m/s^2")
    with pytest.raises(InputError, match="NaN"):
        identify(x.with_data(np.where(np.arange(x.npts) == 7, np.nan, x.data)), y, BAND)
    with pytest.raises(InputError, match="samples"):
        identify(x, y.slice(0, 100), BAND)
    with pytest.raises(InputError, match="upper edge"):
        identify(x, y, (0.5, 400.0))
    with pytest.raises(InputError, match="too short"):
        identify(x.slice(0, 1000), y.slice(0, 1000), (0.25, 20.0))
    with pytest.raises(InputError, match="must be even"):
        identify(x, y, BAND, config=SpectraConfig(nperseg=4095))
    with pytest.raises(InputError, match="unknown FRF method"):
        identify(x, y, BAND, method="h3")
    sp = cross_spectra(x, y, BAND)
    with pytest.raises(InputError, match="S_IO contains NaN"):
        impedance_from_spectra(replace(sp, s_io=np.full_like(sp.s_io, np.nan)), BAND)
    zero = replace(sp, s_ii=np.zeros_like(sp.s_ii))
    with pytest.raises(InputError, match="no power"):
        impedance_from_spectra(zero, BAND)


def test_default_nperseg():
    assert default_nperseg(1000.0, (0.25, 20), 60000) == 8192
    assert default_nperseg(1000.0, (0.5, 20), 60000) == 4096
    assert default_nperseg(1000.0, (0.5, 20), 5000) == 4096
    with pytest.raises(InputError, match="too short"):
        default_nperseg(1000.0, (0.5, 20), 3000)


# -- the simulator ----------------------------------------------------------------------------

def sim_impedance(plant, controller="backstepping", duration=60.0, band=(0.25, 20.0)):
    from shaketest.backends import make_backend

    drive, acc = pretest_on(make_backend("sim", plant=plant, controller=controller),
                            duration=duration, band=band, seed=0)
    return identify(drive, acc, band)


@pytest.mark.parametrize("controller", ["backstepping", "pid"])
def test_linear_preset_matches_the_analytic_closed_loop(controller):
    """Issue 3: within 2 % and 2° wherever coherence > 0.99 in 0.5–20 Hz; H⁻¹·H = 1 too."""
    from shaketest.plant.linear import closed_loop_frf
    from shaketest.plant.presets import load_preset

    imp = sim_impedance("linear", controller)
    f = imp.frequency
    m = (f >= 0.5) & (f <= 20) & (imp.coherence > 0.99)
    assert m.sum() > 0.95 * ((f >= 0.5) & (f <= 20)).sum()
    ratio = imp.H[m] / closed_loop_frf(load_preset("linear"), controller, f[m])
    assert np.max(np.abs(np.abs(ratio) - 1)) < 0.02
    assert np.degrees(np.max(np.abs(np.angle(ratio)))) < 2.0
    np.testing.assert_allclose(imp.H_inv[m] * imp.H[m], 1.0, rtol=1e-12)


def test_paper_backstepping_coherence_and_pid_friction_above_8hz():
    """Defaults give γ² > 0.95 across the band on ``paper``; PID shows the friction (Fig. 10)."""
    from shaketest.chain.impedance_artifact import model_deviation

    bs = sim_impedance("paper")
    assert bs.coherence[bs.in_band()].min() > 0.95
    pid = sim_impedance("paper", "pid")
    prov = {"backend": "sim", "plant": "paper", "controller": "pid"}
    dev_pid = model_deviation(pid, prov)
    dev_bs = model_deviation(bs, dict(prov, controller="backstepping"))
    assert dev_bs["max_magnitude_error_above_8hz"] < 0.01
    assert dev_pid["max_magnitude_error_above_8hz"] > 0.05
    f = pid.frequency
    hi, lo = (f >= 8) & (f <= 20), (f >= 0.25) & (f < 2)
    assert pid.coherence[hi].mean() < pid.coherence[lo].mean() - 0.01
