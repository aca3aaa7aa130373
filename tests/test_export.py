"""`shaketest export`: RPC III read back by an independent reader, CSV and MAT, provenance."""

from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import Artifact, write_artifact
from shaketest.chain.export import export_drive, stored_drive
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

FS = 1000.0


def _drive(k: int) -> np.ndarray:
    t = np.arange(5000) / FS  # 5 s: three RPC groups of 2048, the last one padded
    return 0.01 * k * np.sin(2 * np.pi * 1.3 * t) * np.sin(np.pi * t / 5.0) ** 2


@pytest.fixture
def run_file(tmp_path):
    """An iterate artifact with passes 1 and 2 complete and pass 3 cut short."""
    art = Artifact("iterate", status="incomplete")
    entries = []
    for k in (1, 2, 3):
        art.add_trace(f"iterations/{k:02d}/drive", Trace(_drive(k), FS, "m", "drive"))
        entries.append({"index": k, "complete": k < 3, "frames_done": 1, "n_frames": 1,
                        "metrics": None})
    art.attrs.update(iterations=entries, parameters={"record": "elcentro", "backend": "sim"},
                     incomplete_reason="interrupted")
    return write_artifact(tmp_path / "run.h5", art)


def test_last_complete_pass_is_the_default(run_file):
    drive, chosen, prov = stored_drive(run_file)
    assert chosen == 2 and prov["pass"] == 2 and prov["record"] == "elcentro"
    np.testing.assert_array_equal(drive.data, _drive(2))
    with pytest.raises(InputError, match=r"--pass 3 is not a complete pass .*complete: 1, 2"):
        stored_drive(run_file, 3)


def test_rpc3_round_trips_through_an_independent_reader(run_file, tmp_path, capsys):
    from rpc_reader.rpc_reader import ReadRPC

    out = tmp_path / "drive.drv"
    done = export_drive(run_file, "rpc3", out, pass_index=1, units="mm")
    assert done.npts == 5000 and done.units == "mm"
    reader = ReadRPC(out)
    reader.import_rpc_data_from_file()
    capsys.readouterr()  # the reader prints its progress
    headers = reader.get_headers()
    data = reader.get_data()[:, 0]
    assert int(headers["SAMPLES"]) == 5000 and float(headers["DELTA_T"]) == pytest.approx(1e-3)
    assert headers["UNITS.CHAN_1"] == "mm" and headers["SHAKETEST.PASS"] == "1"
    expected = (_drive(1) * 1e3).astype(np.float32)
    np.testing.assert_array_equal(data[:5000].astype(np.float32), expected)
    assert np.all(data[5000:] == expected[-1])  # RPC pads the last group with the last value
    assert not list(tmp_path.glob(".*tmp*"))


def test_exports_name_the_table_and_the_real_sample_count(run_file, tmp_path, capsys):
    """Provenance names plant and controller, not only the backend spec "sim", and an RPC III
    file says how many of its samples are real (it pads the last group, readers return it)."""
    import h5py
    from rpc_reader.rpc_reader import ReadRPC

    with h5py.File(run_file, "a") as f:  # what every simulated run stores as its source
        f.attrs["source"] = ('{"backend": {"backend": "sim", "plant": "lab", "controller": '
                             '"tvc", "seed": 3}, "backend_name": "sim:lab/tvc"}')
    out = tmp_path / "drive.drv"
    export_drive(run_file, "rpc3", out)
    reader = ReadRPC(out)
    reader.import_rpc_data_from_file()
    capsys.readouterr()
    headers = reader.get_headers()
    assert reader.get_data().shape[0] > 5000  # the padding the reader returns as samples
    assert int(headers["SHAKETEST.SAMPLES"]) == 5000
    assert headers["SHAKETEST.BACKEND"] == "sim:lab/tvc"
    assert headers["SHAKETEST.PLANT"] == "lab" and headers["SHAKETEST.CONTROLLER"] == "tvc"
    text = export_drive(run_file, "csv", tmp_path / "d.csv").path.read_text()
    for line in ("# plant: lab\n", "# controller: tvc\n", "# seed: 3\n", "# samples: 5000\n"):
        assert line in text


