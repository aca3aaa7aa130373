"""files:DIR with several axes: (n × channels) drive CSVs, multi-column responses, per-axis
limits and interlocks, and `rig import` of a multi-column response (docs/rig-protocol.md,
"File exchange", "Several axes")."""

import threading
import time

import numpy as np
import pytest
from cli_helpers import run_cli
from files_helpers import POLL, header_value, write_marker
from rig_helpers import write_drive_artifact

from shaketest.artifacts import read_artifact
from shaketest.backends.files import FileBackend, load_declaration
from shaketest.backends.interface import PlaybackInterrupted, play_drive
from shaketest.backends.multiaxis_table import MultiAxisTable
from shaketest.errors import InputError, LimitError
from shaketest.safety.interlocks import InterlockTrip
from shaketest.signals.trace import Trace
from shaketest.signals.units import G

GIVE_UP = 120.0  # s: the operator thread's bound; a loaded machine can take many seconds a frame

FS = 1000.0
DECLARATION = """\
name = "biaxial lab table"
fs = 1000.0
drive_channels = [["x", "m"], ["y", "m"]]
moving_mass = [200.0, 200.0]
friction_force = 500.0
timeout = 5.0

[limits]
stroke = [0.05, 0.04]
velocity = 0.6
acceleration = 58.8399
force = 22200.0
"""


def lab(tmp_path, text=DECLARATION):
    (tmp_path / "rig.toml").write_text(text)
    return tmp_path


def drive(n: int = 400) -> Trace:
    t = np.arange(n) / FS
    taper = np.sin(np.pi * t / t[-1]) ** 2
    data = np.column_stack([3e-3 * taper * np.sin(2 * np.pi * 2 * t),
                            2e-3 * taper * np.sin(2 * np.pi * 4 * t)])
    return Trace(data, FS, ("m", "m"), "drive", channel_names=("x", "y"))


class BiaxialOperator(threading.Thread):
    """Reads each drive file with numpy alone, plays it on the simulated biaxial table and
    exports the response: SI columns, or g and mm (``si=False``); ``scale_y`` multiplies Y's
    displacement (an interlock test)."""

    def __init__(self, directory, frames: int, si: bool = True, scale_y: float = 1.0):
        super().__init__(daemon=True)
        self.directory, self.frames, self.si, self.scale_y = directory, frames, si, scale_y
        self.table = MultiAxisTable("biaxial")
        self.table.open()
        self.drives, self.headers = [], []

    def run(self):
        deadline = time.monotonic() + GIVE_UP
        k = 1
        while k <= self.frames and time.monotonic() < deadline:
            found = list(self.directory.glob(f"session-*/drive_{k:04d}.csv"))
            if not found:
                time.sleep(POLL)
                continue
            text = found[0].read_text()
            body = [ln for ln in text.splitlines() if not ln.startswith("#")]
            self.headers.append(body[0])
            rows = np.array([[float(c) for c in ln.split(",")] for ln in body[1:]])
            self.drives.append(rows[:, 1:])
            r = self.table.play(rows[:, 1:])
            acc, disp = (1.0, 1.0) if self.si else (1 / G, 1e3)
            cols = [rows[:, 0]]
            for axis in ("x", "y"):
                scale = self.scale_y if axis == "y" else 1.0
                cols += [r.channels[f"{axis}.acceleration"] * acc,
                         r.channels[f"{axis}.displacement"] * disp * scale]
            names = ("time_s,x.acceleration_m/s^2,x.displacement_m,y.acceleration_m/s^2,"
                     "y.displacement_m" if self.si else
                     "time_s,x.acc [g],x.disp_mm,y.acc [g],y.disp_mm")
            out = found[0].with_name(f"response_{k:04d}.csv")
            with open(out, "w") as f:
                f.write(names + "\n")
                np.savetxt(f, np.column_stack(cols), fmt="%.17g", delimiter=",")
            write_marker(out, header_value(text, "session"), k, rows.shape[0])
            k += 1


def test_a_two_axis_drive_round_trips_through_the_files(tmp_path):
    d = drive()
    operator = BiaxialOperator(lab(tmp_path), frames=2)
    operator.start()
    backend = FileBackend(tmp_path, poll=POLL, prompt=lambda _: None)
    with backend:
        got = play_drive(backend, d, frame_samples=200)
    operator.join(GIVE_UP)
    assert operator.headers == ["time_s,x_m,y_m"] * 2
    assert np.array_equal(np.vstack(operator.drives), d.data)  # 17 digits: bit for bit
    expected = MultiAxisTable("biaxial")
    with expected:
        want = expected.play(d.data)
    assert set(got.channels) == {"x.acceleration", "x.displacement", "y.acceleration",
                                 "y.displacement"}
    for name, data in got.channels.items():
        assert np.array_equal(data, want.channels[name]), name
    assert got.units["y.acceleration"] == "m/s^2"


def test_a_response_in_g_and_mm_is_read_in_si(tmp_path):
    d = drive(200)
    operator = BiaxialOperator(lab(tmp_path), frames=1, si=False)
    operator.start()
    with FileBackend(tmp_path, poll=POLL, prompt=lambda _: None) as backend:
        got = play_drive(backend, d)
    operator.join(GIVE_UP)
    with MultiAxisTable("biaxial") as table:
        want = table.play(d.data)
    for name in got.channels:
        np.testing.assert_allclose(got.channels[name], want.channels[name], rtol=1e-14,
                                   atol=1e-18)


