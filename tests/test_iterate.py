"""The iteration stage: splicing, convergence targets, interruption and resume, bad input."""


import numpy as np
import pytest
from failing_sim import Failing, FailingTest

from shaketest.artifacts import read_artifact
from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
from shaketest.chain.framing import frame_bounds, rest_taper, splice_window
from shaketest.chain.iterate import IterateConfig
from shaketest.chain.iterate_artifact import stored_metrics
from shaketest.errors import BackendError, InputError, LimitError


def test_splice_window_is_a_c1_partition_of_unity():
    w = splice_window(400)
    assert np.all(np.diff(w) > 0) and w[0] < 1e-4 and w[-1] > 1 - 1e-4
    slope = np.diff(w) * 400
    assert slope[0] < 0.02 and slope[-1] < 0.02 and slope.max() == pytest.approx(np.pi / 2, 1e-3)
    taper = rest_taper(1000, 100)
    assert taper[0] == 0 and taper[-1] == 0 and np.all(taper[100:900] == 1)


def test_frame_bounds_cover_everything_once():
    bounds = frame_bounds(10_250, 1000)
    assert bounds[0][0] == 0 and bounds[-1][1] == 10_250
    assert all(a[1] == b[0] for a, b in zip(bounds[:-1], bounds[1:], strict=True))
    assert bounds[-1][1] - bounds[-1][0] == 1250   # a short remainder joins the last frame


@pytest.fixture(scope="module")
def elcentro_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    runs = {}
    for controller in ("backstepping", "pid"):
        test = EarthquakeTest(controller=controller)
        runs[controller] = (run_earthquake_test(test, out / f"{controller}.h5"),
                            out / f"{controller}.h5")
    return runs


def test_elcentro_backstepping_beats_the_issue_targets(elcentro_runs):
    run, _ = elcentro_runs["backstepping"]
    first, final = run.completed[0].metrics, run.completed[-1].metrics
    assert len(run.completed) == 5
    assert first.peak_error <= 0.05 and first.correlation >= 0.99
    assert final.peak_error <= 0.01
    assert final.rms_error <= 0.03
    assert final.correlation >= 0.999
    assert final.psd_deviation <= 5e-7


def test_pid_shows_the_cost_of_friction(elcentro_runs):
    bs = elcentro_runs["backstepping"][0].completed[-1].metrics
    pid = elcentro_runs["pid"][0].completed[-1].metrics
    assert pid.peak_error > 0.05 and pid.rms_error > 10 * bs.rms_error
    assert pid.correlation < bs.correlation


def test_drive_is_continuous_in_value_and_slope_at_frame_joints(elcentro_runs):
    run, _ = elcentro_runs["backstepping"]
    d = run.completed[0].drive.data
    step = np.abs(np.diff(d))
    curv = np.abs(np.diff(d, 2))
    for s, _ in frame_bounds(d.size, int(run.config.frame_seconds * 1000))[1:]:
        near = slice(s - 200, s + 200)
        assert step[s - 1] <= 1.5 * np.max(step[s - 200:s - 5]) + 1e-12
        assert curv[s - 2:s + 1].max() <= 3 * np.median(curv[near]) + 1e-9


def test_artifact_holds_every_iteration_and_metrics_agree(elcentro_runs):
    run, path = elcentro_runs["backstepping"]
    art = read_artifact(path, "iterate")
    assert art.status == "complete" and art.attrs["fs"] == 1000.0
    for i in range(1, 6):
        assert art.has(f"iterations/{i:02d}/drive")
        assert art.datasets[f"iterations/{i:02d}/response/acceleration"].units == "m/s^2"
    stored = stored_metrics(art)
    assert [m["iteration"] for m in stored] == [1, 2, 3, 4, 5]
    assert stored[-1]["peak_error_fraction"] == run.completed[-1].metrics.peak_error


