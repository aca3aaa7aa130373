"""``sine``, ``sweep``, ``beat`` and ``play`` on one axis of a multi-axis table, through the
single-axis code (backends/axis_view.py, docs/multiaxis.md §11): the response against what is
known (the single-axis table the biaxial X axis is when Y rests, the command), the coupling
stored, the refusal naming the actuator."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from shaketest.backends import make_backend
from shaketest.backends.axis_view import AxisView
from shaketest.backends.sim import SimBackend
from shaketest.chain.sine import SineSpec, run_sine
from shaketest.cli.main import main
from shaketest.errors import InputError, LimitError
from shaketest.signals.units import G
from shaketest.sinetests.beat import BeatSpec, run_beat
from shaketest.sinetests.sweep import SweepSpec
from shaketest.sinetests.sweep_result import run_sweep


def _run(args, capsys):
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_one_axis_stage_gets_the_view_of_the_first_translation_and_a_single_axis_table_itself():
    view = make_backend("sim", plant="3dof", one_axis=True)
    assert isinstance(view, AxisView) and view.axis == "x"
    assert view.info.drive_channels == ("x",)
    assert view.info.moving_mass == 400.0  # platen and both X actuators' share, the DOF's
    assert make_backend("sim", plant="triaxial", one_axis=True, axis="z").info.limits.force \
        == pytest.approx(make_backend("sim", plant="triaxial").describe().limits.force[2])
    assert isinstance(make_backend("sim", plant="paper", one_axis=True), SimBackend)
    with pytest.raises(InputError, match="--axis y: paper is a single-axis table"):
        make_backend("sim", plant="paper", one_axis=True, axis="y")
    with pytest.raises(InputError, match="--axis yaw: .* drives the translations x, y;"):
        make_backend("sim", plant="3dof", one_axis=True, axis="yaw")
    with pytest.raises(InputError, match="--axis y: --backend rig://127.0.0.1:5020 is driven"):
        make_backend("rig://127.0.0.1:5020", plant="biaxial", one_axis=True, axis="y")


def test_a_sine_on_biaxial_x_is_the_single_axis_tables_sine_and_y_stays_at_rest():
    """With Y at rest the biaxial X axis is the `paper` table (tests/test_multiaxis.py): the
    same sine through the same code gives the same motion, to the kernel's 1e-9."""
    spec = SineSpec(2.0, 0.2 * G)
    with make_backend("sim", plant="paper", controller="backstepping") as single:
        want = run_sine(single, spec)
    with make_backend("sim", plant="biaxial", controller="backstepping", one_axis=True) as view:
        got = run_sine(view, spec)
    acc = got.response.channels["acceleration"]
    assert np.array_equal(acc, got.response.channels["x.acceleration"])
    ref = want.response.channels["acceleration"]
    assert np.max(np.abs(acc - ref)) <= 1e-9 * np.max(np.abs(ref))
    assert got.acceleration.fundamental == pytest.approx(want.acceleration.fundamental, rel=1e-9)
    assert abs(got.acceleration.fundamental / spec.amplitude - 1) <= 0.01
    y = got.cross_axis["axes"]["y"]
    assert y["units"] == "m/s^2" and y["channel"] == "y.acceleration"
    assert y["peak"] == 0.0 and np.all(got.response.channels["y.displacement"] == 0.0)


@pytest.mark.parametrize("plant, axis, other", [("biaxial-lab", "y", "x"),
                                                ("3dof-lab", "x", "y"),
                                                ("triaxial-lab", "z", "x")])
