"""Rig protocol v2: the fields of every message type and the checks on their values.

Each checker takes ``(name, value)`` and returns the checked (normalised) value or raises
:class:`~.codes.ProtocolError` with ``BAD_VALUE``; :func:`validate_fields` refuses a missing or
unknown field with ``BAD_HEADER``. The tables here are docs/rig-protocol.md, "Messages" and
"The declaration".
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ..safety.interlocks import Interlocks
from .codes import (
    EXTENSION_PREFIX,
    MAC_BYTES,
    MAX_CHANNELS,
    MAX_FRAME_SAMPLES,
    MAX_FS,
    MAX_HELLO_TEXT,
    MAX_NAME,
    MAX_QUANTITY,
    MAX_SEQ,
    MAX_SETTINGS_ENTRIES,
    MAX_SETTINGS_TABLES,
    MAX_TEXT,
    MAX_TIMEOUT,
    MAX_VERSION,
    MAX_VERSIONS,
    NONCE_BYTES,
    UNIT_NAME,
    WIRE_CODE_LIMIT,
    ErrorCode,
    MsgType,
    ProtocolError,
    channel_name_problem,
)

Checker = Callable[[str, object], object]
HEX_DIGITS = frozenset("0123456789abcdef")


def _bad(name: str, why: str) -> ProtocolError:
    return ProtocolError(ErrorCode.BAD_VALUE, f"field '{name}' {why}")


def integer(lo: int, hi: int) -> Checker:
    def check(name, value):
        if isinstance(value, bool) or not isinstance(value, int):
            raise _bad(name, f"must be an integer, got {type(value).__name__}")
        if not lo <= value <= hi:
            raise _bad(name, f"must be in [{lo}, {hi}], got {value}")
        return value
    return check


def number(lo: float, hi: float, lo_open: bool = False) -> Checker:
    def check(name, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _bad(name, f"must be a number, got {type(value).__name__}")
        if isinstance(value, int) and not -MAX_SEQ <= value <= MAX_SEQ:
            raise _bad(name, "is an integer too large to be exact")
        value = float(value)
        if not math.isfinite(value):
            raise _bad(name, "must be finite")
        if value > hi or value < lo or (lo_open and value == lo):
            raise _bad(name, f"must be in {'(' if lo_open else '['}{lo}, {hi}], got {value}")
        return value
    return check


def text(max_len: int) -> Checker:
    def check(name, value):
        if not isinstance(value, str):
            raise _bad(name, f"must be a string, got {type(value).__name__}")
        if len(value) > max_len:  # characters are Unicode code points
            raise _bad(name, f"is longer than {max_len} characters")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:  # a lone surrogate escape (\ud800) is no character
            raise _bad(name, "is not valid Unicode (a lone surrogate)") from None
        return value
    return check


def hex_bytes(n_bytes: int) -> Checker:
    """Exactly ``2 n_bytes`` lowercase hex digits (uppercase is refused: one spelling only)."""
    def check(name, value):
        if not isinstance(value, str) or len(value) != 2 * n_bytes or set(value) - HEX_DIGITS:
            raise _bad(name, f"must be {2 * n_bytes} lowercase hex digits")
        return value
    return check


def boolean(name, value):
    if not isinstance(value, bool):
        raise _bad(name, "must be true or false")
    return value


def error_code(name, value):
    integer(1, WIRE_CODE_LIMIT - 1)(name, value)
    try:
        return ErrorCode(value)
    except ValueError:
        raise _bad(name, f"is not a known error code ({value})") from None


def channels(name, value):
    """A list of 1..32 ``[name, units]`` pairs with unique names of the safe set
    (:data:`~.codes.CHANNEL_NAME`) and ASCII units (:data:`~.codes.UNIT_NAME`)."""
    if not isinstance(value, list) or not 1 <= len(value) <= MAX_CHANNELS:
        raise _bad(name, f"must be a list of 1..{MAX_CHANNELS} [name, units] pairs")
    out, seen = [], set()
    for item in value:
        if not (isinstance(item, list) and len(item) == 2):
            raise _bad(name, "entries must be [name, units] pairs")
        ch, units = (text(MAX_NAME)(name, v) for v in item)
        problem = channel_name_problem(ch, MAX_NAME)
        if problem:
            raise _bad(name, f"channel name {ch[:MAX_NAME]!r} {problem}")
        if ch in seen:
            raise _bad(name, f"has a repeated channel name {ch!r}")
        if not UNIT_NAME.fullmatch(units):
            raise _bad(name, f"channel {ch!r} has units {units!r}; units are printable ASCII "
                       "without spaces (m/s^2, N*m)")
        seen.add(ch)
        out.append((ch, units))
    return out


def exact_object(keys: tuple[str, ...], checks: dict[str, Checker]) -> Checker:
    def check(name, value):
        if not isinstance(value, dict) or set(value) != set(keys):
            raise _bad(name, f"must be an object with exactly {', '.join(keys)}")
        return {k: checks[k](f"{name}.{k}", value[k]) for k in keys}
    return check


POSITIVE = number(0.0, MAX_QUANTITY, lo_open=True)
NON_NEGATIVE = number(0.0, MAX_QUANTITY)


def per_channel(check: Checker) -> Checker:
    """One number for every drive channel, or (protocol 3) a list of 1..32, one per channel;
    a list is returned as a tuple. Whether its length matches the drive channels, and whether
    the negotiated version allows a list, is the declaration's rule (:mod:`.declaration`)."""
    def checked(name, value):
        if not isinstance(value, list):
            return check(name, value)
        if not 1 <= len(value) <= MAX_CHANNELS:
            raise _bad(name, f"must be a number or a list of 1..{MAX_CHANNELS} numbers, one "
                       "per drive channel")
        return tuple(check(f"{name}[{k}]", v) for k, v in enumerate(value))
    return checked


