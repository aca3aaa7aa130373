"""Play a user's prepared drive on a table, after the limit check (``shaketest play``).

The drive comes from a CSV file (:func:`~shaketest.backends.response_csv.read_drive_csv`) or a
``drive`` / ``iterate`` artifact (its ``drive``, or the drive of its last complete pass). It is
judged as a whole from a table at rest, followed by the table holding its last command
(docs/limit-check.md, section 4), against the limits the table declares before a session is
opened; a drive over the limits raises :class:`~shaketest.errors.LimitError` and nothing moves.
The run is stored as a ``play`` artifact (docs/artifacts.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..artifacts import Artifact, file_digest
from ..errors import InputError
from ..safety.limits import AT_REST, require_within_limits
from ..signals.bandlimited import HALF_WIDTH
from ..signals.trace import Trace

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


@dataclass
class Prepared:
    """A drive ready to be checked: displacement, m, and where it came from."""

    drive: Trace
    source: dict


def _is_hdf5(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(8) == _HDF5_SIGNATURE
    except OSError:
        return False


def load_drive(path, units: str | None = None, rate: float | None = None) -> Prepared:
    """Read a prepared drive from a CSV file or a ``drive`` / ``iterate`` artifact.

    Parameters
    ----------
    path : path-like
    units : str, optional
        Displacement unit of a CSV without one in its header (m, mm, cm).
    rate : float, optional
        Sample rate, Hz, of a CSV without a time column or ``# fs_hz`` line; must agree with
        the file's (or the artifact's) own rate if it has one.

    Raises
    ------
    InputError, ArtifactError
        One line naming the file and the fix.
    """
    from ..backends.response_csv import read_drive_csv

    path = Path(path)
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise InputError(f"--rate must be a positive number of Hz, got {rate!r}")
    if not _is_hdf5(path):
        drive = read_drive_csv(path, units, rate)
        kind = {"kind": "csv", "units_given": units, "rate_given": rate}
    else:
        from .export import stored_drive

        drive, chosen, prov = stored_drive(path)  # the last complete pass of an iterate run
        kind = {"kind": prov["kind"]} if chosen is None else {"kind": "iterate",
                                                              "iteration": chosen}
        if units is not None and units.strip().lower() != "m":
            raise InputError(f"{path}: an artifact's drive is in m; drop --units {units}")
        if rate is not None and not np.isclose(rate, drive.fs):
            raise InputError(f"{path}: the artifact's drive is at {drive.fs:g} Hz, not "
                             f"--rate {rate:g}; drop --rate")
    return Prepared(Trace(np.asarray(drive.data, dtype=float), drive.fs, "m", "drive"),
                    {"input": str(path), "file_digest": file_digest(path), **kind})


def check_drive(prepared: Prepared, info, table=None) -> None:
    """Refuse, before anything moves, a drive the table ``info`` cannot play.

    The drive is judged from rest and followed by K + 1 samples of its last command (the table
    holds it after the last frame), so a drive that does not end at rest is judged stopping;
    with ``table`` (the Backend), by the table's own checks first (each actuator of a
    multi-axis table, :func:`shaketest.backends.axis_view.require_table_accepts`).

    Raises
    ------
    InputError
        Another rate than the table's.
    LimitError
        Listing every exceedance (docs/limit-check.md).
    """
    drive = prepared.drive
    if not np.isclose(drive.fs, info.fs):
        raise InputError(f"{prepared.source['input']}: the drive is at {drive.fs:g} Hz but "
                         f"{info.name} runs at {info.fs:g} Hz; resample the drive")
    held = Trace(np.concatenate([drive.data, np.full(HALF_WIDTH + 1, drive.data[-1])]),
                 drive.fs, "m", "drive")
    what = f"{prepared.source['input']}: drive"
    if table is not None:
        from ..backends.axis_view import require_table_accepts

        require_table_accepts(table, held, what)
    require_within_limits(held, info.limits, info.moving_mass, info.friction_force,
                          what=what, held=AT_REST, specimen=info.specimen)


def play_artifact(prepared: Prepared, info, response, parameters: dict,
                  stopped_by: BaseException | None = None) -> Artifact:
    """The ``play`` artifact: the drive, every channel measured, the table, where it came from.

    ``response`` may be the frames measured before playback stopped (``stopped_by``): the
    artifact is then ``incomplete``, its response shorter than the drive, and an interlock
    trip is recorded as every stage records one (:func:`shaketest.chain.stopped.mark_stopped`).
    """
    from .pretest import table_attrs
    from .stopped import finite_part, mark_stopped

    art = Artifact("play", attrs={
        "fs": float(info.fs), "parameters": parameters, "table": table_attrs(info),
        "source": {**prepared.source, "backend_name": info.name,
                   "provenance": info.provenance},
        "limit_check": "passed: band-limited reconstruction, docs/limit-check.md"})
    art.add_trace("drive", prepared.drive)
    response = finite_part(response)
    from .cross_axis import cross_axis

    summary = cross_axis(response, info)
    if summary is not None:  # a multi-axis table: every axis, the coupling
        art.attrs["cross_axis"] = summary
    if response is not None:
        for name, data in response.channels.items():
            art.add(f"response/{name}", data, response.units[name])
    if stopped_by is not None:
        mark_stopped(art, stopped_by)
        art.attrs["frames_done"] = 0 if response is None else int(response.npts)
    return art


def play(prepared: Prepared, table, parameters: dict, on_frame=None, output=None):
    """Check the drive against ``table``'s declared limits (and that ``output``, if given,
    has room for its artifact), then play it.

    Returns
    -------
    (Artifact, Exception or None)
        The ``play`` artifact, and the error that stopped playback (its artifact is then
        ``incomplete``, holding the frames measured), for the caller to report.

    Raises
    ------
    InputError, LimitError
        Before a session is opened.
    """
    from ..backends.interface import PlaybackInterrupted, play_drive

    info = table.describe()
    check_drive(prepared, info, table)
    if output is not None:  # the drive and every channel are stored
        from ..artifacts.outputs import require_room, series_bytes

        require_room(output, series_bytes(prepared.drive.npts, len(info.channels) + 1))
    from ..live import channel as live

    with table:
        live.stage("play", fs=info.fs)
        try:
            response = play_drive(table, prepared.drive, on_frame=on_frame)
        except PlaybackInterrupted as exc:
            return play_artifact(prepared, table.info, exc.partial, parameters, exc), exc
    return play_artifact(prepared, table.info, response, parameters), None