def test_a_sine_on_a_lab_table_reaches_its_amplitude_and_the_cross_axis_stays_small(
        plant, axis, other):
    """Sensor noise, calibration errors and mounts that differ from the ideal: the achieved
    fundamental within 2 % of the command (the sine's rigid drive: no amplitude loop), the
    undriven translation's fundamental at the test frequency under 1 % of it, and the
    stored summary is the series' own (recomputed here by least squares)."""
    spec = SineSpec(3.0, 0.25 * G)
    with make_backend("sim", plant=plant, controller="backstepping", seed=5, one_axis=True,
                      axis=axis) as view:
        result = run_sine(view, spec)
    assert abs(result.acceleration.fundamental / spec.amplitude - 1) <= 0.02
    row = result.cross_axis["axes"][other]
    assert row["fundamental_ratio"] <= 0.01
    s, e = result.window
    x = result.response.channels[f"{other}.acceleration"][s:e]
    t = np.arange(s, e) / view.info.fs
    basis = np.column_stack([np.sin(6 * np.pi * t), np.cos(6 * np.pi * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    assert row["fundamental"] == pytest.approx(np.hypot(*coef[:2]), rel=1e-9)
    assert row["fundamental_ratio"] == pytest.approx(
        row["fundamental"] / result.acceleration.fundamental, rel=1e-6)


def test_a_sweep_on_biaxial_x_measures_the_single_axis_tables_closed_loop_gain():
    """The sweep's per-cycle table gain on biaxial X against the `paper` table's (the same
    physics with Y at rest): equal to 1e-6; Y's per-cycle coupling is zero."""
    spec = SweepSpec(2.0, 20.0, 12.0, 0.1 * G)
    with make_backend("sim", plant="paper") as single:
        want = run_sweep(single, spec)
    with make_backend("sim", plant="biaxial", one_axis=True) as view:
        got = run_sweep(view, spec)
    assert np.allclose(got.cycles.amplitude, want.cycles.amplitude, rtol=1e-6, atol=0)
    assert got.metrics()["amplitude_error_max_pct"] == pytest.approx(
        want.metrics()["amplitude_error_max_pct"], rel=1e-5)
    assert np.all(got.cycle_coupling["y"] == 0.0)


def test_a_sweep_on_3dof_lab_stores_the_coupling_per_cycle(tmp_path, capsys):
    out = tmp_path / "sweep.h5"
    code, stdout, err = _run(["sweep", "--plant", "3dof-lab", "--from", "3", "--to", "12",
                              "--rate", "12", "--amplitude", "0.1", "--axis", "y", "-o",
                              str(out), "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["cross_axis"]["driven"] == "y"
    with h5py.File(out) as f:
        ratio = f["cycles/coupling/x"][()]
        amp = f["cycles/amplitude"][()]
        bounds = f["cycles/bounds"][()]
        phase = f["command/phase"][()]
        x = f["response/x.acceleration"][()]
        assert f["response/x.acceleration"].attrs["units"] == "m/s^2"
        assert json.loads(f.attrs["parameters"])["axis"] == "y"
    s, e = bounds[len(bounds) // 2]  # one cycle recomputed by least squares
    basis = np.column_stack([np.sin(phase[s:e]), np.cos(phase[s:e]), np.ones(e - s)])
    coef, *_ = np.linalg.lstsq(basis, x[s:e], rcond=None)
    assert ratio[len(bounds) // 2] == pytest.approx(np.hypot(*coef[:2]) / amp[len(bounds) // 2],
                                                    rel=1e-6)
    row = summary["cross_axis"]["axes"]["x"]
    assert 0 < row["cycle_fundamental_ratio_max"] < 0.02
    assert summary["cross_axis"]["axes"]["yaw"]["peak_of_limit"] < 0.01


def test_a_refused_sine_names_the_actuator_and_the_limit_and_nothing_moves(tmp_path, capsys):
    out = tmp_path / "sine.h5"
    code, _, err = _run(["sine", "--plant", "3dof", "--freq", "0.5", "--amplitude", "0.2",
                         "-o", str(out)], capsys)
    assert code == 2
    assert "actuator x1: displacement 198.7 mm exceeds 50 mm" in err
    assert "actuator x2: displacement" in err and "driving x of sim:3dof" in err
    assert not out.exists()
    view = make_backend("sim", plant="triaxial", one_axis=True, axis="y")
    with view, pytest.raises(LimitError, match="actuator y: displacement 149.8 mm exceeds 50 mm"):
        run_beat(view, BeatSpec(0.8, 0.3 * G, 4, 1, 2.0))


def test_a_beat_on_triaxial_z_reaches_its_amplitude_with_every_axis_stored():
    spec = BeatSpec(5.0, 0.2 * G, 8, 2, 1.0)
    with make_backend("sim", plant="triaxial", one_axis=True, axis="z") as view:
        result = run_beat(view, spec)
    for b in result.beats:
        assert abs(b.amplitude / spec.amplitude - 1) <= 0.02
    axes = result.cross_axis["axes"]
    assert set(axes) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert all(axes[d]["peak_of_limit"] < 0.01 for d in ("roll", "pitch", "yaw"))


def test_play_of_a_short_record_on_triaxial_lab_y(tmp_path, capsys):
    """A 3 s record played on Y: the table follows it (its 3 Hz displacement within 3 % of the
    drive's), the artifact holds every axis with units and the coupling; 20 times the record is
    refused naming the actuator, and nothing is written."""
    fs = 1000.0
    t = np.arange(3000) / fs
    d = 3e-3 * np.sin(np.pi * t / 3) ** 2 * np.sin(2 * np.pi * 3 * t)
    csv = tmp_path / "drive.csv"
    np.savetxt(csv, np.column_stack([t, d]), delimiter=",", header="time_s,displacement_m",
               comments="")
    out = tmp_path / "play.h5"
    code, stdout, err = _run(["play", str(csv), "--plant", "triaxial-lab", "--axis", "y",
                              "-o", str(out), "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["cross_axis"]["driven"] == "y"
    with h5py.File(out) as f:
        y = f["response/displacement"][()]
        assert np.array_equal(y, f["response/y.displacement"][()])
        assert f["response/roll.displacement"].attrs["units"] == "rad"
        assert f["response/act.z1.force"].attrs["units"] == "N"
        source = json.loads(f.attrs["source"])
    assert source["provenance"]["axis"] == "y"
    basis = np.column_stack([np.sin(6 * np.pi * t), np.cos(6 * np.pi * t)])
    got, *_ = np.linalg.lstsq(basis, y, rcond=None)
    want, *_ = np.linalg.lstsq(basis, d, rcond=None)
    assert abs(np.hypot(*got) / np.hypot(*want) - 1) <= 0.03  # the lab valve's lag aside
    assert summary["cross_axis"]["axes"]["x"]["rms_ratio"] < 0.05
    big = tmp_path / "big.csv"
    np.savetxt(big, np.column_stack([t, 20 * d]), delimiter=",",
               header="time_s,displacement_m", comments="")
    code, _, err = _run(["play", str(big), "--plant", "triaxial-lab", "--axis", "y", "-o",
                         str(tmp_path / "big.h5")], capsys)
    assert code == 2 and "actuator y: displacement" in err
    assert not (tmp_path / "big.h5").exists()


def test_report_and_export_read_every_axis_of_a_one_axis_sine(tmp_path, capsys):
    """The report recomputes the stored every-axis summary from the stored series (and says
    so when it does not reproduce), shows its table and figure; export writes the DOF drive
    with the undriven DOF at zero."""
    out = tmp_path / "sine.h5"
    code, _, err = _run(["sine", "--plant", "3dof-lab", "--axis", "y", "--freq", "3",
                         "--amplitude", "0.2", "-o", str(out)], capsys)
    assert code == 0, err
    code, stdout, err = _run(["report", str(out), "-o", str(tmp_path / "rep"), "--json"],
                             capsys)
    assert code == 0, err
    rep = json.loads(stdout)
    run = rep["runs"][0]
    assert run["cross_axis"]["agrees"] and rep["agrees"]
    assert run["cross_axis"]["driven"] == "y" and "01-sine-axes.png" in rep["figures"]
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "Every axis (driven y, the others commanded to zero)" in html
    with h5py.File(out, "r+") as f:  # a stored figure the series do not give
        attrs = json.loads(f.attrs["cross_axis"])
        attrs["axes"]["x"]["fundamental_ratio"] *= 2
        f.attrs["cross_axis"] = json.dumps(attrs)
    code, stdout, _ = _run(["report", str(out), "-o", str(tmp_path / "rep2"), "--json"],
                           capsys)
    rep = json.loads(stdout)
    assert not rep["agrees"] and "x fundamental_ratio" in rep["runs"][0]["disagreements"][0]
    csv = tmp_path / "drive.csv"
    code, stdout, err = _run(["export", str(out), "--format", "csv", "-o", str(csv),
                              "--json"], capsys)
    assert code == 0, err
    assert json.loads(stdout)["channels"] == ["x", "y", "yaw"]
    rows = [r for r in csv.read_text().splitlines() if not r.startswith("#")]
    assert rows[0] == "time [s],x [m],y [m],yaw [rad]"
    data = np.loadtxt(rows[1:], delimiter=",")
    with h5py.File(out) as f:
        drive = f["drive"][()]
    assert np.allclose(data[:, 2], drive, rtol=1e-8, atol=1e-15)
    assert np.all(data[:, 1] == 0.0) and np.all(data[:, 3] == 0.0)


def test_a_sine_more_than_10_percent_over_its_command_is_stopped_with_every_axis_kept(
        tmp_path, monkeypatch):
    """The single-axis overshoot guard on a multi-axis table: a drive made 30 % too large
    (the prediction's gain forced) is stopped once a cycle's fundamental passes 1.1 times the
    command, the table ramped down, and the incomplete artifact keeps every axis measured."""
    import shaketest.chain.sine as sine
    from shaketest.artifacts import read_artifact
    from shaketest.errors import BackendError

    monkeypatch.setattr(sine, "sine_feedforward", lambda backend, spec: (1.3 + 0j, 1 / 1.3))
    out = tmp_path / "sine.h5"
    with make_backend("sim", plant="3dof-lab", one_axis=True, axis="x") as view, \
            pytest.raises(BackendError, match=r"more than 10% over the 0.2 g command"):
        sine.sine_stage(view, SineSpec(3.0, 0.2 * G), {"axis": "x"}, out)
    art = read_artifact(out, "sine", allow_incomplete=True)
    assert art.status == "incomplete"
    n = art.array("response/acceleration").size
    assert 0 < n < art.array("drive").size
    for name in ("x.acceleration", "y.acceleration", "yaw.displacement", "act.x1.force"):
        assert art.array(f"response/{name}").size == n