SECONDS = number(0.0, MAX_TIMEOUT)
LIMIT_FIELDS = ("stroke", "velocity", "acceleration", "force")
SPECIMEN_FIELDS = ("mass", "frequency", "damping")
INTERLOCK_FIELDS = tuple(Interlocks.__dataclass_fields__)
TRIP_FIELDS = ("detector", "value", "limit", "units", "time")

limits = exact_object(LIMIT_FIELDS, dict.fromkeys(LIMIT_FIELDS, per_channel(POSITIVE)))
interlocks = exact_object(INTERLOCK_FIELDS, {**dict.fromkeys(INTERLOCK_FIELDS, POSITIVE),
                                             "ramp_down_seconds": SECONDS,
                                             "high_frequency_window": SECONDS})
_specimen = exact_object(SPECIMEN_FIELDS, {"mass": POSITIVE, "frequency": POSITIVE,
                                           "damping": number(0.0, 1.0)})
trip = exact_object(TRIP_FIELDS, {"detector": text(MAX_NAME), "value": number(-MAX_QUANTITY,
                                  MAX_QUANTITY), "limit": NON_NEGATIVE,
                                  "units": text(MAX_NAME), "time": SECONDS})


def specimen(name, value):
    """null (rigid payload) or {mass kg > 0, frequency Hz > 0, damping in [0, 1]}."""
    return None if value is None else _specimen(name, value)


def json_object(name, value):
    if not isinstance(value, dict):
        raise _bad(name, "must be a JSON object")
    return value


def versions(name, value):
    if not isinstance(value, list) or not 1 <= len(value) <= MAX_VERSIONS:
        raise _bad(name, f"must be a list of 1..{MAX_VERSIONS} protocol versions")
    return [VERSION(name, v) for v in value]


def setting_name(field, value):
    """A name of the channel-name syntax (a controller, a gain, a model key)."""
    value = text(MAX_NAME)(field, value)
    problem = channel_name_problem(value, MAX_NAME)
    if problem:
        raise _bad(field, f"{value[:MAX_NAME]!r} {problem}")
    return value


def _setting(field, value):
    """One setting: a finite number within ±MAX_QUANTITY, true/false, or a short text."""
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        return text(MAX_NAME)(field, value)
    return number(-MAX_QUANTITY, MAX_QUANTITY)(field, value)


def _entries(field, value, check, max_entries=MAX_SETTINGS_ENTRIES, allow_empty=False):
    if not isinstance(value, dict) or len(value) > max_entries or (not value
                                                                   and not allow_empty):
        raise _bad(field, f"must be an object of {0 if allow_empty else 1}..{max_entries} "
                   "entries")
    return {setting_name(f"{field} key", k): check(f"{field}.{k}", v) for k, v in value.items()}


def gains(field, value):
    """``settings.gains``: gain name → number or bool (section 25)."""
    return _entries(field, value, _setting)


def model(field, value):
    """``settings.model``: name → a setting, or → an object of name → setting (one level)."""
    def entry(f, v):
        return _entries(f, v, _setting) if isinstance(v, dict) else _setting(f, v)
    return _entries(field, value, entry, MAX_SETTINGS_TABLES + MAX_SETTINGS_ENTRIES,
                    allow_empty=True)


def settings_capability(field, value):
    """``welcome.x_settings``: {controllers: 1..16 names, active: one of them, id: text}."""
    if not isinstance(value, dict) or set(value) != {"controllers", "active", "id"}:
        raise _bad(field, "must be an object with exactly controllers, active, id")
    names = value["controllers"]
    if not isinstance(names, list) or not 1 <= len(names) <= MAX_SETTINGS_TABLES:
        raise _bad(field, f"controllers must be a list of 1..{MAX_SETTINGS_TABLES} names")
    names = [setting_name(f"{field}.controllers", v) for v in names]
    active = setting_name(f"{field}.active", value["active"])
    if active not in names:
        raise _bad(field, f"active controller {active!r} is not among its controllers")
    return {"controllers": names, "active": active, "id": text(MAX_NAME)(f"{field}.id",
                                                                      value["id"])}


