"""Rig protocol v2: constants, message types, error codes and the protocol's exception.

The wire format is specified in ``docs/rig-protocol.md``; the sections named below are its
sections. This module holds the names both ends share and nothing else, so that the field
checkers (:mod:`.schema`), the framing (:mod:`.protocol`) and the transport can import it
without cycles.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import numpy as np

from ..errors import BackendError

PROTOCOL_VERSION = 2  # one drive channel (the displacement): every single-channel session
#: several drive channels, per-channel limits ("Multi-channel tables, version 3")
MULTI_CHANNEL_VERSION = 3
#: what this client speaks; a rig speaks the one its table needs (:func:`rig_versions`)
SUPPORTED_VERSIONS = (PROTOCOL_VERSION, MULTI_CHANNEL_VERSION)
MAGIC = b"SHKT"  # a plain message (handshake, refusals before authentication)
SEALED_MAGIC = b"SHKS"  # an authenticated message: followed by a 40-byte seal
#: magic, header length, payload length (little-endian); fixed in every protocol version.
PREFIX = struct.Struct("<4sII")
#: message counter (uint64 LE) + HMAC-SHA256 tag, after the payload of a sealed message
SEAL = struct.Struct("<Q32s")
SAMPLE_DTYPE = np.dtype("<f8")

MAX_HEADER_BYTES = 64 * 1024
MAX_CHANNELS = 32
MAX_FRAME_SAMPLES = 1 << 17  # 131 s at 1 kHz
MAX_PAYLOAD_BYTES = MAX_CHANNELS * MAX_FRAME_SAMPLES * SAMPLE_DTYPE.itemsize  # 32 MiB
#: before authentication: a header this long at most, and no payload ("Bounds")
PREAUTH_MAX_HEADER_BYTES = 4096
MAX_TEXT = 1024  # characters in a free-text field (reason, message, name)
MAX_HELLO_TEXT = 256  # characters in hello.client (pre-authentication)
MAX_NAME = 64  # characters in a channel name or unit
MAX_SEQ = (1 << 53) - 1  # exact in a JSON number (IEEE double)
MAX_INT_DIGITS = 16  # decimal digits of MAX_SEQ: a longer JSON integer is refused unparsed
MAX_COUNTER = (1 << 63) - 1  # a sender ends the session before its message counter passes it
MAX_FS = 1.0e6  # Hz
MAX_TIMEOUT = 3600.0  # s, for any declared timeout or ramp time
MAX_QUANTITY = 1.0e9  # bound on any declared physical quantity (SI)
MAX_VERSIONS = 16  # entries in error.x_versions
MAX_SETTINGS_ENTRIES = 64  # gains of a settings message, keys of each of its model tables
MAX_SETTINGS_TABLES = 16  # tables in a settings message's model, controllers in x_settings
NONCE_BYTES = 32
MAC_BYTES = 32  # HMAC-SHA256
EXTENSION_PREFIX = "x_"  # header fields a reader ignores (unless this version defines them)
MIN_HEADER_BYTES = 2  # "{}"
MAX_VERSION = 0xFFFF
WIRE_CODE_LIMIT = 100  # error codes at or above this are local-only and never sent
#: a channel name (docs/rig-protocol.md, "Channels"): ASCII letters, digits, ``_`` and ``-``,
#: in parts joined by single dots (``x.acceleration``, ``act.x1.force``), starting with a
#: letter. Names become HDF5 paths (``response/<name>``) and CSV headers: a ``/`` would nest
#: groups, ``.`` or ``..`` name the group itself, and non-ASCII is not what every lab tool reads.
CHANNEL_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*(\.[A-Za-z0-9_-]+)*")
#: a unit: printable ASCII without spaces (``m/s^2``; a torque is ``N*m`` on the wire)
UNIT_NAME = re.compile(r"[!-~]+")


def channel_name_problem(name: str, max_len: int = 64) -> str:
    """Why ``name`` is not a safe channel name ('' when it is)."""
    if not isinstance(name, str) or not name:
        return "is empty"
    if len(name) > max_len:
        return f"is longer than {max_len} characters"
    if not CHANNEL_NAME.fullmatch(name):
        return ("must be ASCII letters, digits, '_' and '-', in parts joined by single dots, "
                "starting with a letter (e.g. 'x.acceleration')")
    return ""


def rig_versions(n_drive_channels: int) -> tuple[int, ...]:
    """The versions a rig speaks for a table of ``n_drive_channels`` drive channels: v2 for
    one (so a single-channel session is the v2 session, byte for byte), v3 for several (a v2
    client could not drive them and is refused at ``hello``)."""
    return (PROTOCOL_VERSION,) if n_drive_channels == 1 else (MULTI_CHANNEL_VERSION,)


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
    #: the optional inner-loop settings (section 25): only to a rig that declares x_settings
    SETTINGS = "settings"
    SETTINGS_RESULT = "settings_result"


class ErrorCode(IntEnum):
    """Typed errors (docs/rig-protocol.md, "Errors"). Codes below 100 travel on the wire;
    100+ are raised locally only."""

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
    TABLE_NOT_SAFE = 13
    BAD_MAC = 14
    REPLAYED = 15
    OUT_OF_ORDER = 16
    INTERLOCK_TRIP = 17
    CONNECTION_LOST = 100
    RIG_AUTH_FAILED = 101


class ProtocolError(BackendError):
    """A message could not be sent, received or accepted; ``code`` says why.

    ``extra`` holds typed fields an ``error`` message carries besides its text
    (``x_versions``, ``trip``).
    """

    def __init__(self, code: ErrorCode, message: str, fatal: bool = True,
                 extra: dict | None = None):
        super().__init__(message)
        self.code = ErrorCode(code)
        self.fatal = fatal
        self.extra = dict(extra or {})


@dataclass
class Message:
    """A decoded, validated message: its type, header fields, payload (2-D: channels x
    samples, or None) and whether it arrived sealed (authenticated by the session key)."""

    type: MsgType
    fields: dict = field(default_factory=dict)
    payload: np.ndarray | None = None
    sealed: bool = False
