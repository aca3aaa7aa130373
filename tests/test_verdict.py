"""The verdict: every criterion judged by one judge, against the noise floor, on the best pass;
checked against an oracle written apart (tests/verdict_oracle.py) on simulated runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_helpers import run_cli
from verdict_oracle import disagreements, oracle

from shaketest.artifacts import read_artifact
from shaketest.chain.update import stop_reason
from shaketest.errors import InputError
from shaketest.signals.criteria import (
    CriterionResult,
    NoiseContext,
    Verdict,
    best_index,
    judge,
    judge_sine,
    parse_accept,
    resolve_spec,
    worsening,
)
from shaketest.signals.metrics import compute_metrics
from shaketest.signals.trace import Trace

FS = 1000.0


def _reference(seconds=40.0, seed=2):
    """A band-limited random acceleration (m/s², 0.25–20 Hz content), tapered to rest."""
    from shaketest.signals.band_metrics import band_limited

    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    x = band_limited(rng.normal(size=n), FS, 0.5, 15.0) * np.hanning(n)
    return 2.0 * x / np.max(np.abs(x))


# --- the judge and its floors on hand-made cases ---

def test_noise_alone_gives_the_computed_floors():
    """achieved = reference + white noise σ: the in-band error is the floor σ_B/rms(B(r)) and
    the correlation its ceiling, to the scatter of one realisation (a few %)."""
    r, sigma = _reference(), 0.02
    a = r + sigma * np.random.default_rng(9).normal(size=r.size)
    m = compute_metrics(Trace(r, FS, "m/s^2"), Trace(a, FS, "m/s^2"), (0.5, 15.0),
                        signal_band=(0.5, 15.0), acceleration_noise=sigma).as_dict()
    ctx = NoiseContext.of(r, FS, (0.5, 15.0), sigma)
    floors = ctx.floors()
    eps = sigma * math.sqrt(14.5 / 500.0) / np.sqrt(np.mean(r**2))  # r lies all in band
    assert floors["inband_rms_error"] == pytest.approx(eps, rel=1e-3)
    assert m["inband_rms_error_fraction"] == pytest.approx(floors["inband_rms_error"], rel=0.05)
    assert 1 - m["inband_correlation"] == pytest.approx(1 - floors["correlation"], rel=0.1)
    assert m["high_band_noise_ratio"] == pytest.approx(floors["high_band_ratio"], rel=0.03)
    assert m["out_of_band_error_g"] == pytest.approx(floors["out_of_band_error"], rel=0.03)
    # the largest of 40 000 |N(0, σ²)| lies near its median σ Φ⁻¹((1 + 2^(−1/N))/2) ≈ 4.5 σ
    inst = np.max(np.abs(a - r)) / np.max(np.abs(r))
    assert inst == pytest.approx(floors["instantaneous_peak_error"], rel=0.15)
    v = judge(m, None, ctx, 1)
    assert [c.name for c in v.criteria][:2] == ["correlation", "inband_rms_error"]
    assert v.criteria[1].floor == floors["inband_rms_error"]


def test_a_threshold_below_the_floor_reads_at_the_floor_and_still_fails():
    at = CriterionResult("inband_rms_error", "", "max", 0.0106, 0.005, floor=0.010)
    assert not at.passed and at.below_floor and at.status == "AT FLOOR"
    assert at.text() == "at the floor (×1.06)"
    plain = CriterionResult("inband_rms_error", "", "max", 0.04, 0.03, floor=0.010)
    assert not plain.passed and plain.text() == "FAIL" and plain.factor == pytest.approx(4)
    ok = CriterionResult("inband_rms_error", "", "max", 0.02, 0.03, floor=0.010)
    assert ok.passed and ok.text() == "PASS"
    corr = CriterionResult("correlation", "", "min", 0.9990, 0.9999, floor=0.9995)
    assert corr.status == "AT FLOOR" and corr.factor == pytest.approx(2.0)
    v = Verdict([ok, at])
    assert not v.passed and v.banner() == "FAIL, at the floor"
    assert "at the floor (×1.06)" in v.line()
    assert Verdict([ok, plain, at]).banner() == "FAIL"


def test_passed_means_every_criterion_holds():
    r = _reference()
    ctx = NoiseContext.of(r, FS, (0.5, 15.0), 0.01)
    good = {"inband_correlation": 0.9995, "inband_rms_error_fraction": 0.01,
            "instantaneous_peak_error_fraction": 0.05, "peak_error_fraction": 0.02,
            "out_of_band_error_g": 1e-4, "high_band_noise_ratio": 1.5,
            "trs_rrs_ratio_min": 0.95, "trs_rrs_ratio_max": 1.1}
    assert judge(good, None, ctx).passed
    for key, bad in (("inband_correlation", 0.98), ("inband_rms_error_fraction", 0.031),
                     ("instantaneous_peak_error_fraction", 0.2), ("peak_error_fraction", 0.11),
                     ("out_of_band_error_g", 1.0), ("high_band_noise_ratio", 5.1),
                     ("trs_rrs_ratio_min", 0.89), ("trs_rrs_ratio_max", 1.31)):
        v = judge(dict(good, **{key: bad}), None, ctx)
        assert not v.passed and len(v.failing) == 1, key


def test_the_specification_layers_and_refuses_bad_names():
    spec = resolve_spec({"inband_rms_error": 0.02}, ({"correlation": 0.95}, "--accept"))
    assert spec["inband_rms_error"] == 0.02 and spec["correlation"] == 0.95
    assert spec["pga_error"] == 0.10  # the default
    assert parse_accept(["pga_error=0.05", "correlation = 0.9"]) == {"pga_error": 0.05,
                                                                     "correlation": 0.9}
    with pytest.raises(InputError, match="--accept 'pga_error': give NAME=VALUE"):
        parse_accept(["pga_error"])
    with pytest.raises(InputError, match="unknown acceptance criterion 'peak'"):
        parse_accept(["peak=0.1"])
    with pytest.raises(InputError, match="must be a number"):
        resolve_spec(({"pga_error": "big"}, "table.toml: [acceptance]"))


def test_a_sine_is_judged_on_distortion_and_amplitude():
    v = judge_sine({"acc_thd_fundamental_pct": 3.0, "acc_fundamental_g": 0.19,
                    "amplitude_g": 0.2})
    assert v.passed and v.criteria[1].value == pytest.approx(5.0)
    v = judge_sine({"acc_thd_fundamental_pct": 30.0, "acc_fundamental_g": 0.2,
                    "amplitude_g": 0.2})
    assert not v.passed and v.failing[0].name == "sine_distortion_pct"


# --- best pass, stall stop, worsening ---

def test_one_noisy_pass_does_not_stop_the_run_two_do():
    """The issue's sequence: pass 6 at 0.827 % after pass 5 at 0.820 % is one noisy pass."""
    errors = [0.0593, 0.0156, 0.0109, 0.0090, 0.00820, 0.00827]
    assert stop_reason(errors, None, 8) is None
    assert stop_reason(errors + [0.00823], None, 8).startswith("stalled: passes 6–7")
    assert stop_reason(errors + [0.0070], None, 8) is None  # it improved again