SEQ = integer(1, MAX_SEQ)
SAMPLES = integer(1, MAX_FRAME_SAMPLES)
N_CHANNELS = integer(1, MAX_CHANNELS)
VERSION = integer(1, MAX_VERSION)
REASON = text(MAX_TEXT)

#: type -> {field: checker}; every listed field is required, nothing else is allowed
#: (except :data:`OPTIONAL` fields and ignored ``x_``-prefixed extensions).
SCHEMAS: dict[MsgType, dict[str, Checker]] = {
    MsgType.HELLO: {"protocol": VERSION, "client": text(MAX_HELLO_TEXT)},
    MsgType.CHALLENGE: {"protocol": VERSION, "nonce": hex_bytes(NONCE_BYTES)},
    MsgType.AUTH: {"client_nonce": hex_bytes(NONCE_BYTES), "mac": hex_bytes(MAC_BYTES)},
    MsgType.WELCOME: {
        "session": text(MAX_NAME), "name": text(MAX_TEXT),
        "fs": number(0.0, MAX_FS, lo_open=True),
        "drive_channels": channels, "response_channels": channels, "limits": limits,
        "moving_mass": per_channel(POSITIVE), "friction_force": per_channel(NON_NEGATIVE),
        "specimen": specimen,
        "interlocks": interlocks, "acceleration_noise": NON_NEGATIVE,
        "heartbeat_timeout": number(0.0, MAX_TIMEOUT, lo_open=True),
        "ramp_down_seconds": SECONDS, "max_frame_samples": SAMPLES, "provenance": json_object,
    },
    MsgType.DRIVE: {"seq": SEQ, "n_samples": SAMPLES, "n_channels": N_CHANNELS},
    MsgType.RESPONSE: {"seq": SEQ, "n_samples": SAMPLES, "n_channels": N_CHANNELS},
    MsgType.HEARTBEAT: {},
    MsgType.RAMP_DOWN: {"reason": REASON},
    MsgType.AT_REST: {"last_seq": integer(0, MAX_SEQ)},
    MsgType.ABORT: {"reason": REASON},
    MsgType.BYE: {},
    MsgType.ERROR: {"code": error_code, "message": text(MAX_TEXT), "fatal": boolean},
    MsgType.SETTINGS: {"id": text(MAX_NAME), "controller": setting_name, "gains": gains,
                       "model": model},
    MsgType.SETTINGS_RESULT: {"id": text(MAX_NAME), "accepted": boolean,
                              "message": text(MAX_TEXT)},
}
#: type -> {field: checker} for fields that may be present
OPTIONAL: dict[MsgType, dict[str, Checker]] = {
    MsgType.ERROR: {"x_versions": versions, "trip": trip},
    # section 25: optional, so a rig without them is the same v2 rig (and an older client,
    # which ignores x_ fields, reads a rig with them as before)
    MsgType.WELCOME: {"x_piston_area": POSITIVE, "x_settings": settings_capability},
}
#: message types that carry a payload -> header fields giving its shape (rows, columns)
PAYLOAD_SHAPE: dict[MsgType, tuple[str, str]] = {
    MsgType.DRIVE: ("n_channels", "n_samples"),
    MsgType.RESPONSE: ("n_channels", "n_samples"),
}


def validate_fields(mtype: MsgType, fields: dict) -> dict:
    """Check a header's fields against :data:`SCHEMAS`; return them normalised.

    Unknown ``x_`` fields are dropped.

    Raises
    ------
    ProtocolError
        ``BAD_HEADER`` for a missing or unknown field, ``BAD_VALUE`` for a bad value.
    """
    schema, optional = SCHEMAS[mtype], OPTIONAL.get(mtype, {})
    missing = [k for k in schema if k not in fields]
    unknown = [k for k in fields if k not in schema and k not in optional
               and not k.startswith(EXTENSION_PREFIX)]
    if missing or unknown:
        raise ProtocolError(ErrorCode.BAD_HEADER, f"'{mtype}' message: missing fields "
                            f"{missing or 'none'}, unknown fields {unknown or 'none'}")
    out = {k: check(k, fields[k]) for k, check in schema.items()}
    out.update({k: check(k, fields[k]) for k, check in optional.items() if k in fields})
    return out


def payload_shape(mtype: MsgType, fields: dict) -> tuple[int, int] | None:
    """(rows, samples) of the payload a validated header announces, or None."""
    if mtype not in PAYLOAD_SHAPE:
        return None
    rows_key, cols_key = PAYLOAD_SHAPE[mtype]
    return fields[rows_key], fields[cols_key]
