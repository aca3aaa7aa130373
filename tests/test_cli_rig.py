"""`shaketest rig serve|check|clear|import`, and the simulated table over the rig (same
numbers)."""

import json
import os
import select
import signal
import subprocess
import sys

import numpy as np
import pytest
from cli_helpers import run_cli
from fake_backend import FakeBackend, smooth_drive
from rig_helpers import TOKEN, WAIT, client, running_emulator, wait_until, write_drive_artifact

from shaketest.artifacts import read_artifact
from shaketest.backends.auth import TOKEN_ENV
from shaketest.backends.interface import play_drive

STARTUP = 180.0  # s: a fresh interpreter importing numpy/scipy/numba and loading the cache
# (or compiling the kernels, about 10 s on an idle machine, when the cache is cold: a fresh clone)
STOPPING = 60.0  # s: bound on a serving rig closing and exiting after Ctrl-C on a loaded machine


def unwrapped(text: str) -> str:
    """Console output with its line breaks and table rules undone (rich wraps long lines)."""
    return " ".join(text.replace("│", " ").split())

def test_rig_check_prints_the_declaration(monkeypatch, capsys):
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    with running_emulator() as emu:
        code, out, _ = run_cli(["rig", "check", emu.url, "--json", "--timeout", "1"], capsys)
        assert code == 0
        report = json.loads(out)
        assert report["declaration"]["limits"] == FakeBackend().info.limits.as_dict()
        assert report["declaration"]["fs"] == 1000.0
        assert report["zero_frame_samples"] == 100
        assert set(report["zero_frame_peaks"]) == {"acceleration", "displacement", "velocity"}
        code, out, _ = run_cli(["rig", "check", emu.url], capsys)
        assert code == 0 and "±50 mm" in out and "±6 g" in out and "acceleration" in out


def test_rig_check_with_a_wrong_token_fails_with_one_line(monkeypatch, capsys):
    monkeypatch.setenv(TOKEN_ENV, "9e4b0d27c1f3a85e6d2c7b19f0a4e3d5")  # strong, but not the rig's
    with running_emulator() as emu:
        code, _, err = run_cli(["rig", "check", emu.url, "--timeout", "1"], capsys)
    assert code == 3 and err.startswith("error: ") and "AUTH_FAILED" in err
    assert err.count("\n") == 1


def test_rig_check_prints_the_interlocks_and_the_acceleration_noise(monkeypatch, capsys):
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    with running_emulator() as emu:
        code, out, _ = run_cli(["rig", "check", emu.url], capsys)
        out = unwrapped(out)
        assert code == 0
        assert "protocol v2" in out and "every message authenticated" in out
        for row in ("interlock: displacement ±52.5 mm", "interlock: tracking error ±10 mm",
                    "interlock: high frequency acceleration RMS 1.2 g", "acceleration noise"):
            assert row in out, row  # defaults: 1.05 x stroke, 0.2 x stroke, 0.2 x 6 g
        code, out, _ = run_cli(["rig", "check", emu.url, "--json"], capsys)
        decl = json.loads(out)["declaration"]
        assert code == 0 and decl["interlocks"]["tracking_error"] == pytest.approx(0.01)
        assert decl["acceleration_noise"] == 0.0
        assert decl["drive_channels"] == [["displacement", "m"]]
        assert wait_until(lambda: not emu.busy)


def test_rig_clear_lifts_the_latch_the_emulator_set(tmp_path, capsys):
    latch = tmp_path / "latch.json"
    with running_emulator(latch_file=str(latch)) as emu:
        emu.set_latch("ramp-down failed (test)")
        assert latch.exists() and emu.latch["reason"] == "ramp-down failed (test)"
        code, out, _ = run_cli(["rig", "clear", "--latch-file", latch], capsys)
        assert code == 0 and "ramp-down failed (test)" in unwrapped(out)
        assert not latch.exists() and emu.latch is None  # the running rig sees it cleared
    code, out, _ = run_cli(["rig", "clear", "--latch-file", latch], capsys)
    assert code == 0 and "no latch" in unwrapped(out)


def test_rig_check_refuses_a_bad_url(monkeypatch, capsys):
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    code, _, err = run_cli(["rig", "check", "tcp://x:1"], capsys)
    assert code == 2 and "rig://HOST:PORT" in err


def test_rig_serve_refuses_a_public_interface(monkeypatch, capsys):
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    code, _, err = run_cli(["rig", "serve", "--host", "0.0.0.0", "--port", "0"], capsys)
    assert code == 2 and "--allow-remote" in err


