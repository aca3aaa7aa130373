"""Rig streaming protocol v1: message types, error codes, framing and validation.

Shared by both ends (:mod:`shaketest.backends.rig` is the client,
:mod:`shaketest.backends.emulator` a rig). The wire format is specified in
``docs/rig-protocol.md``; this module is its executable form. A message is::

    magic b"SHKT" | uint32 header_len | uint32 payload_len | JSON header | float64 payload

all little-endian. The header is a UTF-8 JSON object with a ``type``; the payload, present only in
``drive`` and ``response`` messages, is raw IEEE-754 float64 little-endian, channel-major. Every
length is bounded before anything is allocated and every value is checked (finite numbers, known
fields, ranges) before a message is handed on, so a malformed message never reaches the table.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import numpy as np

from ..errors import BackendError

PROTOCOL_VERSION = 1
SUPPORTED_VERSIONS = (PROTOCOL_VERSION,)
MAGIC = b"SHKT"
#: magic, header length, payload length (little-endian); fixed in every protocol version.
PREFIX = struct.Struct("<4sII")
SAMPLE_DTYPE = np.dtype("<f8")

MAX_HEADER_BYTES = 64 * 1024
MAX_CHANNELS = 32
MAX_FRAME_SAMPLES = 1 << 17  # 131 s at 1 kHz
MAX_PAYLOAD_BYTES = MAX_CHANNELS * MAX_FRAME_SAMPLES * SAMPLE_DTYPE.itemsize  # 32 MiB
MAX_TEXT = 1024  # characters in a free-text field (reason, message, name)
MAX_NAME = 64  # characters in a channel name or unit
MAX_SEQ = (1 << 53) - 1  # exact in a JSON number (IEEE double)
MAX_FS = 1.0e6  # Hz
MAX_TIMEOUT = 3600.0  # s, for any declared timeout or ramp time
NONCE_BYTES = 32
MAC_BYTES = 32  # HMAC-SHA256
EXTENSION_PREFIX = "x_"  # header fields ignored by v1 readers
MIN_HEADER_BYTES = 2  # "{}"
MAX_VERSION = 0xFFFF
MAX_QUANTITY = 1.0e9  # bound on any declared physical quantity (SI)
WIRE_CODE_LIMIT = 100  # error codes at or above this are local-only and never sent


class MsgType(StrEnum):
    """The ``type`` of a message (docs/rig-protocol.md, "Messages")."""

    HELLO = "hello"
    CHALLENGE = "challenge"
    AUTH = "auth"
    WELCOME = "welcome"
    DRIVE = "drive"
    RESPONSE = "response"
    HEARTBEAT = "heartbeat"
    RAMP_DOWN = "ramp_down"
    AT_REST = "at_rest"
    ABORT = "abort"
    BYE = "bye"
    ERROR = "error"


class ErrorCode(IntEnum):
    """Typed errors. Codes below 100 travel on the wire; 100+ are raised locally only."""

    BAD_FRAMING = 1
    BAD_HEADER = 2
    BAD_VALUE = 3
    UNSUPPORTED_VERSION = 4
    AUTH_FAILED = 5
    BUSY = 6
    UNEXPECTED_MESSAGE = 7
    SEQUENCE = 8
    LIMIT_EXCEEDED = 9
    TIMEOUT = 10
    BACKEND_FAILURE = 11
    SHUTTING_DOWN = 12
    CONNECTION_LOST = 100
    RIG_AUTH_FAILED = 101


class ProtocolError(BackendError):
    """A message could not be sent, received or accepted; ``code`` says why."""

    def __init__(self, code: ErrorCode, message: str, fatal: bool = True):
        super().__init__(message)
        self.code = ErrorCode(code)
        self.fatal = fatal


@dataclass
class Message:
    """A decoded, validated message: its type, header fields and payload (2-D or None)."""

    type: MsgType
    fields: dict = field(default_factory=dict)
    payload: np.ndarray | None = None


# ---- field checkers: each returns the checked value or raises ProtocolError ----------------

Checker = Callable[[str, object], object]


def _bad(name: str, why: str) -> ProtocolError:
    return ProtocolError(ErrorCode.BAD_VALUE, f"field '{name}' {why}")


def _integer(lo: int, hi: int) -> Checker:
    def check(name, value):
        if isinstance(value, bool) or not isinstance(value, int):
            raise _bad(name, f"must be an integer, got {type(value).__name__}")
        if not lo <= value <= hi:
            raise _bad(name, f"must be in [{lo}, {hi}], got {value}")
        return value
    return check


def _number(lo: float, hi: float, lo_open: bool = False) -> Checker:
    def check(name, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _bad(name, f"must be a number, got {type(value).__name__}")
        value = float(value)
        if not math.isfinite(value):
            raise _bad(name, "must be finite")
        if value > hi or value < lo or (lo_open and value == lo):
            raise _bad(name, f"must be in {'(' if lo_open else '['}{lo}, {hi}], got {value}")
        return value
    return check


def _text(max_len: int) -> Checker:
    def check(name, value):
        if not isinstance(value, str):
            raise _bad(name, f"must be a string, got {type(value).__name__}")
        if len(value) > max_len:
            raise _bad(name, f"is longer than {max_len} characters")
        return value
    return check


def _hex(n_bytes: int) -> Checker:
    def check(name, value):
        if not isinstance(value, str) or len(value) != 2 * n_bytes:
            raise _bad(name, f"must be {2 * n_bytes} hex digits")
        try:
            bytes.fromhex(value)
        except ValueError:
            raise _bad(name, "must be hex digits") from None
        return value.lower()
    return check


def _boolean(name, value):
    if not isinstance(value, bool):
        raise _bad(name, "must be true or false")
    return value


def _error_code(name, value):
    _integer(1, WIRE_CODE_LIMIT - 1)(name, value)
    try:
        return ErrorCode(value)
    except ValueError:
        raise _bad(name, f"is not a known error code ({value})") from None


def _channels(name, value):
    if not isinstance(value, list) or not 1 <= len(value) <= MAX_CHANNELS:
        raise _bad(name, f"must be a list of 1..{MAX_CHANNELS} [name, units] pairs")
    out, seen = [], set()
    for item in value:
        if not (isinstance(item, list) and len(item) == 2):
            raise _bad(name, "entries must be [name, units] pairs")
        ch, units = (_text(MAX_NAME)(name, v) for v in item)
        if not ch or ch in seen:
            raise _bad(name, f"has an empty or repeated channel name {ch!r}")
        seen.add(ch)
        out.append((ch, units))
    return out


_POSITIVE = _number(0.0, MAX_QUANTITY, lo_open=True)
LIMIT_FIELDS = ("stroke", "velocity", "acceleration", "force")


def _limits(name, value):
    if not isinstance(value, dict) or set(value) != set(LIMIT_FIELDS):
        raise _bad(name, f"must be an object with exactly {', '.join(LIMIT_FIELDS)}")
    return {k: _POSITIVE(f"{name}.{k}", value[k]) for k in LIMIT_FIELDS}


SPECIMEN_FIELDS = ("mass", "frequency", "damping")


def _specimen(name, value):
    """null (rigid payload) or {mass kg > 0, frequency Hz > 0, damping in [0, 1]}."""
    if value is None:
        return None
    if not isinstance(value, dict) or set(value) != set(SPECIMEN_FIELDS):
        raise _bad(name, f"must be null or an object with exactly {', '.join(SPECIMEN_FIELDS)}")
    checks = {"mass": _POSITIVE, "frequency": _POSITIVE, "damping": _number(0.0, 1.0)}
    return {k: check(f"{name}.{k}", value[k]) for k, check in checks.items()}


def _object(name, value):
    if not isinstance(value, dict):
        raise _bad(name, "must be a JSON object")
    return value


_SEQ = _integer(1, MAX_SEQ)
_SAMPLES = _integer(1, MAX_FRAME_SAMPLES)
_VERSION = _integer(1, MAX_VERSION)
_REASON = _text(MAX_TEXT)

#: type -> {field: checker}; every listed field is required, nothing else is allowed
#: (except ``x_``-prefixed extensions).
SCHEMAS: dict[MsgType, dict[str, Checker]] = {
    MsgType.HELLO: {"protocol": _VERSION, "client": _text(MAX_TEXT)},
    MsgType.CHALLENGE: {"protocol": _VERSION, "nonce": _hex(NONCE_BYTES)},
    MsgType.AUTH: {"client_nonce": _hex(NONCE_BYTES), "mac": _hex(MAC_BYTES)},
    MsgType.WELCOME: {
        "server_mac": _hex(MAC_BYTES), "session": _text(MAX_NAME), "name": _text(MAX_TEXT),
        "fs": _number(0.0, MAX_FS, lo_open=True), "channels": _channels, "limits": _limits,
        "moving_mass": _POSITIVE, "friction_force": _number(0.0, MAX_QUANTITY),
        "specimen": _specimen,
        "heartbeat_timeout": _number(0.0, MAX_TIMEOUT, lo_open=True),
        "ramp_down_seconds": _number(0.0, MAX_TIMEOUT),
        "max_frame_samples": _SAMPLES, "provenance": _object,
    },
    MsgType.DRIVE: {"seq": _SEQ, "n_samples": _SAMPLES},
    MsgType.RESPONSE: {"seq": _SEQ, "n_samples": _SAMPLES,
                       "n_channels": _integer(1, MAX_CHANNELS)},
    MsgType.HEARTBEAT: {},
    MsgType.RAMP_DOWN: {"reason": _REASON},
    MsgType.AT_REST: {"frames": _integer(0, MAX_SEQ)},
    MsgType.ABORT: {"reason": _REASON},
    MsgType.BYE: {},
    MsgType.ERROR: {"code": _error_code, "message": _text(MAX_TEXT), "fatal": _boolean},
}
#: message types that carry a payload -> header fields giving its shape (rows, columns)
PAYLOAD_SHAPE: dict[MsgType, tuple[str | None, str]] = {
    MsgType.DRIVE: (None, "n_samples"),
    MsgType.RESPONSE: ("n_channels", "n_samples"),
}


def validate_fields(mtype: MsgType, fields: dict) -> dict:
    """Check a header's fields against :data:`SCHEMAS`; return them normalised.

    Raises
    ------
    ProtocolError
        ``BAD_HEADER`` for a missing or unknown field, ``BAD_VALUE`` for a bad value.
    """
    schema = SCHEMAS[mtype]
    missing = [k for k in schema if k not in fields]
    unknown = [k for k in fields if k not in schema and not k.startswith(EXTENSION_PREFIX)]
    if missing or unknown:
        raise ProtocolError(ErrorCode.BAD_HEADER, f"'{mtype}' message: missing fields "
                            f"{missing or 'none'}, unknown fields {unknown or 'none'}")
    return {k: check(k, fields[k]) for k, check in schema.items()}


def payload_shape(mtype: MsgType, fields: dict) -> tuple[int, int] | None:
    """(rows, samples) of the payload a validated header announces, or None."""
    if mtype not in PAYLOAD_SHAPE:
        return None
    rows_key, cols_key = PAYLOAD_SHAPE[mtype]
    return (fields[rows_key] if rows_key else 1), fields[cols_key]


# ---- encode / decode -----------------------------------------------------------------------

def encode(mtype: MsgType, fields: dict | None = None, payload=None) -> bytes:
    """One message as bytes, validated exactly as the receiver will validate it.

    Parameters
    ----------
    mtype : MsgType
    fields : dict, optional
        Header fields (``type`` is added).
    payload : array_like, optional
        ``drive``: 1-D samples; ``response``: 2-D (channels, samples). Must be finite.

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
            raise ProtocolError(ErrorCode.BAD_FRAMING, f"'{mtype}' payload has {data.size} "
                                f"values, header announces {shape[0]} x {shape[1]}")
        if not np.all(np.isfinite(data)):
            raise ProtocolError(ErrorCode.BAD_VALUE, f"'{mtype}' payload contains NaN or inf")
        body = data.tobytes()
    elif payload is not None:
        raise ProtocolError(ErrorCode.BAD_FRAMING, f"'{mtype}' messages carry no payload")
    header = json.dumps({"type": str(mtype), **_jsonable(fields)}, allow_nan=False,
                        separators=(",", ":")).encode()
    if len(header) > MAX_HEADER_BYTES:
        raise ProtocolError(ErrorCode.BAD_FRAMING, f"'{mtype}' header is {len(header)} bytes, "
                            f"over the {MAX_HEADER_BYTES}-byte bound")
    return PREFIX.pack(MAGIC, len(header), len(body)) + header + body


