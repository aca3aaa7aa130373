"""The attacks of a hostile network and the faults of a table, each refused with a typed error
over protocol v2: a proxy rewriting the declaration or the measurements, replayed and
reordered messages, slot exhaustion before authentication, an oversized hello, malformed
declarations, a table that could not be ramped down, and an interlock trip on the rig."""

import json
import socket
import threading

import numpy as np
import pytest
from fake_backend import FakeBackend, smooth_drive
from rig_helpers import (
    TIMEOUT,
    TOKEN,
    WAIT,
    EditingProxy,
    ScriptedRig,
    authenticated,
    client,
    declaration,
    drive_fields,
    header_of,
    raw_connection,
    rewrite_header,
    running_emulator,
    wait_until,
)

from shaketest.backends.interface import PlaybackInterrupted, play_drive
from shaketest.backends.protocol import (
    MAGIC,
    PREFIX,
    ErrorCode,
    MsgType,
    ProtocolError,
    encode,
)
from shaketest.errors import BackendError

IDLE_CONNECTIONS = 100


# ---- a man in the middle ---------------------------------------------------------------------

def test_a_proxy_that_rewrites_the_declaration_is_refused():
    def widen_limits(index, message):
        if header_of(message)["type"] != "welcome":
            return [message]
        return [rewrite_header(message, lambda h: {
            **h, "limits": {**h["limits"], "stroke": 0.5, "velocity": 6.0}})]

    with running_emulator() as emu:
        proxy = EditingProxy(emu.address, widen_limits)
        try:
            with pytest.raises(ProtocolError) as info:
                client(proxy.address).open()
            # the client told the rig why it left (through the proxy), and nothing moved
            assert wait_until(lambda: any("client reported BAD_MAC" in e for e in emu.events))
        finally:
            proxy.close()
        assert info.value.code is ErrorCode.RIG_AUTH_FAILED
        assert "declaration failed authentication" in str(info.value)
        assert emu.frames_played == 0 and emu.at_rest


def test_a_proxy_that_halves_the_measured_acceleration_is_refused():
    def halve_acceleration(index, message):
        if header_of(message)["type"] != "response":
            return [message]
        _, header_len, payload_len = PREFIX.unpack(message[:PREFIX.size])
        start = PREFIX.size + header_len
        rows = np.frombuffer(message[start:start + payload_len], "<f8").reshape(3, -1).copy()
        rows[0] *= 0.5  # acceleration is the first declared channel
        return [message[:start] + rows.tobytes() + message[start + payload_len:]]

    drive = smooth_drive(1.0, peak=0.01)
    with running_emulator() as emu:
        proxy = EditingProxy(emu.address, halve_acceleration)
        try:
            with client(proxy.address) as rig:
                with pytest.raises(PlaybackInterrupted) as info:
                    play_drive(rig, drive, frame_samples=500)
        finally:
            proxy.close()
        assert info.value.frames_done == 0 and info.value.partial is None
        assert "BAD_MAC" in repr(info.value.__cause__.code)
        assert wait_until(lambda: emu.at_rest and not emu.busy)


@pytest.mark.parametrize("fault, code", [("drop", ErrorCode.OUT_OF_ORDER),
                                         ("duplicate", ErrorCode.REPLAYED)])
def test_a_rig_message_withheld_or_replayed_is_refused_by_the_client(fault, code):
    """The proxy drops, or plays twice, the first heartbeat the rig sends while it plays."""
    def tamper(index, message):
        if header_of(message)["type"] != "heartbeat" or tamper.done:
            return [message]
        tamper.done = True
        return [] if fault == "drop" else [message, message]
    tamper.done = False

    slow = FakeBackend(delay=4 * TIMEOUT)  # the rig sends heartbeats while it plays
    with running_emulator(slow) as emu:
        proxy = EditingProxy(emu.address, tamper)
        try:
            with client(proxy.address, timeout=WAIT) as rig:
                with pytest.raises(ProtocolError) as info:
                    rig.play(np.zeros(10))
        finally:
            proxy.close()
        assert info.value.code is code
        assert wait_until(lambda: emu.at_rest and not emu.busy)


