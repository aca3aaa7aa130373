"""An interrupted multi-axis run keeps what it measured and resumes to the artifact an
uninterrupted run writes (docs/multiaxis-chain.md §5).

One short biaxial run (X driven by the 20 s Northridge-Sylmar record, a 20 s pretest, the
diagonal baseline and two passes) is played whole, and again stopped in pass 2 (its session
seed is 3: pretest 0, baseline 1, pass 1 2); the stopped one is resumed and compared with the
whole one dataset by dataset.
"""

import json
import shutil

import h5py
import numpy as np
import pytest
from cli_helpers import run_cli
from mimo_failing import SHORT, assert_same_file, pass_bounds, patch_play, short_test

from shaketest.artifacts import file_digest, read_artifact
from shaketest.chain.earthquake import run_earthquake_test
from shaketest.chain.iterate import IterateConfig
from shaketest.chain.pretest import PretestConfig
from shaketest.errors import ArtifactError, BackendError, InputError
from shaketest.report.acceptance import DEFAULT_TOLERANCE
from shaketest.report.axes import analyse_axes
from shaketest.report.runs import load_run

PASS_2 = 3  # session seed of pass 2 (seed 0 + 1 + one pass + the baseline)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    path = tmp_path_factory.mktemp("mimo-whole") / "run.h5"
    run_earthquake_test(short_test(), path)
    return path


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """The run stopped in pass 2 before its third frame ("link lost")."""
    path = tmp_path_factory.mktemp("mimo-stopped") / "run.h5"
    with pytest.MonkeyPatch.context() as mp:
        patch_play(mp, fail=(PASS_2, 2), exc=RuntimeError("link lost"))
        with pytest.raises(BackendError, match="continue with --resume"):
            run_earthquake_test(short_test(), path)
    return path


def _copy(path, tmp_path):
    out = tmp_path / "run.h5"
    shutil.copy(path, out)
    return out


def test_the_pass_playback_stopped_in_is_kept_as_far_as_it_was_measured(whole, stopped):
    art = read_artifact(stopped, "iterate-mimo", allow_incomplete=True)
    assert art.status == "incomplete" and "link lost" in art.attrs["incomplete_reason"]
    n = pass_bounds(art)[1][1]  # two whole frames
    assert art.attrs["partial_pass"] == {"index": 2, "compensation": "matrix",
                                         "frames_done": 2, "n_frames": 3, "samples": n}
    assert [m["index"] for m in art.attrs["metrics"]] == [1] and not art.has("passes/2/drive")
    ref = read_artifact(whole, "iterate-mimo")
    for name in ("drive", "acceleration", "displacement"):
        got, want = art.array(f"partial/{name}"), ref.array(f"passes/2/{name}")
        assert got.shape == (n, 2) and np.array_equal(got, want[:n]), name
        assert art.datasets[f"partial/{name}"].attrs == ref.datasets[f"passes/2/{name}"].attrs
    for key in ("baseline/acceleration", "passes/1/drive", "impedance/H_inv"):
        assert np.array_equal(art.array(key), ref.array(key)), key


def test_a_resumed_run_writes_the_artifact_of_an_uninterrupted_one(whole, stopped, tmp_path,
                                                                   monkeypatch):
    path = _copy(stopped, tmp_path)
    log = patch_play(monkeypatch)
    run = run_earthquake_test(short_test(), path, resume=True)
    assert {seed for seed, _ in log} == {PASS_2}  # no pretest, baseline or pass 1 again
    assert [p.index for p in run.passes] == [1, 2] and run.baseline is not None
    assert read_artifact(path, "iterate-mimo").status == "complete"
    assert_same_file(path, whole)


def test_report_shows_the_complete_passes_of_a_stopped_run_only(stopped, tmp_path, capsys):
    art = load_run(stopped)
    axes = analyse_axes(art, DEFAULT_TOLERANCE)
    assert [p.iteration for p in axes.passes] == [0, 1] and axes.agrees
    assert np.array_equal(axes.achieved.data, art.array("passes/1/acceleration"))
    code, out, _ = run_cli(["report", stopped, "--output", tmp_path / "report", "--format",
                            "html", "--json"], capsys)
    (run,) = json.loads(out)["runs"]
    assert code == 0 and run["status"] == "incomplete"
    assert [p["iteration"] for p in run["passes"]] == [0, 1]
    html = (tmp_path / "report" / "report.html").read_text()
    assert "pass 2 stopped after 2 of 3 frames, stored under partial/ and not shown" in html


def test_an_interlock_trip_in_the_baseline_keeps_the_tripped_frame_and_resumes(whole, tmp_path,
                                                                               monkeypatch):
    path = tmp_path / "run.h5"
    patch_play(monkeypatch, fail=(1, 1), trip_samples=1234)
    with pytest.raises(BackendError, match="interlock tripped"):
        run_earthquake_test(short_test(), path)
    art = read_artifact(path, "iterate-mimo", allow_incomplete=True)
    trip = art.attrs["interlock_trip"]
    assert trip["detector"] == "displacement" and trip["limit"] == 0.05
    assert art.array("interlock_trip/ramp_down/x.acceleration").shape == (50,)
    n = pass_bounds(art)[0][1] + 1234  # one whole frame and the tripped one up to the trip
    entry = art.attrs["partial_pass"]
    assert (entry["index"], entry["compensation"], entry["frames_done"], entry["samples"]) == (
        0, "diagonal", 1, n)
    assert not art.has("baseline/acceleration") and art.attrs["metrics"] == []
    assert np.array_equal(art.array("partial/acceleration"),
                          read_artifact(whole, "iterate-mimo").array("baseline/acceleration")[:n])
    with pytest.raises(ArtifactError, match="nothing complete to show"):
        load_run(path)  # the cut-short baseline is no pass to show
    monkeypatch.undo()
    run_earthquake_test(short_test(), path, resume=True)
    assert_same_file(path, whole)


