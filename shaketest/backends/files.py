"""``files:DIR``: file exchange with a controller that can only import and export files.

The lab declares its table once in ``DIR/rig.toml`` (rate, limits, moving mass, optional
interlock thresholds and sensor noise; see :func:`declaration_example`), so drives are checked
against real limits before anything is written. Each session gets its own folder
``DIR/session-YYYYmmdd-HHMMSS`` and a random session id; frame *k* is written as
``drive_000k.csv`` (its header names the session and frame), the operator is told what to play
and where to save the response, and the backend waits, with a timeout, for the response to be
*complete*: ``response_000k.done``, a completion marker naming the session, the frame, the
number of samples and the SHA-256 of ``response_000k.csv``
(:mod:`~shaketest.backends.files_response`; docs/rig-protocol.md, "File exchange"). The response is
then checked against the table's interlocks. :func:`import_response` turns one exported
response into a ``pretest`` artifact.

MTS RPC III is not written: the only PyPI library for it (``rpc-reader``) reads a subset of the
format and cannot write, so CSV is the exchange format.
"""

from __future__ import annotations

import secrets
import sys
import time
import tomllib
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..artifacts import Artifact, file_digest, read_artifact, write_artifact
from ..defaults import FILES_MAX_RESPONSE_BYTES, FILES_POLL_S, FILES_TIMEOUT_S
from ..errors import BackendError, InputError
from ..safety.limits import Specimen, TableLimits
from .declaration import drive_channels
from .files_axes import (
    axes_interlocks,
    axes_limits,
    axis_values,
    declared_rate,
    drive_axes,
    is_size,
    response_channels,
    size_kind,
)
from .files_response import (
    MARKER_SUFFIX,
    NotYet,
    check_interlocks,
    complete_text,
    parse_interlocks,
    read_marker,
    response_limit,
)
from .interface import REQUIRED_CHANNELS, Backend, BackendInfo, Response
from .response_csv import read_response_csv, write_drive_csv

DECLARATION_FILE = "rig.toml"
DEFAULT_TIMEOUT = FILES_TIMEOUT_S  # s to wait for each response file
DEFAULT_POLL = FILES_POLL_S  # s between looks for the response file
FRAME_DIGITS = 4
ABORT_FILE = "ABORT.txt"
MAX_SESSIONS_PER_SECOND = 1000  # suffixes tried for a session folder name
#: the example declaration shown in errors, filled in with the paper's table
#: (:func:`declaration_example`)
_DECLARATION_TEMPLATE = """\
name = "lab table, file exchange"
fs = 1000.0            # Hz, rate of drive and response files
moving_mass = {mass:<9.1f}# kg, table + payload
friction_force = 0.0   # N, largest expected friction (added to the force check)
timeout = 600.0        # s to wait for each response file (optional)
# max_response_bytes = 67108864   # largest response file read, bytes (optional; 64 MiB)
# acceleration_noise = 0.02   # m/s^2 RMS of the acceleration sensor at fs (optional)

[limits]               # peak values, SI, symmetric
stroke = {stroke:<14g}# m
velocity = {velocity:<12g}# m/s
acceleration = {acceleration:<8.4g}# m/s^2 ({acceleration_g:g} g)
force = {force:<15.1f}# N

# [specimen]           # optional: an SDOF specimen (its mass is part of moving_mass)
# mass = 100.0         # kg
# frequency = 5.0      # Hz, fixed-base natural frequency
# damping = 0.05       # ratio of critical

# [interlocks]         # optional thresholds on the measured response, SI; those left out
# acceleration = {ila:<6.3g}# are 1.05 x stroke, 1.1 x velocity, 1.25 x acceleration, 1.1 x force
"""


@lru_cache(maxsize=1)
def declaration_example() -> str:
    """An example ``rig.toml``: the paper's table (``plant/presets/paper.toml``) as a lab would
    declare it."""
    from ..plant.paper import paper_limits, paper_moving_mass
    from ..safety.interlocks import Interlocks
    from ..signals.units import G

    lim = paper_limits()
    return _DECLARATION_TEMPLATE.format(
        mass=paper_moving_mass(), stroke=lim.stroke, velocity=lim.velocity,
        acceleration=lim.acceleration, acceleration_g=round(lim.acceleration / G, 6),
        force=lim.force, ila=Interlocks.for_limits(lim).acceleration)