def test_interrupted_run_keeps_measured_frames_and_resumes_identically(tmp_path,
                                                                       elcentro_runs):
    Failing.sessions = 0
    path = tmp_path / "run.h5"
    # sessions: 1 = pretest, 2.. = passes; fail in pass 3, frame 3
    test = FailingTest(fail_session=4, fail_frame=2)
    with pytest.raises(BackendError, match="continue with --resume"):
        run_earthquake_test(test, path)
    art = read_artifact(path, "iterate", allow_incomplete=True)
    assert art.status == "incomplete" and "link lost" in art.attrs["incomplete_reason"]
    entries = art.attrs["iterations"]
    assert [e["complete"] for e in entries] == [True, True, False]
    assert entries[2]["frames_done"] == 2
    assert art.array("iterations/03/response/acceleration").size == 20_000
    with pytest.raises(Exception, match="incomplete"):
        read_artifact(path, "iterate")
    Failing.sessions = 0
    resumed = run_earthquake_test(FailingTest(fail_session=-1), path, resume=True)
    reference = elcentro_runs["backstepping"][0]
    assert [it.index for it in resumed.completed] == [1, 2, 3, 4, 5]
    a = resumed.completed[-1].response.channels["acceleration"]
    b = reference.completed[-1].response.channels["acceleration"]
    assert np.array_equal(a, b)
    assert read_artifact(path, "iterate").status == "complete"


def test_ctrl_c_ramps_down_and_keeps_data(tmp_path):
    Failing.sessions = 0
    path = tmp_path / "run.h5"
    test = FailingTest(fail_session=2, fail_frame=1, exc=KeyboardInterrupt())
    with pytest.raises(BackendError, match="interrupted by user"):
        run_earthquake_test(test, path)
    art = read_artifact(path, "iterate", allow_incomplete=True)
    assert art.attrs["iterations"][0]["frames_done"] == 1


def test_resume_from_another_record_is_refused(tmp_path, elcentro_runs):
    _, path = elcentro_runs["backstepping"]
    other = EarthquakeTest(record="elcentro-270")
    with pytest.raises(InputError, match="record"):
        run_earthquake_test(other, path, resume=True)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"config": IterateConfig(frame_seconds=500.0)}, InputError, "longer than the record"),
    ({"config": IterateConfig(frame_seconds=1.0)}, InputError, "too short"),
    ({"config": IterateConfig(iterations=0)}, InputError, "at least 1"),
    ({"pga_g": 9.0}, LimitError, "exceeds"),
    ({"fit_stroke": False}, LimitError, "displacement .* exceeds 50 mm"),
])
def test_bad_requests_are_refused_before_anything_is_written(tmp_path, kwargs, error, match):
    path = tmp_path / "run.h5"
    with pytest.raises(error, match=match):
        run_earthquake_test(EarthquakeTest(**kwargs), path)
    assert not path.exists()


@pytest.mark.parametrize("record", ["northridge-sylmar-090", "lomaprieta-corralitos-000",
                                    "sanfernando-pacoima-164", "user-csv"])
def test_other_records_and_a_users_file_iterate_the_same_way(tmp_path, record):
    if record == "user-csv":
        from shaketest.signals.records import read_record

        rec = read_record("elcentro-270")
        path = tmp_path / "my_record.csv"
        rows = "\n".join(f"{t:.4f},{a / 9.80665:.6e}" for t, a in zip(rec.time, rec.data,
                                                                      strict=True))
        path.write_text("# units: g\ntime,acceleration\n" + rows + "\n")
        record = str(path)
    test = EarthquakeTest(record=record, pga_g=0.2, config=IterateConfig(iterations=2))
    run = run_earthquake_test(test, tmp_path / "run.h5")
    final = run.completed[-1].metrics
    assert final.peak_error <= 0.02 and final.correlation >= 0.999
    assert read_artifact(tmp_path / "run.h5", "iterate").attrs["parameters"]["record"] == record
