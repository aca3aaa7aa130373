"""When a response file of the ``files:DIR`` exchange counts, and what it must not show.

A response counts only once it is complete and belongs to the frame that was played
(docs/rig-protocol.md, "File exchange"): its *completion marker* ``response_000k.done``, a TOML file
written after the response, names this session and frame, the number of samples and the
SHA-256 of the response file's bytes. Until a marker with the right digest is there the response
is not read, so a file still being written, or cut short, is never parsed. Symlinks and files
outside the session folder are refused. A response that counts is then checked against the
table's interlocks (:mod:`shaketest.safety.interlocks`): a measured value past a detector's
threshold raises :class:`~shaketest.safety.interlocks.InterlockTrip`.
"""

from __future__ import annotations

import hashlib
import math
import os
import stat
import tomllib
from pathlib import Path

import numpy as np

from ..defaults import FILES_MAX_RESPONSE_BYTES, FILES_MAX_RESPONSE_BYTES_CAP
from ..errors import InputError
from ..safety.interlocks import DETECTOR_UNITS, Interlocks, InterlockTrip
from .codes import MAX_QUANTITY

MARKER_SUFFIX = ".done"
MAX_MARKER_BYTES = 64 * 1024  # a marker is four lines; nothing longer is read
READ_CHUNK = 1 << 20  # bytes read (and hashed) at a time
LIMIT_HINT = ("; export only the drive's samples and columns, or raise 'max_response_bytes' "
              "in rig.toml")
MARKER_KEYS = {"session": str, "frame": int, "samples": int, "sha256": str}
#: detectors a response file can feed: measured channel -> detector
CHANNEL_DETECTORS = {"displacement": "displacement", "velocity": "velocity",
                     "acceleration": "acceleration", "force": "force"}


class NotYet(Exception):
    """The response is not complete yet: no marker, a marker still incomplete, or a response
    whose bytes do not match the marker's digest (yet). The message says which."""


def read_inside(folder: Path, name: str, what: str, limit: int = MAX_MARKER_BYTES,
                digest: dict | None = None) -> bytes:
    """Bytes of ``folder/name``: a plain file directly in ``folder``, never through a symlink or
    a hard link, read in chunks and never more than ``limit`` bytes.

    With ``digest`` ({"sha256": hex, "cache": dict}), the bytes are hashed as they are read and
    must have that SHA-256; a file whose size, time and identity have not changed since it last
    failed to match is not read again.

    Raises
    ------
    NotYet
        If it does not exist (yet), or (``digest``) its bytes do not match (yet).
    InputError
        A name with a folder part, a symlink, a hard link, something that is not a regular
        file, or a file larger than ``limit``.
    """
    if not name or Path(name).name != name or name in (".", ".."):
        raise InputError(f"{folder}: {what} {name!r} is not a file name in the session folder; "
                         "name a file directly in it")
    path = folder / name
    if path.is_symlink():
        raise InputError(f"{path}: {what} is a symlink; write the file itself in the session "
                         "folder")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except FileNotFoundError:
        raise NotYet(f"missing: {path}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot open {what} ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{path}: {what} is not a regular file")
        if st.st_nlink > 1:  # another name for it may lie anywhere on the file system
            raise InputError(f"{path}: {what} is a hard link ({st.st_nlink} names); write the "
                             "file itself in the session folder")
        if not os.path.samefile(os.path.dirname(os.path.realpath(path)), folder):
            raise InputError(f"{path}: {what} lies outside the session folder {folder}")
        if st.st_size > limit:
            raise InputError(f"{path}: {what} is {st.st_size} bytes, over the {limit}-byte "
                             f"limit{LIMIT_HINT if limit != MAX_MARKER_BYTES else ''}")
        identity = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
        if digest is not None and digest["cache"].get(name, (None,))[0] == identity:
            raise NotYet(digest["cache"][name][1])  # unchanged since it last did not match
        return _read_bounded(f, path, what, limit, digest, name, identity)


def _read_bounded(f, path: Path, what: str, limit: int, digest: dict | None, name: str,
                  identity: tuple) -> bytes:
    data, hasher = bytearray(), hashlib.sha256()
    while chunk := f.read(READ_CHUNK):
        data += chunk
        hasher.update(chunk)
        if len(data) > limit:  # it grew while being read
            raise InputError(f"{path}: {what} grew past the {limit}-byte limit while it was "
                             "read; write it whole before its marker")
    if digest is not None and hasher.hexdigest() != digest["sha256"].lower():
        why = (f"{path}: SHA-256 {hasher.hexdigest()[:12]}… does not match "
               f"{digest['marker']}'s {digest['sha256'][:12]}… (still being written, or "
               "corrupt)")
        digest["cache"][name] = (identity, why)
        raise NotYet(why)
    return bytes(data)


