"""RigBackend against the emulator over real loopback sockets: same numbers, handshake, safety."""

import socket
import threading
import time

import numpy as np
import pytest
from fake_backend import FakeBackend, smooth_drive
from rig_helpers import (
    HEARTBEAT,
    TIMEOUT,
    TOKEN,
    authenticated,
    client,
    raw_connection,
    running_emulator,
    wait_until,
)

from shaketest.backends.auth import client_mac, new_nonce
from shaketest.backends.emulator import resolve_listen_address
from shaketest.backends.interface import play_drive
from shaketest.backends.protocol import ErrorCode, MsgType, ProtocolError
from shaketest.backends.rig import RigBackend, check_rig, parse_rig_url
from shaketest.errors import BackendError, InputError, LimitError
from shaketest.trace import Trace

FRAME = 700  # samples: frames that do not divide the drive evenly


def in_process(drive, frame=FRAME):
    backend = FakeBackend()
    backend.open()
    return play_drive(backend, drive, frame_samples=frame)


def assert_same(a, b):
    assert a.channels.keys() == b.channels.keys()
    for name in a.channels:
        assert np.array_equal(a.channels[name], b.channels[name]), name
    assert a.fs == b.fs and a.units == b.units


def test_round_trip_gives_the_same_numbers_as_in_process():
    drive = smooth_drive(3.0, peak=0.02)
    with running_emulator() as emu, client(emu) as rig:
        over_rig = play_drive(rig, drive, frame_samples=FRAME)
        assert rig.info.limits == FakeBackend().info.limits
        assert rig.info.fs == 1000.0 and rig.info.moving_mass == 200.0
        assert rig.info.channels == FakeBackend().info.channels
        assert rig.info.provenance["backend"] == "fake" and rig.info.provenance["via"] == "rig"
    assert_same(over_rig, in_process(drive))
    assert emu.frames_played == 5 and emu.at_rest and emu.backend.at_rest


def test_frames_longer_than_the_rig_accepts_are_split_transparently():
    drive = smooth_drive(2.0, peak=0.01, seed=3)
    with running_emulator(max_frame_samples=300) as emu, client(emu) as rig:
        over_rig = play_drive(rig, drive, frame_samples=FRAME)
    assert_same(over_rig, in_process(drive))
    assert emu.frames_played == 8  # 700 -> 300+300+100 twice, 600 -> 300+300


def test_heartbeats_keep_an_idle_session_alive():
    with running_emulator() as emu, client(emu) as rig:
        first = rig.play(np.zeros(10))
        time.sleep(3 * HEARTBEAT)  # a stage computing between frames
        second = rig.play(np.zeros(10))
        assert first.npts == second.npts == 10
        assert emu.busy


def test_second_client_is_told_busy_and_served_after():
    with running_emulator() as emu:
        with client(emu):
            with pytest.raises(BackendError, match="BUSY.*another client"):
                client(emu).open()
        assert wait_until(lambda: not emu.busy)
        with client(emu) as rig:
            assert rig.play(np.zeros(5)).npts == 5


def test_back_to_back_sessions_are_never_busy():
    """Stages open a session per pass: reconnecting right after `bye` must find the table free."""
    with running_emulator(FakeBackend(close_delay=0.05)) as emu:
        for _ in range(5):
            with client(emu) as rig:
                rig.play(np.linspace(0.0, 1e-4, 20))
        assert emu.sessions_served == 5 and emu.at_rest


def test_non_loopback_listening_needs_allow_remote():
    with pytest.raises(InputError, match="--allow-remote"):
        resolve_listen_address("0.0.0.0", allow_remote=False)
    assert resolve_listen_address("0.0.0.0", allow_remote=True)[1] == "0.0.0.0"
    assert resolve_listen_address("localhost", allow_remote=False)[1] in ("127.0.0.1", "::1")


def test_drive_over_a_declared_limit_is_refused_before_any_frame():
    t = np.arange(2000) / 1000.0
    drive = Trace(0.06 * np.sin(np.pi * t / 2.0) ** 2, 1000.0, "m", "drive")  # 60 mm > 50 mm
    with running_emulator() as emu, client(emu) as rig:
        with pytest.raises(LimitError) as info:
            play_drive(rig, drive)
    message = str(info.value)
    assert "displacement 60 mm exceeds 50 mm by 20.0 % at t = 1.000 s" in message
    assert info.value.exceedances[0].quantity == "displacement"
    assert emu.frames_played == 0 and emu.backend.frames == 0


def test_rig_checks_each_frame_itself_and_nothing_moves():
    with running_emulator() as emu:
        conn, decl = authenticated(emu.address)
        step = np.full(10, 0.002)  # a 2 mm step from rest: ~2 m/s, far over 0.6 m/s
        conn.send(MsgType.DRIVE, {"seq": 1, "n_samples": 10}, step)
        reply = conn.recv(TIMEOUT)
        assert reply.type is MsgType.ERROR and reply.fields["code"] is ErrorCode.LIMIT_EXCEEDED
        assert not reply.fields["fatal"] and "velocity" in reply.fields["message"]
        assert emu.frames_played == 0 and emu.backend.frames == 0 and emu.at_rest
        conn.send(MsgType.DRIVE, {"seq": 1, "n_samples": 10}, np.zeros(10))  # session goes on
        assert conn.recv(TIMEOUT).type is MsgType.RESPONSE
        conn.close()


