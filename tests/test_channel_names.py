"""Channel names are restricted to a safe set (docs/rig-protocol.md, "Channels"): a rig that
declares `.`, `../../evil`, `a/b` or a non-ASCII name is refused at `welcome`, before anything
is played (they became HDF5 paths: `.` lost the measurement after the drive was played, the
others nested groups); so are such columns of a response file and such axes in rig.toml."""

import json

import pytest
from rig_helpers import ScriptedRig, client, declaration

from shaketest.backends.codes import channel_name_problem
from shaketest.backends.files import declaration_example, load_declaration
from shaketest.backends.protocol import MAGIC, PREFIX, ErrorCode, MsgType, ProtocolError
from shaketest.backends.response_csv import read_response_csv
from shaketest.errors import InputError

BAD = [".", "..", "../../evil", "a/b", "/abs", "größe", "x y", "-x", "_x", "x..y", "x.",
       "1x", "x\x00", "é"]
GOOD = ["acceleration", "x.acceleration", "act.x1.force", "observer_z0", "specimen-accel",
        "Yaw.Disp"]


@pytest.mark.parametrize("name", BAD)
def test_bad_names_are_named_as_bad(name):
    assert channel_name_problem(name)


@pytest.mark.parametrize("name", GOOD)
def test_the_channels_a_table_really_has_are_good(name):
    assert channel_name_problem(name) == ""


def _send_welcome(conn, decl: dict) -> None:
    """A sealed ``welcome`` sent as built, past the sender's own checks (a rig that does not
    check what it declares)."""
    header = json.dumps({"type": "welcome", **decl}).encode()
    conn.send_raw(conn.seal_raw(PREFIX.pack(MAGIC, len(header), 0) + header))


@pytest.mark.parametrize("name", [".", "../../evil", "a/b", "größe", "x..y"])
def test_a_rig_declaring_an_unsafe_channel_name_is_refused_before_anything_is_played(name):
    decl = declaration()
    decl["response_channels"] = decl["response_channels"] + [[name, "m"]]
    rig = ScriptedRig(lambda conn: _send_welcome(conn, decl))
    try:
        backend = client(rig)
        with pytest.raises(ProtocolError) as info:
            backend.open()
        assert info.value.code is ErrorCode.BAD_VALUE and "channel name" in str(info.value)
    finally:
        rig.close()
    report = rig.received[-1]  # the client told the rig why, and sent no drive
    assert report.type is MsgType.ERROR and report.fields["code"] is ErrorCode.BAD_VALUE


def test_a_unit_that_is_not_ascii_is_refused():
    decl = declaration()
    decl["response_channels"] = decl["response_channels"] + [["torque", "N·m"]]
    rig = ScriptedRig(lambda conn: _send_welcome(conn, decl))
    try:
        with pytest.raises(ProtocolError, match="printable ASCII"):
            client(rig).open()
    finally:
        rig.close()


@pytest.mark.parametrize("column", ["a/b_m", "._m", "../../evil_m", "größe_m"])
def test_a_response_file_column_with_an_unsafe_name_is_refused(tmp_path, column):
    path = tmp_path / "response.csv"
    rows = "\n".join(f"{k / 1000:.3f},0,0,0" for k in range(10))
    path.write_text(f"time_s,acceleration_m/s^2,displacement_m,{column}\n{rows}\n",
                    encoding="utf-8")
    with pytest.raises(InputError, match="column name .* rename the column"):
        read_response_csv(path, fs=1000.0, n_samples=10)


@pytest.mark.parametrize("axis", ["a/b", "größe", ".."])
def test_rig_toml_axes_with_unsafe_names_are_refused(tmp_path, axis):
    good = (tmp_path / "good")
    good.mkdir()
    (good / "rig.toml").write_text('drive_channels = [["x", "m"], ["y", "m"]]\n'
                                   + declaration_example(), encoding="utf-8")
    assert load_declaration(good)[0].drive_channels == ("x", "y")  # the same file, good names
    (tmp_path / "rig.toml").write_text(f'drive_channels = [["{axis}", "m"], ["y", "m"]]\n'
                                       + declaration_example(), encoding="utf-8")
    with pytest.raises(InputError, match="drive_channels"):
        load_declaration(tmp_path)

