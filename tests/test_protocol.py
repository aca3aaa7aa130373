"""Rig protocol v2 framing, validation, sealing and keys (shaketest.backends.protocol, .auth)."""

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
    PREAUTH_MAX_HEADER_BYTES,
    PREFIX,
    SEAL,
    ErrorCode,
    MsgType,
    ProtocolError,
    decode,
    encode,
    seal,
)
from shaketest.errors import InputError

KEY = b"session-key-for-tests-0123456789"


def sealed(data: bytes) -> bytes:
    """A plain message sealed as the first of a session (payloads travel only sealed)."""
    return seal(data, KEY, 0)


def opened(data: bytes):
    return decode(data, KEY, 0)


def raw(header: dict | bytes, payload: bytes = b"") -> bytes:
    """A sealed message built by hand, bypassing the encoder's validation."""
    h = header if isinstance(header, bytes) else json.dumps(header).encode()
    return sealed(PREFIX.pack(MAGIC, len(h), len(payload)) + h + payload)


def code_of(data: bytes) -> ErrorCode:
    with pytest.raises(ProtocolError) as info:
        opened(data)
    return info.value.code


def test_prefix_layout_is_little_endian_magic_and_two_lengths():
    data = encode(MsgType.HEARTBEAT)
    assert data[:4] == b"SHKT"
    header_len, payload_len = struct.unpack("<II", data[4:12])
    assert payload_len == 0 and json.loads(data[12:12 + header_len]) == {"type": "heartbeat"}


def test_drive_round_trip_is_bit_exact():
    x = np.random.default_rng(1).standard_normal(1000) * 1e-3
    data = encode(MsgType.DRIVE, {"seq": 7, "n_samples": 1000, "n_channels": 1}, x)
    assert data[-8000:] == x.astype("<f8").tobytes()
    msg = opened(sealed(data))
    assert msg.type is MsgType.DRIVE
    assert msg.fields == {"seq": 7, "n_samples": 1000, "n_channels": 1}
    assert np.array_equal(msg.payload[0], x)


def test_response_payload_is_channel_major():
    rows = np.arange(6, dtype=float).reshape(2, 3)
    fields = {"seq": 1, "n_samples": 3, "n_channels": 2}
    msg = opened(sealed(encode(MsgType.RESPONSE, fields, rows)))
    assert np.array_equal(msg.payload, rows)
    assert encode(MsgType.RESPONSE, {"seq": 1, "n_samples": 3, "n_channels": 2}, rows)[-48:] \
        == np.array([0, 1, 2, 3, 4, 5], "<f8").tobytes()


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_payload_is_refused_both_ways(value):
    x = np.zeros(4)
    x[2] = value
    with pytest.raises(ProtocolError) as info:
        encode(MsgType.DRIVE, {"seq": 1, "n_samples": 4, "n_channels": 1}, x)
    assert info.value.code is ErrorCode.BAD_VALUE
    bad = raw({"type": "drive", "seq": 1, "n_samples": 4, "n_channels": 1},
              x.astype("<f8").tobytes())
    assert code_of(bad) is ErrorCode.BAD_VALUE


@pytest.mark.parametrize("text", ['{"type":"drive","seq":NaN,"n_samples":1,"n_channels":1}',
                                  '{"type":"drive","seq":1,"n_samples":Infinity,"n_channels":1}',
                                  '{"type":"at_rest","last_seq":1e400}'])
def test_non_finite_header_numbers_are_refused(text):
    assert code_of(raw(text.encode(), b"\0" * 8)) is ErrorCode.BAD_VALUE


def test_payload_length_must_match_header():
    good = np.zeros(3).astype("<f8").tobytes()
    assert code_of(raw({"type": "drive", "seq": 1, "n_samples": 4, "n_channels": 1}, good)) \
        is ErrorCode.BAD_FRAMING
    assert code_of(raw({"type": "heartbeat"}, good)) is ErrorCode.BAD_FRAMING


