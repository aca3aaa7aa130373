"""Huge finite numbers are refused before any arithmetic can overflow (issue: a sample of 1e308
made the limit check's continuation compute inf − inf = NaN, which is never above a limit, so
the drive was played): the limit check, `shaketest play`, the rig's frames, rig.toml and plant
files."""

import json

import numpy as np
import pytest
from cli_helpers import run_cli
from rig_helpers import TIMEOUT, authenticated, drive_fields, running_emulator

from shaketest.backends.files import declaration_example, load_declaration
from shaketest.backends.protocol import MAGIC, PREFIX, ErrorCode, MsgType
from shaketest.errors import InputError, LimitError, PresetError
from shaketest.plant.paper import paper_limits, paper_moving_mass
from shaketest.plant.presets import load_preset
from shaketest.safety.limits import (
    AT_REST,
    LARGEST_COMMAND,
    TableLimits,
    drive_exceedances,
    require_within_limits,
)
from shaketest.signals.trace import Trace

FS = 1000.0


@pytest.mark.parametrize("value", [1e306, 1e308, -1e308, 1.7e308])
@pytest.mark.parametrize("where", [0, 1000, 1999])
def test_a_huge_sample_is_refused_on_its_own_value(value, where):
    x = np.zeros(2000)
    x[where] = value
    found = drive_exceedances(Trace(x, FS, "m", "drive"), paper_limits(), paper_moving_mass(),
                              held=AT_REST)
    assert [e.quantity for e in found] == ["displacement"]
    assert found[0].peak == abs(value) and found[0].time == pytest.approx(where / FS)
    with pytest.raises(LimitError, match="displacement .* exceeds (0.05 m|50 mm)"):
        require_within_limits(Trace(x, FS, "m", "drive"), paper_limits(), paper_moving_mass())


def test_below_the_bound_the_reconstruction_still_judges_every_quantity():
    x = np.zeros(2000)
    x[1000] = LARGEST_COMMAND / 10  # computed, not short-cut: all four quantities exceed
    found = drive_exceedances(Trace(x, FS, "m", "drive"), paper_limits(), paper_moving_mass())
    assert {e.quantity for e in found} == {"displacement", "velocity", "acceleration", "force"}
    assert all(np.isfinite(e.peak) for e in found)


def test_limits_and_masses_the_arithmetic_cannot_take_are_refused():
    drive = Trace(np.zeros(100), FS, "m", "drive")
    with pytest.raises(InputError, match="moving mass"):
        drive_exceedances(drive, paper_limits(), 1e300)
    with pytest.raises(InputError, match="held commands"):
        drive_exceedances(drive, paper_limits(), 100.0, held=np.full(64, 1e300))


def test_play_refuses_the_csv_with_a_1e308_row_before_anything_moves(tmp_path, capsys):
    csv = tmp_path / "huge.csv"
    csv.write_text("time_s,displacement_m\n" + "".join(f"{k / FS:.3f},0\n" for k in range(1999))
                   + "1.999,1e308\n")
    out = tmp_path / "out.h5"
    code, _, err = run_cli(["play", csv, "--output", out], capsys)
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "displacement 1e+308 m exceeds 0.05 m" in lines[0]
    assert not out.exists() and not list(tmp_path.glob("*.h5*"))


def test_the_rig_refuses_a_frame_with_a_1e308_sample_before_its_limit_check():
    with running_emulator() as emu:
        conn, _ = authenticated(emu.address)
        header = json.dumps({"type": "drive", **drive_fields(1, 3)}).encode()
        payload = np.array([0.0, 1e308, 0.0]).astype("<f8").tobytes()
        conn.send_raw(conn.seal_raw(PREFIX.pack(MAGIC, len(header), len(payload)) + header
                                    + payload))
        reply = conn.recv(TIMEOUT)
        assert reply.type is MsgType.ERROR and reply.fields["code"] is ErrorCode.BAD_VALUE
        assert "beyond 1e+09" in reply.fields["message"]
        assert emu.frames_played == 0 and emu.at_rest
        conn.close()


def test_a_huge_response_sample_is_refused_by_the_decoder():
    from shaketest.backends.protocol import ProtocolError, decode_body, encode

    with pytest.raises(ProtocolError) as info:
        encode(MsgType.RESPONSE, {"seq": 1, "n_samples": 2, "n_channels": 1}, [0.0, 1e300])
    assert info.value.code is ErrorCode.BAD_VALUE
    header = json.dumps({"type": "response", "seq": 1, "n_samples": 2, "n_channels": 1})
    with pytest.raises(ProtocolError) as info:
        decode_body(header.encode(), np.array([0.0, 1e300]).astype("<f8").tobytes(), True)
    assert info.value.code is ErrorCode.BAD_VALUE


@pytest.mark.parametrize("old, new", [("stroke = 0.05", "stroke = 1e308"),
                                      ("moving_mass = 200.0", "moving_mass = 1e300"),
                                      ("fs = 1000.0", "fs = 1e12")])
def test_rig_toml_with_a_huge_value_is_refused(tmp_path, old, new):
    text = declaration_example()
    assert old in text
    (tmp_path / "rig.toml").write_text(text.replace(old, new))
    with pytest.raises(InputError, match=new.split(" = ")[0]):
        load_declaration(tmp_path)


def test_a_plant_file_with_a_huge_stroke_is_refused(tmp_path):
    plant = tmp_path / "huge.toml"
    plant.write_text('base = "paper"\n[limits]\nstroke = 1e308\n')
    with pytest.raises(PresetError, match="limits.stroke.*at most 1e\\+12"):
        load_preset(str(plant))


def test_table_limits_of_inf_still_mean_no_limit():
    x = np.sin(np.linspace(0, 2 * np.pi, 2000)) * 0.01
    limits = TableLimits(0.05, np.inf, np.inf, np.inf)
    assert drive_exceedances(Trace(x, FS, "m", "drive"), limits, 100.0) == []


@pytest.mark.parametrize("cell, column", [("1e308", "displacement"), ("1e308", "time"),
                                          ("1e307", "acceleration")])
def test_a_response_file_with_a_huge_value_is_refused(tmp_path, cell, column):
    from shaketest.backends.response_csv import read_response_csv

    rows = [[f"{k / FS:.3f}", "0", "0"] for k in range(10)]
    rows[5][["time", "acceleration", "displacement"].index(column)] = cell
    path = tmp_path / "response.csv"
    path.write_text("time_s,acceleration_g,displacement_m\n"
                    + "".join(",".join(r) + "\n" for r in rows))
    with pytest.raises(InputError, match=f"column '{column}' has a value of magnitude"):
        read_response_csv(path, fs=FS, n_samples=10)