def read_marker(folder: Path, name: str, session: str, frame: int, samples: int) -> dict:
    """The completion marker of ``frame``, checked to belong to this ``session`` and frame.

    Raises
    ------
    NotYet
        No marker yet, or one that does not parse or lacks a field (it may be being written).
    InputError
        A marker of another session or frame, or of another sample count.
    """
    path = folder / name
    try:
        marker = tomllib.loads(read_inside(folder, name, "completion marker").decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise NotYet(f"{path}: not a TOML marker yet ({exc})") from None
    missing = [k for k, kind in MARKER_KEYS.items() if not isinstance(marker.get(k), kind)
               or isinstance(marker.get(k), bool)]
    if missing:  # perhaps caught half-written: waited for, and named if it stays so
        raise NotYet(f"{path}: completion marker needs {', '.join(missing)} "
                         f"(session = \"...\", frame = {frame}, samples = {samples}, "
                         "sha256 = \"<hex of the response file>\")")
    if marker["session"] != session:
        raise InputError(f"{path}: belongs to session {marker['session']!r}, not this one "
                         f"({session!r}): a stale or copied answer; export this frame again")
    if marker["frame"] != frame:
        raise InputError(f"{path}: is for frame {marker['frame']}, not frame {frame}")
    if marker["samples"] != samples:
        raise InputError(f"{path}: declares {marker['samples']} samples, the drive has "
                         f"{samples}; export exactly the drive's duration")
    return marker


def complete_text(folder: Path, name: str, marker: dict, marker_name: str,
                  limit: int = FILES_MAX_RESPONSE_BYTES, cache: dict | None = None) -> str:
    """The response file's text, once its bytes (at most ``limit``) match the marker's SHA-256.

    ``cache`` (kept by the caller across polls) spares reading again a file that has not
    changed since it last did not match.

    Raises
    ------
    NotYet
        Missing, or not (yet) the bytes the marker declares.
    """
    data = read_inside(folder, name, "response file", limit, {
        "sha256": marker["sha256"], "marker": marker_name,
        "cache": {} if cache is None else cache})
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{folder / name}: not UTF-8 text ({exc})") from None


def response_limit(decl: dict, path: Path) -> int:
    """``max_response_bytes``: the largest response file read (refused unread beyond)."""
    value = decl.get("max_response_bytes", FILES_MAX_RESPONSE_BYTES)
    if (isinstance(value, bool) or not isinstance(value, int)
            or not 1 <= value <= FILES_MAX_RESPONSE_BYTES_CAP):
        raise InputError(f"{path}: 'max_response_bytes' must be a whole number of bytes from 1 "
                         f"to {FILES_MAX_RESPONSE_BYTES_CAP}, got {value!r}")
    return value


def check_interlocks(channels: dict, interlocks: Interlocks, fs: float, t0: float,
                     axes: dict | None = None) -> None:
    """Raise :class:`InterlockTrip` for the first measured sample past a detector's threshold.

    ``channels`` are SI; ``t0`` (s) is the time of the frame's first sample in the drive.
    ``axes`` (a multi-axis table) maps each axis name to ``(interlocks, units)``: its channels
    ``<axis>.displacement`` … are checked against its own thresholds (units ``rad`` for an
    angle axis), and a trip names the axis (``y.displacement``); ``interlocks`` is then unused.
    """
    first = None
    for prefix, (il, units) in (axes or {"": (interlocks, "m")}).items():
        for channel, detector in CHANNEL_DETECTORS.items():
            data = channels.get(f"{prefix}.{channel}" if prefix else channel)
            if data is None:
                continue
            limit = getattr(il, detector)
            over = np.flatnonzero(np.abs(data) > limit)
            if over.size and (first is None or over[0] < first[0]):
                name = f"{prefix}.{detector}" if prefix else detector
                unit = DETECTOR_UNITS[detector]
                if units == "rad" and detector != "force":
                    unit = unit.replace("m", "rad", 1)
                first = (int(over[0]), name, float(abs(data[over[0]])), limit, unit)
    if first is not None:
        i, detector, value, limit, unit = first
        raise InterlockTrip(detector, value, limit, unit, t0 + i / fs)


def parse_interlocks(table, limits, where: str, example: str) -> Interlocks:
    """Interlocks from an optional ``[interlocks]`` table (any subset of the thresholds, SI),
    the rest from :meth:`Interlocks.for_limits`."""
    defaults = Interlocks.for_limits(limits).as_dict()
    if table is None:
        return Interlocks(**defaults)
    if not isinstance(table, dict):
        raise InputError(f"{where}: [interlocks] must be a table; example:\n{example}")
    unknown = sorted(set(table) - set(defaults))
    if unknown:
        raise InputError(f"{where} [interlocks]: unknown key {unknown[0]!r}; use "
                         f"{', '.join(defaults)}")
    for key, value in table.items():
        if (not isinstance(value, (int, float)) or isinstance(value, bool)
                or not math.isfinite(value) or not 0 < value <= MAX_QUANTITY):
            raise InputError(f"{where} [interlocks]: '{key}' must be a positive number up to "
                             f"{MAX_QUANTITY:g} (SI), "
                             f"got {value!r}")
        defaults[key] = float(value)
    return Interlocks(**defaults)
