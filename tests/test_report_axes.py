"""The report of multi-channel runs: a 2×2 impedance as figure grids, a multi-axis iterate run
per axis (time series, response spectra, RotD50/RotD100, cross-axis coupling), and single-axis
runs drawn as before.

The impedance is identified by identify_mimo from a linear 2×2 system (tests/axes_helpers.py);
the iterate artifacts hold the real El Centro 180/270 pair on x/y in the chain's iterate-mimo
layout, with achieved motions made from it (tests/test_report_mimo.py reports a real run).
"""

import json

import numpy as np
import pytest
from axes_helpers import (
    BAND,
    elcentro_xy,
    identified_2x2,
    write_axes_iterate,
    write_impedance_2x2,
)
from scipy import signal
from scipy.signal import resample_poly

from shaketest.artifacts import read_artifact, write_artifact
from shaketest.errors import ArtifactError
from shaketest.report.build import build_report
from shaketest.report.figures_grid import (
    GridCurve,
    coherence_grid,
    condition_figure,
    magnitude_grid,
)
from shaketest.signals.metrics import compute_metrics
from shaketest.signals.records import read_record
from shaketest.signals.rotd import rotd_spectrum
from shaketest.signals.trace import Trace

GRID = ["frf-magnitude", "frf-phase", "frf-coherence", "frf-condition"]


@pytest.fixture(scope="module")
def mimp():
    return identified_2x2()


@pytest.fixture(scope="module")
def xy():
    ref, fs = elcentro_xy(20.0)
    rng = np.random.default_rng(1)
    sos = signal.butter(2, 8.0, fs=fs, output="sos")
    # pass 1: 5 % too strong, 3 % of the other axis leaks in; pass 2: 1 % gain error, noise
    p1 = 1.05 * ref + 0.03 * signal.sosfilt(sos, ref[:, ::-1], axis=0)
    p2 = 1.01 * ref + 0.002 * rng.standard_normal(ref.shape)
    return ref, fs, [p1, p2]


def _panel_lines(fig, n_in, o, i):
    return fig.axes[o * n_in + i].get_lines()


def test_magnitude_grid_draws_every_pair_with_its_names_and_units(mimp):
    frf = mimp.frf
    fig = magnitude_grid([GridCurve("2x2", frf)], "t", BAND)
    show = (frf.frequency > 0) & (frf.frequency >= 0.5) & (frf.frequency <= 30.0)
    for o in range(2):
        for i in range(2):
            curve = [ln for ln in _panel_lines(fig, 2, o, i) if ln.get_label() == "2x2"][0]
            np.testing.assert_array_equal(curve.get_ydata(), np.abs(frf.H[show, o, i]))
            np.testing.assert_array_equal(curve.get_xdata(), frf.frequency[show])
    assert fig.axes[0].get_title() == "from fx (N)" and fig.axes[1].get_title() == "from fy (N)"
    assert "ax" in fig.axes[0].get_ylabel() and "(m/s²)/N" in fig.axes[0].get_ylabel()
    assert "ay" in fig.axes[2].get_ylabel()
    assert fig.axes[0].get_shared_y_axes().joined(fig.axes[0], fig.axes[3])


def test_coherence_grid_has_ordinary_per_pair_and_multiple_per_output(mimp):
    frf = mimp.frf
    fig = coherence_grid([GridCurve("2x2", frf)], "t", BAND)
    show = (frf.frequency > 0) & (frf.frequency >= 0.5) & (frf.frequency <= 30.0)
    for o in range(2):
        for i in range(2):
            lines = {ln.get_label(): ln for ln in _panel_lines(fig, 2, o, i)}
            np.testing.assert_array_equal(lines["ordinary γ², 2x2"].get_ydata(),
                                          frf.ordinary[show, o, i])
            name = frf.outputs[o]
            np.testing.assert_array_equal(lines[f"multiple γ² of {name}, 2x2"].get_ydata(),
                                          frf.coherence[show, o])
    # both inputs together explain at least as much of an output as either one alone
    assert np.all(frf.coherence[:, :, None] >= frf.ordinary - 1e-12)
    fig = condition_figure([GridCurve("2x2", frf)], "t", BAND, 100.0)
    line = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "2x2"][0]
    np.testing.assert_allclose(line.get_ydata(), np.linalg.cond(frf.H[show]), rtol=1e-10)


