"""Campaigns on a multi-axis table: the MIMO earthquake test as a campaign run, its keys refused
on a single-axis plant, resume-skip of a complete run, an interrupted run continued from its
last complete pass, the summary's per-axis figures."""

import pytest
from cli_helpers import run_cli
from mimo_failing import assert_same_file, patch_play

from shaketest.artifacts import read_artifact
from shaketest.campaign.plan import load_campaign
from shaketest.campaign.run import artifact_path
from shaketest.campaign.runner import run_campaign
from shaketest.campaign.summary import per_axis_text, summary_rows
from shaketest.errors import InputError

#: one biaxial run: X driven by a 20 s record, one pass (plus the diagonal baseline)
PLAN = """\
[[run]]
kind = "iterate"
plant = "biaxial"
record = "northridge-sylmar-090"
axes = ["x"]
pga_g = 0.1
iterations = 1
band = [0.5, 20.0]
pretest_duration_s = 20.0
"""


def write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    base = tmp_path_factory.mktemp("campaign-mimo")
    campaign = load_campaign(write(base / "plan.toml", PLAN))
    result = run_campaign(campaign, base / "out", workers=1)
    return campaign, result, base


def test_a_biaxial_run_writes_an_iterate_mimo_artifact(done):
    campaign, result, base = done
    (spec,) = campaign.runs
    (outcome,) = result.outcomes
    assert outcome.status == "done", outcome.error
    art = read_artifact(artifact_path(base / "out", spec.name), "iterate-mimo")
    assert art.attrs["driven"] == ["x"]
    last = art.attrs["metrics"][-1]["axes"]["x"]
    assert outcome.metrics["x_correlation"] == pytest.approx(last["correlation"])
    assert outcome.metrics["x_peak_error_fraction"] == pytest.approx(
        last["peak_error_fraction"])
    assert 0 <= outcome.metrics["y_coupling_rms_fraction"] < 1
    assert 0.5 < outcome.metrics["x_correlation"] <= 1
    # pretest (20 s) + baseline + one pass of a >= 20 s record
    assert outcome.simulated_s >= 60.0


def test_a_complete_mimo_run_is_skipped_on_resume(done):
    campaign, _, base = done
    again = run_campaign(campaign, base / "out", workers=1)
    assert [o.status for o in again.outcomes] == ["skipped"]


def test_an_interrupted_mimo_run_resumes_from_its_last_complete_pass(done, tmp_path,
                                                                      monkeypatch):
    campaign, _, base = done
    (spec,) = campaign.runs
    out = tmp_path / "out"
    patch_play(monkeypatch, fail=(2, 1), exc=RuntimeError("link lost"))  # pass 1, frame 2
    (failed,) = run_campaign(campaign, out, workers=1).outcomes
    assert failed.status == "failed" and "link lost" in failed.error
    stopped = read_artifact(artifact_path(out, spec.name), "iterate-mimo",
                            allow_incomplete=True)
    assert stopped.has("baseline/acceleration") and stopped.attrs["partial_pass"]["index"] == 1
    monkeypatch.undo()
    log = patch_play(monkeypatch)
    (outcome,) = run_campaign(campaign, out, workers=1).outcomes
    assert outcome.status == "done", outcome.error
    assert {seed for seed, _ in log} == {2}  # pass 1 only: no pretest, no baseline again
    assert_same_file(artifact_path(out, spec.name), artifact_path(base / "out", spec.name))


def test_summary_shows_per_axis_figures_and_a_verdict(done):
    campaign, result, base = done
    (row,) = summary_rows(base / "out")
    assert row["status"] == "done" and row["axes"] == "x" and row["axes_driven"] == "x"
    assert row["acceptance"] in ("PASS", "FAIL")
    assert row["x_correlation"] == pytest.approx(result.outcomes[0].metrics[
        "x_correlation"])
    text = per_axis_text(row)
    assert text.startswith("x ") and "y coupling" in text
    assert per_axis_text({"name": "single", "correlation": 0.99}) == ""


def test_summary_command_prints_the_per_axis_column(done, capsys):
    _, _, base = done
    code, stdout, _ = run_cli(["campaign", "summary", str(base / "out")], capsys)
    (row,) = summary_rows(base / "out")
    assert code == 0 and "per" in stdout and row["acceptance"] in stdout
    header = (base / "out" / "summary.csv").read_text(encoding="utf-8").splitlines()[0]
    assert {"x_correlation", "x_peak_error_fraction", "y_coupling_rms_fraction"} <= set(
        header.split(","))


def test_components_as_table_and_text_name_the_same_run(tmp_path):
    head = PLAN.replace('axes = ["x"]\n', "")
    a = load_campaign(write(tmp_path / "a.toml", head + 'components = {x = "elcentro"}\n'))
    b = load_campaign(write(tmp_path / "b.toml", head + 'components = "x=elcentro"\n'))
    assert a.runs[0].name == b.runs[0].name
    assert a.runs[0].parameters["components"] == "x=elcentro"


@pytest.mark.parametrize(("key", "value", "line"), [
    ("axes", '["x"]', 4), ("components", '"x=elcentro"', 4)])
def test_multiaxis_keys_are_refused_on_a_single_axis_plant(tmp_path, key, value, line):
    text = f'[[run]]\nkind = "iterate"\nplant = "lab"\n{key} = {value}\n'
    path = write(tmp_path / "plan.toml", text)
    with pytest.raises(InputError) as err:
        load_campaign(path)
    message = str(err.value)
    assert message.startswith(f"{path}, line {line}: [[run]] #1 key '{key}' ")
    assert "multi-axis plant" in message and "\n" not in message


def test_an_axis_the_table_lacks_is_refused_naming_the_key(tmp_path):
    text = PLAN.replace('axes = ["x"]', 'components = "z=elcentro"')
    path = write(tmp_path / "plan.toml", text)
    with pytest.raises(InputError, match=r"line 5: \[\[run\]\] #1 key 'components' .*'z'"):
        load_campaign(path)


def test_a_pretest_too_short_for_the_band_is_refused_before_running(tmp_path):
    text = PLAN.replace("band = [0.5, 20.0]\n", "")
    with pytest.raises(InputError, match=r"line 8: .*'pretest_duration_s' does not fit"):
        load_campaign(write(tmp_path / "plan.toml", text))


def test_multiaxis_keys_do_not_apply_to_a_sine_run(tmp_path):
    text = '[[run]]\nkind = "sine"\nfreq_hz = 1.0\namplitude_g = 0.1\naxes = ["x"]\n'
    with pytest.raises(InputError, match=r"line 5: .*key 'axes' does not apply to a 'sine'"):
        load_campaign(write(tmp_path / "plan.toml", text))


def test_single_axis_parameters_carry_no_multiaxis_keys(tmp_path):
    text = '[[run]]\nkind = "iterate"\nplant = "lab"\nrecord = "northridge-sylmar-090"\n'
    (spec,) = load_campaign(write(tmp_path / "plan.toml", text)).runs
    assert "axes" not in spec.parameters and "components" not in spec.parameters


def test_plan_estimates_a_multiaxis_campaign_from_its_finished_runs(done):
    from shaketest.campaign.estimate import estimate

    campaign, _, base = done
    est = estimate(campaign, workers=1, output=base / "out")
    (cost,) = est.runs
    assert cost.skip and cost.simulated_s >= 40.0