def test_wrong_token_is_refused_and_the_rig_keeps_serving():
    with running_emulator() as emu:
        with pytest.raises(BackendError, match="AUTH_FAILED.*SHAKETEST_RIG_TOKEN"):
            client(emu, token=b"wrong-token-wrong-token").open()
        assert emu.frames_played == 0 and emu.sessions_served == 0
        with client(emu) as rig:
            assert rig.play(np.zeros(3)).npts == 3


def test_wrong_protocol_version_is_refused_with_a_clear_error(monkeypatch):
    with running_emulator() as emu:
        conn = raw_connection(emu.address)
        conn.send(MsgType.HELLO, {"protocol": 2, "client": "from the future"})
        reply = conn.recv(TIMEOUT)
        assert reply.fields["code"] is ErrorCode.UNSUPPORTED_VERSION and reply.fields["fatal"]
        assert "client speaks protocol 2, this rig speaks 1" in reply.fields["message"]
        conn.close()
        monkeypatch.setattr("shaketest.backends.rig.PROTOCOL_VERSION", 3)
        with pytest.raises(BackendError, match="UNSUPPORTED_VERSION.*protocol 3"):
            client(emu).open()
        assert emu.sessions_served == 0 and emu.at_rest


def test_heartbeats_are_allowed_during_the_handshake():
    with running_emulator() as emu:
        conn = raw_connection(emu.address)
        conn.send(MsgType.HELLO, {"protocol": 1, "client": "raw"})
        nonce = conn.recv(TIMEOUT).fields["nonce"]
        conn.send(MsgType.HEARTBEAT)
        cn = new_nonce()
        conn.send(MsgType.AUTH, {"client_nonce": cn, "mac": client_mac(TOKEN, nonce, cn)})
        assert conn.recv(TIMEOUT).type is MsgType.WELCOME
        conn.close()


def test_out_of_sequence_frame_ends_the_session_without_moving():
    with running_emulator() as emu:
        conn, _ = authenticated(emu.address)
        conn.send(MsgType.DRIVE, {"seq": 2, "n_samples": 4}, np.zeros(4))
        reply = conn.recv(TIMEOUT)
        assert reply.fields["code"] is ErrorCode.SEQUENCE and reply.fields["fatal"]
        assert emu.backend.frames == 0
        conn.close()


def _impostor(listener: socket.socket) -> None:
    """Accepts one client and answers the handshake without knowing the token."""
    sock, _ = listener.accept()
    from shaketest.backends.transport import Connection

    conn = Connection(sock, "impostor", TIMEOUT)
    conn.recv(TIMEOUT)
    conn.send(MsgType.CHALLENGE, {"protocol": 1, "nonce": new_nonce()})
    conn.recv(TIMEOUT)
    conn.send(MsgType.WELCOME, {
        "server_mac": "00" * 32, "session": "x", "name": "fake rig", "fs": 1000.0,
        "channels": [["acceleration", "m/s^2"], ["displacement", "m"]],
        "limits": {"stroke": 1.0, "velocity": 10.0, "acceleration": 1e3, "force": 1e6},
        "moving_mass": 1.0, "friction_force": 0.0, "specimen": None, "heartbeat_timeout": 1.0,
        "ramp_down_seconds": 1.0, "max_frame_samples": 100, "provenance": {}})
    time.sleep(TIMEOUT)
    conn.close()


def test_client_refuses_a_rig_that_cannot_prove_the_token():
    listener = socket.create_server(("127.0.0.1", 0))
    thread = threading.Thread(target=_impostor, args=(listener,), daemon=True)
    thread.start()
    with pytest.raises(ProtocolError) as info:
        RigBackend(*listener.getsockname()[:2], TOKEN, timeout=TIMEOUT).open()
    assert info.value.code is ErrorCode.RIG_AUTH_FAILED
    thread.join(2 * TIMEOUT)
    listener.close()


def test_check_rig_reports_the_declaration_and_round_trips_zeros():
    with running_emulator() as emu:
        report = check_rig(client(emu))
    assert report.zero_frame_samples == 100
    assert report.zero_frame_peaks == {"acceleration": 0.0, "displacement": 0.0, "velocity": 0.0}
    assert report.declaration["limits"]["stroke"] == 0.05
    assert report.declaration["heartbeat_timeout"] == HEARTBEAT
    assert "server_mac" not in report.declaration
    assert emu.at_rest and wait_until(lambda: not emu.busy)


def test_connection_refused_is_a_clear_error():
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]
    with pytest.raises(BackendError, match="cannot connect to rig://127.0.0.1.*rig serve"):
        RigBackend("127.0.0.1", port, TOKEN, connect_timeout=TIMEOUT).open()


@pytest.mark.parametrize("url, expected", [("rig://lab:5020", ("lab", 5020)),
                                           ("rig://[::1]:7", ("::1", 7))])
def test_parse_rig_url(url, expected):
    assert parse_rig_url(url) == expected


@pytest.mark.parametrize("url", ["rig://lab", "tcp://lab:1", "rig://:5", "rig://h:99999",
                                 "rig://h:5/x"])
def test_parse_rig_url_refuses(url):
    with pytest.raises(InputError, match="rig://HOST:PORT"):
        parse_rig_url(url)



def test_a_specimen_on_the_served_table_is_declared_to_the_client():
    from shaketest.backends.sim import SimBackend
    from shaketest.plant.presets import load_preset

    plant = load_preset("paper", {"payload.type": "sdof", "payload.specimen_frequency": 3.0})
    with running_emulator(SimBackend(plant, "backstepping")) as emu, client(emu) as rig:
        assert rig.info.specimen == emu.backend.info.specimen
        assert rig.info.specimen.frequency == 3.0 and rig.info.moving_mass == 200.0
