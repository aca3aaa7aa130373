"""`shaketest report` on real ``iterate-mimo`` artifacts (the MIMO chain on the simulated
biaxial tables): the per-axis metrics the report recomputes from the stored series equal the
ones the chain stored with each pass, and the baseline's coupling is shown as pass 0.

Short runs (the 20 s Northridge-Sylmar pair, a 20 s pretest, one matrix pass) keep this fast.
"""

import json

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
from shaketest.chain.iterate import IterateConfig
from shaketest.chain.mimo_iterate_artifact import read_mimo_iterate
from shaketest.chain.pretest import PretestConfig

GRID = ["frf-magnitude", "frf-phase", "frf-coherence", "frf-condition"]


def _run(path, plant, axes=None):
    test = EarthquakeTest(record="northridge-sylmar-090", pga_g=0.15, plant=plant,
                          axes=axes, plant_overrides={"specimen.enabled": True},
                          config=IterateConfig(iterations=1, online_update=False,
                                                   stop_on_stall=False),
                          pretest=PretestConfig(duration=20.0, ramp=2.0))
    run_earthquake_test(test, path)
    return read_mimo_iterate(path)


@pytest.fixture(scope="module")
def lab_pair(tmp_path_factory):
    """Both horizontal axes driven on the lab table (declared sensor noise), with specimen."""
    path = tmp_path_factory.mktemp("mimo") / "pair.h5"
    return path, _run(path, "biaxial-lab")


def _report(capsys, path, out, *extra):
    code, stdout, _ = run_cli(["report", path, "--output", out, "--json", *extra], capsys)
    return code, json.loads(stdout)


def test_report_of_a_real_biaxial_run_equals_its_stored_metrics(tmp_path, capsys, lab_pair):
    path, art = lab_pair
    assert art.kind == "iterate-mimo" and art.attrs["driven"] == ["x", "y"]
    assert min(art.attrs["acceleration_noise"]) > 0  # the lab table declares its noise
    code, res = _report(capsys, path, tmp_path / "out", "--format", "html,png")
    assert code == 0
    assert res["figures"] == [f"01-iterate-mimo-{g}.png" for g in
                              ["axes-time", "axes-spectra", "axes-rotd", *GRID]]
    for f in res["figures"]:
        assert (tmp_path / "out" / "figures" / f).stat().st_size > 0
    html = (tmp_path / "out" / "report.html").read_text()
    assert "Multi-axis earthquake tests" in html
    run = res["runs"][0]
    assert run["agrees"] and run["disagreements"] == []
    stored = art.attrs["metrics"]
    assert [p["iteration"] for p in run["passes"]] == [m["index"] for m in stored] == [1]
    for got, want in zip(run["passes"], stored, strict=True):
        assert set(got["metrics"]) == set(want["axes"]) == {"x", "y"}
        for axis, m in got["metrics"].items():
            for key, value in want["axes"][axis].items():
                if isinstance(value, float):
                    assert m[key] == pytest.approx(value, rel=1e-9, abs=1e-15), (axis, key)
                else:
                    assert m[key] == value, (axis, key)
    # per driven axis a response-spectrum verdict, and the pair's RotD
    assert set(run["response_spectrum"]["per_axis"]) == {"x", "y"}
    assert len(run["rotd"]["achieved_rotd50_m_per_s2"]) == len(run["rotd"]["frequencies_hz"])
    ratio = (np.asarray(run["rotd"]["achieved_rotd50_m_per_s2"])
             / run["rotd"]["reference_rotd50_m_per_s2"])
    stored_rotd = art.attrs["rotd_last_pass"]
    # the chain's 20-point RotD50 ratio range and the report's 60-point one describe one pass
    assert abs(ratio.min() - stored_rotd["rotd50_ratio_min"]) < 0.05
    assert abs(ratio.max() - stored_rotd["rotd50_ratio_max"]) < 0.05


def test_strict_fails_on_a_stored_metric_the_series_do_not_reproduce(tmp_path, capsys,
                                                                      lab_pair):
    from shaketest.artifacts import write_artifact

    path, art = lab_pair
    # Northridge-Sylmar 090/360 is no pair of independent components (ρ ≈ −0.41), and one
    # pass leaves the in-band error above 3 %: the multi-axis verdict fails on those alone
    code, res = _report(capsys, path, tmp_path / "verdict", "--format", "html", "--strict")
    failing = [c["name"] for c in res["runs"][0]["verdict"]["criteria"] if not c["passed"]]
    assert code == 1 and failing == ["inband_rms_error(x)", "inband_rms_error(y)",
                                     "axes_correlation(x-y)"]
    loose = ("--accept", "axes_correlation=0.45", "--accept", "inband_rms_error=0.05")
    code, res = _report(capsys, path, tmp_path / "ok", "--format", "html", "--strict", *loose)
    assert code == 0 and res["failures"] == []
    art.attrs["metrics"][0]["axes"]["y"]["correlation"] += 0.01
    write_artifact(tmp_path / "edited.h5", art)
    code, res = _report(capsys, tmp_path / "edited.h5", tmp_path / "bad", "--format", "html",
                        "--strict", *loose)
    assert code != 0 and not res["agrees"]
    assert res["runs"][0]["disagreements"][0].startswith("pass 1 axis y: correlation stored")
    assert "DISAGREEMENT: pass 1 axis y" in (tmp_path / "bad" / "report.html").read_text()


def test_baseline_pass_0_and_its_coupling_are_reported(tmp_path, capsys):
    """x alone on the biaxial table: the diagonal baseline is pass 0; the report's coupling
    y/x (the one driven axis) is the chain's stored coupling of every pass."""
    path = tmp_path / "x.h5"
    art = _run(path, "biaxial", axes="x")
    assert art.has("baseline/acceleration") and art.attrs["driven"] == ["x"]
    code, res = _report(capsys, path, tmp_path / "out", "--format", "html,png")
    assert code == 0
    run = res["runs"][0]
    assert run["agrees"] and run["driven"] == [True, False]
    assert [p["iteration"] for p in run["passes"]] == [0, 1]
    stored = [art.attrs["baseline_metrics"]] + art.attrs["metrics"]
    for got, want in zip(run["passes"], stored, strict=True):
        assert got["coupling"]["y/x"] == pytest.approx(want["coupling_rms_fraction"]["y"],
                                                       rel=1e-12)
        assert got["coupling_inband"]["y/x"] == pytest.approx(
            want["coupling_inband_rms_fraction"]["y"], rel=1e-12)
        assert got["metrics"]["x"]["correlation"] == pytest.approx(
            want["axes"]["x"]["correlation"], rel=1e-12)
    assert "Cross-axis coupling per pass" in (tmp_path / "out" / "report.html").read_text()
    assert list(run["response_spectrum"]["per_axis"]) == ["x"]  # the driven axis only