def test_csv_and_mat_carry_units_rate_and_provenance(run_file, tmp_path):
    from scipy.io import loadmat

    csv = export_drive(run_file, "csv", tmp_path / "d.csv").path
    text = csv.read_text()
    assert "# units: m\n" in text and "# sample_rate_hz: 1000\n" in text
    assert "time [s],drive [m]\n" in text and "# pass: 2\n" in text
    header = text.splitlines().index("time [s],drive [m]")
    data = np.loadtxt(csv, delimiter=",", comments="#", skiprows=header + 1)
    np.testing.assert_allclose(data[:, 1], _drive(2), rtol=1e-8, atol=1e-12)
    mat = loadmat(export_drive(run_file, "mat", tmp_path / "d.mat").path)
    np.testing.assert_array_equal(mat["drive"][:, 0], _drive(2))
    assert float(mat["fs"][0, 0]) == FS and str(mat["units"][0]) == "m"


def test_bad_requests_are_refused(run_file, tmp_path, capsys):
    with pytest.raises(InputError, match="--format 'xls'"):
        export_drive(run_file, "xls", tmp_path / "d.xls")
    with pytest.raises(InputError, match="the output is the input"):
        export_drive(run_file, "csv", run_file)
    code, _, err = run_cli(["export", str(run_file), "--format", "csv", "--pass", "9",
                       "--output", str(tmp_path / "x.csv")], capsys)
    assert code == 2 and "--pass 9 is not a complete pass" in err
    assert not (tmp_path / "x.csv").exists()


@pytest.fixture
def mimo_file(tmp_path):
    """An iterate-mimo artifact of a 3-DOF table: passes 1 and 2 complete, pass 3 cut short
    (stored under ``partial/``, not listed in ``metrics``)."""
    art = Artifact("iterate-mimo", status="incomplete")
    for key, k in (("passes/1", 1), ("passes/2", 2), ("partial", 3)):
        data = np.column_stack([_drive(k), -0.5 * _drive(k), 0.02 * _drive(k)])
        art.add_trace(f"{key}/drive", Trace(data, FS, ("m", "m", "rad"), "drive",
                                            channel_names=("x", "y", "yaw")))
    art.attrs.update(metrics=[{"index": 1}, {"index": 2}], dofs=["x", "y", "yaw"],
                     parameters={"record": "elcentro", "plant": "3dof"},
                     partial_pass={"index": 3}, incomplete_reason="interrupted")
    return write_artifact(tmp_path / "mimo.h5", art)


def _dof_drive(k: int, units_per_m: float = 1.0) -> np.ndarray:
    return np.column_stack([_drive(k) * units_per_m, -0.5 * _drive(k) * units_per_m,
                            0.02 * _drive(k)])


def test_a_multi_axis_run_exports_one_channel_per_dof(mimo_file, tmp_path, capsys):
    from rpc_reader.rpc_reader import ReadRPC
    from scipy.io import loadmat

    drive, chosen, prov = stored_drive(mimo_file)
    assert chosen == 2 and drive.channels == ("x", "y", "yaw") and prov["backend"] == "3dof"
    with pytest.raises(InputError, match=r"--pass 3 is not a complete pass .*complete: 1, 2"):
        stored_drive(mimo_file, 3)  # the partial pass is never exported
    done = export_drive(mimo_file, "rpc3", tmp_path / "dof.drv", pass_index=1, units="mm")
    assert done.channel_units == ("mm", "mm", "rad") and done.channels == ("x", "y", "yaw")
    reader = ReadRPC(tmp_path / "dof.drv")
    reader.import_rpc_data_from_file()
    capsys.readouterr()
    headers, data = reader.get_headers(), reader.get_data()
    assert int(headers["CHANNELS"]) == 3 and headers["SHAKETEST.PASS"] == "1"
    assert [headers[f"UNITS.CHAN_{k}"] for k in (1, 2, 3)] == ["mm", "mm", "rad"]
    assert [headers[f"DESC.CHAN_{k}"] for k in (1, 2, 3)] == ["drive_x", "drive_y", "drive_yaw"]
    np.testing.assert_array_equal(data[:5000].astype(np.float32),
                                  _dof_drive(1, 1e3).astype(np.float32))
    csv = export_drive(mimo_file, "csv", tmp_path / "dof.csv").path
    assert "time [s],x [m],y [m],yaw [rad]\n" in csv.read_text()
    header = csv.read_text().splitlines().index("time [s],x [m],y [m],yaw [rad]")
    table = np.loadtxt(csv, delimiter=",", comments="#", skiprows=header + 1)
    np.testing.assert_allclose(table[:, 1:], _dof_drive(2), rtol=1e-8, atol=1e-12)
    mat = loadmat(export_drive(mimo_file, "mat", tmp_path / "dof.mat").path)
    np.testing.assert_array_equal(mat["drive"], _dof_drive(2))
    assert [str(u[0]) for u in mat["units"][0]] == ["m", "m", "rad"]
    assert [str(c[0]) for c in mat["channels"][0]] == ["x", "y", "yaw"]