def test_bounds_are_checked_from_the_prefix_alone():
    huge_header = PREFIX.pack(b"SHKS", MAX_HEADER_BYTES + 1, 0)
    huge_payload = PREFIX.pack(b"SHKS", 10, MAX_PAYLOAD_BYTES + 8)
    assert code_of(huge_header) is ErrorCode.BAD_FRAMING
    assert code_of(huge_payload) is ErrorCode.BAD_FRAMING
    assert code_of(b"GET / HTTP/1.1\r\n\r\n") is ErrorCode.BAD_FRAMING


@pytest.mark.parametrize("header_len, payload_len", [(PREAUTH_MAX_HEADER_BYTES + 1, 0),
                                                     (100, 8), (100, 32 << 20)])
def test_plain_messages_are_small_and_carry_no_payload(header_len, payload_len):
    """A plain message (all there is before authentication) is refused from its prefix alone
    when it is longer than the pre-authentication bound or announces any payload."""
    assert code_of(PREFIX.pack(MAGIC, header_len, payload_len)) is ErrorCode.BAD_FRAMING


@pytest.mark.parametrize("fields, code", [
    ({"seq": 0, "n_samples": 1}, ErrorCode.BAD_VALUE),  # seq starts at 1
    ({"seq": True, "n_samples": 1}, ErrorCode.BAD_VALUE),  # bool is not an integer
    ({"seq": 1.5, "n_samples": 1}, ErrorCode.BAD_VALUE),
    ({"seq": 1, "n_samples": MAX_FRAME_SAMPLES + 1}, ErrorCode.BAD_VALUE),
    ({"seq": 1, "n_samples": 1, "n_channels": 0}, ErrorCode.BAD_VALUE),
    ({"seq": 1, "n_samples": None}, ErrorCode.BAD_VALUE),
    ({"seq": 1}, ErrorCode.BAD_HEADER),  # missing field
    ({"seq": 1, "n_samples": 1, "speed": 9}, ErrorCode.BAD_HEADER),  # unknown field
])
def test_header_fields_are_validated(fields, code):
    assert code_of(raw({"type": "drive", "n_channels": 1, **fields}, b"\0" * 8)) is code


def test_duplicate_keys_are_refused_not_last_one_wins():
    text = b'{"type":"ramp_down","reason":"a","reason":"b"}'
    assert code_of(raw(text)) is ErrorCode.BAD_HEADER
    nested = b'{"type":"at_rest","last_seq":1,"x_v":{"k":1,"k":2}}'
    assert code_of(raw(nested)) is ErrorCode.BAD_HEADER


@pytest.mark.parametrize("digits", [17, 400, 5000])
def test_long_integers_are_refused_as_out_of_range(digits):
    text = b'{"type":"at_rest","last_seq":' + b"9" * digits + b"}"
    with pytest.raises(ProtocolError, match=f"has {digits} digits") as info:
        opened(raw(text))
    assert info.value.code is ErrorCode.BAD_VALUE


def test_a_400_digit_integer_in_welcome_is_a_typed_refusal():
    fields = json.dumps({"type": "welcome", **WELCOME}).replace('"moving_mass": 200.0',
                                                                 '"moving_mass": ' + "1" * 400)
    assert '"moving_mass": 111' in fields
    assert code_of(raw(fields.encode())) is ErrorCode.BAD_VALUE


def test_hex_is_lowercase_only():
    upper = {"client_nonce": "AB" * 32, "mac": "00" * 32}
    assert code_of(raw({"type": "auth", **upper})) is ErrorCode.BAD_VALUE
    assert opened(raw({"type": "auth", "client_nonce": "ab" * 32, "mac": "00" * 32}))


def test_extension_fields_are_tolerated():
    msg = opened(raw({"type": "heartbeat", "x_vendor": "acme"}))
    assert msg.fields == {}
    msg = opened(raw({"type": "error", "code": 4, "message": "v", "fatal": True,
                      "x_versions": [2]}))
    assert msg.type is MsgType.ERROR and msg.fields["x_versions"] == [2]


def test_unknown_type_and_non_object_headers_are_refused():
    assert code_of(raw({"type": "launch"})) is ErrorCode.BAD_HEADER
    assert code_of(raw(b"[1, 2]")) is ErrorCode.BAD_HEADER
    assert code_of(raw(b"\xff\xfe{}")) is ErrorCode.BAD_HEADER


