"""Fuzz-style: random bytes and truncated or corrupted messages, before and after authentication.
The emulator must never crash, never play a frame, and keep serving a proper client."""

import contextlib
import socket

import numpy as np
import pytest
from rig_helpers import TOKEN, authenticated, client, running_emulator, wait_until

from shaketest.backends.auth import client_mac, new_nonce
from shaketest.backends.protocol import MAGIC, PREFIX, MsgType, ProtocolError, decode, encode

SEED = 20240607
CASES = 240
MAX_RANDOM_BYTES = 600
CONNECT_TIMEOUT = 3.0  # s: allows a SYN retransmit if a burst of connects fills the backlog


def valid_messages(rng) -> list[bytes]:
    """Well-formed messages to cut or corrupt."""
    drive = rng.uniform(-1e-4, 1e-4, int(rng.integers(1, 50)))
    return [
        encode(MsgType.HELLO, {"protocol": 1, "client": "fuzz"}),
        encode(MsgType.AUTH, {"client_nonce": new_nonce(),
                              "mac": client_mac(TOKEN, new_nonce(), new_nonce())}),
        encode(MsgType.DRIVE, {"seq": 1, "n_samples": drive.size}, drive),
        encode(MsgType.RAMP_DOWN, {"reason": "fuzz"}),
    ]


def pick(rng, items):
    return items[int(rng.integers(len(items)))]


def truncated(rng) -> bytes:
    msg = pick(rng, valid_messages(rng))
    return msg[:int(rng.integers(0, len(msg)))]


def corrupted_header(rng) -> bytes | None:
    """A valid message with header bytes changed; None if it still decodes (not malformed)."""
    msg = bytearray(pick(rng, valid_messages(rng)))
    header_len = PREFIX.unpack(bytes(msg[:PREFIX.size]))[1]
    for _ in range(int(rng.integers(1, 4))):
        msg[PREFIX.size + int(rng.integers(0, header_len))] = int(rng.integers(0, 256))
    try:
        decode(bytes(msg))
    except ProtocolError:
        return bytes(msg)
    return None


def bad_prefix(rng) -> bytes:
    header_len = int(rng.choice([0, 1, 2**16 + 1, 2**32 - 1, int(rng.integers(0, 2**32))]))
    payload_len = int(rng.choice([0, 7, 2**31, int(rng.integers(0, 2**32))]))
    return PREFIX.pack(MAGIC, header_len, payload_len) + rng.bytes(int(rng.integers(0, 64)))


GENERATORS = [
    lambda rng: rng.bytes(int(rng.integers(0, MAX_RANDOM_BYTES))),
    lambda rng: MAGIC + rng.bytes(int(rng.integers(0, MAX_RANDOM_BYTES))),
    truncated,
    corrupted_header,
    bad_prefix,
]


def throw(address, data: bytes) -> bool:
    """Connect, send ``data``, close; False if the connection could not be made."""
    try:
        with socket.create_connection(address, CONNECT_TIMEOUT) as s:
            with contextlib.suppress(OSError):  # the rig may already have hung up
                s.sendall(data)
    except OSError:
        return False
    return True


@pytest.mark.parametrize("after_auth", [False, True], ids=["unauthenticated", "authenticated"])
def test_garbage_never_crashes_or_moves_the_table(after_auth):
    rng = np.random.default_rng(SEED + after_auth)
    with running_emulator() as emu:
        thrown = 0
        for case in range(CASES):
            data = GENERATORS[case % len(GENERATORS)](rng)
            if data is None:
                continue
            if after_auth:
                assert wait_until(lambda: emu.connections == 0)
                conn, _ = authenticated(emu.address)
                with contextlib.suppress(ProtocolError):
                    conn.send_raw(data)
                conn.close()
                thrown += 1
            else:
                thrown += throw(emu.address, data)
            assert emu.frames_played == 0 and emu.backend.frames == 0, data
        assert thrown > CASES * 3 // 4
        # garbage sessions end on their own (handshake timeout + linger); until they have, a new
        # client may rightly be told BUSY, so wait for every connection, not just the session
        assert wait_until(lambda: emu.connections == 0)
        assert emu.at_rest and emu.backend.at_rest
        assert not any("internal error" in e for e in emu.events)
        assert emu._acceptor.is_alive()
        with client(emu) as rig:  # still serving
            assert rig.play(np.zeros(8)).npts == 8
