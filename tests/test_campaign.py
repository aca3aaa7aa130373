"""Campaigns: validation before anything runs, three engines with identical results, resume."""

import json
import os
import shutil
import socket

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact
from shaketest.campaign.plan import load_campaign
from shaketest.campaign.run import artifact_path, error_path, plant_path
from shaketest.campaign.runner import CampaignInterrupted, read_manifest, run_campaign
from shaketest.errors import InputError
from shaketest.plant.presets import load_preset

#: four sine runs and one short iterate run (one pass, 20 s record) on a doubled friction
PLAN = """\
[campaign]
name = "test"

[defaults]
kind = "sine"
amplitude_g = 0.2

[matrix]
freq_hz = [1.0, 2.0]
controller = ["pid", "backstepping"]

[[run]]
kind = "iterate"
record = "northridge-sylmar-090"
pga_g = 0.1
iterations = 1
band = [0.5, 20.0]
pretest_duration_s = 20.0
friction_scale = 2.0
"""

SINES = """\
[defaults]
kind = "sine"
amplitude_g = 0.1

[matrix]
freq_hz = [1.0, 2.0]
controller = ["pid", "backstepping"]
"""


def write(path, text):
    path.write_text(text, encoding="utf-8")
    return path



@pytest.fixture(scope="module")
def engines(tmp_path_factory):
    """The same campaign run sequentially, on a 2-process pool and on a Dask LocalCluster."""
    from distributed import LocalCluster

    base = tmp_path_factory.mktemp("campaign")
    campaign = load_campaign(write(base / "plan.toml", PLAN))
    results = {"sequential": run_campaign(campaign, base / "seq", workers=1),
               "pool": run_campaign(campaign, base / "pool", workers=2)}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        results["dask"] = run_campaign(campaign, base / "dask",
                                       scheduler=cluster.scheduler_address)
    dirs = {"sequential": base / "seq", "pool": base / "pool", "dask": base / "dask"}
    return campaign, results, dirs


def _response_datasets(path, kind):
    art = read_artifact(path, kind)
    prefix = "response/" if kind == "sine" else "iterations/01/response/"
    return {k: v.data for k, v in art.datasets.items() if k.startswith(prefix)}


def test_three_engines_give_identical_results(engines):
    campaign, results, dirs = engines
    assert len(campaign.runs) == 5
    for result in results.values():
        assert [o.status for o in result.outcomes] == ["done"] * 5
    manifests = {k: read_manifest(d) for k, d in dirs.items()}
    me = f":{os.getpid()}"
    for engine in ("pool", "dask"):  # really two other processes
        hosts = {e["host"] for e in manifests[engine]["runs"].values()}
        assert len(hosts) == 2 and not any(h.endswith(me) for h in hosts)
    assert {e["host"] for e in manifests["sequential"]["runs"].values()} == {
        f"{socket.gethostname()}{me}"}
    for spec in campaign.runs:
        metrics = [m["runs"][spec.name]["metrics"] for m in manifests.values()]
        assert metrics[0] == metrics[1] == metrics[2]
        data = [_response_datasets(artifact_path(d, spec.name), spec.kind)
                for d in dirs.values()]
        assert data[0] and data[0].keys() == data[1].keys() == data[2].keys()
        for key in data[0]:
            assert np.array_equal(data[0][key], data[1][key])
            assert np.array_equal(data[0][key], data[2][key])


def test_run_plant_is_a_derived_preset_next_to_the_artifact(engines):
    campaign, _, dirs = engines
    spec = campaign.runs[-1]
    plant = load_preset(str(plant_path(dirs["sequential"], spec.name)))
    paper = load_preset("paper")
    assert plant.friction.coulomb == 2 * paper.friction.coulomb
    assert plant.friction.static == 2 * paper.friction.static
    assert plant.friction.sigma0 == paper.friction.sigma0
    assert plant.controller_friction == paper.friction  # the controller keeps its belief
    art = read_artifact(artifact_path(dirs["sequential"], spec.name), "iterate")
    assert art.attrs["parameters"]["plant"] == str(plant_path(dirs["sequential"],
                                                              spec.name).resolve())


