"""Rig streaming protocol v2: framing, strict JSON headers, and sealed (authenticated) messages.

Shared by both ends (:mod:`shaketest.backends.rig` is the client,
:mod:`shaketest.backends.emulator` a rig). The wire format is specified in
``docs/rig-protocol.md``; this module is its executable form. A message is::

    magic | uint32 header_len | uint32 payload_len | JSON header | float64 payload [| seal]

all little-endian. ``SHKT`` messages are plain (the handshake, and refusals before
authentication); ``SHKS`` messages end with a seal, a uint64 message counter and an
HMAC-SHA256 tag over everything before it, under the session key of their direction
(:mod:`.auth`). Every length is bounded before anything is buffered, a sealed message is
authenticated before its header is parsed, and every value is checked (no duplicate keys,
finite and bounded numbers, known fields, ranges) before a message is handed on.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math

import numpy as np

from .codes import (  # noqa: F401  (re-exported: the names both ends use)
    MAC_BYTES,
    MAGIC,
    MAX_CHANNELS,
    MAX_COUNTER,
    MAX_FRAME_SAMPLES,
    MAX_HEADER_BYTES,
    MAX_INT_DIGITS,
    MAX_NAME,
    MAX_PAYLOAD_BYTES,
    MAX_QUANTITY,
    MAX_SEQ,
    MAX_TEXT,
    MIN_HEADER_BYTES,
    NONCE_BYTES,
    PREAUTH_MAX_HEADER_BYTES,
    PREFIX,
    PROTOCOL_VERSION,
    SAMPLE_DTYPE,
    SEAL,
    SEALED_MAGIC,
    SUPPORTED_VERSIONS,
    WIRE_CODE_LIMIT,
    ErrorCode,
    Message,
    MsgType,
    ProtocolError,
)
from .schema import payload_shape, validate_fields


def _framing(message: str) -> ProtocolError:
    return ProtocolError(ErrorCode.BAD_FRAMING, message)


# ---- encode ----------------------------------------------------------------------------------

def encode(mtype: MsgType, fields: dict | None = None, payload=None) -> bytes:
    """One plain (``SHKT``) message as bytes, validated exactly as the receiver will.

    Parameters
    ----------
    mtype : MsgType
    fields : dict, optional
        Header fields (``type`` is added).
    payload : array_like, optional
        ``drive``/``response``: 2-D (channels, samples) or, for one channel, 1-D. Finite.

    Raises
    ------
    ProtocolError
        If the message would be refused by the other end.
    """
    mtype = MsgType(mtype)
    fields = validate_fields(mtype, dict(fields or {}))
    shape = payload_shape(mtype, fields)
    body = b""
    if shape is not None:
        data = np.ascontiguousarray(payload, dtype=SAMPLE_DTYPE).reshape(-1)
        if data.size != shape[0] * shape[1]:
            raise _framing(f"'{mtype}' payload has {data.size} values, header announces "
                           f"{shape[0]} x {shape[1]}")
        _check_samples(mtype, data)
        body = data.tobytes()
    elif payload is not None:
        raise _framing(f"'{mtype}' messages carry no payload")
    header = json.dumps({"type": str(mtype), **_jsonable(fields)}, allow_nan=False,
                        separators=(",", ":")).encode()
    if len(header) > MAX_HEADER_BYTES:
        raise _framing(f"'{mtype}' header is {len(header)} bytes, over the "
                       f"{MAX_HEADER_BYTES}-byte bound")
    return PREFIX.pack(MAGIC, len(header), len(body)) + header + body


def _jsonable(fields: dict) -> dict:
    return {k: (int(v) if isinstance(v, ErrorCode) else v) for k, v in fields.items()}


def tag(key: bytes, sealed_part, counter: int) -> bytes:
    """HMAC-SHA256 under ``key`` of a sealed message up to its tag, the counter included:
    ``HMAC(key, prefix | header | payload | counter as uint64 LE)`` (pieces fed in turn, so
    a 32 MiB payload is never copied for it)."""
    mac = hmac.new(key, digestmod=hashlib.sha256)
    for piece in (sealed_part if isinstance(sealed_part, tuple) else (sealed_part,)):
        mac.update(piece)
    mac.update(counter.to_bytes(8, "little"))
    return mac.digest()


def seal(plain: bytes, key: bytes, counter: int) -> bytes:
    """Turn a plain message into a sealed one: magic ``SHKS``, then counter and tag appended."""
    if not 0 <= counter <= MAX_COUNTER:
        raise ProtocolError(ErrorCode.BAD_VALUE, "message counter exhausted; start a new session")
    rest = memoryview(plain)[len(MAGIC):]
    return b"".join((SEALED_MAGIC, rest,
                     SEAL.pack(counter, tag(key, (SEALED_MAGIC, rest), counter))))


# ---- decode ----------------------------------------------------------------------------------

def check_magic(start: bytes, allowed=(MAGIC, SEALED_MAGIC)) -> None:
    """Refuse a stream whose first bytes cannot begin an allowed message (byte by byte)."""
    n = min(len(start), len(MAGIC))
    if not any(start[:n] == magic[:n] for magic in allowed):
        names = " or ".join(repr(m) for m in allowed)
        raise _framing(f"expected a message starting with {names}, got {bytes(start[:n])!r}")


def decode_prefix(prefix: bytes) -> tuple[bool, int, int]:
    """(sealed?, header length, payload length) from the 12-byte prefix, checked against the
    bounds. A plain message (the only kind before authentication) has a header of at most
    :data:`PREAUTH_MAX_HEADER_BYTES` and no payload."""
    magic, header_len, payload_len = PREFIX.unpack(prefix)
    check_magic(magic)
    sealed = magic == SEALED_MAGIC
    max_header = MAX_HEADER_BYTES if sealed else PREAUTH_MAX_HEADER_BYTES
    max_payload = MAX_PAYLOAD_BYTES if sealed else 0
    where = "" if sealed else " in a plain message (before authentication)"
    if not MIN_HEADER_BYTES <= header_len <= max_header:
        raise _framing(f"header length {header_len} outside [{MIN_HEADER_BYTES}, {max_header}] "
                       f"bytes{where}")
    if payload_len > max_payload or payload_len % SAMPLE_DTYPE.itemsize:
        raise _framing(f"payload length {payload_len} is not a multiple of 8 up to "
                       f"{max_payload} bytes{where}")
    return sealed, header_len, payload_len


def open_seal(message: bytes, key: bytes, expected: int) -> None:
    """Check a whole sealed message: its tag under ``key``, then its counter.

    Raises
    ------
    ProtocolError
        ``BAD_MAC`` if the tag is wrong (altered, or not from the session's peer),
        ``REPLAYED`` for a counter already received, ``OUT_OF_ORDER`` for one that skips ahead.
    """
    counter, received = SEAL.unpack(message[-SEAL.size:])
    if not hmac.compare_digest(tag(key, memoryview(message)[:-SEAL.size], counter), received):
        raise ProtocolError(ErrorCode.BAD_MAC, "message failed authentication (altered on the "
                            "way, or not sent by this session's peer)")
    if counter < expected:
        raise ProtocolError(ErrorCode.REPLAYED, f"message {counter} was already received "
                            f"(expected message {expected}): a replay")
    if counter > expected:
        raise ProtocolError(ErrorCode.OUT_OF_ORDER, f"message {counter} arrived when message "
                            f"{expected} was expected: messages were reordered or withheld")


def _reject_constant(name: str):
    raise ProtocolError(ErrorCode.BAD_VALUE, f"header contains {name}; numbers must be finite")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ProtocolError(ErrorCode.BAD_VALUE, f"header number {text[:32]} is not finite")
    return value


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ProtocolError(ErrorCode.BAD_VALUE, f"header integer {text[:20]}... has "
                            f"{len(text.lstrip('-'))} digits, more than {MAX_INT_DIGITS}")
    return int(text)


def _unique_keys(pairs: list) -> dict:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen, dup = set(), ""
        for k, _ in pairs:
            if k in seen:
                dup = k
                break
            seen.add(k)
        raise ProtocolError(ErrorCode.BAD_HEADER, f"header has the key {dup[:MAX_NAME]!r} "
                            "twice; each key may appear once")
    return obj


def parse_json(raw: bytes):
    """Strict JSON: UTF-8, no duplicate keys, no NaN/Infinity, integers of at most
    :data:`MAX_INT_DIGITS` digits, floats finite."""
    try:
        return json.loads(raw.decode("utf-8"), object_pairs_hook=_unique_keys,
                          parse_constant=_reject_constant, parse_float=_finite_float,
                          parse_int=_bounded_int)
    except ProtocolError:
        raise
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(ErrorCode.BAD_HEADER, f"header is not UTF-8 JSON ({exc})") from None


def decode_header(raw: bytes) -> tuple[MsgType, dict]:
    """Parse and validate a JSON header: known type, known fields, finite values."""
    obj = parse_json(raw)
    if not isinstance(obj, dict) or not isinstance(obj.get("type"), str):
        raise ProtocolError(ErrorCode.BAD_HEADER, "header must be a JSON object with a 'type'")
    try:
        mtype = MsgType(obj.pop("type"))
    except ValueError:
        raise ProtocolError(ErrorCode.BAD_HEADER, "unknown message type") from None
    return mtype, validate_fields(mtype, obj)


def decode_body(header: bytes, payload: bytes, sealed: bool = False) -> Message:
    """A validated :class:`Message` from its header and payload bytes (prefix already read)."""
    mtype, fields = decode_header(header)
    shape = payload_shape(mtype, fields)
    expected = 0 if shape is None else shape[0] * shape[1] * SAMPLE_DTYPE.itemsize
    if len(payload) != expected:
        raise _framing(f"'{mtype}' payload is {len(payload)} bytes, header announces "
                       f"{expected}")
    if shape is None:
        return Message(mtype, fields, None, sealed)
    data = np.frombuffer(payload, dtype=SAMPLE_DTYPE).astype(float).reshape(shape)
    _check_samples(mtype, data)
    return Message(mtype, fields, data, sealed)


def _check_samples(mtype: MsgType, data: np.ndarray) -> None:
    """Every sample finite and within ±:data:`MAX_QUANTITY` (SI), before anything computes
    with it: a 1e308 in a drive would overflow the limit check's arithmetic."""
    if not np.all(np.isfinite(data)):
        raise ProtocolError(ErrorCode.BAD_VALUE, f"'{mtype}' payload contains NaN or inf")
    if data.size and np.max(np.abs(data)) > MAX_QUANTITY:
        raise ProtocolError(ErrorCode.BAD_VALUE, f"'{mtype}' payload has a sample of magnitude "
                            f"{np.max(np.abs(data)):.3g}, beyond {MAX_QUANTITY:g} (SI)")


def decode(data: bytes, key: bytes | None = None, expected: int = 0) -> Message:
    """Decode exactly one complete message (tests and tools; streams use the transport).

    A sealed message is opened with ``key`` (its tag and counter checked first).
    """
    if len(data) < PREFIX.size:
        raise _framing(f"message shorter than its {PREFIX.size}-byte prefix")
    sealed, header_len, payload_len = decode_prefix(data[:PREFIX.size])
    size = PREFIX.size + header_len + payload_len + (SEAL.size if sealed else 0)
    if len(data) != size:
        raise _framing("message length disagrees with its prefix")
    if sealed:
        if key is None:
            raise _framing("a sealed message, but no session key")
        open_seal(data, key, expected)
    start = PREFIX.size + header_len
    return decode_body(data[PREFIX.size:start], data[start:start + payload_len], sealed)