def test_a_criterion_worsening_pass_after_pass_is_warned_of():
    def v(i, ratio):
        return Verdict([CriterionResult("high_band_ratio", "", "max", ratio, 5.0)], i)

    grows = [v(1, 1.52), v(2, 1.60), v(3, 1.70), v(4, 1.78)]
    (w,) = worsening(grows)
    assert w.startswith("high_band_ratio worsened in each of the last 2 passes: 1.6 (pass 2)")
    assert worsening([v(1, 1.52), v(2, 1.60), v(3, 1.58), v(4, 1.61)]) == []
    assert worsening([v(1, 1.52), v(2, 1.521), v(3, 1.522)]) == []  # less than 3 % in all


def test_the_best_pass_fails_fewest_criteria_then_has_the_lowest_in_band_error():
    def v(n_fail):
        return Verdict([CriterionResult("x", "", "max", 2.0 if k < n_fail else 0.0, 1.0)
                        for k in range(3)])

    assert best_index([v(1), v(0), v(0), v(2)], [0.01, 0.02, 0.015, 0.001]) == 2
    assert best_index([v(1), v(1)], [0.02, 0.02]) == 0


# --- simulated runs against the oracle ---

NOISY = ('base = "lab"\ndescription = "lab with twice its acceleration noise"\n'
         "[sensors]\nacceleration_noise = 0.02\n"
         "[acceptance]\ninband_rms_error = 0.01\n")  # below this table's floor on the record


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Five short runs: lab with both controllers, its heavy specimen, and a table with twice
    lab's noise whose plant file asks an in-band error below its floor."""
    root = tmp_path_factory.mktemp("verdict")
    (root / "noisy.toml").write_text(NOISY)
    (root / "plan.toml").write_text(
        '[campaign]\nname = "verdict"\n'
        "[acceptance]\nhigh_band_ratio = 6.0\n"
        '[defaults]\nrecord = "northridge-sylmar-090"\npga_g = 0.1\niterations = 2\n'
        "pretest_duration_s = 30.0\n"
        '[matrix]\nplant = ["lab", "lab-specimen-heavy", "noisy.toml"]\n'
        'controller = ["backstepping"]\n'
        '[[run]]\nplant = "lab"\ncontroller = "pid"\n'
        '[[run]]\nplant = "lab"\ncontroller = "tvc"\npga_g = 0.15\n')
    from shaketest.cli.main import main  # a module fixture has no capsys: call main directly

    out = root / "out"
    try:
        main(["campaign", "run", str(root / "plan.toml"), "-o", str(out), "--workers", "1",
              "--json"])
    except SystemExit as exc:
        assert exc.code in (0, None)
    return root, out, sorted((out / "runs").glob("*.h5"))


