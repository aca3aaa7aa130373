"""Stages on an interlock trip: one line, non-zero exit, an incomplete artifact without NaN."""

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact

UNSTABLE_PID = 'base = "lab"\n[controllers.pid]\nkp = 40000\n'
DIVERGING = ('base = "paper"\n[valve]\nmodel = "second-order"\nbandwidth = 60.0\n'
             '[payload]\ntype = "sdof"\n')
NO_DETECTORS = "[interlocks]\n" + "".join(
    f"{k} = 1e12\n" for k in ("displacement", "velocity", "acceleration", "force",
                              "tracking_error", "high_frequency_acceleration"))
#: trips an El Centro pass at 0.26 g (2.55 m/s²), not the 0.02 g RMS pretest
LOW_ACCELERATION = 'base = "paper"\n[interlocks]\nacceleration = 1.5\n'


def _preset(tmp_path, text, name="table.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _assert_finite(art):
    for key, ds in art.datasets.items():
        assert np.all(np.isfinite(ds.data)), key


def _one_error_line(err):
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1
    return lines[0]


def test_the_issues_unstable_pid_sine_exits_non_zero_naming_the_detector(tmp_path, capsys):
    plant = _preset(tmp_path, UNSTABLE_PID)
    out = tmp_path / "sine.h5"
    code, _, err = run_cli(["sine", "--freq", "2", "--amplitude", "0.1", "--controller", "pid",
                            "--plant", plant, "--output", out, "--json"], capsys)
    line = _one_error_line(err)
    assert code == 3
    assert "interlock tripped: acceleration" in line and "exceeds 73.55 m/s^2 at t =" in line
    assert str(out) in line and "(incomplete)" in line
    art = read_artifact(out, "sine", allow_incomplete=True)  # read refuses NaN: none here
    assert art.status == "incomplete" and "interlock tripped" in art.attrs["incomplete_reason"]
    trip = art.attrs["interlock_trip"]
    assert trip["detector"] == "acceleration" and trip["units"] == "m/s^2"
    assert trip["value"] > trip["limit"] == pytest.approx(1.25 * 6 * 9.80665)
    n = art.array("response/acceleration").size
    # response sample k is at k/fs: the stored samples end just before the trip
    assert 0 < n < art.array("drive").size and (n - 1) / 1000 < trip["time"] <= n / 1000
    assert art.has("interlock_trip/ramp_down/displacement") and "metrics" not in art.attrs
    _assert_finite(art)


@pytest.mark.parametrize("detectors, detector", [("", "acceleration"),
                                                 (NO_DETECTORS, "non_finite")])
def test_a_diverging_loop_trips_the_same_way_and_no_nan_is_written(tmp_path, capsys,
                                                                    detectors, detector):
    plant = _preset(tmp_path, DIVERGING + detectors)
    out = tmp_path / "sine.h5"
    code, _, err = run_cli(["sine", "--freq", "2", "--amplitude", "0.1", "--plant", plant,
                            "--output", out], capsys)
    line = _one_error_line(err)
    assert code == 3 and "interlock tripped" in line
    art = read_artifact(out, "sine", allow_incomplete=True)
    assert art.status == "incomplete" and art.attrs["interlock_trip"]["detector"] == detector
    _assert_finite(art)


def test_a_pretest_that_trips_keeps_what_it_measured(tmp_path, capsys):
    plant = _preset(tmp_path, UNSTABLE_PID)
    out = tmp_path / "pretest.h5"
    code, _, err = run_cli(["pretest", "--controller", "pid", "--plant", plant, "--output",
                            out, "--json"], capsys)
    assert code == 3 and "interlock tripped" in _one_error_line(err)
    art = read_artifact(out, "pretest", allow_incomplete=True)
    assert art.status == "incomplete" and art.attrs["interlock_trip"]["time"] > 0
    assert art.array("response/acceleration").size < art.array("drive").size
    _assert_finite(art)
    code, _, err = run_cli(["identify", out, "--output", tmp_path / "imp.h5"], capsys)
    assert code == 2 and "incomplete" in err  # an incomplete pretest is not identified


def test_an_iterate_pass_that_trips_is_stored_incomplete_with_the_trip(tmp_path, capsys):
    plant = _preset(tmp_path, LOW_ACCELERATION)
    out = tmp_path / "run.h5"
    code, _, err = run_cli(["iterate", "--plant", plant, "--iterations", "2", "--output", out,
                            "--json"], capsys)
    line = _one_error_line(err)
    assert code == 3 and "interlock tripped: acceleration" in line and "1.5 m/s^2" in line
    art = read_artifact(out, "iterate", allow_incomplete=True)
    assert art.attrs["interlock_trip"]["detector"] == "acceleration"
    entry = art.attrs["iterations"][0]
    assert not entry["complete"]
    n = art.array("iterations/01/response/acceleration").size
    assert 0 < n == art.array("iterations/01/drive").size < art.array(
        "reference/acceleration").size
    assert np.max(np.abs(art.array("iterations/01/response/acceleration"))) <= 1.5
    assert art.has("impedance/initial/H")  # the pretest's identification is kept
    _assert_finite(art)


def test_an_iterate_run_whose_pretest_trips_cannot_be_resumed(tmp_path, capsys):
    plant = _preset(tmp_path, UNSTABLE_PID)
    out = tmp_path / "run.h5"
    args = ["iterate", "--controller", "pid", "--plant", plant, "--iterations", "1", "--json"]
    code, _, err = run_cli([*args, "--output", out], capsys)
    line = _one_error_line(err)
    assert code == 3 and line.startswith("error: pretest:") and "interlock tripped" in line
    art = read_artifact(out, "iterate", allow_incomplete=True)
    assert art.attrs["interlock_trip"]["detector"] == "acceleration"
    assert not art.has("impedance/initial/H")
    code, _, err = run_cli([*args, "--resume", out], capsys)
    assert code == 2 and "before its pretest was identified" in _one_error_line(err)
