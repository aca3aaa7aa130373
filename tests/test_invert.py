"""The inverse FIR h⁻¹ = IFFT(H⁻¹) (Eq. 33), its delay, its application d = r * h⁻¹ and its error.

The error of h * h⁻¹ against a delayed impulse is measured against the *exact* FRF of the LTI
test table on a grid 25 times finer than the identification's, and against the simulator's
analytic friction-free loop.
"""

from dataclasses import replace

import numpy as np
import pytest
from lti_backend import LTIBackend

from shaketest.chain.identify import band_weight, identify
from shaketest.chain.inverse_refine import refine_inverse
from shaketest.chain.inversion_quality import frequency_response, inversion_quality
from shaketest.chain.invert import (
    apply_inverse,
    default_taps,
    design_inverse,
    pad_reference,
)
from shaketest.chain.pretest import PretestConfig, run_pretest
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

BAND = (0.25, 20.0)


@pytest.fixture(scope="module")
def lti():
    b = LTIBackend()
    with b:
        pt = run_pretest(b, PretestConfig(band=BAND, duration=60.0, seed=4))
    return b, identify(pt.drive, pt.response.acceleration, BAND)


def test_default_fir_inverts_the_true_table_within_2_percent(lti):
    b, imp = lti
    inv = design_inverse(imp)
    assert inv.taps == default_taps(imp.fs, BAND) == 32768 and inv.delay_samples == 16384
    f = np.linspace(*BAND, 8000)
    q = inversion_quality(inv, f, b.frf(f))
    assert q.max_error < 0.02
    above = inversion_quality(inv, f[f >= 0.5], b.frf(f[f >= 0.5]))
    assert above.max_error < 0.01 and above.rms_error < 0.003


def test_time_domain_impulse_check_agrees(lti):
    """(h * h⁻¹)[n] against the delayed band-limited impulse, computed in the time domain."""
    b, imp = lti
    inv = design_inverse(imp)
    n = 1 << 17
    f = np.fft.rfftfreq(n, 1 / imp.fs)
    h_fwd = np.fft.irfft(b.frf(f), n)               # forward impulse response (periodic)
    both = np.fft.rfft(np.fft.irfft(np.fft.rfft(h_fwd) * np.fft.rfft(inv.h_inv, n), n))
    target = np.exp(-2j * np.pi * f * inv.delay_samples / imp.fs)
    m = (f >= BAND[0]) & (f <= BAND[1])
    assert np.max(np.abs(both[m] - target[m])) < 0.02


def test_shorter_filters_are_worse_and_reported_so(lti):
    b, imp = lti
    f = np.linspace(*BAND, 4000)
    errs = [inversion_quality(design_inverse(imp, taps=t), f, b.frf(f)).max_error
            for t in (8192, 16384, 32768)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] > 0.1


def test_delay_and_fir_layout(lti):
    _, imp = lti
    inv = design_inverse(imp, taps=8192, tukey_alpha=0.0)
    assert inv.delay_samples == 4096 and inv.taps == 8192 and inv.nfft == 8192
    # no window, full grid: the FIR reproduces H⁻¹ exactly on its own grid
    m = imp.in_band()
    np.testing.assert_allclose(frequency_response(inv, imp.frequency[m]), imp.H_inv[m],
                               rtol=1e-9, atol=1e-12 * np.abs(imp.H_inv[m]).max())
    # circular IFFT rotated by D: coefficient D is time 0 of the two-sided response
    h = np.fft.irfft(imp.H_inv, 8192)
    assert inv.h_inv[4096] == pytest.approx(h[0])
    assert inv.h_inv[4095] == pytest.approx(h[-1])
    late = design_inverse(imp, taps=8192, delay=6000, tukey_alpha=0.0)
    assert late.h_inv[6000] == pytest.approx(h[0])
    raw = frequency_response(late, imp.frequency[m], compensate_delay=False)
    shift = np.exp(-2j * np.pi * imp.frequency[m] * 6000 / imp.fs)
    np.testing.assert_allclose(raw, imp.H_inv[m] * shift, rtol=1e-8,
                               atol=1e-12 * np.abs(imp.H_inv[m]).max())