def test_report_of_a_2x2_impedance(tmp_path):
    m = write_impedance_2x2(tmp_path / "imp.h5")
    res = build_report([tmp_path / "imp.h5"], tmp_path / "out", formats="html,png")
    assert res.figures == [f"01-impedance-{g}.png" for g in GRID]
    assert len(list((tmp_path / "out" / "figures").glob("*.png"))) == 4
    s = res.runs[0]["summary"]
    sel = m.in_band() & (m.frequency > 0)
    assert s["mean_coherence"] == pytest.approx(m.frf.coherence[sel].mean(), rel=1e-12)
    assert s["max_condition_number"] == pytest.approx(np.linalg.cond(m.frf.H[sel]).max(),
                                                      rel=1e-9)
    assert s["outputs"] == ["ax", "ay"] and s["inputs"] == ["fx", "fy"]
    assert s["fraction_regularized"] == pytest.approx(np.mean(m.lam[sel] > 0))
    table = res.summary[0]
    assert table.title == "Multi-channel impedance identification"
    html = (tmp_path / "out" / "report.html").read_text()
    assert "from fx (N)" not in html  # figures are images, their captions name the channels
    assert "ax, ay" in html and "fx, fy" in html


def test_multiaxis_iterate_report_per_axis(tmp_path, xy, mimp):
    ref, fs, passes = xy
    write_axes_iterate(tmp_path / "it.h5", ref, fs, passes, frf=mimp.frf)
    res = build_report([tmp_path / "it.h5"], tmp_path / "out")
    assert res.figures == [f"01-iterate-mimo-{g}.png" for g in
                           ["axes-time", "axes-spectra", "axes-rotd", *GRID]]
    assert res.pdf_figure_pages == len(res.figures)
    run = res.runs[0]
    assert run["axes"] == ["x", "y"] and run["driven"] == [True, True]
    ach = passes[-1]
    for k, axis in enumerate("xy"):
        m = run["metrics"][axis]
        r, a = ref[:, k], ach[:, k]
        assert m["correlation"] == pytest.approx(np.corrcoef(r, a)[0, 1], rel=1e-12)
        peak = abs(np.abs(a).max() - np.abs(r).max()) / np.abs(r).max()
        assert m["peak_error_fraction"] == pytest.approx(peak, rel=1e-12)
        expected = compute_metrics(Trace(r, fs, "m/s^2"), Trace(a, fs, "m/s^2"),
                                   (0.25, 20.0)).as_dict()
        assert m["trs_rrs_ratio_min"] == pytest.approx(expected["trs_rrs_ratio_min"])
    assert run["response_spectrum"]["passed"] and res.failures == []
    rotd = run["rotd"]
    f = np.asarray(rotd["frequencies_hz"])
    mine = rotd_spectrum(Trace(ach, fs, "m/s^2", channel_names=("x", "y")), f)
    np.testing.assert_allclose(rotd["achieved_rotd50_m_per_s2"], mine.rotd50, rtol=1e-12)
    np.testing.assert_allclose(rotd["achieved_rotd100_m_per_s2"], mine.rotd100, rtol=1e-12)
    # a 1 % stronger motion in both axes: RotD 1 % up, within the noise's share
    ratio = np.asarray(rotd["achieved_rotd50_m_per_s2"]) / rotd["reference_rotd50_m_per_s2"]
    assert np.all(np.abs(ratio - 1.01) < 0.01)
    titles = [t.title for t in res.summary]
    # the verdict (docs/acceptance.md, "Multi-axis runs") comes first, then the per-axis table
    assert titles == ["Verdict", "Multi-axis earthquake tests (last complete pass, per axis)"]
    assert res.summary[1].header[1:] == [f"{run['label']} · x", f"{run['label']} · y"]
    assert (tmp_path / "out" / "report.pdf").stat().st_size > 0