def test_a_replayed_frame_is_refused_and_does_not_move_the_table():
    with running_emulator() as emu:
        conn, _ = authenticated(emu.address)
        frame = conn.sealed_bytes(MsgType.DRIVE, drive_fields(1, 50), np.linspace(0, 1e-4, 50))
        conn.send_raw(frame)
        assert conn.recv(TIMEOUT).type is MsgType.RESPONSE
        conn.send_raw(frame)
        reply = conn.recv(TIMEOUT)
        assert reply.type is MsgType.ERROR and reply.fields["code"] is ErrorCode.REPLAYED
        assert reply.sealed and reply.fields["fatal"]
        assert emu.backend.frames == 1
        conn.close()
        assert wait_until(lambda: emu.at_rest and not emu.busy)


def test_a_frame_replayed_into_another_session_fails_authentication():
    with running_emulator() as emu:
        first, _ = authenticated(emu.address)
        frame = first.sealed_bytes(MsgType.DRIVE, drive_fields(1, 10), np.zeros(10))
        first.close()
        assert wait_until(lambda: not emu.busy)
        second, _ = authenticated(emu.address)
        second.send_raw(frame)
        reply = second.recv(TIMEOUT)
        assert reply.fields["code"] is ErrorCode.BAD_MAC and emu.backend.frames == 0
        second.close()


def test_reordered_frames_are_refused_and_do_not_move_the_table():
    with running_emulator() as emu:
        conn, _ = authenticated(emu.address)
        one = conn.sealed_bytes(MsgType.DRIVE, drive_fields(1, 10), np.zeros(10))
        two = conn.sealed_bytes(MsgType.DRIVE, drive_fields(2, 10), np.zeros(10))
        conn.send_raw(two + one)
        reply = conn.recv(TIMEOUT)
        assert reply.fields["code"] is ErrorCode.OUT_OF_ORDER and emu.backend.frames == 0
        conn.close()


# ---- before authentication -------------------------------------------------------------------

def idle_sockets(address, n: int) -> list[socket.socket]:
    return [socket.create_connection(address, timeout=WAIT) for _ in range(n)]


@pytest.mark.parametrize("max_handshakes", [128, 16], ids=["all-held", "oldest-dropped"])
def test_a_hundred_idle_connections_do_not_lock_out_the_client(max_handshakes):
    with running_emulator(max_handshakes=max_handshakes, handshake_timeout=WAIT) as emu:
        idle = idle_sockets(emu.address, IDLE_CONNECTIONS)
        try:
            assert wait_until(lambda: emu.connections >= min(IDLE_CONNECTIONS, max_handshakes))
            with client(emu) as rig:
                assert rig.play(np.zeros(10)).npts == 10
        finally:
            for s in idle:
                s.close()
        assert emu.sessions_served == 1


def test_a_client_is_served_while_an_attacker_keeps_reconnecting():
    """The issue's attacker: reconnecting every few ms, holding 20 connections idle (with v1's
    four shared slots it locked the client out; here the handshake table holds 128)."""
    stop = threading.Event()
    with running_emulator(handshake_timeout=WAIT) as emu:
        def attack():
            held = []
            while not stop.wait(0.01):
                held.append(socket.create_connection(emu.address, timeout=WAIT))
                if len(held) > 20:
                    held.pop(0).close()
            for s in held:
                s.close()
        attacker = threading.Thread(target=attack, daemon=True)
        attacker.start()
        try:
            for _ in range(10):
                with client(emu) as rig:
                    assert rig.play(np.zeros(5)).npts == 5
        finally:
            stop.set()
            attacker.join(WAIT)
        assert emu.sessions_served == 10


def test_busy_can_arrive_before_hello():
    with running_emulator(max_handshakes=2, handshake_timeout=WAIT) as emu:
        first = raw_connection(emu.address)
        others = idle_sockets(emu.address, 2)  # the third connection drops the oldest
        reply = first.recv(TIMEOUT)
        assert reply.type is MsgType.ERROR and reply.fields["code"] is ErrorCode.BUSY
        assert not reply.sealed
        first.close()
        for s in others:
            s.close()


