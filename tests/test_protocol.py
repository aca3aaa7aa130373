"""Rig protocol v1 framing and validation (shaketest.backends.protocol, .auth)."""

import hashlib
import hmac
import json
import os
import struct

import numpy as np
import pytest

from shaketest.backends import auth
from shaketest.backends.protocol import (
    MAGIC,
    MAX_FRAME_SAMPLES,
    MAX_HEADER_BYTES,
    MAX_PAYLOAD_BYTES,
    PREFIX,
    ErrorCode,
    MsgType,
    ProtocolError,
    decode,
    encode,
)
from shaketest.errors import InputError


def raw(header: dict | bytes, payload: bytes = b"") -> bytes:
    """A message built by hand, bypassing the encoder's validation."""
    h = header if isinstance(header, bytes) else json.dumps(header).encode()
    return PREFIX.pack(MAGIC, len(h), len(payload)) + h + payload


def code_of(data: bytes) -> ErrorCode:
    with pytest.raises(ProtocolError) as info:
        decode(data)
    return info.value.code


def test_prefix_layout_is_little_endian_magic_and_two_lengths():
    data = encode(MsgType.HEARTBEAT)
    assert data[:4] == b"SHKT"
    header_len, payload_len = struct.unpack("<II", data[4:12])
    assert payload_len == 0 and json.loads(data[12:12 + header_len]) == {"type": "heartbeat"}


def test_drive_round_trip_is_bit_exact():
    x = np.random.default_rng(1).standard_normal(1000) * 1e-3
    data = encode(MsgType.DRIVE, {"seq": 7, "n_samples": 1000}, x)
    assert data[-8000:] == x.astype("<f8").tobytes()
    msg = decode(data)
    assert msg.type is MsgType.DRIVE and msg.fields == {"seq": 7, "n_samples": 1000}
    assert np.array_equal(msg.payload[0], x)


def test_response_payload_is_channel_major():
    rows = np.arange(6, dtype=float).reshape(2, 3)
    msg = decode(encode(MsgType.RESPONSE, {"seq": 1, "n_samples": 3, "n_channels": 2}, rows))
    assert np.array_equal(msg.payload, rows)
    assert encode(MsgType.RESPONSE, {"seq": 1, "n_samples": 3, "n_channels": 2}, rows)[-48:] \
        == np.array([0, 1, 2, 3, 4, 5], "<f8").tobytes()


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_payload_is_refused_both_ways(value):
    x = np.zeros(4)
    x[2] = value
    with pytest.raises(ProtocolError) as info:
        encode(MsgType.DRIVE, {"seq": 1, "n_samples": 4}, x)
    assert info.value.code is ErrorCode.BAD_VALUE
    bad = raw({"type": "drive", "seq": 1, "n_samples": 4}, x.astype("<f8").tobytes())
    assert code_of(bad) is ErrorCode.BAD_VALUE


@pytest.mark.parametrize("text", ['{"type":"drive","seq":NaN,"n_samples":1}',
                                  '{"type":"drive","seq":1,"n_samples":Infinity}',
                                  '{"type":"at_rest","frames":1e400}'])
def test_non_finite_header_numbers_are_refused(text):
    assert code_of(raw(text.encode(), b"\0" * 8)) in (ErrorCode.BAD_VALUE, ErrorCode.BAD_FRAMING)


def test_payload_length_must_match_header():
    good = np.zeros(3).astype("<f8").tobytes()
    assert code_of(raw({"type": "drive", "seq": 1, "n_samples": 4}, good)) is \
        ErrorCode.BAD_FRAMING
    assert code_of(raw({"type": "heartbeat"}, good)) is ErrorCode.BAD_FRAMING


def test_bounds_are_checked_from_the_prefix_alone():
    huge_header = PREFIX.pack(MAGIC, MAX_HEADER_BYTES + 1, 0)
    huge_payload = PREFIX.pack(MAGIC, 10, MAX_PAYLOAD_BYTES + 8)
    assert code_of(huge_header) is ErrorCode.BAD_FRAMING
    assert code_of(huge_payload) is ErrorCode.BAD_FRAMING
    assert code_of(b"GET / HTTP/1.1\r\n\r\n") is ErrorCode.BAD_FRAMING


@pytest.mark.parametrize("fields, code", [
    ({"seq": 0, "n_samples": 1}, ErrorCode.BAD_VALUE),  # seq starts at 1
    ({"seq": True, "n_samples": 1}, ErrorCode.BAD_VALUE),  # bool is not an integer
    ({"seq": 1.5, "n_samples": 1}, ErrorCode.BAD_VALUE),
    ({"seq": 1, "n_samples": MAX_FRAME_SAMPLES + 1}, ErrorCode.BAD_VALUE),
    ({"seq": 1}, ErrorCode.BAD_HEADER),  # missing field
    ({"seq": 1, "n_samples": 1, "speed": 9}, ErrorCode.BAD_HEADER),  # unknown field
])
def test_header_fields_are_validated(fields, code):
    assert code_of(raw({"type": "drive", **fields}, b"\0" * 8)) is code


