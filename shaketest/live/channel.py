"""The live view's side channel: what a running test writes, frame by frame, for a viewer.

A run started with ``--live`` appends one JSON line per event to a small file next to its
artifact (:func:`channel_path`): ``run`` when it starts, ``stage`` when a stage begins (a
pretest, an iterate pass, a sine, a sweep, a played drive, with its reference), ``play``
when a session starts playing frames (what the table declares: rate, interlock thresholds),
``frame`` after every measured frame (its drive and response), ``note`` for what a stage
concludes (a pass's metrics), ``stop`` when playback stops early and ``end`` when the
run ends. Arrays are stored as base64 of their little-endian bytes.

Why a side channel and not the artifact: the artifact is an HDF5 file the run holds open
for writing while a pass streams into it (:mod:`shaketest.artifacts.stream`), without
SWMR; HDF5's file locking refuses a second process that opens it (or, with locking off,
lets it read metadata half written). A viewer therefore never opens the artifact: it
follows this file, which the run only appends whole lines to and never reads, so the
viewer can neither block nor slow the writer, and a viewer that crashes or never starts
changes nothing for the run.

The writer is off unless a command opens it (:func:`writing`): every hook
(:func:`frame`, :func:`stage`, :func:`note`, :func:`stopped`) then costs one context-variable
lookup. A channel that cannot be written (a full disk) is closed with one warning and the
test goes on.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import sys
import time
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

#: suffix of the side channel beside a file artifact
SUFFIX = ".live"
#: name of the side channel inside an output folder (qualify)
FOLDER_NAME = "live.jsonl"
#: format version, in the ``run`` record
VERSION = 1
#: response channels a frame carries (the rest a viewer does not show); float32 suffices for
#: those the verdict does not judge
EXACT_CHANNELS = ("acceleration", "displacement")
SHOWN_CHANNELS = EXACT_CHANNELS + ("velocity", "pressure", "reference",
                                   "specimen_acceleration")

_current: ContextVar[ChannelWriter | None] = ContextVar("shaketest_live", default=None)


def channel_path(output: str | os.PathLike, folder: bool | None = None) -> Path:
    """The side channel of the artifact ``output`` (``RUN.h5`` -> ``RUN.h5.live``), or of the
    output folder ``output`` (``folder`` True, or None and ``output`` is a folder):
    ``FOLDER/live.jsonl``."""
    out = Path(output)
    if folder or (folder is None and out.is_dir()):
        return out / FOLDER_NAME
    return out.with_name(out.name + SUFFIX)


def encode(a, dtype: str = "<f8") -> dict:
    """An array as a JSON-able dict (base64 of its bytes, little-endian)."""
    arr = np.ascontiguousarray(np.asarray(a), dtype=dtype)
    return {"b64": base64.b64encode(arr.tobytes()).decode("ascii"), "dtype": dtype,
            "shape": list(arr.shape)}


def decode(d: dict) -> np.ndarray:
    """Inverse of :func:`encode`."""
    raw = base64.b64decode(d["b64"])
    return np.frombuffer(raw, dtype=d["dtype"]).reshape(d["shape"])


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return encode(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)  # JSON has no NaN
    return value


@dataclass
class ChannelWriter:
    """Appends whole JSON lines to the side channel at ``path`` (created afresh)."""

    path: Path
    stream: object = field(default=None, repr=False)
    frames: int = 0

    def open(self, meta: dict) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.stream = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 (kept open)
        self.write({"t": "run", "version": VERSION, "pid": os.getpid(),
                    "host": socket.gethostname(), "started": time.time(), **meta})

    def write(self, record: dict) -> None:
        """One record, one line, flushed to the system (a reader sees whole lines only)."""
        if self.stream is None:
            return
        try:
            self.stream.write(json.dumps(_jsonable(record), allow_nan=False) + "\n")
            self.stream.flush()
        except (OSError, ValueError) as exc:
            self.close()
            print(f"warning: the live view's channel {self.path} could not be written "
                  f"({exc}); the test goes on without it", file=sys.stderr)

    def close(self) -> None:
        if self.stream is not None:
            try:
                self.stream.close()
            except OSError:
                pass
            self.stream = None


@contextmanager
def writing(path: str | os.PathLike, **meta):
    """Write the side channel at ``path`` while the block runs (the hooks write to it).

    Ends with an ``end`` record saying whether the block finished or how it stopped.
    """
    writer = ChannelWriter(Path(path))
    try:
        writer.open(meta)
    except OSError as exc:
        raise InputError(f"--live: cannot write the live view's channel {path} ({exc}); "
                         "choose a writable --output folder") from exc
    token = _current.set(writer)
    try:
        yield writer
    except BaseException as exc:
        writer.write({"t": "end", "ok": False, "why": str(exc) or type(exc).__name__,
                      "time": time.time()})
        raise
    else:
        writer.write({"t": "end", "ok": True, "time": time.time()})
    finally:
        _current.reset(token)
        writer.close()


def active() -> bool:
    """A side channel is being written (some stages then add what only the view needs)."""
    return _current.get() is not None


def stage(kind: str, **fields) -> None:
    """A stage begins (``kind``: pretest, pass, sine, sweep, beat, play); arrays in ``fields``
    (the reference acceleration, m/s², at ``fs``) are stored whole."""
    w = _current.get()
    if w is not None:
        w.write({"t": "stage", "kind": kind, "time": time.time(), **fields})


def frame(info, index: int, n_frames: int, drive, response) -> None:
    """Frame ``index`` of ``n_frames`` was measured: its drive (m) and response.

    Called by :func:`shaketest.backends.interface.play_frames` after every frame; frame 0 is
    preceded by a ``play`` record of what the table declares.
    """
    w = _current.get()
    if w is None:
        return
    if index == 0:
        il = getattr(info, "interlocks", None)
        w.write({"t": "play", "fs": float(info.fs), "table": info.name,
                 "units": dict(info.channels), "n_frames": int(n_frames),
                 "interlocks": None if il is None else il.as_dict(),
                 "piston_area": info.piston_area})
    chans = {name: encode(response.channels[name],
                          "<f8" if name in EXACT_CHANNELS else "<f4")
             for name in SHOWN_CHANNELS if name in response.channels}
    w.frames += 1
    w.write({"t": "frame", "i": int(index), "n": int(n_frames), "seq": w.frames,
             "time": time.time(), "drive": encode(drive, "<f4"), "channels": chans})


def note(kind: str, **fields) -> None:
    """What a stage concluded (``pass_end`` with the pass's metrics, ...)."""
    w = _current.get()
    if w is not None:
        w.write({"t": "note", "kind": kind, "time": time.time(), **fields})


def stopped(why: str, trip: dict | None = None) -> None:
    """Playback stopped early: why, and the interlock trip if one stopped it."""
    w = _current.get()
    if w is not None:
        w.write({"t": "stop", "why": why, "trip": trip, "time": time.time()})


@dataclass
class ChannelReader:
    """Follows a side channel: :meth:`read` returns the records appended since the last call.

    Only whole lines are returned; a file that was replaced or truncated (a new run at the
    same name) starts again from its beginning (``restarted`` set).
    """

    path: Path
    offset: int = 0
    rest: bytes = b""
    inode: int | None = None
    restarted: bool = False

    def read(self, most: int | None = None) -> list[dict]:
        """New records (at most ``most`` lines' worth); [] when nothing new or no file yet."""
        self.restarted = False
        try:
            with open(self.path, "rb") as f:
                st = os.fstat(f.fileno())
                if self.inode is not None and (st.st_ino != self.inode
                                               or st.st_size < self.offset):
                    self.offset, self.rest, self.restarted = 0, b"", True
                self.inode = st.st_ino
                f.seek(self.offset)
                data = f.read()
        except FileNotFoundError:
            return []
        self.offset += len(data)
        lines = (self.rest + data).split(b"\n")
        self.rest = lines.pop()
        if most is not None and len(lines) > most:  # keep the rest for the next call
            self.rest = b"\n".join(lines[most:]) + b"\n" + self.rest
            lines = lines[:most]
        return [json.loads(line) for line in lines if line.strip()]
