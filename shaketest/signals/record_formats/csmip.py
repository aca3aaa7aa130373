"""CSMIP (California Strong Motion Instrumentation Program) Volume 1 and Volume 2 files, as
CESMD distributes them (``.V1``, ``.V2``; docs/records.md, "CSMIP Volume 1 and 2").

A channel of such a file is, in order: a text header (13 lines in Volume 1, 25 in Volume 2;
its first line names the volume, ``UNCORRECTED ACCELEROGRAM DATA`` or ``CORRECTED
ACCELEROGRAM``), an integer header of 100 values in 7 lines of 16 five-character fields, a real
header (7 lines in Volume 1, 13 in Volume 2) of ten-character fields, 8 to a line, and then the
acceleration, introduced by a line that states how many points there are, their spacing, their
units and their Fortran format, e.g. ``8000 points of accel data equally spaced at .005 sec, in
g/10. (8f10.6)``; Volume 2 follows it with velocity and displacement, each introduced the same
way. Every field is fixed-width, and fields touch when a value fills its width
(``.4779007-999.00000`` is ``.4779007`` and ``-999.00000``), so fields are cut by column, never
split at blanks. An older Volume 1 has no data line: its samples follow the real header as
pairs of time (s) and acceleration in seven-character fields, 5 pairs to a line, the count in
the integer header (value 28, or 33 where set) and the units in text line 12. Only the first
channel's acceleration is read.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...errors import InputError
from ..units import G
from .common import Parsed, check_finite, number, positive_step, unit_factor

NAME = "csmip"
_V1 = "UNCORRECTED ACCELEROGRAM"
_V2 = "CORRECTED ACCELEROGRAM"
#: (text, integer, real) header lines of each volume
_LAYOUT = {"V1": (13, 7, 7), "V2": (25, 7, 13)}
_INT_WIDTH, _REAL_WIDTH = 5, 10
_PAIR_WIDTH, _PAIRS_PER_LINE = 7, 5
_NPTS_V1, _NPTS_V1_NEW = 27, 32  # 0-based indices into the integer header
_DATA_LINE = re.compile(
    r"^\s*(\d+)\s+points\s+of\s+(?:[\w-]+\s+)*?accel\w*\s+data\s+equally\s+spaced\s+at\s+"
    r"([\d.]+)\s*sec\w*[.,]?\s*(?:,?\s*(?:in|units:?)\s+([^()]*?))?[.,\s]*"
    r"\(\s*(\d+)\s*[fFeE]\s*(\d+)", re.IGNORECASE)
_UNITS_IN_TEXT = re.compile(r"\bin\s+(?:units\s+of\s+)?(g/10|g\*10|10g|g|gals?|cm/se?c?/se?c?|"
                            r"cm/se?c?2|cm/se?c?\^2)\b", re.IGNORECASE)


def sniff(path: Path, lines: list[str]) -> bool:
    return bool(lines) and (_V1 in lines[0].upper() or lines[0].upper().lstrip().startswith(_V2))


def _volume(lines: list[str]) -> str:
    return "V1" if _V1 in lines[0].upper() else "V2"


def fields(line: str, width: int) -> list[str]:
    """``line`` cut into ``width``-character fields (blank ones dropped), touching or not."""
    text = line.rstrip("\n").rstrip()
    return [text[i:i + width] for i in range(0, len(text), width) if text[i:i + width].strip()]


def _values(path: Path, lines: list[str], start: int, count: int, width: int) -> list[float]:
    out = []
    for k, line in enumerate(lines[start:start + count]):
        out += [number(t.strip(), path, start + k + 1) for t in fields(line, width)]
    return out


def _factor(units: str, where: str) -> tuple[float, str]:
    """Factor to m/s² of the units CSMIP writes (``g/10`` and ``g*10`` among them)."""
    key = units.strip().lower().rstrip(".").replace(" ", "")
    if key == "g/10":
        return G / 10, "g/10"
    if key in ("g*10", "10g"):
        return G * 10, "g*10"
    if key in ("gal", "gals"):
        key = "gal"
    return unit_factor(key, where), units.strip()


def parse(path: Path, lines: list[str], units: str | None, dt: float | None) -> Parsed:
    volume = _volume(lines)
    n_text, n_int, n_real = _LAYOUT[volume]
    at = n_text + n_int + n_real  # 0-based index of the line after the real header
    if len(lines) <= at:
        raise InputError(f"{path}, line {len(lines)}: the file ends inside the CSMIP "
                         f"{volume} headers ({at} lines expected before the data)")
    ints = _values(path, lines, n_text, n_int, _INT_WIDTH)
    reals = _values(path, lines, n_text + n_int, n_real, _REAL_WIDTH)
    header = [line.rstrip() for line in lines[:n_text]]
    extra = {"volume": volume, "station": header[4 if volume == "V1" else 5][12:17].strip()}
    for i in range(at, min(at + 3, len(lines))):  # the data line (a comment line may precede)
        m = _DATA_LINE.match(lines[i])
        if m:
            return _stated_series(path, lines, i, m, units, dt, header, extra)
    if volume == "V2" or re.search("[A-Za-z]", lines[at]):
        raise InputError(f"{path}, line {at + 1}: no 'N points of accel data equally spaced at "
                         "DT sec, in UNITS (FORMAT)' line after the CSMIP headers; the file "
                         "is truncated or not a CSMIP Volume 1/2 file")
    return _paired_series(path, lines, at, ints, reals, units, dt, header, extra)


def _given_units(path, found, units, lineno):
    """The file's units win; a user's that differ are refused (as for every reader)."""
    factor, name = _factor(found, f"{path}, line {lineno}")
    if units is not None and not np.isclose(unit_factor(units, str(path)), factor):
        raise InputError(f"{path}, line {lineno}: file states units {found!r} but {units!r} "
                         "was given; drop --units")
    return factor, name


def _stated_series(path, lines, i, m, units, dt, header, extra) -> Parsed:
    npts, step = int(m.group(1)), positive_step(float(m.group(2)), f"{path}, line {i + 1}")
    per_line, width = int(m.group(4)), int(m.group(5))
    found = (m.group(3) or "").strip()
    if not found:
        raise InputError(f"{path}, line {i + 1}: the data line states no units; give them "
                         "with --units")
    factor, name = _given_units(path, found, units, i + 1)
    if dt is not None and abs(dt - step) > 1e-6 * step:
        raise InputError(f"{path}, line {i + 1}: file states a step of {step:g} s but --dt "
                         f"{dt} was given; drop --dt")
    rows = -(-npts // per_line)
    body = lines[i + 1:i + 1 + rows]
    values, where = [], []
    for k, line in enumerate(body):
        for tok in fields(line, width):
            values.append(number(tok.strip(), path, i + 2 + k))
            where.append(i + 2 + k)
    if len(values) < npts:
        raise InputError(f"{path}, line {i + 1}: {npts} points announced, {len(values)} found; "
                         "the file is truncated")
    acc = np.asarray(values[:npts])
    check_finite(acc, path, where[:npts])
    return Parsed(acc * factor, step, NAME, name, header, extra)


def _paired_series(path, lines, at, ints, reals, units, dt, header, extra) -> Parsed:
    npts = 0
    for index in (_NPTS_V1_NEW, _NPTS_V1):
        if len(ints) > index and ints[index] > 0:
            npts = int(ints[index])
            break
    if npts < 2:
        raise InputError(f"{path}, line 14: the integer header states no number of points "
                         "(values 28 and 33)")
    m = _UNITS_IN_TEXT.search(header[11]) if len(header) > 11 else None
    if m is None and units is None:
        raise InputError(f"{path}, line 12: acceleration units not stated; give them with "
                         "--units")
    factor, name = (_given_units(path, m.group(1), units, 12) if m is not None
                    else (unit_factor(units, str(path)), units))
    rows = -(-npts // _PAIRS_PER_LINE)
    values, where = [], []
    for k, line in enumerate(lines[at:at + rows]):
        for tok in fields(line, _PAIR_WIDTH):
            values.append(number(tok.strip(), path, at + 1 + k))
            where.append(at + 1 + k)
    if len(values) < 2 * npts:
        raise InputError(f"{path}, line {at + 1}: {npts} time-acceleration pairs announced, "
                         f"{len(values) // 2} found; the file is truncated")
    t, acc = np.asarray(values[0:2 * npts:2]), np.asarray(values[1:2 * npts:2])
    check_finite(t, path, where[0:2 * npts:2])
    check_finite(acc, path, where[1:2 * npts:2])
    from .columns import regular_step

    step = regular_step(t, path, where[0:2 * npts:2])
    if dt is not None and abs(dt - step) > 1e-6 * step:
        raise InputError(f"{path}, line {at + 1}: the time pairs' step is {step:.6g} s but --dt "
                         f"{dt} was given; drop --dt")
    extra["t0"] = float(t[0])
    return Parsed(acc * factor, step, NAME, name, header, extra)