def test_rig_import_writes_a_pretest_artifact(tmp_path, capsys):
    drive = smooth_drive(0.2, peak=0.001)
    drive_path = write_drive_artifact(tmp_path / "drive.h5", drive)
    rows = np.column_stack([drive.time, np.zeros(drive.npts), drive.data * 1e3])
    csv = tmp_path / "export.csv"
    np.savetxt(csv, rows, fmt="%.17g", delimiter=",", comments="",
               header="time_s,acceleration_g,displacement_mm")
    out_path = tmp_path / "pretest.h5"
    code, out, _ = run_cli(["rig", "import", str(csv), "--drive", str(drive_path),
                            "--output", str(out_path), "--json"], capsys)
    assert code == 0 and json.loads(out)["channels"] == ["acceleration", "displacement"]
    art = read_artifact(out_path, kind="pretest")
    np.testing.assert_allclose(art.array("response/displacement"), drive.data, rtol=1e-15)


@pytest.mark.parametrize("preset", ["paper", "lab"])
def test_simulated_table_over_the_rig_gives_the_same_numbers(preset):
    from shaketest.backends.sim import SimBackend

    drive = smooth_drive(4.0, peak=0.01)
    local = SimBackend(preset, "backstepping", seed=3)
    local.open()
    expected = play_drive(local, drive, frame_samples=1500)
    with running_emulator(SimBackend(preset, "backstepping", seed=3),
                          heartbeat_timeout=WAIT) as emu, client(emu, timeout=WAIT) as rig:
        measured = play_drive(rig, drive, frame_samples=1500)
        assert rig.info.channels == local.info.channels
        assert rig.info.limits == local.info.limits
        assert rig.info.provenance["plant"] == preset and rig.info.provenance["seed"] == 3
    for name, data in expected.channels.items():
        assert np.array_equal(measured.channels[name], data), name
    assert emu.at_rest and emu.backend.at_rest


def test_rig_serve_runs_the_simulator_and_stops_cleanly_on_ctrl_c(tmp_path, sigint):
    token_file = tmp_path / "rig.token"
    token_file.write_text(TOKEN.decode() + "\n")
    token_file.chmod(0o600)
    env = {k: v for k, v in os.environ.items() if not k.startswith("SHAKETEST_RIG")}
    # the child sets its own SIGINT disposition: started from a shell that ignores SIGINT (a
    # background job, nohup) it would inherit SIG_IGN and never see the Ctrl-C
    proc = subprocess.Popen([sys.executable, "-m", "shaketest.cli.main", "rig", "serve",
                             "--port", "0", "--plant", "linear", "--token-file",
                             str(token_file), "--latch-file", str(tmp_path / "latch.json")],
                            stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert select.select([proc.stderr], [], [], STARTUP)[0], "rig serve did not start"
        first = proc.stderr.readline()
        assert "listening on rig://127.0.0.1:" in first
        port = int(first.rsplit(":", 1)[1])
        with client(("127.0.0.1", port), timeout=WAIT) as rig:
            assert rig.info.name.endswith("(sim:linear/backstepping)")
            assert rig.play(np.zeros(50)).npts == 50
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=STOPPING)
        assert proc.returncode == 0
        assert "stopped after 1 sessions and 1 frames; table at rest: True" in err
    finally:
        proc.kill()
        proc.wait(WAIT)


def test_rig_check_prints_the_channels_and_per_channel_limits_of_a_multi_axis_rig(
        monkeypatch, capsys):
    from shaketest.backends.multiaxis_table import MultiAxisTable

    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    with running_emulator(MultiAxisTable("3dof")) as emu:
        code, out, _ = run_cli(["rig", "check", emu.url], capsys)
        text = unwrapped(out)
        assert code == 0 and "protocol v3" in text
        for row in ("x: stroke ±50 mm", "y: force ±44.4 kN", "yaw: stroke ±0.02 rad",
                    "yaw: moving mass 96 kg·m²", "yaw: force ±53.28 kN·m",
                    "drive channels x (m), y (m), yaw (rad)", "yaw.acceleration rad/s^2",
                    "act.x1.force N"):
            assert row in text, row
        # the rig frees its one session slot on its own thread after the client leaves
        assert wait_until(lambda: not emu.busy)
        code, out, _ = run_cli(["rig", "check", emu.url, "--json"], capsys)
        report = json.loads(out)
        assert report["declaration"]["limits"]["stroke"] == [0.05, 0.05, 0.02]
        assert report["zero_frame_peaks"]["yaw.displacement"] < 1e-6
        assert wait_until(lambda: not emu.busy)


def test_rig_serve_serves_a_multi_axis_preset(tmp_path):
    from serve_helpers import ANSWER, Rig

    served = Rig(tmp_path, plant="biaxial")  # its stderr read by a thread: no line is missed
    try:
        with client(("127.0.0.1", served.port), timeout=STARTUP) as rig:
            assert rig.info.drive_channels == ("x", "y")
            response = rig.play(np.zeros((50, 2)))
            assert response.npts == 50 and "y.acceleration" in response.channels
        served.proc.send_signal(signal.SIGINT)
        served.wait_for("stopped after", ANSWER)
        assert served.proc.wait(ANSWER) == 0
        text = unwrapped("".join(served.seen))
        assert "protocol v3, drive channels x (m), y (m)" in text
        assert "stopped after 1 sessions and 1 frames; table at rest: True" in text
    finally:
        served.stop()