def test_refined_grid_agrees_on_the_original_points(lti):
    _, imp = lti
    fine = refine_inverse(imp.frequency, imp.H_inv, imp.fs, imp.band, 4 * 8192)
    np.testing.assert_allclose(fine[::4], imp.H_inv, rtol=1e-9, atol=1e-15)
    # exact for a pure power law (the double integration of H⁻¹ in band)
    f = imp.frequency
    law = band_weight(f, imp.band) * np.where(f > 0, -1.0 / np.maximum(f, 1e-9) ** 2, 0.0)
    fine_f = np.arange(fine.size) * imp.fs / (4 * 8192)
    got = refine_inverse(f, law + 0j, imp.fs, imp.band, 4 * 8192)
    m = (fine_f >= 0.3) & (fine_f <= 20)
    np.testing.assert_allclose(got[m], -1.0 / fine_f[m] ** 2, rtol=1e-9)


def test_apply_inverse_recovers_the_drive(lti):
    """r = table response to x; d = r * h⁻¹ gives back x in band (delay compensated)."""
    b, imp = lti
    inv = design_inverse(imp)
    rng = np.random.default_rng(9)
    n = 40000
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1e-3)
    spec[(f < 1.0) | (f > 15.0)] = 0
    x = Trace(np.fft.irfft(spec, n) * 1e-4, 1000.0, "m", "drive")
    b2 = LTIBackend()
    b2.open()
    acc = b2.play(np.tile(x.data, 3)).channels["acceleration"]   # periodic steady state
    d = apply_inverse(Trace(acc, 1000.0, "m/s^2", "reference"), inv)
    assert d.units == "m" and d.npts == 3 * n
    err = d.data[n:2 * n] - x.data
    assert np.sqrt(np.mean(err ** 2)) < 0.005 * np.sqrt(np.mean(x.data ** 2))


def test_apply_inverse_padding_is_aligned(lti):
    _, imp = lti
    inv = design_inverse(imp, taps=4096)
    r = Trace(np.random.default_rng(1).standard_normal(3000), 1000.0, "m/s^2", "reference")
    d = apply_inverse(r, inv)
    dp = apply_inverse(r, inv, pad=True)
    rp = pad_reference(r, inv)
    assert dp.npts == rp.npts == r.npts + inv.taps - 1
    assert dp.meta["lead_in_samples"] == inv.delay_samples
    np.testing.assert_allclose(dp.data[inv.delay_samples: inv.delay_samples + r.npts], d.data,
                               atol=1e-12 * np.abs(d.data).max())
    np.testing.assert_array_equal(rp.data[inv.delay_samples: inv.delay_samples + r.npts], r.data)
    full = np.convolve(r.data, inv.h_inv)
    np.testing.assert_allclose(dp.data, full, atol=1e-9 * np.abs(full).max())


def test_bad_input_is_refused(lti):
    _, imp = lti
    inv = design_inverse(imp, taps=1024)
    with pytest.raises(InputError, match="--taps 4: must be in 8–"):
        design_inverse(imp, taps=4)
    with pytest.raises(InputError, match="delay"):
        design_inverse(imp, taps=64, delay=64)
    with pytest.raises(InputError, match="rfft grid"):
        design_inverse(replace(imp, frequency=imp.frequency * 1.01))
    r = Trace(np.zeros(100), 500.0, "m/s^2")
    with pytest.raises(InputError, match="resample"):
        apply_inverse(r, inv)
    with pytest.raises(InputError, match="m/s\\^2"):
        apply_inverse(Trace(np.zeros(100), 1000.0, "g"), inv)
    with pytest.raises(InputError, match="NaN"):
        apply_inverse(Trace(np.full(100, np.nan), 1000.0, "m/s^2"), inv)


@pytest.mark.parametrize("plant, controller, limit", [
    ("linear", "backstepping", 0.02), ("paper", "backstepping", 0.02), ("lab", "backstepping",
                                                                          0.04)])
def test_inverse_on_the_simulator(plant, controller, limit):
    """Against the friction-free analytic loop: < 2 % in band on linear and paper."""
    from shaketest.backends import make_backend
    from shaketest.plant.linear import closed_loop_frf
    from shaketest.plant.presets import load_preset

    b = make_backend("sim", plant=plant, controller=controller)
    with b:
        pt = run_pretest(b, PretestConfig(band=BAND, duration=60.0))
    imp = identify(pt.drive, pt.response.acceleration, BAND)
    inv = design_inverse(imp)
    f = np.linspace(*BAND, 4000)
    model = load_preset(plant, overrides={"friction.enabled": False})
    q = inversion_quality(inv, f, closed_loop_frf(model, controller, f))
    assert q.max_error < limit
