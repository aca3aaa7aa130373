"""Rig protocol 3: a multi-axis table served over loopback (docs/rig-protocol.md,
"Multi-channel tables, version 3")."""

from __future__ import annotations

import numpy as np
import pytest
from rig_helpers import TIMEOUT, TOKEN, client, raw_connection, running_emulator

from shaketest.backends.auth import client_mac, new_nonce, session_keys
from shaketest.backends.codes import ErrorCode, MsgType, ProtocolError
from shaketest.backends.declaration import adopt
from shaketest.backends.interface import play_drive
from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
from shaketest.backends.multiaxis_table import MultiAxisTable, served_channels
from shaketest.errors import LimitError
from shaketest.signals.trace import Trace

FS = 1000.0


def two_axis_drive(n: int = 300) -> np.ndarray:
    """(n × 2) smooth drive from rest: 2 mm on X at 3 Hz, 1 mm on Y at 5 Hz, cosine-tapered."""
    t = np.arange(n) / FS
    taper = np.sin(np.pi * t / t[-1]) ** 2
    return np.column_stack([2e-3 * taper * np.sin(2 * np.pi * 3 * t),
                            1e-3 * taper * np.sin(2 * np.pi * 5 * t)])


def v3_session(emu):
    """A raw, sealed protocol-3 connection through the handshake, and the declaration."""
    conn = raw_connection(emu.address)
    conn.send(MsgType.HELLO, {"protocol": 3, "client": "raw v3 client"})
    challenge = conn.recv(TIMEOUT).fields
    assert challenge["protocol"] == 3
    cn = new_nonce()
    conn.send(MsgType.AUTH, {"client_nonce": cn,
                             "mac": client_mac(TOKEN, challenge["nonce"], cn, 3)})
    to_rig, to_client = session_keys(TOKEN, challenge["nonce"], cn, 3)
    conn.seal(send_key=to_rig, recv_key=to_client)
    welcome = conn.recv(TIMEOUT)
    assert welcome.type is MsgType.WELCOME
    return conn, welcome.fields


def test_the_emulator_plays_a_two_axis_drive_bit_identical_to_in_process():
    drive = two_axis_drive()
    local = MultiAxisSimBackend("biaxial", "backstepping", 0)
    with local:
        expected = local.play(drive)
    with running_emulator(MultiAxisTable("biaxial", "backstepping", 0)) as emu:
        with client(emu) as rig:
            info = rig.info
            got = play_drive(rig, Trace(drive, FS, ("m", "m"), "drive",
                                        channel_names=("x", "y")), frame_samples=128)
    assert info.drive_channels == ("x", "y")
    assert info.provenance["protocol"] == 3
    assert info.limits.stroke == (0.05, 0.05) and info.moving_mass == (200.0, 200.0)
    names = served_channels(expected.names, ("x", "y"), ("x", "y"))
    assert list(got.channels) == names and "y.acceleration" in names
    for name in names:  # bit for bit, across three frames
        assert np.array_equal(got.channels[name], expected[name]), name
    assert np.max(np.abs(got.channels["x.displacement"])) > 1e-3  # the table moved


def test_3dof_declares_yaw_in_rad_with_its_inertia_and_torque():
    drive = np.column_stack([two_axis_drive(200), 1e-3 * two_axis_drive(200)[:, 0]])
    with MultiAxisTable("3dof") as local:
        expected = local.play(drive)
    with running_emulator(MultiAxisTable("3dof")) as emu:
        with client(emu) as rig:
            info, decl = rig.info, rig._decl
            got = rig.play(drive)
    for name, data in expected.channels.items():  # yaw included, bit for bit
        assert np.array_equal(got.channels[name], data), name
    assert decl["drive_channels"] == [("x", "m"), ("y", "m"), ("yaw", "rad")]
    assert info.channels["yaw.acceleration"] == "rad/s^2"
    assert info.limits.stroke[2] == 0.02 and info.moving_mass[2] == 96.0
    assert info.friction_force[2] == 0.0 and len(info.channels) <= 32


def test_a_frame_with_the_wrong_channel_count_is_refused_before_anything_moves():
    table = MultiAxisTable("biaxial")
    with running_emulator(table) as emu:
        conn, decl = v3_session(emu)
        assert len(decl["drive_channels"]) == 2
        conn.send(MsgType.DRIVE, {"seq": 1, "n_samples": 4, "n_channels": 1}, np.zeros(4))
        reply = conn.recv(TIMEOUT)
        conn.close()
        assert reply.fields["code"] is ErrorCode.BAD_VALUE and reply.fields["fatal"]
        assert "has 1 channels, the declaration has 2" in reply.fields["message"]
        assert emu.frames_played == 0 and emu.at_rest


def test_the_client_refuses_a_wrong_shape_before_sending():
    with running_emulator(MultiAxisTable("biaxial")) as emu:
        with client(emu) as rig:
            with pytest.raises(Exception, match="n × 2 \\(x, y\\)"):
                rig.play(np.zeros(10))
        assert emu.frames_played == 0


def test_a_drive_over_one_axis_limit_is_refused_by_the_client_naming_the_axis():
    drive = two_axis_drive()
    drive[:, 1] *= 60.0  # 60 mm peak on Y, over its 50 mm stroke
    with running_emulator(MultiAxisTable("biaxial")) as emu:
        with client(emu) as rig:
            with pytest.raises(LimitError, match="y displacement"):
                play_drive(rig, Trace(drive, FS, "m", "drive", channel_names=("x", "y")))
        assert emu.frames_played == 0


