"""The qualification sequence (shaketest.qualify): the plan's checks, the verdict's rules, the
manifest's resume, and a short sequence on the simulated lab table with its light specimen
(the full example's numbers are in docs/qualification-sequence.md)."""

import dataclasses
import json

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.errors import InputError
from shaketest.qualify.plan import read_plan
from shaketest.qualify.sequence import run_qualification
from shaketest.qualify.steps import Steps
from shaketest.signals.units import G
from shaketest.sinetests.resonance import Resonance
from shaketest.synthesis.verdict import PGACheck, resonance_shifts

SHORT = """
[table]
plant = "lab-specimen-light"
[rrs]
standard = "ac156"
sds = 1.5
z_over_h = 0.0
[synthesis]
duration = 12.0
strong = 8.0
[iterate]
iterations = {iterations}
[sweep]
from = 4.0
to = 9.0
rate = 8.0
"""


def write_plan(tmp_path, text, name="plan.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- the plan -------------------------------------------------------------------------------

def test_plan_defaults_and_the_shipped_example():
    plan = read_plan("examples/ac156.toml")
    assert plan.axes == ("x",)
    assert plan.rrs == {"standard": "ac156", "file": None, "sds": 1.5, "z_over_h": 0.0}
    assert plan.sweep["rate"] == 2.0 and plan.sweep["specimen_channel"] is None
    assert plan.judge == {"frequency_shift": 0.10, "share": 1.0, "margin": 0.05}
    assert plan.iterate["band"] == [0.25, 50.0]


@pytest.mark.parametrize("text, words", [
    ('[rrs]\nstandard = "ac156"\nsds = 1.0\nz_over_h = 1.0\n[sweep]\nrate = -2\n',
     ["line 6", "[sweep] key 'rate'", "must be a rate"]),
    ('[rrs]\nstandard = "ac156"\nsds = 1.0\nz_over_h = 1.0\n[sweep]\nspeed = 2\n',
     ["[sweep] key 'speed'", "is unknown", "known: from, to"]),
    ('[rrs]\nstandard = "ac156"\nsds = 1.0\n', ["[rrs]", "needs z_over_h"]),
    ('[rrs]\nstandard = "ac156"\nfile = "x.csv"\nsds = 1.0\nz_over_h = 1\n',
     ["[rrs]", "not both"]),
    ('[rrs]\nstandard = "ieee"\n', ["[rrs] key 'standard'", "must be one of ac156"]),
    ('[rrs]\nfile = "x.csv"\n[synthesis]\nduration = 10.0\nstrong = 20.0\n',
     ["[synthesis] key 'strong'", "longer than the duration"]),
    ('[rrs]\nfile = "x.csv"\n[sweep]\nfrom = 33.0\nto = 1.0\n', ["[sweep] key 'to'"]),
    ('[rrs]\nfile = "x.csv"\n[synthesis]\nduration = 5.0\nstrong = 2.0\n',
     ["[synthesis] key 'duration'", "shorter than one 10 s frame"]),
    ('axes = ["x", "w"]\n[rrs]\nfile = "x.csv"\n', ["line 1", "key 'axes'", "distinct axes"]),
    ('[rrs]\nfile = "x.csv"\n[payload]\nmass = 50\n', ["[payload]", "not a plan table"]),
    ('[table]\ncontroller = "magic"\n[rrs]\nfile = "x.csv"\n',
     ["[table] key 'controller'", "must be one of"]),
    ('[rrs]\nfile = "x.csv"\n[specimen]\ndamping = 2.0\n',
     ["[specimen] key 'damping'", "must be a damping ratio"]),
    ('[table]\nplant = "nowhere.toml"\n[rrs]\nfile = "x.csv"\n',
     ["[table] key 'plant'", "does not make a plant"]),
    ('[rrs\n', ["not valid TOML"]),
])
def test_bad_plans_are_one_line_errors_naming_file_and_key(tmp_path, text, words):
    path = write_plan(tmp_path, text)
    with pytest.raises(InputError) as exc:
        read_plan(path)
    message = str(exc.value)
    assert "\n" not in message and message.startswith(str(path))
    for w in words:
        assert w in message


def test_bad_plan_exits_2_before_anything_runs(tmp_path, capsys):
    path = write_plan(tmp_path, '[rrs]\nstandard = "ac156"\nsds = 0\nz_over_h = 1\n')
    code, _, err = run_cli(["qualify", path, "--output", tmp_path / "out"], capsys)
    assert code == 2 and "[rrs] key 'sds'" in err
    assert not (tmp_path / "out").exists()


def test_specimen_table_puts_an_sdof_specimen_on_the_plant(tmp_path):
    from shaketest.plant.presets import load_preset
    from shaketest.qualify.sequence import _with_specimen

    path = write_plan(tmp_path, '[table]\nplant = "lab"\n[specimen]\nmass = 50.0\n'
                      'frequency = 8.0\ndamping = 0.04\n[rrs]\nfile = "x.csv"\n')
    plan = _with_specimen(read_plan(path), tmp_path)
    payload = load_preset(plan.table["plant"]).payload
    assert (payload.type, payload.specimen_mass, payload.specimen_frequency,
            payload.specimen_damping) == ("sdof", 50.0, 8.0, 0.04)
    assert plan.table["specimen"]["frequency"] == 8.0  # keys every step's inputs
    assert plan.table["base_plant"] == "lab"
    assert _with_specimen(read_plan("examples/ac156.toml"), tmp_path).table["plant"] == \
        "lab-specimen-light"  # no [specimen]: the plant as it is


def test_rrs_file_is_read_relative_to_the_plan(tmp_path):
    path = write_plan(tmp_path, '[rrs]\nfile = "spectra/rrs.csv"\n')
    assert read_plan(path).rrs["file"] == str(tmp_path / "spectra" / "rrs.csv")


# --- the verdict's rules --------------------------------------------------------------------

def resonance(f, zeta=0.03):
    return Resonance(f, zeta, 1 / (2 * zeta), 1.0, f, 1 / (2 * zeta), zeta, "fit")


def test_resonance_shift_over_the_threshold_is_flagged_and_a_lost_one_too():
    before = [resonance(6.0), resonance(20.0)]
    shifts = resonance_shifts(before, [resonance(6.3), resonance(17.4)], 0.10)
    assert shifts[0].shift == pytest.approx(0.05) and not shifts[0].damage_suspected
    assert shifts[1].shift == pytest.approx(-0.13) and shifts[1].damage_suspected
    lost = resonance_shifts([resonance(6.0)], [resonance(9.0)], 0.10)[0]
    assert lost.after is None and lost.shift is None and lost.damage_suspected
    assert lost.as_dict()["after_hz"] is None


def test_pga_check_is_the_zpa_less_the_lower_tolerance():
    assert PGACheck(0.9 * 0.6 * G, 0.6 * G).passed
    assert not PGACheck(0.899 * 0.6 * G, 0.6 * G).passed
    assert PGACheck(0.6 * G, 0.6 * G).as_dict()["ratio"] == pytest.approx(1.0)


# --- the manifest ---------------------------------------------------------------------------

def test_manifest_skips_only_unchanged_steps_with_unchanged_artifacts(tmp_path):
    steps = Steps(tmp_path, resume=False)
    path = steps.start("a", {"k": 1}, "a.txt")
    path.write_text("one")
    steps.finish("a", {"n": 1})
    again = Steps(tmp_path, resume=True)
    assert again.done("a", {"k": 1})["summary"] == {"n": 1}
    assert again.done("a", {"k": 2}) is None  # other inputs
    (tmp_path / "a.txt").write_text("changed")
    assert again.done("a", {"k": 1}) is None  # the artifact changed since
    with pytest.raises(InputError, match="--resume"):
        Steps(tmp_path, resume=False)  # a finished folder is never overwritten silently


# --- a short sequence on lab with the light specimen -------------------------------------------

@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("qualify")
    plan = read_plan(write_plan(tmp, SHORT.format(iterations=3)))
    return tmp, plan, run_qualification(plan, tmp / "out")


def test_short_sequence_on_lab_passes_the_trs_at_every_point(short_run):
    tmp, plan, result = short_run
    v = result.axes[0].verdict
    assert v.trs.share_within == 1.0 and v.trs.passed  # every 1/12-octave point, 1.3-33 Hz
    assert v.trs.ratio.min() >= 0.9 and v.trs.ratio.max() <= 1.3
    assert v.pga.passed and v.pga.zpa == pytest.approx(0.6 * G, rel=1e-9)  # 0.4 S_DS
    assert 1 <= v.iterations <= 3
    # a 12 s motion is short of AC156's 30 s / 20 s: judged, and the verdict says so
    assert not v.duration.passed and not result.passed
    [shift] = v.shifts  # the specimen's 6 Hz, 3 % found before and after
    assert shift.before.frequency_hz == pytest.approx(6.0, rel=0.02)
    assert shift.before.damping_ratio == pytest.approx(0.03, rel=0.25)
    assert abs(shift.shift) < 0.01 and not v.damage_suspected
    out = tmp / "out"
    for name in ("report.html", "summary.json", "trs-x.png", "resonance-x.png",
                 "x/pre-sweep.h5", "x/rrs.csv", "x/motion.csv", "x/iterate.h5",
                 "x/post-sweep.h5"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"] == "FAIL" and summary["axes"]["x"]["trs"]["share_within"] == 1.0
    assert "TRS within" in (out / "report.html").read_text()
    assert result.axes[0].stop_reason.startswith(("qualified: TRS within", "converged", "done"))
    # the RRS and the motion first: everything that can refuse the plan, before it moves
    assert result.ran == [f"x/{s}" for s in ("rrs", "synthesis", "pre-sweep", "iterate",
                                             "post-sweep")]


def test_trs_of_the_report_is_the_achieved_table_motion(short_run):
    from shaketest.artifacts import read_artifact
    from shaketest.chain.iterate_artifact import achieved
    from shaketest.synthesis.compliance import spectrum_compliance
    from shaketest.synthesis.rrs import read_rrs

    tmp, _, result = short_run
    acc, _ = achieved(read_artifact(tmp / "out" / "x" / "iterate.h5", "iterate"))
    c = spectrum_compliance(acc, read_rrs(tmp / "out" / "x" / "rrs.csv"))
    assert c.trs == pytest.approx(result.axes[0].verdict.trs.trs, rel=1e-12)


def test_resume_skips_unchanged_steps_and_reruns_what_changed(short_run):
    tmp, plan, first = short_run
    out = tmp / "out"
    again = run_qualification(plan, out, resume=True)
    assert again.ran == [] and len(again.skipped) == 5
    assert again.summary()["axes"] == first.summary()["axes"]
    changed = read_plan(write_plan(tmp, SHORT.format(iterations=2), "plan2.toml"))
    third = run_qualification(changed, out, resume=True)
    assert third.ran == ["x/iterate", "x/post-sweep"]  # the test and what follows it
    assert third.skipped == ["x/rrs", "x/synthesis", "x/pre-sweep"]
    # a run killed after its last pass was written but before the step was recorded done:
    # --resume finds the pass already complies and plays nothing more
    manifest = out / "qualify.json"
    data = json.loads(manifest.read_text())
    before = data["steps"]["x/iterate"]["sha256"]
    data["steps"]["x/iterate"]["status"] = "started"
    manifest.write_text(json.dumps(data))
    fourth = run_qualification(changed, out, resume=True)
    assert fourth.ran == ["x/iterate"] and "x/post-sweep" in fourth.skipped
    assert json.loads(manifest.read_text())["steps"]["x/iterate"]["sha256"] == before


def test_cli_json_summary_and_exit_code_on_fail(short_run, capsys):
    tmp, _, _ = short_run  # every step done by the tests above: the CLI only judges again
    code, out, _ = run_cli(["qualify", tmp / "plan2.toml", "--output", tmp / "out",
                            "--resume", "--json"], capsys)
    summary = json.loads(out)
    assert code == 1 and summary["verdict"] == "FAIL" and not summary["passed"]
    assert summary["steps_run"] == [] and summary["axis_by_axis"] is False
    x = summary["axes"]["x"]
    assert x["trs"]["share_within"] == 1.0 and not x["duration"]["passed"]
    assert x["resonances"][0]["threshold_pct"] == 10.0
    assert summary["report"]["html"].endswith("report.html")


def test_a_shifted_resonance_is_flagged_as_possible_damage_in_the_report(short_run, tmp_path):
    from shaketest.report.qualification import write_qualification_report
    from shaketest.synthesis.verdict import resonance_shifts

    _, _, result = short_run
    run = result.axes[0]
    before = run.verdict.shifts[0].before
    moved = dataclasses.replace(before, frequency_hz=before.frequency_hz * 0.85)
    verdict = dataclasses.replace(run.verdict,
                                  shifts=resonance_shifts([before], [moved], 0.10))
    assert verdict.damage_suspected and not verdict.passed
    paths = write_qualification_report(tmp_path, {"verdict": "FAIL", "plan": "p"},
                                       [dataclasses.replace(run, verdict=verdict)], [])
    html = open(paths["html"]).read()
    assert "possible damage" in html and "-15.000 %" in html


def test_an_interrupted_iteration_continues_on_resume_without_a_new_pretest(tmp_path,
                                                                           monkeypatch):
    import shaketest.chain.iterate as iterate_module
    import shaketest.chain.pretest as pretest_module
    from shaketest.backends.interface import PlaybackInterrupted
    from shaketest.errors import BackendError

    plan = read_plan(write_plan(tmp_path, SHORT.format(iterations=2).replace(
        "from = 4.0\nto = 9.0\nrate = 8.0", "from = 5.0\nto = 8.0\nrate = 12.0")))
    real_play, real_pretest, pretests = iterate_module.play_frames, pretest_module.run_pretest, []

    def stopped(*args, **kwargs):
        raise PlaybackInterrupted("stopped by the operator", None, 0)

    def counted(*args, **kwargs):
        pretests.append(1)
        return real_pretest(*args, **kwargs)

    monkeypatch.setattr(pretest_module, "run_pretest", counted)
    monkeypatch.setattr(iterate_module, "play_frames", stopped)
    with pytest.raises(BackendError, match="stopped by the operator"):
        run_qualification(plan, tmp_path / "out")
    steps = json.loads((tmp_path / "out" / "qualify.json").read_text())["steps"]
    assert steps["x/iterate"]["status"] == "started" and "x/post-sweep" not in steps
    monkeypatch.setattr(iterate_module, "play_frames", real_play)
    result = run_qualification(plan, tmp_path / "out", resume=True)
    assert result.ran == ["x/iterate", "x/post-sweep"]
    assert result.skipped == ["x/rrs", "x/synthesis", "x/pre-sweep"]
    assert len(pretests) == 1  # the identification kept in the incomplete artifact was reused
    assert result.axes[0].verdict.trs.share_within == 1.0


# --- every input checked before anything moves ------------------------------------------------

def _no_sweep(monkeypatch):
    """Record every sweep the sequence would play (none may, in these cases)."""
    import shaketest.sinetests.sweep_result as sweep_result

    swept = []
    monkeypatch.setattr(sweep_result, "sweep_stage", lambda *a, **k: swept.append(a))
    return swept


@pytest.mark.parametrize("rrs_file, words", [
    (None, ["[rrs] key 'file'", "no such RRS file"]),
    ("# damping: 0\nfrequency [Hz],psa [g]\n1.3,1.0\n33,0.5\n",
     ["[rrs] key 'file'", "damping: '0' is not a damping ratio"]),
])
def test_a_missing_or_bad_rrs_file_is_refused_before_the_pre_sweep(tmp_path, capsys, monkeypatch,
                                                                  rrs_file, words):
    swept = _no_sweep(monkeypatch)
    if rrs_file is not None:
        (tmp_path / "rrs.csv").write_text(rrs_file)
    plan = write_plan(tmp_path, SHORT.format(iterations=1).replace(
        'standard = "ac156"\nsds = 1.5\nz_over_h = 0.0', 'file = "rrs.csv"'))
    code, _, err = run_cli(["qualify", plan, "--output", tmp_path / "out"], capsys)
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert code == 2 and swept == [] and len(lines) == 1, err
    assert lines[0].startswith(f"error: {plan}: ")
    for w in words:
        assert w in err
    assert not (tmp_path / "out" / "x" / "pre-sweep.h5").exists()


def test_a_plan_the_table_cannot_hold_exits_2_before_the_pre_sweep(tmp_path, capsys,
                                                                  monkeypatch):
    swept = _no_sweep(monkeypatch)
    plan = write_plan(tmp_path, SHORT.format(iterations=1).replace("sds = 1.5", "sds = 4.5")
                      .replace("z_over_h = 0.0", "z_over_h = 1.0"))
    code, _, err = run_cli(["qualify", plan, "--output", tmp_path / "out"], capsys)
    assert code == 2 and swept == [], err  # a LimitError, as docs/qualification-sequence.md says
    assert "cannot hold this RRS on axis x" in err
    assert not (tmp_path / "out" / "x" / "pre-sweep.h5").exists()


def test_a_ctrl_c_in_the_pre_sweep_set_up_names_what_was_kept(tmp_path, capsys, monkeypatch):
    import shaketest.sinetests.sweep_result as sweep_result

    def interrupted(*args, **kwargs):  # Ctrl-C while the session opens, before playback
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_result, "sweep_stage", interrupted)
    plan = write_plan(tmp_path, SHORT.format(iterations=1))
    code, _, err = run_cli(["qualify", plan, "--output", tmp_path / "out"], capsys)
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert code == 3 and len(lines) == 1, err
    assert "interrupted by the user in x/pre-sweep" in lines[0]
    assert "the steps done (x/rrs, x/synthesis) are kept" in lines[0]
    assert f"--output {tmp_path / 'out'} --resume" in lines[0]
    steps = json.loads((tmp_path / "out" / "qualify.json").read_text())["steps"]
    assert steps["x/synthesis"]["status"] == "done"


# --- what a reviewer reads: the checks, the anomaly log, the report's parts --------------------

def test_short_sequence_verdict_has_every_check_and_logs_what_failed(short_run):
    tmp, _, result = short_run
    run = result.axes[0]
    v = run.verdict
    assert v.trs_sixth.per_octave == 6 and v.trs_sixth.frequencies.size == 29
    assert set(v.trs_sixth.frequencies[:-1]) <= set(v.trs.frequencies)  # every other point
    assert v.zpa.frequency == 33.0 and v.zpa.trs == pytest.approx(v.trs.trs[-1], rel=1e-9)
    assert v.zpa.pga == v.pga.pga
    # the table motion's durations are measured on the achieved acceleration
    from shaketest.qualify.sequence import _achieved
    from shaketest.synthesis.duration import d5_95_of

    acc, _, _ = _achieved(run.files["iterate"])
    assert v.table_duration.d5_95 == pytest.approx(d5_95_of(acc), rel=1e-12)
    # 12 s with 8 s of strong motion: short of 30 s / 20 s, said in the anomaly log
    assert any("motion: total duration 12.0 s < 30 s" in a for a in run.anomalies)
    assert any("strong motion (D5-95)" in a for a in run.anomalies)
    summary = json.loads((tmp / "out" / "summary.json").read_text())
    x = summary["axes"]["x"]
    assert x["anomalies"] == run.anomalies and x["zpa"]["frequency_hz"] == 33.0
    assert x["margin"]["target"] == 0.05 and x["trs_sixth_octave"]["points"] == 29
    html = (tmp / "out" / "report.html").read_text()
    for words in ("Anomaly log", "required response spectrum", "A_FLX-H = S_DS (1 + 2 z/h)",
                  "commissioning: none recorded", "1/6 octave", "bracketed duration",
                  "ZPA: TRS at the rigid frequency 33 Hz", "oct/min"):
        assert words in html, words
    assert (tmp / "out" / "time-x.png").is_file()


def test_a_trs_short_of_its_margin_is_an_anomaly_and_does_not_stop_the_passes(short_run):
    from shaketest.qualify.sequence import _qualifies
    from shaketest.synthesis.compliance import SpectrumCompliance

    _, _, result = short_run
    v = dataclasses.replace(result.axes[0].verdict, margin=0.15)
    assert v.trs.passed and not v.margin_met
    assert any("keeps only" in a and "margin aimed at: 15 %" in a for a in v.anomalies)
    f = np.array([2.0, 10.0, 33.0])
    near = SpectrumCompliance(f, np.array([1.0, 1.0, 1.27]), np.ones(3), 0.05,
                              required_share=1.0)
    assert near.passed and near.margin == pytest.approx(1 - 1.27 / 1.3)
    assert near.margin_hz == 33.0
    judge = {"margin": 0.05, "share": 1.0}
    assert not _qualifies(near, judge)  # inside the bounds, 2.3 % from the top: go on
    inside = dataclasses.replace(near, trs=np.array([1.0, 1.0, 1.2]))
    assert _qualifies(inside, judge)


def test_commissioning_record_is_read_from_a_plant_file_that_has_one(tmp_path):
    from shaketest.report.qualification_parts import commissioning_of, table_section

    assert commissioning_of("lab-specimen-light") is None  # a preset: not commissioned
    plant = tmp_path / "table.toml"
    plant.write_text('[commissioning]\ndate = "2026-12-21"\nbackend = "rig://lab:50020"\n'
                     "[commissioning.fit]\nmoving_mass_kg = 412.5\nvalve_bandwidth_hz = 96.0\n")
    record = commissioning_of(str(plant))
    assert record["date"] == "2026-12-21" and record["fit"]["moving_mass_kg"] == 412.5
    section = table_section({"plant": str(plant), "backend": "sim", "controller": "pid",
                             "seed": 0})
    line = next(x for x in section.lines if x.startswith("commissioning:"))
    assert "rig://lab:50020 on 2026-12-21" in line and "moving mass 412.5 kg" in line
    assert "valve bandwidth 96 Hz" in line and section.provenance["commissioning"] == record
    (tmp_path / "plain.toml").write_text("[limits]\nstroke = 0.05\n")
    assert commissioning_of(str(tmp_path / "plain.toml")) is None
