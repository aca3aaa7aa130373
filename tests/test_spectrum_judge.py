"""One TRS/RRS judge with one tolerance convention (shaketest.signals.spectrum_judge): the
qualification's compliance, the report's spectrum check, the campaign summary, the criteria and
the NCREE score all give the same answer on the same ratios, the bounds included; and where two
of them used to answer differently (the report's check and the campaign summary ignored the
acceptance specification's ``trs_rrs_min``/``trs_rrs_max``), they now answer as the verdict."""

import json

import numpy as np
import pytest
from cli_helpers import run_cli
from test_report import synthetic_iterate

from shaketest.campaign.summary import acceptance, mimo_verdict_columns
from shaketest.defaults import SPECTRUM_TOLERANCE
from shaketest.report.acceptance import SpectrumCheck
from shaketest.signals.criteria import NoiseContext, judge, resolve_spec
from shaketest.signals.gof import ncree
from shaketest.signals.spectrum_judge import (
    SpectrumJudgement,
    bounds,
    extremes_comply,
    side,
    tolerance_of_spec,
)
from shaketest.synthesis.compliance import BOUNDS, SpectrumCompliance
from shaketest.synthesis.verdict import ZPACheck

#: ratios about both bounds: just outside, on them, inside
RATIOS = np.array([0.8999999, 0.9, 0.95, 1.0, 1.25, 1.3, 1.3000001, 2.0, 0.5])
EXPECTED = [-1, 0, 0, 0, 0, 0, 1, 1, -1]


def test_the_convention_is_fractions_with_inclusive_bounds():
    assert SPECTRUM_TOLERANCE == (-0.10, 0.30)
    assert bounds() == BOUNDS == (0.9, 1.3)
    assert list(side(RATIOS)) == EXPECTED
    # the specification's thresholds are the same bounds, exactly, both ways
    spec = resolve_spec({})
    assert (spec["trs_rrs_min"], spec["trs_rrs_max"]) == bounds()
    assert bounds(tolerance_of_spec(spec)) == bounds()
    assert bounds(tolerance_of_spec({"trs_rrs_min": 0.85, "trs_rrs_max": 1.2})) == (0.85, 1.2)


def test_every_judge_gives_the_same_answer_point_by_point():
    f = np.geomspace(1.0, 20.0, RATIOS.size)
    rrs = np.full(f.size, 3.0)
    trs = RATIOS * rrs
    qualification = SpectrumCompliance(f, trs, rrs, 0.05, required_share=1.0, per_octave=12)
    report = SpectrumCheck(f, trs, rrs, 0.05, SPECTRUM_TOLERANCE)
    zpa = [ZPACheck(33.0, float(t), float(r), 1.0).passed for t, r in zip(trs, rrs,
                                                                              strict=True)]
    inside = [e == 0 for e in EXPECTED]
    assert list(qualification.within) == list(report.side == 0) == zpa == inside
    assert not qualification.passed and not report.passed
    assert ncree(np.ones(4), np.ones(4), rrs, trs).sa_outside_share == pytest.approx(
        EXPECTED.count(1) / len(EXPECTED) + EXPECTED.count(-1) / len(EXPECTED))
    # a spectrum whose points lie within: every judge passes it, also its stored extremes
    good = RATIOS[np.array(EXPECTED) == 0]
    g = f[:good.size]
    assert SpectrumJudgement(g, good * 3.0, np.full(good.size, 3.0), 0.05).passed
    assert extremes_comply(good.min(), good.max())


def _metrics(lo: float, hi: float) -> dict:
    return {"trs_rrs_ratio_min": lo, "trs_rrs_ratio_max": hi, "out_of_band_passed": True}


@pytest.mark.parametrize("lo, hi", [(0.9, 1.3), (0.8999999, 1.0), (1.0, 1.3000001),
                                    (0.95, 1.25)])