def test_the_rig_refuses_a_frame_its_actuators_cannot_take():
    """X and yaw each within their declared limits, an actuator beyond its stroke: the rig's
    own check (per actuator) refuses it, not fatal, nothing moves."""
    n = 400
    t = np.arange(n) / FS
    taper = np.sin(np.pi * t / t[-1]) ** 2
    drive = np.column_stack([0.04 * taper, np.zeros(n), 0.018 * taper])  # 40 mm + 0.6 m·18 mrad
    with running_emulator(MultiAxisTable("3dof")) as emu:
        conn, _ = v3_session(emu)
        conn.send(MsgType.DRIVE, {"seq": 1, "n_samples": n, "n_channels": 3}, drive.T)
        reply = conn.recv(TIMEOUT * 4)
        assert reply.fields["code"] is ErrorCode.LIMIT_EXCEEDED and not reply.fields["fatal"]
        assert "actuator" in reply.fields["message"]
        conn.send(MsgType.DRIVE, {"seq": 1, "n_samples": 4, "n_channels": 3}, np.zeros((3, 4)))
        assert conn.recv(TIMEOUT * 4).type is MsgType.RESPONSE  # seq 1 was not used up
        conn.close()


def test_a_v2_client_is_refused_by_a_multi_channel_rig_at_hello():
    with running_emulator(MultiAxisTable("biaxial")) as emu:
        conn = raw_connection(emu.address)
        conn.send(MsgType.HELLO, {"protocol": 2, "client": "a v2 client"})
        reply = conn.recv(TIMEOUT)
        conn.close()
    assert reply.fields["code"] is ErrorCode.UNSUPPORTED_VERSION and not reply.sealed
    assert reply.fields["x_versions"] == [3]
    assert "client speaks protocol 2, this rig speaks 3" in reply.fields["message"]


def test_a_version_rewritten_on_the_path_fails_authentication():
    """The version is bound into the proof: v2 labels against a v3 rig are AUTH_FAILED."""
    with running_emulator(MultiAxisTable("biaxial")) as emu:
        conn = raw_connection(emu.address)
        conn.send(MsgType.HELLO, {"protocol": 3, "client": "raw"})
        nonce = conn.recv(TIMEOUT).fields["nonce"]
        cn = new_nonce()
        conn.send(MsgType.AUTH, {"client_nonce": cn, "mac": client_mac(TOKEN, nonce, cn, 2)})
        reply = conn.recv(TIMEOUT)
        conn.close()
    assert reply.fields["code"] is ErrorCode.AUTH_FAILED


def _v3_declaration(**changes):
    from shaketest.backends.declaration import declare

    info = MultiAxisTable("biaxial").info
    decl = declare(info, "s", heartbeat_timeout=1.0, ramp_down_seconds=1.0,
                   max_frame_samples=1000)
    decl["limits"] = {k: tuple(v) if isinstance(v, list) else v
                      for k, v in decl["limits"].items()}
    for k in ("moving_mass", "friction_force"):
        decl[k] = tuple(decl[k]) if isinstance(decl[k], list) else decl[k]
    return {**decl, **changes}


def test_declarations_the_versions_do_not_allow_are_refused():
    ok = adopt(_v3_declaration(), "rig://t", 3)
    assert ok.limits.force == (22200.0, 22200.0)
    cases = [
        (_v3_declaration(), 2, "protocol 2 drives one axis"),
        (_v3_declaration(moving_mass=(200.0, 200.0, 1.0)), 3, "3 values for 2 drive"),
        (_v3_declaration(drive_channels=[["x", "m"], ["y", "V"]]), 3, "in 'V'"),
        (_v3_declaration(drive_channels=[["x", "m"]], moving_mass=200.0, friction_force=0.0,
                         limits={"stroke": 0.05, "velocity": 0.6, "acceleration": 58.8,
                                 "force": 2.2e4}), 3, "one channel is protocol 2"),
        (_v3_declaration(response_channels=[["x.displacement", "m"], ["x.acceleration",
                                                                      "m/s^2"]]),
         3, "no 'y.displacement'"),
    ]
    for decl, version, why in cases:
        with pytest.raises(ProtocolError, match=why) as err:
            adopt(decl, "rig://t", version)
        assert err.value.code is ErrorCode.BAD_VALUE
    single = _v3_declaration(drive_channels=[["displacement", "m"]], moving_mass=200.0,
                             friction_force=0.0,
                             response_channels=[["acceleration", "m/s^2"],
                                                ["displacement", "m"]])
    with pytest.raises(ProtocolError, match="'limits.stroke' is given per channel"):
        adopt(single, "rig://t", 2)


def test_a_v3_client_and_a_single_channel_rig_speak_v2():
    """The client offers 3; a rig whose table has one drive channel answers 2, and the
    session is the v2 one (the test backend of the v2 tests)."""
    with running_emulator() as emu:
        conn = raw_connection(emu.address)
        conn.send(MsgType.HELLO, {"protocol": 3, "client": "a v3 client"})
        assert conn.recv(TIMEOUT).fields["protocol"] == 2
        conn.close()
        with client(emu) as rig:
            assert rig.info.provenance["protocol"] == 2
            assert rig._decl["drive_channels"] == [("displacement", "m")]
            assert rig.play(np.zeros(5)).npts == 5