WELCOME = {
    "session": "s", "name": "n", "fs": 1000.0, "drive_channels": [["displacement", "m"]],
    "response_channels": [["acceleration", "m/s^2"], ["displacement", "m"]],
    "limits": {"stroke": 0.05, "velocity": 0.6, "acceleration": 58.8, "force": 2.2e4},
    "moving_mass": 200.0, "friction_force": 0.0, "specimen": None,
    "interlocks": {"displacement": 0.0525, "velocity": 0.66, "acceleration": 73.5,
                   "force": 24420.0, "tracking_error": 0.01,
                   "high_frequency_acceleration": 11.76, "ramp_down_seconds": 0.5,
                   "high_frequency_corner": 250.0, "high_frequency_window": 0.02},
    "acceleration_noise": 0.01, "heartbeat_timeout": 3.0, "ramp_down_seconds": 1.0,
    "max_frame_samples": 5000, "provenance": {}}


def test_welcome_limits_must_be_positive_and_complete():
    base = WELCOME
    assert opened(sealed(encode(MsgType.WELCOME, base))).fields["limits"]["stroke"] == 0.05
    for bad in ({"stroke": 0.0}, {"force": -1.0}):
        fields = {**base, "limits": {**base["limits"], **bad}}
        assert code_of(raw({"type": "welcome", **fields})) is ErrorCode.BAD_VALUE
    no_force = {k: v for k, v in base["limits"].items() if k != "force"}
    assert code_of(raw({"type": "welcome", **base, "limits": no_force})) is ErrorCode.BAD_VALUE
    dup = {**base, "response_channels": [["a", "m"], ["a", "m"]]}
    assert code_of(raw({"type": "welcome", **dup})) is ErrorCode.BAD_VALUE


def test_welcome_interlocks_and_noise_are_checked():
    for bad in ({"tracking_error": 0.0}, {"ramp_down_seconds": -1.0}, {"velocity": "fast"}):
        fields = {**WELCOME, "interlocks": {**WELCOME["interlocks"], **bad}}
        assert code_of(raw({"type": "welcome", **fields})) is ErrorCode.BAD_VALUE
    partial = {k: v for k, v in WELCOME["interlocks"].items() if k != "force"}
    assert code_of(raw({"type": "welcome", **WELCOME, "interlocks": partial})) is \
        ErrorCode.BAD_VALUE
    assert code_of(raw({"type": "welcome", **WELCOME, "acceleration_noise": -0.1})) is \
        ErrorCode.BAD_VALUE


def test_welcome_specimen_is_null_or_complete_and_physical():
    base = {k: v for k, v in WELCOME.items() if k != "specimen"}
    good = {"mass": 100.0, "frequency": 5.0, "damping": 0.05}
    welcome = opened(sealed(encode(MsgType.WELCOME, {**base, "specimen": good})))
    assert welcome.fields["specimen"] == good
    assert code_of(raw({"type": "welcome", **base})) is ErrorCode.BAD_HEADER  # required
    for bad in ({"damping": 1.5}, {"frequency": 0.0}, {"mass": float("nan")}):
        fields = {**base, "specimen": {**good, **bad}}
        assert code_of(raw({"type": "welcome", **fields})) is ErrorCode.BAD_VALUE
    partial = {**base, "specimen": {"mass": 100.0}}
    assert code_of(raw({"type": "welcome", **partial})) is ErrorCode.BAD_VALUE


def test_error_codes_on_the_wire_are_known_ones():
    msg = opened(sealed(encode(MsgType.ERROR, {"code": 6, "message": "busy", "fatal": True})))
    assert msg.fields["code"] is ErrorCode.BUSY
    assert code_of(raw({"type": "error", "code": 42, "message": "?", "fatal": True})) is \
        ErrorCode.BAD_VALUE
    assert code_of(raw({"type": "error", "code": int(ErrorCode.CONNECTION_LOST),
                        "message": "local only", "fatal": True})) is ErrorCode.BAD_VALUE


def test_client_mac_is_hmac_sha256_of_label_and_nonces():
    token, sn, cn = b"k" * 32, "ab" * 32, "cd" * 32
    expected = hmac.new(token, b"shaketest-rig/2 client" + bytes.fromhex(sn) + bytes.fromhex(cn),
                        hashlib.sha256).hexdigest()
    assert auth.client_mac(token, sn, cn) == expected
    assert auth.macs_equal(expected, expected) and not auth.macs_equal(expected, "0" * 64)


