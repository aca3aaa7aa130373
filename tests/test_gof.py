"""Anderson's (2004) score and the NCREE triple against hand-computed cases."""

import math

import numpy as np
import pytest

from shaketest.signals.gof import ANDERSON_MEASURES, anderson, fourier_bins, ncree, score

FS = 200.0


def _record(n=4000, seed=3):
    """A band-limited, tapered random acceleration that starts and ends at rest (m/s²)."""
    rng = np.random.default_rng(seed)
    x = np.convolve(rng.normal(size=n), np.hanning(41), mode="same")
    return x * np.hanning(n) * 0.5


def _psa(x):
    from shaketest.signals.metrics import response_spectrum
    from shaketest.signals.trace import Trace

    return response_spectrum(Trace(x, FS, "m/s^2", "a"), np.geomspace(1, 20, 12)).psa


def test_the_scalar_score_is_andersons_formula():
    assert score(2.0, 2.0) == 10.0
    assert score(1.0, 1.5) == pytest.approx(10 * math.exp(-0.25))
    assert score(1.5, 1.0) == pytest.approx(10 * math.exp(-0.25))  # symmetric
    assert score(1.0, 2.0) == pytest.approx(10 * math.exp(-1))
    assert score(0.0, 1.0) == 0.0


def test_a_record_against_itself_scores_ten_everywhere():
    r = _record()
    s = anderson(r, r, FS, (0.5, 20), _psa(r), _psa(r))
    assert set(s.scores) == set(ANDERSON_MEASURES)
    assert all(v == pytest.approx(10.0) for v in s.scores.values())
    assert s.overall == pytest.approx(10.0) and s.rating == "excellent"
    n = ncree(r, r, _psa(r), _psa(r))
    assert (n.rms_error, n.sa_outside_share, n.pga_error_ratio) == (0.0, 0.0, 0.0)


def test_a_record_twice_as_strong_scores_as_worked_out_by_hand():
    """a = 2 r: the normalised integrals are the same shapes (10), energies 4× (S(1, 4) =
    10 e⁻⁹), peaks and spectra 2× (10 e⁻¹), correlation 1 (10)."""
    r = _record()
    s = anderson(r, 2 * r, FS, (0.5, 20), _psa(r), _psa(2 * r)).scores
    one, nine = 10 * math.exp(-1), 10 * math.exp(-9)
    want = {"arias_duration": 10, "energy_duration": 10, "arias_intensity": nine,
            "energy_integral": nine, "pga": one, "pgv": one, "pgd": one,
            "response_spectrum": one, "fourier_spectrum": one, "cross_correlation": 10}
    for k, v in want.items():
        assert s[k] == pytest.approx(v, rel=1e-9, abs=1e-9), k
    total = anderson(r, 2 * r, FS, (0.5, 20), _psa(r), _psa(2 * r)).overall
    assert total == pytest.approx((3 * 10 + 2 * nine + 5 * one) / 10)


def test_an_inverted_record_loses_only_the_cross_correlation():
    r = _record()
    s = anderson(r, -r, FS, (0.5, 20), _psa(r), _psa(-r)).scores
    assert s["cross_correlation"] == 0.0
    assert all(v == pytest.approx(10.0) for k, v in s.items() if k != "cross_correlation")


def test_a_late_record_loses_the_duration_shape():
    """Delayed by a quarter of its length, the normalised Arias integral differs from the
    reference's by most of its range at some time: C1 well below 10, C3 still 10."""
    r = _record()
    late = np.roll(r, r.size // 4)
    s = anderson(r, late, FS, (0.5, 20), _psa(r), _psa(late)).scores
    assert s["arias_duration"] < 5.0
    assert s["arias_intensity"] == pytest.approx(10.0, rel=1e-3)


def test_the_ncree_triple_of_a_scaled_record():
    r = _record()
    n = ncree(r, 1.1 * r, _psa(r), _psa(1.1 * r))
    assert n.rms_error == pytest.approx(0.1) and n.pga_error_ratio == pytest.approx(0.1)
    assert n.sa_outside_share == 0.0  # 1.1 lies within −10 %/+30 %
    n = ncree(r, 1.4 * r, _psa(r), _psa(1.4 * r))
    assert n.sa_outside_share == 1.0 and n.pga_error_ratio == pytest.approx(0.4)
    n = ncree(r, 0.8 * r, _psa(r), _psa(0.8 * r))
    assert n.sa_outside_share == 1.0 and n.pga_error_ratio == pytest.approx(-0.2)


def test_fourier_bins_average_the_amplitude_of_a_sine_in_its_bin():
    t = np.arange(int(10 * FS)) / FS
    x = np.sin(2 * np.pi * 5.0 * t)
    f, amp = fourier_bins(x, FS, (1.0, 20.0))
    k = int(np.argmax(amp))
    assert f[k] / 2 ** (1 / 12) <= 5.0 <= f[k] * 2 ** (1 / 12)
    # |X(5 Hz)|/fs = n/(2 fs) = T/2 = 5 for one line in the bin, averaged with the others
    lines = np.fft.rfftfreq(t.size, 1 / FS)
    lo, hi = f[k] / 2 ** (1 / 12), f[k] * 2 ** (1 / 12)
    inside = np.count_nonzero((lines >= lo) & (lines < hi))
    assert amp[k] == pytest.approx(5.0 / inside, rel=1e-6)
