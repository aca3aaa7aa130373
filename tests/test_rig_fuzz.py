"""A seeded fuzzer for protocol v2 that checks the rig's *replies*: each malformed input, before
and after authentication, must be answered with the typed error the spec gives for it (or, for
an input cut short, with silence), must never move the table, and must leave the emulator
serving a proper client.

The expected reply is worked out from docs/rig-protocol.md's order of checks (magic, bounds,
seal, counter, header, state); only "is this header valid JSON of a known shape" is asked of
the decoder, which tests/test_protocol.py checks on its own.
"""

import contextlib
import socket

import numpy as np
from rig_helpers import (
    TIMEOUT,
    TOKEN,
    WAIT,
    authenticated,
    client,
    drive_fields,
    running_emulator,
    wait_until,
)

from shaketest.backends.auth import client_mac, new_nonce
from shaketest.backends.protocol import (
    MAGIC,
    MAX_HEADER_BYTES,
    MAX_PAYLOAD_BYTES,
    MIN_HEADER_BYTES,
    PREAUTH_MAX_HEADER_BYTES,
    PREFIX,
    SEAL,
    SEALED_MAGIC,
    SUPPORTED_VERSIONS,
    ErrorCode,
    MsgType,
    ProtocolError,
    decode_body,
    encode,
)

SEED = 20261216
PREAUTH_CASES = 200
SESSION_CASES = 90
MAX_RANDOM_BYTES = 600
SILENT = None  # the expected reply to an input cut short: none (the rig sees EOF)


# ---- the oracle: the reply the spec gives ----------------------------------------------------

def expected_framing(data: bytes, magics: tuple[bytes, ...]) -> tuple[ErrorCode | None, int]:
    """(code, message length) from the magic and the prefix alone; code None and length 0
    while the message is incomplete, code None and a length once it is framed."""
    n = min(len(data), 4)
    if not any(data[:n] == m[:n] for m in magics):
        return ErrorCode.BAD_FRAMING, 0
    if len(data) < PREFIX.size:
        return None, 0
    magic, header_len, payload_len = PREFIX.unpack(data[:PREFIX.size])
    sealed = magic == SEALED_MAGIC
    max_header = MAX_HEADER_BYTES if sealed else PREAUTH_MAX_HEADER_BYTES
    max_payload = MAX_PAYLOAD_BYTES if sealed else 0
    if not MIN_HEADER_BYTES <= header_len <= max_header:
        return ErrorCode.BAD_FRAMING, 0
    if payload_len > max_payload or payload_len % 8:
        return ErrorCode.BAD_FRAMING, 0
    total = PREFIX.size + header_len + payload_len + (SEAL.size if sealed else 0)
    return None, total if len(data) >= total else 0


def header_verdict(message: bytes) -> tuple[ErrorCode | None, MsgType | None, dict]:
    _, header_len, payload_len = PREFIX.unpack(message[:PREFIX.size])
    start = PREFIX.size + header_len
    try:
        msg = decode_body(message[PREFIX.size:start], message[start:start + payload_len])
    except ProtocolError as exc:
        return exc.code, None, {}
    return None, msg.type, msg.fields


def expected_preauth(data: bytes) -> ErrorCode | None:
    """The first message of a connection must be a valid plain hello of a spoken version."""
    code, total = expected_framing(data, (MAGIC,))
    if code is not None or total == 0:
        return code
    code, mtype, fields = header_verdict(data[:total])
    if code is not None:
        return code
    if mtype is MsgType.HEARTBEAT:
        return expected_preauth(data[total:])
    if mtype is MsgType.ERROR:  # the client gives up: the rig closes without an answer
        return SILENT
    if mtype is not MsgType.HELLO:
        return ErrorCode.UNEXPECTED_MESSAGE
    if fields["protocol"] < min(SUPPORTED_VERSIONS):
        return ErrorCode.UNSUPPORTED_VERSION
    return SILENT  # a challenge, then EOF


# ---- inputs ----------------------------------------------------------------------------------

def pick(rng, items):
    return items[int(rng.integers(len(items)))]


def plain_messages(rng) -> list[bytes]:
    return [
        encode(MsgType.HELLO, {"protocol": int(rng.integers(1, 4)), "client": "fuzz"}),
        encode(MsgType.AUTH, {"client_nonce": new_nonce(),
                              "mac": client_mac(TOKEN, new_nonce(), new_nonce())}),
        encode(MsgType.RAMP_DOWN, {"reason": "fuzz"}),
        encode(MsgType.HEARTBEAT),
        encode(MsgType.ERROR, {"code": 4, "message": "fuzz", "fatal": True}),
    ]


def flip_bytes(rng, data: bytes, lo: int = 0) -> bytes:
    out = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        out[int(rng.integers(lo, len(out)))] ^= int(rng.integers(1, 256))
    return bytes(out)


PREAUTH_INPUTS = [
    lambda rng: rng.bytes(int(rng.integers(1, MAX_RANDOM_BYTES))),
    lambda rng: MAGIC + rng.bytes(int(rng.integers(0, MAX_RANDOM_BYTES))),
    lambda rng: (lambda m: m[:int(rng.integers(1, len(m)))])(pick(rng, plain_messages(rng))),
    lambda rng: flip_bytes(rng, pick(rng, plain_messages(rng)), lo=PREFIX.size),
    lambda rng: PREFIX.pack(MAGIC, int(rng.choice([0, 1, PREAUTH_MAX_HEADER_BYTES + 1, 2**32 - 1,
                                                   int(rng.integers(0, 2**32))])),
                            int(rng.choice([0, 8, 2**25, int(rng.integers(0, 2**32))])))
    + rng.bytes(int(rng.integers(0, 64))),
    lambda rng: pick(rng, plain_messages(rng)),
]