def test_hkdf_matches_rfc5869_test_case_1():
    okm = auth.hkdf_sha256(bytes([0x0B]) * 22, bytes(range(13)), bytes(range(0xF0, 0xFA)), 42)
    assert okm.hex() == ("3cb25f25faacd57a90434f64d0362f2a2d2d0a90cf1a5a4c5db02d56ecc4c5bf"
                         "34007208d5b887185865")


def test_session_keys_are_hkdf_of_token_and_both_nonces():
    token, sn, cn = b"t" * 20, "01" * 32, "02" * 32
    to_rig, to_client = auth.session_keys(token, sn, cn)
    prk = hmac.new(bytes.fromhex(sn + cn), token, hashlib.sha256).digest()
    t1 = hmac.new(prk, b"shaketest-rig/2 session keys\x01", hashlib.sha256).digest()
    t2 = hmac.new(prk, t1 + b"shaketest-rig/2 session keys\x02", hashlib.sha256).digest()
    assert (to_rig, to_client) == (t1, t2) and to_rig != to_client
    assert auth.session_keys(token, sn, "03" * 32)[0] != to_rig  # fresh nonce, fresh keys


def test_seal_is_hmac_over_the_message_and_its_counter():
    key = b"k" * 32
    plain = encode(MsgType.AT_REST, {"last_seq": 3})
    sealed = seal(plain, key, 5)
    body = b"SHKS" + plain[4:]
    counter, tag = SEAL.unpack(sealed[len(body):])
    assert sealed.startswith(body) and counter == 5 and len(sealed) == len(plain) + 40
    assert tag == hmac.new(key, body + (5).to_bytes(8, "little"), hashlib.sha256).digest()
    assert decode(sealed, key, expected=5).fields == {"last_seq": 3}


def test_altered_replayed_and_reordered_sealed_messages_are_refused():
    key = b"k" * 32
    sealed = seal(encode(MsgType.AT_REST, {"last_seq": 3}), key, 5)
    flipped = bytearray(sealed)
    flipped[PREFIX.size + 5] ^= 0x01  # one bit of the header
    for data, k, expected, code in [
        (bytes(flipped), key, 5, ErrorCode.BAD_MAC),
        (sealed, b"x" * 32, 5, ErrorCode.BAD_MAC),  # the other direction's key
        (sealed, key, 6, ErrorCode.REPLAYED),
        (sealed, key, 4, ErrorCode.OUT_OF_ORDER),
    ]:
        with pytest.raises(ProtocolError) as info:
            decode(data, k, expected)
        assert info.value.code is code


T1 = "9f3c61d0a7b24e58c1e6f0293ad47b15"  # 32 random hex digits (16 bytes): strong enough
T2 = "Qm7x-Lp2Vr9k_Zt4Nw8sJc6Hd3Fb5Ga1Ye0u"  # random letters, digits and signs


def test_token_from_env_file_and_refusals(tmp_path):
    assert auth.load_token(env={auth.TOKEN_ENV: T1 + "\n"}) == T1.encode()
    # ASCII whitespace only is stripped; a non-breaking space is part of the token
    assert auth.load_token(env={auth.TOKEN_ENV: "\u00a0" + T1}) == b"\xc2\xa0" + T1.encode()
    f = tmp_path / "rig.token"
    f.write_text(T2 + "\n")
    os.chmod(f, 0o600)
    assert auth.load_token(env={auth.TOKEN_FILE_ENV: str(f)}) == T2.encode()
    assert auth.load_token(f, env={auth.TOKEN_ENV: T1}) == T2.encode()  # file wins
    with pytest.raises(InputError, match="SHAKETEST_RIG_TOKEN"):
        auth.load_token(env={})
    with pytest.raises(InputError, match="at least 16"):
        auth.load_token(env={auth.TOKEN_ENV: "short"})
    os.chmod(f, 0o644)
    with pytest.raises(InputError, match="chmod 600"):
        auth.load_token(f, env={})
