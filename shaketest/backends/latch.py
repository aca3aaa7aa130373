"""The rig's "table not safe" latch and its "table away from rest" marker, kept on disk so that
they outlive the rig (docs/rig-protocol.md, "Obligations").

The latch is a small JSON file ``{"reason", "time"}``: while it exists every new session is
refused with ``TABLE_NOT_SAFE``. It is written whole and durably (a temporary file, fsynced,
renamed over the latch, the folder fsynced) before the session that set it lets go of the
connection. Anything in its place that cannot be read as a latch (unreadable, not UTF-8, not
JSON, a folder) counts as one: the rig refuses sessions and says why.

The marker ``<latch>.moving`` exists, written the same way, for as long as the table is away
from rest: the rig writes it before it plays the first frame after rest and removes it once a
ramp-down has been confirmed. A rig that finds one when it starts was stopped (killed, crashed,
the machine lost power) without bringing the table to rest, and latches. :func:`clear_latch`
removes the latch, and a marker whose rig is no longer running.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

MARKER_SUFFIX = ".moving"
MAX_LATCH_BYTES = 64 * 1024  # a latch is a line; anything longer is not one (read no more)


def marker_path(latch_file: str | os.PathLike) -> Path:
    """Where the "table away from rest" marker of ``latch_file`` lives."""
    return Path(f"{os.fspath(latch_file)}{MARKER_SUFFIX}")


def now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def read_record(path: str | os.PathLike) -> dict | None:
    """The JSON object in ``path`` ({"reason", "time", ...}), None if there is no file.

    What cannot be read as one (an unreadable file, a folder, bytes that are not UTF-8 JSON, an
    object without a text ``reason``) is returned as a record saying so: it is never ignored.
    """
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_LATCH_BYTES + 1)
    except FileNotFoundError:
        return None
    except OSError as exc:
        return {"reason": f"{path} cannot be read ({exc.strerror or exc})", "time": ""}
    try:
        data = json.loads(raw.decode("utf-8"))
        if not isinstance(data, dict) or not isinstance(data.get("reason"), str):
            raise ValueError("no 'reason'")
    except ValueError:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        return {"reason": f"{path} is present but is not a latch record (not UTF-8 JSON "
                          "with a 'reason')", "time": ""}
    return {**data, "reason": data["reason"], "time": str(data.get("time", ""))}


def write_record(path: str | os.PathLike, record: dict) -> None:
    """Write ``record`` to ``path`` whole and durably: a temporary file in the same folder,
    fsynced, renamed over ``path``, then the folder fsynced.

    Raises
    ------
    OSError
        If any step fails (the temporary file is removed).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    data = (json.dumps(record) + "\n").encode()
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    _sync_folder(path)


def remove_record(path: str | os.PathLike) -> None:
    """Remove ``path`` (if there), durably (the folder fsynced). Raises OSError."""
    try:
        os.unlink(path)
    except FileNotFoundError:
        return
    _sync_folder(Path(path))


def _sync_folder(path: Path) -> None:
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return  # some file systems cannot open a folder; the rename itself has happened
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_latch(path: str | os.PathLike) -> dict | None:
    """The latch recorded in ``path`` ({"reason", "time"}), or None if the table is cleared."""
    record = read_record(path)
    return None if record is None else {"reason": record["reason"], "time": record["time"]}


def write_marker(latch_file: str | os.PathLike) -> None:
    """Record, durably, that the table is leaving rest (raises OSError if it cannot)."""
    write_record(marker_path(latch_file), {
        "reason": "the rig stopped while the table was away from rest, without a confirmed "
                  "ramp-down", "time": now(), "pid": os.getpid()})


def marker_latch(latch_file: str | os.PathLike) -> dict | None:
    """The latch a marker left by a rig that stopped away from rest means, or None."""
    record = read_record(marker_path(latch_file))
    if record is None:
        return None
    pid = record.get("pid")
    by = f" (rig process {pid})" if isinstance(pid, int) else ""
    return {"reason": f"{record['reason']}{by}", "time": record["time"]}


def _alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: it exists
        return True
    return True


def clear_latch(path: str | os.PathLike) -> dict | None:
    """Clear the latch in ``path`` (the operator has inspected the table), and a marker left
    by a rig that is no longer running; returns what they said, or None if there was neither.

    Raises
    ------
    OSError
        If the latch (or a stale marker) exists but cannot be removed.
    """
    latch = read_latch(path)
    remove_record(path)
    marker = read_record(marker_path(path))
    if marker is not None and not _alive(marker.get("pid")):
        stale = marker_latch(path)
        remove_record(marker_path(path))
        latch = latch or stale
    return latch