def test_rerun_completes_only_what_is_missing(engines, tmp_path):
    campaign, _, dirs = engines
    out = tmp_path / "resume"
    shutil.copytree(dirs["sequential"], out)
    names = [s.name for s in campaign.runs]
    artifact_path(out, names[0]).unlink()                      # artifact lost
    with open(artifact_path(out, names[1]), "ab") as f:        # artifact changed
        f.write(b"\0")
    manifest = read_manifest(out)
    del manifest["runs"][names[4]]                             # killed before the manifest
    (out / "manifest.json").write_text(json.dumps(manifest))
    kept = artifact_path(out, names[2]).stat().st_mtime_ns
    result = run_campaign(campaign, out, workers=1)
    assert set(result.by_status("done")) == {names[0], names[1], names[4]}
    assert set(result.by_status("skipped")) == {names[2], names[3]}
    assert artifact_path(out, names[2]).stat().st_mtime_ns == kept
    again = run_campaign(campaign, out, workers=1)
    assert again.by_status("skipped") == names


def test_interrupted_campaign_resumes(tmp_path):
    campaign = load_campaign(write(tmp_path / "plan.toml", SINES))
    out = tmp_path / "out"

    def interrupt(progress):
        if progress.done == 2:
            raise KeyboardInterrupt

    with pytest.raises(CampaignInterrupted, match="2 of 4 runs are complete"):
        run_campaign(campaign, out, workers=1, on_progress=interrupt)
    assert len(read_manifest(out)["runs"]) == 2
    result = run_campaign(campaign, out, workers=1)
    names = [s.name for s in campaign.runs]
    assert result.by_status("skipped") == names[:2]
    assert result.by_status("done") == names[2:]


def test_failed_run_is_recorded_and_retried(tmp_path, monkeypatch):
    import shaketest.chain.sine as sine

    campaign = load_campaign(write(tmp_path / "plan.toml", SINES))
    out = tmp_path / "out"
    real = sine.run_sine

    def flaky(backend, spec, on_frame=None):
        if spec.freq == 2.0 and "pid" in backend.info.name:
            raise RuntimeError("valve stuck")
        return real(backend, spec, on_frame)

    monkeypatch.setattr(sine, "run_sine", flaky)
    result = run_campaign(campaign, out, workers=1)
    failed = result.by_status("failed")
    assert len(failed) == 1 and len(result.by_status("done")) == 3
    record = json.loads(error_path(out, failed[0]).read_text())
    assert record["error"] == "RuntimeError: valve stuck"
    assert record["parameters"]["freq_hz"] == 2.0 and "Traceback" in record["traceback"]
    assert failed[0] not in read_manifest(out)["runs"]
    monkeypatch.setattr(sine, "run_sine", real)
    again = run_campaign(campaign, out, workers=1)
    assert again.by_status("done") == failed
    assert not error_path(out, failed[0]).exists()


def test_rig_runs_wait_for_confirmation(tmp_path):
    plan = write(tmp_path / "plan.toml", SINES.replace("[matrix]", """\
[[run]]
backend = "rig://127.0.0.1:1"
freq_hz = 1.0
controller = "pid"

[matrix]"""))
    campaign = load_campaign(plan)
    asked = []
    result = run_campaign(campaign, tmp_path / "out", workers=2,
                          confirm=lambda spec: asked.append(spec.name) or False)
    rig = [s.name for s in campaign.runs if s.on_rig]
    assert asked == rig and result.not_run == rig
    assert len(result.by_status("done")) == 4


def test_second_campaign_in_the_same_folder_is_refused(tmp_path):
    from shaketest.campaign.runner import _locked

    campaign = load_campaign(write(tmp_path / "plan.toml", SINES))
    with _locked(tmp_path / "out"), pytest.raises(InputError, match="another campaign"):
        run_campaign(campaign, tmp_path / "out")


def test_names_are_deterministic_and_independent_of_layout(tmp_path):
    a = load_campaign(write(tmp_path / "a.toml", SINES))
    b = load_campaign(write(tmp_path / "b.toml", SINES))
    assert [r.name for r in a.runs] == [r.name for r in b.runs]
    single = load_campaign(write(tmp_path / "c.toml", """\
[[run]]
kind = "sine"
controller = "backstepping"
freq_hz = 2
amplitude_g = 0.1
"""))
    assert single.runs[0].name == a.runs[3].name
    assert single.runs[0].name.startswith("sine-2hz-0.1g-backstepping-paper-")
    other = load_campaign(write(tmp_path / "d.toml", SINES.replace("0.1", "0.1000001")))
    assert {r.name for r in other.runs}.isdisjoint(r.name for r in a.runs)