def test_the_summary_and_the_criteria_judge_the_extremes_alike(lo, hi):
    m = _metrics(lo, hi)
    v = judge(m, None, NoiseContext.of(np.ones(100), 100.0, (0.5, 20.0), 0.0))
    trs = [c.passed for c in v.criteria if c.name in ("trs_rrs_min", "trs_rrs_max")]
    assert (acceptance(m) == "PASS") == all(trs) == extremes_comply(lo, hi)


def test_the_campaign_summary_judges_a_multi_axis_run_under_the_acceptance(tmp_path):
    """It judged the TRS of a multi-axis run at −10/+30 % whatever the campaign's
    ``[acceptance]`` or ``--accept`` said, where a single-axis run of the same campaign was
    judged under them: the specification is the judge's (docs/acceptance.md), so it was
    wrong; this fails on it (the summary's multi-axis verdict took no specification). The
    summary now judges a multi-axis run as the report does (shaketest.report.axes_verdict)."""
    from axes_helpers import elcentro_xy, write_axes_iterate

    from shaketest.artifacts import read_artifact, write_artifact

    ref, fs = elcentro_xy(30.0)
    write_axes_iterate(tmp_path / "xy.h5", ref, fs, [ref])
    art = read_artifact(tmp_path / "xy.h5", "iterate-mimo")
    art.attrs["metrics"][-1]["axes"] = {"x": _metrics(0.85, 1.1), "y": _metrics(0.95, 1.05)}
    write_artifact(tmp_path / "xy.h5", art)
    art = read_artifact(tmp_path / "xy.h5", "iterate-mimo")

    def verdict(spec):
        return mimo_verdict_columns(art, resolve_spec(spec))["acceptance"]

    assert verdict({}) == "FAIL"  # 0.85 < 0.9
    assert verdict({"trs_rrs_min": 0.8}) == "PASS"
    assert verdict({"trs_rrs_min": 0.8, "trs_rrs_max": 1.08}) == "FAIL"


def test_the_report_checks_the_spectrum_under_the_verdicts_bounds(tmp_path, capsys):
    """The report judged a run's TRS/RRS twice: in the verdict under the specification (the
    run's stored acceptance, then ``--accept``) and in its response-spectrum check and figure
    at ``--tolerance`` only, so ``--accept trs_rrs_max=…`` failed the verdict while the check
    read PASS (``report --strict`` and the verdict were right, the check was wrong). Now the
    check uses the verdict's bounds; this fails on the old check."""
    m = synthetic_iterate(tmp_path / "run.h5")
    lo, hi = m["trs_rrs_ratio_min"], m["trs_rrs_ratio_max"]
    assert 0.9 < lo < hi < 1.3  # the default passes it
    tight = 0.5 * (lo + hi)  # below the highest ratio: the top of the spectrum fails
    code, out, _ = run_cli(["report", str(tmp_path / "run.h5"), "--format", "html", "--output",
                            str(tmp_path / "o"), "--accept", f"trs_rrs_max={tight}",
                            "--json"], capsys)
    assert code == 0
    run = json.loads(out)["runs"][0]
    trs_max = next(c for c in run["verdict"]["criteria"] if c["name"] == "trs_rrs_max")
    spectrum = run["response_spectrum"]
    assert not trs_max["passed"] and not run["passed"]
    assert not spectrum["passed"] and "high" in spectrum["line"]
    assert spectrum["tolerance"] == pytest.approx([SPECTRUM_TOLERANCE[0], tight - 1.0])
    # with the defaults both pass, and agree
    code, out, _ = run_cli(["report", str(tmp_path / "run.h5"), "--format", "html", "--output",
                            str(tmp_path / "o2"), "--json"], capsys)
    run = json.loads(out)["runs"][0]
    assert run["response_spectrum"]["passed"] and next(
        c for c in run["verdict"]["criteria"] if c["name"] == "trs_rrs_max")["passed"]