def test_undriven_axis_gives_the_cross_axis_coupling_per_pass(tmp_path, xy):
    ref, fs, _ = xy
    ref = ref.copy()
    ref[:, 1] = 0.0  # --axes x: y is not driven
    sos = signal.butter(2, 5.0, fs=fs, output="sos")
    leak = signal.sosfilt(sos, ref[:, 0])
    passes = []
    for share in (0.12, 0.02):
        p = ref.copy()
        p[:, 1] = share * leak
        passes.append(p)
    write_axes_iterate(tmp_path / "it.h5", ref, fs, passes)
    res = build_report([tmp_path / "it.h5"], tmp_path / "out", formats="html")
    run = res.runs[0]
    assert run["driven"] == [True, False] and list(run["metrics"]) == ["x"]

    def rms(x):
        return np.sqrt(np.mean(x * x))

    got = [p["coupling"]["y/x"] for p in run["passes"]]
    want = [rms(p[:, 1]) / rms(p[:, 0]) for p in passes]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert got[1] < got[0]
    # in band (0.25–20 Hz): the signal made of the FFT bins there
    n = ref.shape[0]
    keep = (np.fft.rfftfreq(n, 1 / fs) >= 0.25) & (np.fft.rfftfreq(n, 1 / fs) <= 20.0)

    def inband_rms(x):
        return rms(np.fft.irfft(np.where(keep, np.fft.rfft(x), 0), n))

    inband = [inband_rms(p[:, 1]) / inband_rms(p[:, 0]) for p in passes]
    np.testing.assert_allclose([p["coupling_inband"]["y/x"] for p in run["passes"]], inband,
                               rtol=1e-9)
    html = (tmp_path / "out" / "report.html").read_text()
    assert "Cross-axis coupling per pass" in html
    tables = {t.title: t for t in res.summary}
    axes_table = tables["Multi-axis earthquake tests (last complete pass, per axis)"]
    rows = [t for t in axes_table.rows if t[0].startswith("coupling")]
    assert rows == [["coupling y / x (RMS)", f"{100 * want[1]:.2f} %"],
                    ["coupling y / x (RMS in band)", f"{100 * inband[1]:.2f} %"]]
    # the verdict judges the in-band coupling against its 5 % default
    verdict = [t for t in tables["Verdict"].rows if t[0] == "coupling(y)"]
    assert verdict == [["coupling(y)", f"{100 * inband[1]:.2f} % (≤ 5 %): PASS"]]


def test_response_channels_are_matched_by_name(tmp_path, xy):
    ref, fs, passes = xy
    write_axes_iterate(tmp_path / "a.h5", ref, fs, passes, displacement=False)
    write_axes_iterate(tmp_path / "b.h5", ref, fs, passes, displacement=False, order=[1, 0])
    ra = build_report([tmp_path / "a.h5"], tmp_path / "oa", formats="html").runs[0]
    rb = build_report([tmp_path / "b.h5"], tmp_path / "ob", formats="html").runs[0]
    assert ra["metrics"] == rb["metrics"]
    # the multi-axis simulator's names (x.acceleration) match the reference's axes too
    art = read_artifact(tmp_path / "b.h5")
    for k in (1, 2):
        art.datasets[f"passes/{k}/acceleration"].attrs["channels"] = [
            "y.acceleration", "x.acceleration"]
    write_artifact(tmp_path / "c.h5", art)
    rc = build_report([tmp_path / "c.h5"], tmp_path / "oc", formats="html").runs[0]
    assert rc["metrics"] == ra["metrics"]
    assert ra["metrics"]["x"]["displacement_peak_error_fraction"] is None


