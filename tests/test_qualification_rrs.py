"""Required response spectra: AC156 levels and shape against hand-computed values, RRS files,
the compliance check, and the suite's response spectrum against an independent SDOF solver."""

import math

import numpy as np
import pytest
from cli_helpers import run_cli
from scipy.signal import lsim

from shaketest.errors import InputError
from shaketest.signals.metrics import response_spectrum
from shaketest.signals.trace import Trace
from shaketest.signals.units import G
from shaketest.synthesis.compliance import spectrum_compliance
from shaketest.synthesis.rrs import (
    RRS,
    ac156,
    ac156_levels,
    ieee693,
    ieee693_beta,
    octave_points,
    read_rrs,
    write_rrs,
)


@pytest.mark.parametrize("sds, zh, vertical, flexible, rigid", [
    (1.5, 1.0, False, 2.4, 1.8),     # 1.5·3 = 4.5 capped at 1.6·1.5; 0.4·1.5·3 = 1.8 = cap
    (1.5, 0.0, False, 1.5, 0.6),     # at grade: S_DS and 0.4 S_DS
    (1.0, 0.25, False, 1.5, 0.6),    # 1·1.5 (under 1.6); 0.4·1.5
    (1.0, 0.5, False, 1.6, 0.8),     # 2.0 capped at 1.6; 0.4·2 = 0.8 (under 1.2)
    (1.0, 0.9, False, 1.6, 1.12),    # 0.4·2.8 = 1.12 (under 1.2)
    (1.5, 1.0, True, 1.005, 0.405),  # vertical 0.67 S_DS and 0.27 S_DS, no height factor
    (0.6, 0.3, True, 0.402, 0.162),
])
def test_ac156_levels_hand_values(sds, zh, vertical, flexible, rigid):
    lv = ac156_levels(sds, zh, vertical)
    assert lv.flexible == pytest.approx(flexible, rel=1e-12)
    assert lv.rigid == pytest.approx(rigid, rel=1e-12)


def test_ac156_shape_corner_values():
    rrs = ac156(1.5, 1.0)
    assert rrs.damping == 0.05 and rrs.band == (1.3, 33.0)
    g = rrs.at([1.3, 4.0, 8.3, 33.0]) / G
    np.testing.assert_allclose(g, [2.4, 2.4, 2.4, 1.8], rtol=1e-12)
    # straight on log-log axes: at the geometric mean of 8.3 and 33 Hz, the geometric mean
    # of the two levels; at 16 Hz, 2.4 (16/8.3)^(ln(1.8/2.4)/ln(33/8.3)) = 2.0932 g by hand
    assert rrs.at([math.sqrt(8.3 * 33)])[0] / G == pytest.approx(math.sqrt(2.4 * 1.8))
    assert rrs.at([16.0])[0] / G == pytest.approx(2.0932, abs=1e-4)
    assert np.isnan(rrs.at([1.0, 40.0])).all()  # not defined outside 1.3-33 Hz


def test_octave_points_twelfth_octave_1p3_to_33():
    f = octave_points(1.3, 33.0, 12)
    assert f.size == 57 and f[0] == 1.3 and f[-1] == 33.0
    np.testing.assert_allclose(f[1:-1] / f[:-2], 2 ** (1 / 12))


@pytest.mark.parametrize("sds, zh", [(0.0, 0.5), (-1, 0.5), (6.0, 0.5), (1.0, 1.5),
                                     (1.0, -0.1), (float("nan"), 0.5)])
def test_ac156_refuses_bad_parameters(sds, zh):
    with pytest.raises(InputError):
        ac156_levels(sds, zh)


def test_rrs_file_round_trip(tmp_path):
    rrs = ac156(0.9, 0.5, vertical=True)
    path = write_rrs(rrs, tmp_path / "rrs.csv")
    lines = path.read_text().splitlines()
    assert "# damping: 0.05" in lines and "frequency [Hz],psa [g]" in lines
    back = read_rrs(path)
    np.testing.assert_allclose(back.frequencies, rrs.frequencies, rtol=1e-5)
    np.testing.assert_allclose(back.psa, rrs.psa, rtol=1e-5)
    assert back.damping == 0.05 and "AC156 vertical" in back.source