def test_every_pass_of_every_run_agrees_with_the_oracle(campaign):
    _, _, paths = campaign
    assert len(paths) == 5
    for path in paths:
        art = read_artifact(path, "iterate")
        exp = oracle(path)
        stored = art.attrs["verdict"]
        assert disagreements(stored, exp["passes"][stored["iteration"]]) == [], path.name
        floors = art.attrs["noise_context"]["floors"]
        for name, value in exp["floors"].items():
            assert floors[name] == pytest.approx(value, rel=1e-9)
        # no run passes with a failing criterion
        assert stored["passed"] == all(c["passed"] for c in stored["criteria"])


def test_the_report_judges_every_pass_as_the_oracle(campaign, capsys, tmp_path):
    _, _, paths = campaign
    code, out, _ = run_cli(["report", *paths, "-o", tmp_path / "rep", "--format", "html",
                            "--json"], capsys)
    assert code == 0
    runs = json.loads(out)["runs"]
    for path, run in zip(paths, runs, strict=True):
        exp = oracle(path)
        for v in run["pass_verdicts"]:
            assert disagreements(v, exp["passes"][v["iteration"]]) == [], (path.name, v)
        assert run["verdict"]["iteration"] == run["best_pass"]
        assert run["passed"] == all(c["passed"] for c in run["verdict"]["criteria"])


def _noisy(paths):
    (path,) = [p for p in paths if read_artifact(p, "iterate").attrs["parameters"]["plant"]
               .endswith("noisy.toml")]
    return path