def _stderr_prompt(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _positive(table: dict, key: str, where: str, allow_zero: bool = False) -> float:
    value = table.get(key)
    if not is_size(value, allow_zero):
        raise InputError(f"{where}: '{key}' must be a {size_kind(allow_zero)}, got "
                         f"{value!r}; example:\n{declaration_example()}")
    return float(value)


def _specimen(decl: dict, path: Path) -> Specimen | None:
    table = decl.get("specimen")
    if table is None:
        return None
    where = f"{path} [specimen]"
    if not isinstance(table, dict):
        raise InputError(f"{where}: must be a table; example:\n{declaration_example()}")
    specimen = Specimen(_positive(table, "mass", where), _positive(table, "frequency", where),
                        _positive(table, "damping", where, allow_zero=True))
    if specimen.damping > 1.0 or specimen.mass >= _positive(decl, "moving_mass", str(path)):
        raise InputError(f"{where}: need damping ≤ 1 and a mass below moving_mass (the "
                         "specimen is part of the moving mass)")
    return specimen


def load_declaration(directory) -> tuple[BackendInfo, float]:
    """(BackendInfo, response timeout in s) from ``DIR/rig.toml``.

    With ``drive_channels`` the table has several axes (:mod:`.files_axes`).

    Raises
    ------
    InputError
        Missing file, bad TOML, or a missing / non-positive value (the message shows an example).
    """
    return _load(directory)[:2]


def _load(directory) -> tuple[BackendInfo, float, dict | None, int]:
    """:func:`load_declaration`, for several axes each axis's (interlocks, units), and the
    largest response file read, bytes."""
    path = Path(directory) / DECLARATION_FILE
    if not path.is_file():
        raise InputError(f"{path}: files:{directory} needs this file declaring the table; "
                         f"write one like:\n{declaration_example()}")
    try:
        decl = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    limits = decl.get("limits")
    if not isinstance(limits, dict):
        raise InputError(f"{path}: missing [limits] table; example:\n{declaration_example()}")
    axes = drive_axes(decl, path)
    if axes is None:
        table_limits = TableLimits(*(_positive(limits, k, f"{path} [limits]")
                                     for k in ("stroke", "velocity", "acceleration", "force")))
        mass = _positive(decl, "moving_mass", str(path))
        friction = _positive({"friction_force": decl.get("friction_force", 0.0)},
                             "friction_force", str(path), allow_zero=True)
        interlocks = parse_interlocks(decl.get("interlocks"), table_limits, str(path),
                                      declaration_example())
        per_axis, specimen, channels, drives = None, _specimen(decl, path), None, ("drive",)
    else:
        n = len(axes)
        table_limits = axes_limits(limits, f"{path} [limits]", n)
        mass = axis_values(decl, "moving_mass", str(path), n)
        friction = axis_values(decl, "friction_force", str(path), n, 0.0, allow_zero=True)
        if "specimen" in decl:
            raise InputError(f"{path}: [specimen] declares one axis's SDOF specimen; a table "
                             "with drive_channels declares none")
        per_axis = axes_interlocks(decl.get("interlocks"), table_limits, axes, str(path),
                                   declaration_example())
        interlocks = per_axis[axes[0][0]][0]  # the first axis's; each axis is checked by its own
        specimen, channels, drives = None, response_channels(axes), tuple(n for n, _ in axes)
    info = BackendInfo(
        name=f"files:{directory} ({decl.get('name', 'file exchange')})",
        fs=declared_rate(decl, path, _positive), channels=channels or dict(REQUIRED_CHANNELS),
        limits=table_limits, moving_mass=mass, friction_force=friction,
        provenance={"backend": "files", "directory": str(directory),
                    "declaration_sha256": file_digest(path)},
        specimen=specimen, interlocks=interlocks,
        acceleration_noise=_positive({"acceleration_noise": decl.get("acceleration_noise",
                                                                     0.0)},
                                     "acceleration_noise", str(path), allow_zero=True),
        drive_channels=drives)
    timeout = _positive({"timeout": decl.get("timeout", DEFAULT_TIMEOUT)}, "timeout", str(path))
    return info, timeout, per_axis, response_limit(decl, path)



def _peaks(x: np.ndarray, axes) -> str:
    """The frame's peak command(s) for the operator: mm (mrad for an angle axis)."""
    if axes is None:
        return f"peak {1e3 * np.max(np.abs(x), initial=0):.3f} mm"
    return "peaks " + ", ".join(f"{name} {1e3 * np.max(np.abs(x[:, k]), initial=0):.3f} m{u}"
                                for k, (name, u) in enumerate(axes))


def _response_columns(info: BackendInfo, axes) -> str:
    if axes is None:
        return "time_s, acceleration_m/s^2 (or _g), displacement_m (or _mm)"
    return "time_s, " + ", ".join(f"{name}_{units}" for name, units in info.channels.items())


class FileBackend(Backend):
    """Drive and response frames as files in a folder (see module docstring).

    Parameters
    ----------
    directory : path-like
        Folder shared with the controller; holds ``rig.toml``.
    timeout : float, optional
        Seconds to wait for each response file (default: ``rig.toml``'s, else 600).
    poll : float
        Seconds between looks for the response file.
    prompt : callable, optional
        Receives each instruction for the operator (default: printed on stderr).
    """

    def __init__(self, directory, *, timeout: float | None = None, poll: float = DEFAULT_POLL,
                 prompt: Callable[[str], None] | None = None):
        self.directory = Path(directory)
        self._timeout_override = timeout
        self.poll = poll
        self.prompt = prompt or _stderr_prompt
        self.session_dir: Path | None = None
        self.session_id = ""
        self.frame = 0
        self.samples_played = 0
        self._axes: dict | None = None  # several axes: each one's (interlocks, units)
        self.max_response_bytes = FILES_MAX_RESPONSE_BYTES
        self._unmatched: dict = {}  # response files seen not to match their marker, by name

    def describe(self) -> BackendInfo:
        """The declared table (``rig.toml``), without starting a session."""
        return load_declaration(self.directory)[0]

    def open(self) -> BackendInfo:
        """Read the declaration and start a fresh session folder."""
        self.info, declared_timeout, self._axes, self.max_response_bytes = _load(
            self.directory)
        self.timeout = self._timeout_override or declared_timeout
        stamp = time.strftime("%Y%m%d-%H%M%S")
        for n in range(MAX_SESSIONS_PER_SECOND):
            candidate = self.directory / f"session-{stamp}{'' if n == 0 else f'-{n}'}"
            try:
                candidate.mkdir()
                break
            except FileExistsError:
                continue
            except OSError as exc:
                raise BackendError(f"{candidate}: cannot create session folder ({exc})") from None
        else:
            raise BackendError(f"{self.directory}: too many sessions this second; retry")
        self.session_dir, self.frame, self.samples_played = candidate, 0, 0
        self.session_id = secrets.token_hex(8)  # what a response must name to count
        return self.info

    def _names(self, frame: int) -> tuple[str, str, str]:
        k = f"{frame:0{FRAME_DIGITS}d}"
        return f"drive_{k}.csv", f"response_{k}.csv", f"response_{k}{MARKER_SUFFIX}"

    def play(self, drive: np.ndarray) -> Response:
        """Write the frame, tell the operator, wait for the complete response, check it.

        Raises
        ------
        InterlockTrip
            If the measured response passes a detector's threshold (the run must stop).
        """
        if self.session_dir is None:
            raise BackendError(f"files:{self.directory}: no open session; open() it first")
        x = np.asarray(drive, dtype=float)
        n = x.shape[0]
        self.frame += 1
        drive_name, response_name, marker_name = self._names(self.frame)
        drive_path = self.session_dir / drive_name
        axes = drive_channels(self.info) if self._axes else None
        write_drive_csv(drive_path, x, self.info.fs, channels=axes, notes=[
            f"session = {self.session_id}", f"frame = {self.frame}",
            f"play as the table displacement command at {self.info.fs:g} Hz, export the "
            f"measured response to {response_name} in this folder, then write "
            f"{marker_name} with session, frame, samples and the response's sha256",
        ])
        self.prompt(
            f"frame {self.frame}: play {drive_path} ({n} samples at {self.info.fs:g} Hz, "
            f"{n / self.info.fs:.3f} s, {_peaks(x, axes)}), "
            f"then save the measured response as {self.session_dir / response_name} with "
            f"columns {_response_columns(self.info, axes)}, and when it "
            f"is complete write {marker_name} (session = \"{self.session_id}\", frame = "
            f"{self.frame}, samples = {n}, sha256 = \"<hex>\"); waiting up to "
            f"{self.timeout:g} s")
        self._unmatched.clear()
        table = self._wait_for(self.frame, n)
        t0, self.samples_played = self.samples_played / self.info.fs, self.samples_played + n
        check_interlocks(table.channels, self.info.interlocks, self.info.fs, t0, self._axes)
        return Response(table.channels, self.info.fs, table.units)

    def _read_complete(self, frame: int, n: int):
        """The response of ``frame`` if it is complete (:mod:`.files_response`), else NotYet."""
        _, response_name, marker_name = self._names(frame)
        marker = read_marker(self.session_dir, marker_name, self.session_id, frame, n)
        name = marker.get("file", response_name)
        if not isinstance(name, str):
            raise InputError(f"{self.session_dir / marker_name}: 'file' must be a file name")
        text = complete_text(self.session_dir, name, marker, marker_name,
                             self.max_response_bytes, self._unmatched)
        required = dict(self.info.channels) if self._axes else None
        return read_response_csv(self.session_dir / name, fs=self.info.fs, n_samples=n,
                                 text=text, required=required)

    def _wait_for(self, frame: int, n: int):
        """Poll until the response is complete; a file that is there but not (yet) complete is
        named to the operator once, and in the timeout's message."""
        deadline = time.monotonic() + self.timeout
        told = ""
        while True:
            try:
                return self._read_complete(frame, n)
            except NotYet as exc:
                if exc.args[0] != told and not exc.args[0].startswith("missing:"):
                    told = exc.args[0]
                    self.prompt(f"waiting for frame {frame}: {told}")
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                _, response_name, marker_name = self._names(frame)
                why = f"; last seen: {told}" if told else ""
                raise BackendError(f"{self.session_dir / response_name}: no complete response "
                                   f"after {self.timeout:g} s ({marker_name} with its sha256 "
                                   "is what completes it); play "
                                   f"{response_name.replace('response', 'drive')} and export "
                                   f"the response there (or raise 'timeout' in rig.toml){why}")
            time.sleep(min(self.poll, remaining))

    def ramp_down(self) -> None:
        """Leave an abort note and tell the operator to bring the table to rest by hand."""
        if self.session_dir is None:
            return
        note = self.session_dir / ABORT_FILE
        note.write_text(f"aborted after frame {self.frame}: stop playback and bring the table "
                        "to rest on the controller\n", encoding="utf-8")
        self.prompt(f"ABORT: stop playback on the controller and bring the table to rest "
                    f"(note left in {note})")

    def close(self) -> None:
        if self.session_dir is not None:
            self.prompt(f"file-exchange session over ({self.frame} frames in {self.session_dir})")
        self.session_dir = None


def import_response(response_csv, drive_artifact, output, command: str | None = None) -> Path:
    """Pair a controller's exported response with the drive it played, as a ``pretest`` artifact.

    Parameters
    ----------
    response_csv : path-like
        The controller's export (see :func:`~shaketest.backends.response_csv.read_response_csv`).
    drive_artifact : path-like
        The ``drive`` or ``pretest`` artifact whose ``drive`` dataset was played.
    output : path-like
        Where to write the ``pretest`` artifact (datasets ``drive``, ``response/<channel>``).

    Raises
    ------
    ArtifactError, InputError
        A wrong or unreadable artifact; a response of another rate or length, or unreadable.
    """
    source = read_artifact(drive_artifact, kind=("drive", "pretest"))
    if not isinstance(source.attrs.get("table"), dict):
        raise InputError(f"{drive_artifact}: the drive artifact does not say which table it was "
                         "made for (root attribute 'table'); make the drive with shaketest "
                         "(`pretest`, `drive`) against this table's declaration")
    drive = source.trace("drive")
    required = None  # one axis: acceleration and displacement
    if drive.n_channels > 1:
        required = response_channels(list(zip(drive.channels, drive.channel_units,
                                              strict=True)))
    table = read_response_csv(response_csv, fs=drive.fs, n_samples=drive.npts,
                              required=required)
    parameters = dict(source.attrs.get("parameters") or {})
    parameters["imported"] = True
    art = Artifact("pretest", attrs={
        "fs": float(drive.fs), "parameters": parameters, "table": source.attrs["table"],
        "source": {"backend": "files", "response_file": str(response_csv),
                   "response_sha256": file_digest(response_csv),
                   "drive_artifact": str(drive_artifact),
                   "drive_sha256": file_digest(drive_artifact),
                   "drive_kind": source.kind, "drive_source": source.attrs.get("source")}})
    art.add_trace("drive", drive)
    for name, data in table.channels.items():
        art.add(f"response/{name}", data, table.units[name])
    return write_artifact(output, art, command)