def test_extension_fields_are_tolerated():
    msg = decode(raw({"type": "heartbeat", "x_vendor": "acme"}))
    assert msg.type is MsgType.HEARTBEAT and msg.fields == {}


def test_unknown_type_and_non_object_headers_are_refused():
    assert code_of(raw({"type": "launch"})) is ErrorCode.BAD_HEADER
    assert code_of(raw(b"[1, 2]")) is ErrorCode.BAD_HEADER
    assert code_of(raw(b"\xff\xfe{}")) is ErrorCode.BAD_HEADER


def test_welcome_limits_must_be_positive_and_complete():
    base = {"server_mac": "00" * 32, "session": "s", "name": "n", "fs": 1000.0,
            "channels": [["acceleration", "m/s^2"], ["displacement", "m"]],
            "limits": {"stroke": 0.05, "velocity": 0.6, "acceleration": 58.8, "force": 2.2e4},
            "moving_mass": 200.0, "friction_force": 0.0, "specimen": None,
            "heartbeat_timeout": 3.0, "ramp_down_seconds": 1.0, "max_frame_samples": 5000,
            "provenance": {}}
    assert decode(encode(MsgType.WELCOME, base)).fields["limits"]["stroke"] == 0.05
    for bad in ({"stroke": 0.0}, {"force": -1.0}):
        fields = {**base, "limits": {**base["limits"], **bad}}
        assert code_of(raw({"type": "welcome", **fields})) is ErrorCode.BAD_VALUE
    no_force = {k: v for k, v in base["limits"].items() if k != "force"}
    assert code_of(raw({"type": "welcome", **base, "limits": no_force})) is ErrorCode.BAD_VALUE
    dup = {**base, "channels": [["a", "m"], ["a", "m"]]}
    assert code_of(raw({"type": "welcome", **dup})) is ErrorCode.BAD_VALUE


def test_welcome_specimen_is_null_or_complete_and_physical():
    base = {"server_mac": "00" * 32, "session": "s", "name": "n", "fs": 1000.0,
            "channels": [["acceleration", "m/s^2"], ["displacement", "m"]],
            "limits": {"stroke": 0.05, "velocity": 0.6, "acceleration": 58.8, "force": 2.2e4},
            "moving_mass": 200.0, "friction_force": 0.0, "heartbeat_timeout": 3.0,
            "ramp_down_seconds": 1.0, "max_frame_samples": 5000, "provenance": {}}
    good = {"mass": 100.0, "frequency": 5.0, "damping": 0.05}
    assert decode(encode(MsgType.WELCOME, {**base, "specimen": good})).fields["specimen"] == good
    assert code_of(raw({"type": "welcome", **base})) is ErrorCode.BAD_HEADER  # required
    for bad in ({"damping": 1.5}, {"frequency": 0.0}, {"mass": float("nan")}):
        fields = {**base, "specimen": {**good, **bad}}
        assert code_of(raw({"type": "welcome", **fields})) is ErrorCode.BAD_VALUE
    partial = {**base, "specimen": {"mass": 100.0}}
    assert code_of(raw({"type": "welcome", **partial})) is ErrorCode.BAD_VALUE


def test_error_codes_on_the_wire_are_known_ones():
    msg = decode(encode(MsgType.ERROR, {"code": 6, "message": "busy", "fatal": True}))
    assert msg.fields["code"] is ErrorCode.BUSY
    assert code_of(raw({"type": "error", "code": 42, "message": "?", "fatal": True})) is \
        ErrorCode.BAD_VALUE
    assert code_of(raw({"type": "error", "code": int(ErrorCode.CONNECTION_LOST),
                        "message": "local only", "fatal": True})) is ErrorCode.BAD_VALUE


def test_macs_are_hmac_sha256_of_label_and_nonces():
    token, sn, cn = b"k" * 32, "ab" * 32, "cd" * 32
    expected = hmac.new(token, b"shaketest-rig/1 client" + bytes.fromhex(sn) + bytes.fromhex(cn),
                        hashlib.sha256).hexdigest()
    assert auth.client_mac(token, sn, cn) == expected
    assert auth.server_mac(token, sn, cn) != expected  # distinct labels: no reflection
    assert auth.macs_equal(expected, expected) and not auth.macs_equal(expected, "0" * 64)


def test_token_from_env_file_and_refusals(tmp_path):
    assert auth.load_token(env={auth.TOKEN_ENV: "t" * 20 + "\n"}) == b"t" * 20
    f = tmp_path / "rig.token"
    f.write_text("s" * 32 + "\n")
    os.chmod(f, 0o600)
    assert auth.load_token(env={auth.TOKEN_FILE_ENV: str(f)}) == b"s" * 32
    assert auth.load_token(f, env={auth.TOKEN_ENV: "other" * 5}) == b"s" * 32  # file wins
    with pytest.raises(InputError, match="SHAKETEST_RIG_TOKEN"):
        auth.load_token(env={})
    with pytest.raises(InputError, match="at least 16"):
        auth.load_token(env={auth.TOKEN_ENV: "short"})
    os.chmod(f, 0o644)
    with pytest.raises(InputError, match="chmod 600"):
        auth.load_token(f, env={})