def test_a_threshold_below_the_floor_is_at_the_floor_everywhere(campaign, capsys, tmp_path):
    root, out, paths = campaign
    path = _noisy(paths)
    art = read_artifact(path, "iterate")
    spec = art.attrs["acceptance"]
    assert spec["inband_rms_error"] == 0.01 and spec["high_band_ratio"] == 6.0  # plant, plan
    (c,) = [c for c in art.attrs["verdict"]["criteria"] if c["name"] == "inband_rms_error"]
    assert c["floor"] > c["threshold"] == 0.01 and c["status"] == "AT FLOOR"
    factor = f"at the floor (×{c['value'] / c['floor']:.2f})"
    assert c["verdict"] == factor and not art.attrs["verdict"]["passed"]
    # report --json and --strict
    code, text, err = run_cli(["report", path, "-o", tmp_path / "r", "--format", "html",
                               "--json"], capsys)
    (rc,) = [x for x in json.loads(text)["runs"][0]["verdict"]["criteria"]
             if x["name"] == "inband_rms_error"]
    assert rc["verdict"] == factor
    code, text, err = run_cli(["report", path, "-o", tmp_path / "r2", "--format", "html",
                               "--strict"], capsys)
    assert code == 1 and factor in " ".join(err.split()) and factor in " ".join(text.split())
    html = (tmp_path / "r2" / "report.html").read_text()
    assert factor in html and 'class="banner fail"' in html
    # campaign summary: a column per criterion
    code, text, _ = run_cli(["campaign", "summary", out, "--json"], capsys)
    rows = {r["name"]: r for r in json.loads(text)["rows"]}
    (row,) = [r for r in rows.values() if str(r.get("plant", "")).endswith("noisy.toml")]
    assert row["accept_inband_rms_error"] == factor
    assert row["acceptance"] == art.attrs["verdict"]["banner"]
    assert all(f"accept_{c['name']}" in row for c in art.attrs["verdict"]["criteria"])
    csv = (out / "summary.csv").read_text()
    assert "accept_inband_rms_error" in csv.splitlines()[0] and factor in csv
    # --accept on the summary judges anew with the same judge
    code, text, _ = run_cli(["campaign", "summary", out, "--json", "--accept",
                             "high_band_ratio=0.5"], capsys)
    assert all(r["accept_high_band_ratio"] != "PASS" for r in json.loads(text)["rows"])


# --- the best pass and the stop ---