def test_a_response_without_the_references_channels_is_refused(tmp_path, xy):
    ref, fs, passes = xy
    write_axes_iterate(tmp_path / "a.h5", ref, fs, passes[:1], displacement=False)
    art = read_artifact(tmp_path / "a.h5")
    art.datasets["passes/1/acceleration"].attrs["channels"] = ["x", "z"]
    write_artifact(tmp_path / "bad.h5", art)
    with pytest.raises(ArtifactError, match=r"bad\.h5: dataset 'passes/1/"
                                            r"acceleration' has channels \['x', 'z'\]"):
        build_report([tmp_path / "bad.h5"], tmp_path / "out", formats="html")
    assert not (tmp_path / "out").exists()


def test_yaw_channel_is_shown_in_its_units_and_kept_out_of_the_coupling(tmp_path, xy):
    ref, fs, passes = xy
    yaw = np.zeros((ref.shape[0], 1))
    ref3 = np.hstack([ref, yaw])
    ach3 = [np.hstack([p, 1e-3 * p[:, :1]]) for p in passes]
    write_axes_iterate(tmp_path / "it3.h5", ref3, fs, ach3, axes=("x", "y", "yaw"),
                       displacement=False, units=("m/s^2", "m/s^2", "rad/s^2"))
    axes = ("x", "y", "yaw")
    res = build_report([tmp_path / "it3.h5"], tmp_path / "out", formats="png")
    run = res.runs[0]
    assert run["axes"] == list(axes) and run["driven"] == [True, True, False]
    assert list(run["metrics"]) == ["x", "y"]
    assert all(p["coupling"] == {} for p in run["passes"])  # rad/s² is not compared with m/s²
    assert "01-iterate-mimo-axes-rotd.png" in res.figures


def test_single_axis_iterate_report_is_drawn_as_before(tmp_path):
    from test_report import synthetic_iterate

    synthetic_iterate(tmp_path / "one.h5")
    res = build_report([tmp_path / "one.h5"], tmp_path / "out", formats="html")
    assert res.figures == [f"01-iterate-{g}.png" for g in
                           ["time-histories", "time-zoom", "psd", "impedance", "convergence",
                            "response-spectrum"]]
    assert [t.title for t in res.summary] == ["Verdict", "Earthquake tests (best pass)"]
    assert "axes" not in res.runs[0]
    json.dumps(res.as_dict())


def test_x_alone_on_the_biaxial_table_with_its_rotated_specimen(tmp_path):
    """Real plant data: El Centro 180 on x alone, played open loop (drive = the reference's
    displacement) on the simulated biaxial table with its 30°-rotated specimen; y moves only
    through the specimen, and the report's coupling is that measured ratio."""
    from axes_helpers import _disp

    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
    from shaketest.plant.multiaxis_preset import load_multiaxis
    from shaketest.signals.units import G

    table = MultiAxisSimBackend(load_multiaxis("biaxial", {"specimen.enabled": True}),
                                "backstepping")
    fs = table.info.fs
    rec = read_record("elcentro")
    x = resample_poly(rec.data[:int(10 * rec.fs)], int(round(fs / rec.fs)), 1)
    x = signal.sosfiltfilt(signal.butter(4, [0.25, 20.0], "bandpass", fs=fs, output="sos"), x)
    x *= np.minimum(1.0, np.arange(x.size)[::-1] / fs) * 0.1 * G / np.abs(x).max()
    ref = np.column_stack([x, np.zeros_like(x)])
    d = _disp(ref, fs)
    with table:
        res = table.play(d - d[0])
    acc = np.column_stack([res["x.acceleration"], res["y.acceleration"]])
    write_axes_iterate(tmp_path / "xonly.h5", ref, fs, [acc], displacement=False)
    run = build_report([tmp_path / "xonly.h5"], tmp_path / "out", formats="html").runs[0]
    ratio = np.sqrt(np.mean(acc[:, 1] ** 2) / np.mean(acc[:, 0] ** 2))
    assert run["passes"][0]["coupling"]["y/x"] == pytest.approx(ratio, rel=1e-12)
    assert 1e-4 < ratio < 0.05  # the specimen couples y, a little, before any compensation
    assert run["metrics"]["x"]["correlation"] > 0.98