def _write(tmp_path, text):
    p = tmp_path / "user.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, words", [
    ("frequency [Hz],psa [g]\n1,1\n2,2\n", ["damping", "# damping: 0.05"]),
    ("# damping: 5\nfrequency [Hz],psa [g]\n1,1\n2,2\n", ["line 1", "damping", "fraction"]),
    ("# damping: 0.05\nfrequency [Hz],psa [g]\n1,1\n3,2\n2,2\n",
     ["line 5", "frequency", "does not increase", "sort"]),
    ("# damping: 0.05\nfrequency [Hz],psa [g]\n1,1\n1,2\n", ["line 4", "does not increase"]),
    ("# damping: 0.05\nf,a\n1,1\n2,2\n", ["line 2", "header", "frequency [Hz],psa [g]"]),
    ("# damping: 0.05\nfrequency [Hz],psa [g]\n1,x\n2,2\n", ["line 3", "row", "two numbers"]),
    ("# damping: 0.05\nfrequency [Hz],psa [g]\n1,-1\n2,2\n", ["line 3", "positive"]),
    ("# damping: 0.05\nfrequency [Hz],psa [g]\n1,1\n", ["one point", "two"]),
])
def test_read_rrs_refuses_bad_files(tmp_path, text, words):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        read_rrs(p)
    msg = str(exc.value)
    assert str(p) in msg and "\n" not in msg
    for w in words:
        assert w in msg


def test_read_rrs_accepts_si_units_and_percent(tmp_path):
    p = _write(tmp_path, "# a user's spectrum\n# damping: 2 %\nfrequency [Hz],psa [m/s^2]\n"
               "1.0, 9.80665\n10.0, 19.6133\n")
    rrs = read_rrs(p)
    assert rrs.damping == pytest.approx(0.02)
    np.testing.assert_allclose(rrs.psa / G, [1.0, 2.0])


def test_cli_rrs_ac156_and_from(tmp_path, capsys):
    out = tmp_path / "rrs.csv"
    code, stdout, _ = run_cli(["rrs", "ac156", "--sds", 1.5, "--z-over-h", 1, "--output", out],
                              capsys)
    assert code == 0 and "2.4 g" in stdout
    assert read_rrs(out).at([8.3])[0] == pytest.approx(2.4 * G)
    code, stdout, _ = run_cli(["rrs", "--from", out, "--json"], capsys)
    assert code == 0 and '"flexible_g"' not in stdout and '"damping_ratio": 0.05' in stdout


def test_cli_rrs_from_refuses_missing_damping(tmp_path, capsys):
    p = _write(tmp_path, "frequency [Hz],psa [g]\n1,1\n2,2\n")
    code, _, err = run_cli(["rrs", "--from", p], capsys)
    assert code == 2
    line = err.strip()
    assert line.startswith("error:") and str(p) in line and "damping" in line
    assert len(line.splitlines()) == 1


def _sdof_psa_lsim(acc: Trace, f: float, zeta: float) -> float:
    """PSA by scipy's LTI solver of u'' + 2ζωu' + ω²u = -a (linear interpolation of a)."""
    w = 2 * np.pi * f
    t = np.arange(acc.npts) * acc.dt
    _, u, _ = lsim(([-1.0], [1.0, 2 * zeta * w, w * w]), acc.data, t, interp=True)
    return w * w * np.max(np.abs(u))


@pytest.mark.parametrize("zeta", [0.02, 0.05])
def test_response_spectrum_matches_an_independent_sdof_solver(zeta):
    rng = np.random.default_rng(3)
    fs = 200.0
    a = rng.standard_normal(int(8 * fs)) * np.hanning(int(8 * fs)) * 3.0
    acc = Trace(a, fs, "m/s^2")
    f = np.array([1.3, 4.0, 8.3, 20.0, 33.0])
    ours = response_spectrum(acc, f, zeta).psa
    theirs = np.array([_sdof_psa_lsim(acc, fi, zeta) for fi in f])
    np.testing.assert_allclose(ours, theirs, rtol=1e-6)


def test_compliance_counts_points_within_tolerance():
    fs = 200.0
    t = np.arange(int(20 * fs)) / fs
    acc = Trace(np.sin(2 * np.pi * 5 * t) * np.hanning(t.size), fs, "m/s^2")
    f = octave_points(1.3, 33.0)
    trs = response_spectrum(acc, f).psa
    # an RRS equal to the TRS everywhere but 25 % above it at two points: 55 of 57 comply
    wanted = trs.copy()
    wanted[[3, 40]] *= 1.25
    c = spectrum_compliance(acc, RRS(f, wanted, 0.05, "test"))
    assert c.frequencies.size == 57 and int(c.within.sum()) == 55
    assert c.share_within == pytest.approx(55 / 57) and not c.passed  # 96.5 % < 98 %
    assert c.compliant_from == pytest.approx(f[41])