def test_a_run_stopped_in_its_pretest_is_not_resumed(tmp_path, monkeypatch):
    path = tmp_path / "run.h5"
    patch_play(monkeypatch, fail=(0, 1), exc=RuntimeError("link lost"))
    with pytest.raises(BackendError, match="no identification to resume from"):
        run_earthquake_test(short_test(), path)
    art = read_artifact(path, "iterate-mimo", allow_incomplete=True)
    assert art.has("reference") and not art.has("impedance/H")
    with pytest.raises(InputError, match=f"{path}: the run stopped before its pretest was "
                                         r"identified .*link lost.*without --resume"):
        run_earthquake_test(short_test(), path, resume=True)


@pytest.mark.parametrize("change, key", [
    ({"record": "elcentro"}, "record"),
    ({"pga_g": 0.12}, "pga_g"),
    ({"plant": "biaxial-lab"}, "plant"),
    ({"controller": "pid"}, "controller"),
    ({"seed": 1}, "seed"),
    ({"axes": None}, "axes"),
    ({"components": "x=elcentro"}, "components"),
    ({"config": IterateConfig(iterations=3, online_update=False, stop_on_stall=False)},
     "config.iterations"),
    ({"pretest": PretestConfig(duration=30.0, ramp=2.0)}, "pretest.duration"),
])
def test_resume_with_another_test_is_refused_naming_the_key(stopped, tmp_path, change, key):
    path = _copy(stopped, tmp_path)
    before = file_digest(path)
    with pytest.raises(InputError, match=rf"^{path}: resume file has {key} = .* but this "
                                         "command asks for .*; resume with the same options"):
        run_earthquake_test(short_test(**change), path, resume=True)
    assert file_digest(path) == before


def test_an_edited_inverse_or_a_file_without_thresholds_is_refused(stopped, tmp_path):
    path = _copy(stopped, tmp_path)
    with h5py.File(path, "r+") as f:
        f["impedance/H_inv"][10] *= 1.01
    with pytest.raises(ArtifactError, match="H_inv is not the regularised inverse of H"):
        run_earthquake_test(short_test(), path, resume=True)
    path = _copy(stopped, tmp_path)
    with h5py.File(path, "r+") as f:
        del f.attrs["condition_max"]
    with pytest.raises(InputError, match="'condition_max' is missing .*without --resume"):
        run_earthquake_test(short_test(), path, resume=True)


def test_iterate_resume_continues_a_multiaxis_run(tmp_path, capsys, monkeypatch):
    path = tmp_path / "run.h5"
    args = ["iterate", "--plant", "biaxial", "--record", SHORT, "--pga", "0.1", "--axes", "x",
            "--iterations", "1", "--json"]
    patch_play(monkeypatch, fail=(2, 1), exc=RuntimeError("link lost"))  # pass 1, frame 2
    code, _, err = run_cli(args + ["-o", path], capsys)
    assert code != 0 and "continue with --resume" in err
    assert read_artifact(path, "iterate-mimo", allow_incomplete=True).attrs[
        "partial_pass"]["index"] == 1
    code, _, err = run_cli(args[:6] + ["0.2"] + args[7:] + ["--resume", path], capsys)
    assert code == 2 and f"{path}: resume file has pga_g = 0.1" in err
    monkeypatch.undo()
    code, out, _ = run_cli(args + ["--resume", path], capsys)
    assert code == 0
    data = json.loads(out)
    assert data["artifact"] == str(path) and [m["iteration"] for m in data["iterations"]] == [1]
    assert read_artifact(path, "iterate-mimo").attrs["partial_pass"] is None


@pytest.mark.parametrize("plant", ["biaxial-lab", "3dof-lab"])
def test_both_axes_driven_resume_identically(plant, tmp_path, monkeypatch):
    """No baseline (seed 2 is pass 2), the RotD of the last pass, declared sensor noise, and on
    3dof yaw and the force fight."""
    whole, path = tmp_path / "whole.h5", tmp_path / "run.h5"
    run_earthquake_test(short_test(plant=plant, axes=None), whole)
    patch_play(monkeypatch, fail=(2, 1), exc=RuntimeError("link lost"))
    with pytest.raises(BackendError, match="link lost"):
        run_earthquake_test(short_test(plant=plant, axes=None), path)
    monkeypatch.undo()
    run = run_earthquake_test(short_test(plant=plant, axes=None), path, resume=True)
    assert run.baseline is None and run.rotd is not None
    assert_same_file(path, whole)
    assert read_artifact(path, "iterate-mimo").has("passes/2/force_fight") == (plant == "3dof-lab")