def test_a_32_mib_hello_is_refused_from_its_prefix():
    """Only the prefix and 64 KiB are ever sent: the refusal comes first."""
    with running_emulator() as emu, socket.create_connection(emu.address, WAIT) as s:
        s.sendall(PREFIX.pack(MAGIC, 100, 32 << 20) + b"\0" * (64 << 10))
        s.settimeout(WAIT)
        data = b""
        while chunk := s.recv(4096):  # the rig half-closes after its error
            data += chunk
        header = header_of(data)
        assert header["type"] == "error" and header["code"] == ErrorCode.BAD_FRAMING
        assert "before authentication" in header["message"]
        assert emu.sessions_served == 0


def test_an_unauthenticated_connection_is_dropped_after_the_handshake_timeout():
    with running_emulator() as emu:
        conn = raw_connection(emu.address)
        reply = conn.recv(WAIT)
        assert reply.fields["code"] is ErrorCode.TIMEOUT and "not authenticated" in \
            reply.fields["message"]
        conn.close()


# ---- malformed declarations at the client ----------------------------------------------------

def _scripted_welcome(text: bytes):
    def script(conn):
        conn.send_raw(conn.seal_raw(PREFIX.pack(MAGIC, len(text), 0) + text))
    return script


@pytest.mark.parametrize("edit, code", [
    (lambda t: t.replace('"moving_mass": 200.0', '"moving_mass": ' + "4" * 400),
     ErrorCode.BAD_VALUE),
    (lambda t: t.replace('"fs": 1000.0', '"fs": 1000.0, "fs": 1e6'), ErrorCode.BAD_HEADER),
], ids=["400-digit-integer", "duplicate-key"])
def test_a_malformed_declaration_is_a_typed_refusal(edit, code):
    text = edit(json.dumps({"type": "welcome", **declaration()}))
    rig = ScriptedRig(_scripted_welcome(text.encode()))
    try:
        with pytest.raises(ProtocolError) as info:
            client(rig.address).open()
    finally:
        rig.close()
    assert info.value.code is code
    report = rig.received[0]  # the client says why it leaves
    assert report.type is MsgType.ERROR and report.fields["code"] is code


def test_rig_check_reports_a_400_digit_welcome_in_one_line(capsys, monkeypatch):
    from shaketest.backends.auth import TOKEN_ENV
    from shaketest.cli.main import main

    text = json.dumps({"type": "welcome", **declaration()}).replace(
        '"moving_mass": 200.0', '"moving_mass": ' + "4" * 400)
    rig = ScriptedRig(_scripted_welcome(text.encode()))
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    try:
        with pytest.raises(SystemExit) as info:
            main(["rig", "check", f"rig://{rig.address[0]}:{rig.address[1]}"])
    finally:
        rig.close()
    err = capsys.readouterr().err
    assert info.value.code == 3 and "Traceback" not in err
    assert err.count("\n") == 1 and "BAD_VALUE" in err and "400 digits" in err


def test_a_v1_rig_is_reported_clearly():
    """A v1 rig answers a v2 hello with its v1 refusal: no x_versions, the versions in text."""
    def v1_rig(listener):
        sock, _ = listener.accept()
        with sock:
            sock.recv(4096)
            sock.sendall(encode(MsgType.ERROR, {"code": 4, "fatal": True, "message":
                                                "client speaks protocol 2, this rig speaks 1"}))
            sock.shutdown(socket.SHUT_WR)
            sock.recv(4096)

    listener = socket.create_server(("127.0.0.1", 0))
    thread = threading.Thread(target=v1_rig, args=(listener,), daemon=True)
    thread.start()
    with pytest.raises(BackendError, match="UNSUPPORTED_VERSION: client speaks protocol 2, "
                       "this rig speaks 1"):
        client(listener.getsockname()[:2]).open()
    thread.join(WAIT)
    listener.close()