BAD = {
    "unknown key": ('[defaults]\nkind = "sine"\n\npga = 0.3\n', 4, "pga", "is unknown"),
    "bad value": ('[matrix]\nrecord = ["elcentro"]\npga_g = [0.1, -0.2]\n', 3, "pga_g",
                  "must be a peak acceleration in g > 0, got -0.2"),
    "empty matrix list": ('[defaults]\nkind = "iterate"\n[matrix]\npga_g = []\n', 4, "pga_g",
                          "empty list"),
    "empty matrix": ('# nothing varies\n[matrix]\n', 2, None, r"\[matrix\] is empty"),
    "key of another kind": ('[[run]]\nrecord = "elcentro"\n[[run]]\nkind = "sine"\n'
                            'freq_hz = 1.0\namplitude_g = 0.1\nrecord = "elcentro"\n', 7,
                            "record", "does not apply to a 'sine' run"),
    "over the limits": ('[[run]]\nkind = "sine"\nfreq_hz = 2.0\namplitude_g = 9.0\n', 4,
                        "amplitude_g", "beyond the table"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_campaign_file_names_line_and_key_before_running(case, tmp_path, capsys):
    text, line, key, message = BAD[case]
    plan = write(tmp_path / "plan.toml", text)
    with pytest.raises(InputError, match=message) as exc:
        load_campaign(plan)
    assert str(exc.value).startswith(f"{plan}, line {line}: ")
    if key:
        assert f"key '{key}'" in str(exc.value)
    out = tmp_path / "out"
    code, _, err = run_cli(["campaign", "run", str(plan), "--output", str(out)], capsys)
    assert code == 2 and err.startswith(f"error: {plan}, line {line}: ")
    assert not out.exists()  # refused before anything ran or was written


def test_summary_table_csv_hdf5_and_figures(engines, capsys):
    import csv

    from shaketest.campaign.summary import iterate_verdict_columns

    campaign, _, dirs = engines
    code, stdout, _ = run_cli(["campaign", "summary", str(dirs["pool"]), "--json"], capsys)
    assert code == 0
    rows = json.loads(stdout)["rows"]
    assert [r["name"] for r in rows] == [s.name for s in campaign.runs]
    quake = rows[-1]
    art = read_artifact(artifact_path(dirs["pool"], quake["name"]), "iterate")
    best = next(e["metrics"] for e in art.attrs["iterations"]
                if e["index"] == art.attrs["best_pass"])
    assert quake["best_pass"] == art.attrs["best_pass"]
    assert quake["peak_error_fraction"] == best["peak_error_fraction"]
    assert quake["friction_scale"] == 2.0 and quake["status"] == "done"
    assert quake["acceptance"] == art.attrs["verdict"]["banner"] != ""
    assert quake["acceptance"] == iterate_verdict_columns(art)["acceptance"]
    assert quake["inband_rms_error_fraction"] == pytest.approx(
        best["inband_rms_error_fraction"])
    with open(dirs["pool"] / "summary.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 5 and float(table[0]["acc_thd_fundamental_pct"]) == pytest.approx(
        rows[0]["acc_thd_fundamental_pct"])
    summary = read_artifact(dirs["pool"] / "summary.h5", "campaign-summary")
    assert summary.datasets["columns/pga_g"].units == "g"
    assert summary.array("missing/pga_g").tolist() == [True] * 4 + [False]
    assert summary.array("columns/name")[4].decode() == quake["name"]
    for png in ("summary-peak-error-vs-pga.png", "summary-sine-distortion.png"):
        assert (dirs["pool"] / png).stat().st_size > 0


def test_plan_lists_runs_and_estimates_without_running(engines, tmp_path, capsys):
    campaign, _, dirs = engines
    code, stdout, _ = run_cli(["campaign", "plan", str(campaign.path), "--workers", "2",
                               "--output", str(dirs["sequential"]), "--json"], capsys)
    assert code == 0
    plan = json.loads(stdout)
    assert [r["name"] for r in plan["runs"]] == [s.name for s in campaign.runs]
    assert all(r["skip"] for r in plan["runs"]) and plan["estimated_wall_s"] == 0.0
    fresh = tmp_path / "fresh"
    code, stdout, _ = run_cli(["campaign", "plan", str(campaign.path), "--json"], capsys)
    plan = json.loads(stdout)
    assert code == 0 and plan["estimated_wall_s"] > 0 and not fresh.exists()
    quake = plan["runs"][-1]
    assert quake["simulated_s"] == pytest.approx(20.0 + 20.0)  # pretest + one 20 s pass