def test_response_spectrum_matches_pyrotd():
    """pyrotd computes the oscillator response in the frequency domain (Kottke's pyRotd)."""
    import pyrotd
    from scipy.signal import butter, sosfiltfilt

    fs = 1000.0
    rng = np.random.default_rng(7)
    n = int(20 * fs)
    sos = butter(4, (0.5, 50.0), btype="bandpass", fs=fs, output="sos")
    a = sosfiltfilt(sos, rng.standard_normal(n)) * np.hanning(n) * 20.0
    acc = Trace(a, fs, "m/s^2")
    f = octave_points(1.3, 33.0, 3)
    ours = response_spectrum(acc, f, 0.05).psa
    theirs = pyrotd.calc_spec_accels(acc.dt, a, f, 0.05).spec_accel
    np.testing.assert_allclose(ours, theirs, rtol=5e-3)


def test_ieee693_damping_factor_hand_values():
    assert ieee693_beta(0.05) == pytest.approx(1.0, abs=1e-5)  # the 5 % shape is the base
    assert ieee693_beta(0.02) == pytest.approx((3.21 - 0.68 * math.log(2)) / 2.1156)
    assert ieee693_beta(0.02) == pytest.approx(1.29451, abs=1e-5)
    with pytest.raises(InputError):
        ieee693_beta(0.5)


def test_ieee693_high_level_hand_values():
    rrs = ieee693("high", 0.02)
    assert rrs.damping == 0.02 and rrs.band == (0.3, 50.0)
    b = 1.2945074
    f = [0.5, 1.1, 4.0, 8.0, 16.0, 33.0, 50.0]
    hand = [1.144 * b * 0.5, 1.25 * b, 1.25 * b, 1.25 * b,
            (13.2 * b - 5.28) / 16 - 0.4 * b + 0.66, 0.5, 0.5]
    # 16 Hz lies between tabulated points: log-log interpolation of the 1/f branch, 3e-5 off
    np.testing.assert_allclose(rrs.at(f) / G, hand, rtol=1e-4)
    np.testing.assert_allclose(rrs.psa / G, np.select(
        [rrs.frequencies < 1.1, rrs.frequencies <= 8, rrs.frequencies <= 33],
        [1.144 * b * rrs.frequencies, np.full(rrs.frequencies.size, 1.25 * b),
         (13.2 * b - 5.28) / rrs.frequencies - 0.4 * b + 0.66], 0.5), rtol=1e-6)
    # the 8-33 Hz branch meets the plateau at 8 Hz and the ZPA at 33 Hz
    assert (13.2 * b - 5.28) / 8 - 0.4 * b + 0.66 == pytest.approx(1.25 * b, rel=1e-3)
    assert (13.2 * b - 5.28) / 33 - 0.4 * b + 0.66 == pytest.approx(0.5, rel=1e-6)


def test_ieee693_levels_scale_together():
    high = ieee693("high", 0.05)
    f = high.frequencies
    np.testing.assert_allclose(ieee693("moderate", 0.05).at(f), high.psa / 2)
    np.testing.assert_allclose(ieee693("high", 0.05, vertical=True).at(f), 0.8 * high.psa)
    np.testing.assert_allclose(ieee693("high", 0.05, performance=True).at(f), 2 * high.psa)
    assert ieee693("moderate", 0.05).at([50.0])[0] == pytest.approx(0.25 * G)
    assert ieee693("high", 0.02, low=1.0).band == (1.0, 50.0)
    with pytest.raises(InputError):
        ieee693("severe")


def test_cli_rrs_ieee693(tmp_path, capsys):
    out = tmp_path / "ieee.csv"
    code, stdout, _ = run_cli(["rrs", "ieee693", "--level", "moderate", "--damping", 0.02,
                               "--low", 1, "--output", out], capsys)
    assert code == 0 and "beta 1.2945" in stdout
    rrs = read_rrs(out)
    assert rrs.damping == 0.02 and rrs.band == (1.0, 50.0)
    assert rrs.at([4.0])[0] / G == pytest.approx(0.625 * 1.2945074, rel=1e-5)
