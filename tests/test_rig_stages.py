"""Stages against the emulator over loopback give the same numbers as the in-process simulator
(same plant, controller, seed), and an iterate run cut by a rig fault or Ctrl-C keeps every
measured frame and resumes to the same result."""

import json
import os
import select
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rig_helpers import (
    CONTROLLER,
    PLANT,
    SEED,
    TOKEN,
    WAIT,
    FlakyTable,
    running_emulator,
    sigint_raises_keyboard_interrupt,
)

from shaketest.artifacts import read_artifact
from shaketest.backends.auth import TOKEN_ENV
from shaketest.backends.sim import SimBackend
from shaketest.cli.main import main

ITERATIONS = "2"  # for the fault tests; the same-numbers test runs the default 5
STARTUP = 180.0  # s for an emulator subprocess to start (imports; a cold cache compiles)
TESTS = Path(__file__).resolve().parent
VOLATILE = {"artifact", "backend", "backend_name"}  # where a run's output names its table


@pytest.fixture(autouse=True)
def rig_token(monkeypatch):
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())


def cli(argv, capsys) -> tuple[int, dict, str]:
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, (json.loads(out.out) if code == 0 else {}), out.err


def stable(obj):
    """A command's JSON output without the fields that name the table or the file."""
    if isinstance(obj, dict):
        return {k: stable(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [stable(v) for v in obj]
    return obj


def assert_same_datasets(path_a, path_b, kind, allow_incomplete=False):
    a = read_artifact(path_a, kind, allow_incomplete=allow_incomplete)
    b = read_artifact(path_b, kind, allow_incomplete=allow_incomplete)
    assert a.datasets.keys() == b.datasets.keys()
    for key in a.datasets:
        assert a.datasets[key].units == b.datasets[key].units, key
        assert np.array_equal(a.array(key), b.array(key)), key
    return a, b


def both(argv, tmp_path, capsys, emu):
    """Run ``argv`` in-process and over the rig; return (outputs, paths)."""
    sim, rig = tmp_path / "sim.h5", tmp_path / "rig.h5"
    code_s, out_s, err_s = cli([*argv, "--output", str(sim), "--json"], capsys)
    code_r, out_r, err_r = cli([*argv, "--backend", emu.url, "--output", str(rig), "--json"],
                               capsys)
    assert code_s == 0, err_s
    assert code_r == 0, err_r
    return (out_s, out_r), (sim, rig)


def test_sine_over_the_rig_gives_the_same_numbers(tmp_path, capsys):
    with running_emulator(SimBackend(PLANT, CONTROLLER, SEED), heartbeat_timeout=WAIT) as emu:
        (out_s, out_r), (sim, rig) = both(["sine", "--freq", "2", "--amplitude", "0.2",
                                           "--plant", PLANT, "--controller", CONTROLLER],
                                          tmp_path, capsys, emu)
    assert stable(out_s) == stable(out_r) and out_r["backend"].startswith("rig://")
    assert_same_datasets(sim, rig, "sine")
    assert emu.at_rest and emu.backend.at_rest


def test_identify_over_the_rig_gives_the_same_numbers(tmp_path, capsys):
    with running_emulator(SimBackend(PLANT, CONTROLLER, SEED), heartbeat_timeout=WAIT) as emu:
        (out_s, out_r), (sim, rig) = both(["identify", "--plant", PLANT, "--controller",
                                           CONTROLLER, "--seed", str(SEED)],
                                          tmp_path, capsys, emu)
    assert stable(out_s) == stable(out_r)
    assert "model_deviation" in out_r  # the emulator's table is known to be the simulator
    assert_same_datasets(sim, rig, "impedance")
    assert_same_datasets(tmp_path / "sim-pretest.h5", tmp_path / "rig-pretest.h5", "pretest")


ELCENTRO = ["iterate", "--record", "elcentro", "--pga", "0.26", "--plant", PLANT,
            "--controller", CONTROLLER]
ITERATE = [*ELCENTRO, "--iterations", ITERATIONS]


def test_iterate_over_the_rig_gives_the_same_numbers(tmp_path, capsys):
    with running_emulator(SimBackend(PLANT, CONTROLLER, SEED), heartbeat_timeout=WAIT) as emu:
        (out_s, out_r), (sim, rig) = both(ELCENTRO, tmp_path, capsys, emu)
    assert len(out_r["iterations"]) == 5
    assert stable(out_s) == stable(out_r)
    assert_same_datasets(sim, rig, "iterate")
    assert emu.at_rest and emu.backend.at_rest


@pytest.mark.parametrize("mode", ["fail", "ctrl-c"])
def test_iterate_interrupted_on_the_rig_keeps_every_frame_and_resumes(tmp_path, capsys, mode,
                                                                       sigint):
    whole = tmp_path / "whole.h5"
    with running_emulator(SimBackend(PLANT, CONTROLLER, SEED), heartbeat_timeout=WAIT) as emu:
        code, _, err = cli([*ITERATE, "--backend", emu.url, "--output", str(whole), "--json"],
                           capsys)
        assert code == 0, err
        total = emu.frames_played
    flaky = FlakyTable(fault_at=total - 2, mode=mode)  # two frames before the end: last pass
    cut = tmp_path / "cut.h5"
    with sigint_raises_keyboard_interrupt(), running_emulator(flaky, heartbeat_timeout=WAIT) \
            as emu:
        url = emu.url
        code, _, err = cli([*ITERATE, "--backend", url, "--output", str(cut), "--json"],
                           capsys)
        error = err.strip().splitlines()[-1]  # after the live progress lines
        assert code == 3 and error.startswith("error: playback stopped after")
        assert ("servo-valve fault" if mode == "fail" else "interrupted by user") in error
        assert "continue with --resume" in error
        assert emu.at_rest and flaky.at_rest
        art = read_artifact(cut, "iterate", allow_incomplete=True)
        assert art.status == "incomplete" and art.attrs["incomplete_reason"]
        first, last = art.attrs["iterations"][0], art.attrs["iterations"][-1]
        assert first["complete"] and not last["complete"]
        frames_kept = last["frames_done"]
        assert frames_kept >= 1
        whole_art = read_artifact(whole, "iterate")
        passes = sorted({k.split("/")[1] for k in art.keys_under("iterations")})
        for key in art.keys_under(f"iterations/{passes[-1]}/response"):  # the cut pass
            kept = art.array(key)
            assert kept.size > 0 and np.array_equal(kept, whole_art.array(key)[:kept.size]), key
        for key in art.keys_under(f"iterations/{passes[0]}"):  # the complete pass
            assert np.array_equal(art.array(key), whole_art.array(key)), key
        code, _, err = cli([*ITERATE, "--backend", url, "--resume", str(cut), "--json"],
                           capsys)
        assert code == 0, err
    assert_same_datasets(whole, cut, "iterate")


EMULATOR = """
import sys
sys.path.insert(0, {tests!r})
from rig_helpers import TOKEN, FlakyTable
from shaketest.backends.emulator import EmulatorConfig, RigEmulator
emu = RigEmulator(FlakyTable({fault_at}, {mode!r}), TOKEN, EmulatorConfig(port={port})).start()
print(emu.url, flush=True)
emu.serve_forever()
"""


def start_emulator(port: int, fault_at: int, mode: str) -> subprocess.Popen:
    code = EMULATOR.format(tests=str(TESTS), fault_at=fault_at, mode=mode, port=port)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            env=env)
    assert select.select([proc.stdout], [], [], STARTUP)[0], "emulator did not start"
    assert proc.stdout.readline().strip() == f"rig://127.0.0.1:{port}"
    return proc


def test_iterate_survives_the_emulator_process_dying_mid_pass(tmp_path, capsys):
    whole = tmp_path / "whole.h5"
    with running_emulator(SimBackend(PLANT, CONTROLLER, SEED), heartbeat_timeout=WAIT) as emu:
        assert cli([*ITERATE, "--backend", emu.url, "--output", str(whole), "--json"],
                   capsys)[0] == 0
        total = emu.frames_played
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]
    url, cut = f"rig://127.0.0.1:{port}", tmp_path / "cut.h5"
    dying = start_emulator(port, fault_at=total - 2, mode="exit")
    try:
        code, _, err = cli([*ITERATE, "--backend", url, "--output", str(cut), "--json"], capsys)
        assert dying.wait(WAIT) == FlakyTable.EXIT_CODE
    finally:
        dying.kill()
    error = err.strip().splitlines()[-1]
    assert code == 3 and "connection" in error and "continue with --resume" in error
    art = read_artifact(cut, "iterate", allow_incomplete=True)
    assert art.status == "incomplete" and art.attrs["iterations"][0]["complete"]
    healthy = start_emulator(port, fault_at=0, mode="none")
    try:
        code, _, err = cli([*ITERATE, "--backend", url, "--resume", str(cut), "--json"],
                           capsys)
        assert code == 0, err
    finally:
        healthy.kill()
        healthy.wait(WAIT)
    assert_same_datasets(whole, cut, "iterate")