def test_eight_passes_keep_and_mark_their_best(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, text, _ = run_cli(["iterate", "--plant", "lab", "--controller", "pid", "--record",
                             "northridge-sylmar-090", "--pga", "0.1", "--iterations", "8",
                             "--no-stop-on-stall", "-o", out, "--json"], capsys)
    assert code == 0
    got = json.loads(text)
    art = read_artifact(out, "iterate")
    passes = [e for e in art.attrs["iterations"] if e["complete"]]
    assert len(passes) == 8
    ctx = NoiseContext.of(art.array("reference/acceleration"), 1000.0,
                          art.attrs["conditioning"]["band_hz"], 0.01)
    verdicts = [judge(e["metrics"], art.attrs["acceptance"], ctx, e["index"]) for e in passes]
    keys = [(len(v.failing), e["metrics"]["inband_rms_error_fraction"], e["index"])
            for v, e in zip(verdicts, passes, strict=True)]
    best = min(keys)[2]
    assert art.attrs["best_pass"] == got["best_pass"] == best
    assert got["verdict"]["iteration"] == best
    # the text table marks it, the report and the export default to it
    code, text, _ = run_cli(["report", out, "-o", tmp_path / "rep", "--format", "html",
                             "--json"], capsys)
    assert json.loads(text)["runs"][0]["best_pass"] == best
    code, text, _ = run_cli(["export", out, "--format", "csv", "-o", tmp_path / "d.csv",
                             "--json"], capsys)
    assert code == 0 and json.loads(text)["pass"] == best


# --- a pretest that tripped ---

UNSTABLE_PID = 'base = "lab"\n[controllers.pid]\nkp = 40000\n'


def test_report_strict_on_a_tripped_pretest_reports_the_trip(tmp_path, capsys):
    """It exited 2 with "no dataset 'impedance/initial/frequency'"; now it reports what
    tripped, when and how the table came to rest, and --strict exits 1."""
    plant = tmp_path / "table.toml"
    plant.write_text(UNSTABLE_PID)
    run = tmp_path / "run.h5"
    code, _, _ = run_cli(["iterate", "--controller", "pid", "--plant", plant,
                          "--iterations", "1", "--json", "-o", run], capsys)
    assert code == 3
    code, out, err = run_cli(["report", run, "-o", tmp_path / "rep", "--strict"], capsys)
    out, err = " ".join(out.split()), " ".join(err.split())  # as rich wrapped them
    assert code == 1, err
    assert "no dataset" not in err
    assert "stopped in the pretest: interlock acceleration" in err
    assert "ramped down over" in out
    code, out, _ = run_cli(["report", run, "-o", tmp_path / "rep2", "--format", "html",
                            "--json"], capsys)
    rep = json.loads(out)
    trip = rep["runs"][0]["trip"]
    assert trip["stage"] == "pretest" and trip["interlock_trip"]["detector"] == "acceleration"
    assert not rep["passed"] and rep["banner"].startswith("FAIL")
    assert "TRIPPED in the pretest" in (tmp_path / "rep2" / "report.html").read_text()


def test_the_floor_measured_by_a_replay_agrees_with_the_declared_noise(tmp_path, capsys):
    """On the simulated `lab` the only unrepeatable part is the declared white noise, so the
    replay's in-band floor is the computed one to the scatter of one realisation; the replay
    uses a seed no pass used and the verdict carries both floors."""
    out = tmp_path / "run.h5"
    code, text, _ = run_cli(["iterate", "--plant", "lab", "--record", "northridge-sylmar-090",
                             "--pga", "0.1", "--iterations", "1", "--measure-floor", "-o", out,
                             "--json"], capsys)
    assert code == 0
    art = read_artifact(out, "iterate")
    m = art.attrs["noise_floor_measured"]
    assert m["pass"] == 1 and m["seed"] == 0 + 1 + 1
    computed = art.attrs["noise_context"]["floors"]
    assert m["floors"]["inband_rms_error"] == pytest.approx(computed["inband_rms_error"],
                                                             rel=0.1)
    (c,) = [c for c in art.attrs["verdict"]["criteria"] if c["name"] == "inband_rms_error"]
    assert c["floor_measured"] == m["floors"]["inband_rms_error"]
    assert json.loads(text)["noise_floor_measured"] == m
    assert art.has("iterations/01/response/acceleration")  # the pass is kept as it was


def test_a_bad_acceptance_table_is_refused_naming_the_file_and_key(tmp_path, capsys):
    from shaketest.campaign.plan import load_campaign
    from shaketest.plant.presets import plant_acceptance

    plan = tmp_path / "plan.toml"
    plan.write_text('[acceptance]\ninband_rms_error = 0.02\nfoo = 1.0\n'
                    '[[run]]\nrecord = "elcentro"\n')
    with pytest.raises(InputError, match=r"plan.toml, line 3: \[acceptance\] key 'foo' "
                                         "unknown acceptance criterion"):
        load_campaign(plan)
    plant = tmp_path / "table.toml"
    plant.write_text('base = "lab"\n[acceptance]\npga_error = "ten"\n')
    with pytest.raises(InputError, match=r"table.toml: \[acceptance\]: acceptance 'pga_error'"):
        plant_acceptance(str(plant))
    code, _, err = run_cli(["iterate", "--plant", plant, "-o", tmp_path / "r.h5"], capsys)
    assert code == 2 and "pga_error" in err and not (tmp_path / "r.h5").exists()
    code, _, err = run_cli(["iterate", "--accept", "nonsense", "-o", tmp_path / "r.h5"], capsys)
    assert code == 2 and "--accept 'nonsense': give NAME=VALUE" in err
    good = tmp_path / "good.toml"
    good.write_text('base = "lab"\n[acceptance]\npga_error = 0.05\n')
    assert plant_acceptance(str(good)) == {"pga_error": 0.05}
    # a plant run with a commissioned table's settings (PLANT@TABLE.toml): the plant's criteria
    other = tmp_path / "other.toml"
    other.write_text('base = "lab"\n[acceptance]\npga_error = 0.07\n')
    assert plant_acceptance(f"{good}@{other}") == {"pga_error": 0.05}
    assert load_campaign(_ok_plan(tmp_path)).runs[0].acceptance == {"correlation": 0.95}


def _ok_plan(tmp_path):
    p = tmp_path / "ok.toml"
    p.write_text('[acceptance]\ncorrelation = 0.95\n[[run]]\nrecord = "elcentro"\n')
    return p