def _jsonable(fields: dict) -> dict:
    return {k: (int(v) if isinstance(v, ErrorCode) else v) for k, v in fields.items()}


def check_magic(start: bytes) -> None:
    """Refuse a stream whose first bytes cannot begin a message (checked byte by byte)."""
    n = min(len(start), len(MAGIC))
    if start[:n] != MAGIC[:n]:
        raise ProtocolError(ErrorCode.BAD_FRAMING,
                            "stream does not start with the protocol magic b'SHKT'")


def decode_prefix(prefix: bytes) -> tuple[int, int]:
    """Header and payload lengths from the 12-byte prefix, checked against the bounds."""
    magic, header_len, payload_len = PREFIX.unpack(prefix)
    check_magic(magic)
    if not MIN_HEADER_BYTES <= header_len <= MAX_HEADER_BYTES:
        raise ProtocolError(ErrorCode.BAD_FRAMING, f"header length {header_len} outside "
                            f"[{MIN_HEADER_BYTES}, {MAX_HEADER_BYTES}] bytes")
    if payload_len > MAX_PAYLOAD_BYTES or payload_len % SAMPLE_DTYPE.itemsize:
        raise ProtocolError(ErrorCode.BAD_FRAMING, f"payload length {payload_len} is not a "
                            f"multiple of 8 up to {MAX_PAYLOAD_BYTES} bytes")
    return header_len, payload_len