def reply_to(address, data: bytes):
    """Send ``data``, half-close, and return the rig's reply: the error's code, or None if it
    closed without one (a challenge is skipped)."""
    with socket.create_connection(address, WAIT) as s:
        with contextlib.suppress(OSError):
            s.sendall(data)
            s.shutdown(socket.SHUT_WR)
        s.settimeout(WAIT)
        buf = b""
        with contextlib.suppress(OSError):
            while chunk := s.recv(65536):
                buf += chunk
    while buf:
        _, header_len, _ = PREFIX.unpack(buf[:PREFIX.size])
        message, buf = buf[:PREFIX.size + header_len], buf[PREFIX.size + header_len:]
        code, mtype, fields = header_verdict(message)
        assert code is None, f"the rig sent a malformed message {message!r}"
        if mtype is MsgType.ERROR:
            assert fields["fatal"] and not buf
            return fields["code"]
        assert mtype is MsgType.CHALLENGE
    return None


def test_every_unauthenticated_input_gets_the_reply_the_spec_gives():
    rng = np.random.default_rng(SEED)
    with running_emulator(handshake_timeout=WAIT) as emu:
        seen = set()
        for case in range(PREAUTH_CASES):
            data = PREAUTH_INPUTS[case % len(PREAUTH_INPUTS)](rng)
            expected = expected_preauth(data)
            got = reply_to(emu.address, data)
            assert got == expected, (case, data[:80])
            seen.add(got)
            assert emu.frames_played == 0 and emu.backend.frames == 0
        # the inputs reach every kind of refusal, and silence
        assert {ErrorCode.BAD_FRAMING, ErrorCode.BAD_HEADER, ErrorCode.UNEXPECTED_MESSAGE,
                ErrorCode.UNSUPPORTED_VERSION, None} <= seen
        assert_still_serving(emu)


# ---- after authentication --------------------------------------------------------------------

def session_input(rng, conn) -> tuple[bytes, ErrorCode | None]:
    """One malformed sealed input for an authenticated connection and its expected reply."""
    drive = rng.uniform(-1e-5, 1e-5, int(rng.integers(1, 40)))
    kind = int(rng.integers(6))
    if kind == 0:  # altered anywhere after the prefix: header, payload, counter or tag
        data = flip_bytes(rng, conn.sealed_bytes(MsgType.DRIVE, drive_fields(1, drive.size),
                                                 drive), lo=PREFIX.size)
        return data, ErrorCode.BAD_MAC
    if kind == 1:  # altered in the prefix: wrong magic, or lengths out of bounds or moved
        message = conn.sealed_bytes(MsgType.DRIVE, drive_fields(1, drive.size), drive)
        data = flip_bytes(rng, message[:PREFIX.size]) + message[PREFIX.size:]
        code, total = expected_framing(data, (SEALED_MAGIC,))
        if code is None:  # framed at other boundaries: the tag cannot match, or it waits
            code = ErrorCode.BAD_MAC if total else SILENT
        return data, code
    if kind == 2:  # authentic (sealed with the key), but its header is malformed
        plain = flip_bytes(rng, encode(MsgType.DRIVE, drive_fields(1, drive.size), drive),
                           lo=PREFIX.size)
        code, _, _ = header_verdict(plain)
        return conn.seal_raw(plain), code if code is not None else "valid"
    if kind == 3:  # a counter that skips ahead
        conn.sent_count += int(rng.integers(1, 5))
        return conn.sealed_bytes(MsgType.HEARTBEAT), ErrorCode.OUT_OF_ORDER
    if kind == 4:  # a message replayed
        beat = conn.sealed_bytes(MsgType.HEARTBEAT)
        return beat + beat, ErrorCode.REPLAYED
    message = conn.sealed_bytes(MsgType.DRIVE, drive_fields(1, drive.size), drive)
    return message[:int(rng.integers(1, len(message)))], SILENT  # cut short


def test_every_authenticated_malformed_input_gets_the_reply_the_spec_gives():
    rng = np.random.default_rng(SEED + 1)
    with running_emulator(handshake_timeout=WAIT) as emu:
        seen, cases = set(), 0
        while cases < SESSION_CASES:
            assert wait_until(lambda: emu.connections == 0)
            conn, _ = authenticated(emu.address)
            data, expected = session_input(rng, conn)
            if expected == "valid":  # the flipped header still means something: skip it
                conn.close()
                continue
            with contextlib.suppress(ProtocolError):
                conn.send_raw(data)
            conn.sock.shutdown(socket.SHUT_WR)
            try:
                reply = conn.recv(WAIT)
                got = reply.fields["code"] if reply.type is MsgType.ERROR else reply.type
                assert reply.sealed and reply.fields["fatal"]
            except ProtocolError as exc:
                assert exc.code is ErrorCode.CONNECTION_LOST
                got = SILENT
            conn.close()
            assert got == expected, (cases, data[:80])
            assert emu.frames_played == 0 and emu.backend.frames == 0
            seen.add(got)
            cases += 1
        assert {ErrorCode.BAD_MAC, ErrorCode.BAD_FRAMING, ErrorCode.BAD_HEADER,
                ErrorCode.OUT_OF_ORDER, ErrorCode.REPLAYED, SILENT} <= seen
        assert_still_serving(emu)


def assert_still_serving(emu):
    assert wait_until(lambda: emu.connections == 0)
    assert emu.at_rest and emu.backend.at_rest
    assert not any("internal error" in e for e in emu.events)
    assert emu._acceptor.is_alive()
    with client(emu, timeout=TIMEOUT) as rig:
        assert rig.play(np.zeros(8)).npts == 8
