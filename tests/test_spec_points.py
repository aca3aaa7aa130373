"""The points docs/rig-protocol.md makes explicit (its section 24) hold in the code: integers and
numbers, digits and the minus sign, characters, extensions in nested objects, empty text, a
counter past its bound, a byte-order mark."""

import json

import pytest
from rig_helpers import declaration

from shaketest.backends.codes import MAX_COUNTER
from shaketest.backends.protocol import (
    MAGIC,
    SEAL,
    SEALED_MAGIC,
    ErrorCode,
    ProtocolError,
    decode,
    decode_header,
    encode,
    seal,
    tag,
)

KEY = bytes(32)


def _code(raw: bytes) -> ErrorCode:
    with pytest.raises(ProtocolError) as info:
        decode_header(raw)
    return info.value.code


def test_an_integer_field_refuses_1_0_and_a_number_field_takes_an_integer():
    assert _code(b'{"type":"at_rest","last_seq":1.0}') is ErrorCode.BAD_VALUE
    assert _code(b'{"type":"at_rest","last_seq":1e0}') is ErrorCode.BAD_VALUE
    assert decode_header(b'{"type":"at_rest","last_seq":1}')[1]["last_seq"] == 1
    decl = declaration(fs=1000)  # an integer in a number field
    assert decode_header(json.dumps({"type": "welcome", **decl}).encode())[1]["fs"] == 1000.0


def test_the_minus_sign_is_not_a_digit():
    sixteen = "-" + "9" * 16
    assert _code(f'{{"type":"at_rest","last_seq":{sixteen}}}'.encode()) is ErrorCode.BAD_VALUE
    with pytest.raises(ProtocolError, match="range|in \\["):  # parsed (16 digits), then ranged
        decode_header(f'{{"type":"at_rest","last_seq":{sixteen}}}'.encode())
    with pytest.raises(ProtocolError, match="17 digits"):
        decode_header(b'{"type":"at_rest","last_seq":-' + b"9" * 17 + b"}")


def test_characters_are_code_points_and_a_lone_surrogate_is_refused():
    ok = decode_header('{"type":"ramp_down","reason":"é"}'.encode())
    assert ok[1]["reason"] == "é"
    long_ = "é" * 1024  # 1 024 characters, 2 048 bytes: within MAX_TEXT
    assert decode_header(json.dumps({"type": "abort", "reason": long_}).encode())
    assert _code(json.dumps({"type": "abort", "reason": long_ + "é"}).encode()) \
        is ErrorCode.BAD_VALUE
    assert _code(b'{"type":"ramp_down","reason":"\\ud800"}') is ErrorCode.BAD_VALUE


def test_x_fields_only_at_the_top_level():
    decl = declaration(x_vendor={"anything": 1})
    assert decode_header(json.dumps({"type": "welcome", **decl}).encode())
    nested = declaration()
    nested["limits"] = {**nested["limits"], "x_margin": 0.1}
    assert _code(json.dumps({"type": "welcome", **nested}).encode()) is ErrorCode.BAD_VALUE
    free = declaration(provenance={"x_anything": [1, 2], "preset": "paper"})
    assert decode_header(json.dumps({"type": "welcome", **free}).encode())


def test_reason_and_message_may_be_empty():
    assert decode_header(b'{"type":"ramp_down","reason":""}')[1]["reason"] == ""
    assert decode_header(b'{"type":"error","code":9,"message":"","fatal":false}')


def test_a_byte_order_mark_is_not_json():
    assert _code(b'\xef\xbb\xbf{"type":"bye"}') is ErrorCode.BAD_HEADER


def test_a_counter_above_its_bound_is_out_of_order_and_never_sent():
    plain = encode("heartbeat")
    rest = plain[len(MAGIC):]
    big = MAX_COUNTER + 1
    forged = SEALED_MAGIC + rest + SEAL.pack(big, tag(KEY, (SEALED_MAGIC, rest), big))
    with pytest.raises(ProtocolError) as info:
        decode(forged, KEY, expected=5)
    assert info.value.code is ErrorCode.OUT_OF_ORDER
    with pytest.raises(ProtocolError, match="exhausted"):
        seal(plain, KEY, big)
