"""`shaketest rig check` prints what the rig declared (interlocks and sensor noise included),
and `shaketest rig clear` is how the operator lifts the "table not safe" latch."""

import json

import pytest
from rig_helpers import TOKEN, running_emulator, wait_until

from shaketest.backends.auth import TOKEN_ENV
from shaketest.cli.main import main


@pytest.fixture(autouse=True)
def rig_token(monkeypatch):
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())


def run(argv, capsys) -> tuple[int, str, str]:
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, " ".join(out.out.split()), out.err  # unwrapped: the console breaks lines


def test_rig_check_prints_the_interlocks_and_the_acceleration_noise(capsys):
    with running_emulator() as emu:
        code, out, err = run(["rig", "check", emu.url], capsys)
        assert code == 0, err
        assert "protocol v2" in out and "every message authenticated" in out
        for row in ("interlock: displacement", "interlock: tracking error",
                    "interlock: high frequency acceleration", "acceleration noise"):
            assert row in out, row
        assert "±10 mm" in out  # tracking error default: 0.2 x the 50 mm stroke
        code, out, err = run(["rig", "check", emu.url, "--json"], capsys)  # JSON survives joining
        assert code == 0, err
        decl = json.loads(out)["declaration"]
        assert decl["interlocks"]["tracking_error"] == pytest.approx(0.01)
        assert decl["acceleration_noise"] == 0.0
        assert decl["drive_channels"] == [["displacement", "m"]]
        assert wait_until(lambda: not emu.busy)


def test_rig_clear_removes_the_latch_the_emulator_set(tmp_path, capsys):
    latch = tmp_path / "latch.json"
    with running_emulator(latch_file=str(latch)) as emu:
        emu.set_latch("ramp-down failed (test)")
        assert latch.exists() and emu.latch["reason"] == "ramp-down failed (test)"
        code, out, err = run(["rig", "clear", "--latch-file", str(latch)], capsys)
        assert code == 0, err
        assert "ramp-down failed (test)" in out and not latch.exists()
        assert emu.latch is None  # the file is the latch: the running rig sees it cleared
    code, out, _ = run(["rig", "clear", "--latch-file", str(latch)], capsys)
    assert code == 0 and "no latch" in out