def test_the_declaration_has_per_axis_limits_and_the_check_names_the_axis(tmp_path):
    info, _ = load_declaration(lab(tmp_path))
    assert info.drive_channels == ("x", "y") and info.limits.stroke == (0.05, 0.04)
    assert info.moving_mass == (200.0, 200.0) and info.friction_force == 500.0
    over = drive()
    over.data[:, 1] *= 22.0  # 44 mm on Y: within X's 50 mm, over Y's 40 mm
    prompts = []
    with FileBackend(tmp_path, poll=POLL, prompt=prompts.append) as backend:
        with pytest.raises(LimitError, match="y displacement 4[0-9.]+ mm exceeds 40 mm"):
            play_drive(backend, Trace(over.data, FS, "m", "drive", channel_names=("x", "y")))
        assert not list(backend.session_dir.glob("drive_*.csv"))  # nothing written


@pytest.mark.parametrize("change, message", [
    ('stroke = [0.05, 0.04]', "'stroke' has 3 values for 2 drive channels"),
    ('drive_channels = [["x", "m"], ["y", "m"]]', "'drive_channels' must list two or more"),
    ('moving_mass = [200.0, 200.0]',
     "'moving_mass' must be a positive number up to 1e\\+09, got -1"),
])
def test_a_bad_multi_axis_declaration_is_one_line_naming_the_key(tmp_path, change, message):
    bad = {"stroke = [0.05, 0.04]": "stroke = [0.05, 0.04, 0.03]",
           'drive_channels = [["x", "m"], ["y", "m"]]': 'drive_channels = [["x", "m"], '
                                                        '["y", "V"]]',
           "moving_mass = [200.0, 200.0]": "moving_mass = [200.0, -1]"}[change]
    with pytest.raises(InputError, match=message) as err:
        load_declaration(lab(tmp_path, DECLARATION.replace(change, bad)))
    assert "rig.toml" in str(err.value).splitlines()[0]


def test_each_axis_is_watched_by_its_own_interlocks(tmp_path):
    """Y's measured displacement scaled past 1.05 × its 40 mm stroke trips 'y.displacement'
    (X's 52.5 mm threshold would not have)."""
    t = np.arange(1000) / FS
    bump = 0.03 * np.sin(np.pi * t / t[-1]) ** 2  # 30 mm on Y, within its limits
    d = Trace(np.column_stack([np.zeros_like(t), bump]), FS, "m", "drive",
              channel_names=("x", "y"))
    operator = BiaxialOperator(lab(tmp_path), frames=1, scale_y=1.5)  # ~45 mm "measured"
    operator.start()
    with FileBackend(tmp_path, poll=POLL, prompt=lambda _: None) as backend:
        with pytest.raises(PlaybackInterrupted) as stop:
            play_drive(backend, d)
    operator.join(GIVE_UP)
    trip = stop.value.__cause__
    assert isinstance(trip, InterlockTrip) and trip.detector == "y.displacement"
    assert trip.limit == pytest.approx(1.05 * 0.04) and trip.units == "m"


def test_rig_import_of_a_multi_column_response(tmp_path, capsys):
    d = drive(300)
    drive_path = write_drive_artifact(tmp_path / "drive.h5", d)
    with MultiAxisTable("biaxial") as table:
        r = table.play(d.data)
    csv = tmp_path / "export.csv"
    cols = [d.time] + [r.channels[f"{a}.{q}"] for a in ("x", "y")
                       for q in ("acceleration", "displacement", "velocity")]
    np.savetxt(csv, np.column_stack(cols), fmt="%.17g", delimiter=",", comments="",
               header="time_s," + ",".join(f"{a}.{q}_{u}" for a in ("x", "y") for q, u in
                                            (("acc", "m/s^2"), ("disp", "m"), ("vel", "m/s"))))
    out = tmp_path / "pretest.h5"
    code, text, _ = run_cli(["rig", "import", str(csv), "--drive", str(drive_path),
                             "--output", str(out)], capsys)
    assert code == 0 and "300 samples" in text and "y.acceleration" in text
    art = read_artifact(out, kind="pretest")
    assert art.array("drive").shape == (300, 2)
    for name in ("x.acceleration", "y.displacement", "y.velocity"):
        assert np.array_equal(art.array(f"response/{name}"), r.channels[name]), name
    assert art.datasets["response/y.velocity"].units == "m/s"
    missing = tmp_path / "no_y.csv"
    missing.write_text("time_s,x.acc_m/s^2,x.disp_m\n0,0,0\n0.001,0,0\n")
    code, _, err = run_cli(["rig", "import", str(missing), "--drive", str(drive_path),
                            "--output", str(tmp_path / "no.h5")], capsys)
    assert code == 2 and "needs a 'y.displacement' column" in err
    assert not (tmp_path / "no.h5").exists()


def test_a_multi_column_drive_csv_reads_back_bit_for_bit(tmp_path):
    from shaketest.backends.response_csv import read_drive_csv, write_drive_csv

    d = drive(250)
    data = np.column_stack([d.data, 1e-3 * d.data[:, 0]])  # yaw in rad
    path = write_drive_csv(tmp_path / "d.csv", data, FS, ["a note"],
                           channels=[("x", "m"), ("y", "m"), ("yaw", "rad")])
    assert "time_s,x_m,y_m,yaw_rad" in path.read_text().splitlines()
    back = read_drive_csv(path)
    assert back.fs == FS and back.channels == ("x", "y", "yaw")
    assert back.channel_units == ("m", "m", "rad") and np.array_equal(back.data, data)
    mm = tmp_path / "mm.csv"
    mm.write_text("# fs_hz = 1000\nx_mm,y_mm\n1,2\n3,4\n")
    assert np.array_equal(read_drive_csv(mm).data, [[1e-3, 2e-3], [3e-3, 4e-3]])
    with pytest.raises(InputError, match="drop --units"):
        read_drive_csv(mm, units="mm")