def _reject_constant(name: str):
    raise ProtocolError(ErrorCode.BAD_VALUE, f"header contains {name}; numbers must be finite")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ProtocolError(ErrorCode.BAD_VALUE, f"header number {text[:32]} is not finite")
    return value


def decode_header(raw: bytes) -> tuple[MsgType, dict]:
    """Parse and validate a JSON header: known type, known fields, finite values."""
    try:
        obj = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant,
                         parse_float=_finite_float)
    except ProtocolError:
        raise
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(ErrorCode.BAD_HEADER, f"header is not UTF-8 JSON ({exc})") from None
    if not isinstance(obj, dict) or not isinstance(obj.get("type"), str):
        raise ProtocolError(ErrorCode.BAD_HEADER, "header must be a JSON object with a 'type'")
    try:
        mtype = MsgType(obj.pop("type"))
    except ValueError:
        raise ProtocolError(ErrorCode.BAD_HEADER, "unknown message type") from None
    return mtype, validate_fields(mtype, obj)


def decode_body(header: bytes, payload: bytes) -> Message:
    """A validated :class:`Message` from its header and payload bytes (prefix already read)."""
    mtype, fields = decode_header(header)
    shape = payload_shape(mtype, fields)
    expected = 0 if shape is None else shape[0] * shape[1] * SAMPLE_DTYPE.itemsize
    if len(payload) != expected:
        raise ProtocolError(ErrorCode.BAD_FRAMING, f"'{mtype}' payload is {len(payload)} bytes, "
                            f"header announces {expected}")
    if shape is None:
        return Message(mtype, fields)
    data = np.frombuffer(payload, dtype=SAMPLE_DTYPE).astype(float).reshape(shape)
    if not np.all(np.isfinite(data)):
        raise ProtocolError(ErrorCode.BAD_VALUE, f"'{mtype}' payload contains NaN or inf")
    return Message(mtype, fields, data)


def decode(data: bytes) -> Message:
    """Decode exactly one complete message (tests and tools; streams use the transport)."""
    if len(data) < PREFIX.size:
        raise ProtocolError(ErrorCode.BAD_FRAMING,
                            f"message shorter than its {PREFIX.size}-byte prefix")
    header_len, payload_len = decode_prefix(data[:PREFIX.size])
    if len(data) != PREFIX.size + header_len + payload_len:
        raise ProtocolError(ErrorCode.BAD_FRAMING, "message length disagrees with its prefix")
    start = PREFIX.size + header_len
    return decode_body(data[PREFIX.size:start], data[start:])
