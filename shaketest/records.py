"""Ground-motion records: the shipped library and a reader for AT2 and two-column files.

:func:`read_record` turns a library name (``"elcentro"``) or a file path into an acceleration
:class:`~shaketest.trace.Trace` in m/s². It reads

- PEER AT2 files, both header variants: the NGA line ``NPTS=  5372, DT=   .0100 SEC`` and the
  older SMD line ``3930 0.00500 NPTS, DT`` (the 4th header line in both);
- two-column text or CSV (time in s, acceleration), optionally with a header row and ``#``
  comment lines; the acceleration unit comes from the ``units`` argument, a ``# units: g``
  comment, or the header's column label (``acceleration [cm/s^2]``).

Every malformed input raises :class:`~shaketest.errors.InputError` with one line naming the file
and the line. The library lives in ``records/`` next to the package (``SHAKETEST_RECORDS``
overrides it) and is described by ``records/index.toml``.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .trace import Trace
from .units import G

#: Accepted spellings of acceleration units -> factor to m/s².
UNIT_FACTORS: dict[str, float] = {
    "g": G,
    "m/s^2": 1.0, "m/s2": 1.0, "m/s/s": 1.0, "m/sec/sec": 1.0, "m/sec^2": 1.0, "m/s²": 1.0,
    "cm/s^2": 0.01, "cm/s2": 0.01, "cm/s/s": 0.01, "cm/sec/sec": 0.01, "cm/sec^2": 0.01,
    "cm/sec2": 0.01, "cm/s²": 0.01, "gal": 0.01,
    "mm/s^2": 1e-3, "mm/s2": 1e-3, "mm/s²": 1e-3,
}

_NGA_HEADER = re.compile(r"NPTS\s*=\s*(\d+)\s*,?\s*DT\s*=\s*([0-9.eE+-]+)", re.IGNORECASE)
_OLD_HEADER = re.compile(r"^\s*(\d+)\s+([0-9]*\.?[0-9]+(?:[eE][+-]?\d+)?)\s*(NPTS.*)?$",
                         re.IGNORECASE)
_AT2_UNITS = re.compile(r"UNITS\s+OF\s+([A-Za-z0-9/^²]+)", re.IGNORECASE)
_COMMENT_UNITS = re.compile(r"units?\s*[:=]\s*(\S+)", re.IGNORECASE)
_LABEL_UNITS = re.compile(r"[\[(]\s*([^\])]+?)\s*[\])]")


@dataclass(frozen=True)
class RecordEntry:
    """One record of the shipped library, as listed in ``records/index.toml``.

    Parameters
    ----------
    name : str
        Short name used on the command line (``"elcentro"``).
    file : str
        File name inside the records folder.
    component : str
        Sensor orientation as PEER states it (``"180"``, ``"UP"``).
    dt : float
        Sample interval, s.
    npts : int
        Number of samples.
    pga_g : float
        Peak ground acceleration of the file as shipped, g.
    event, station, source, licence : str
        Provenance.
    aliases : list of str
        Other names that select this record.
    """

    name: str
    file: str
    component: str
    dt: float
    npts: int
    pga_g: float
    event: str = ""
    station: str = ""
    source: str = ""
    licence: str = ""
    aliases: list = field(default_factory=list)

    @property
    def duration(self) -> float:
        """Length, s."""
        return self.npts * self.dt


def records_dir() -> Path:
    """Folder of the shipped records: ``$SHAKETEST_RECORDS`` or ``<repo>/records``."""
    env = os.environ.get("SHAKETEST_RECORDS")
    if env:
        return Path(env)
    import shaketest

    return Path(shaketest.__file__).parents[1] / "records"


def list_records() -> list[RecordEntry]:
    """The entries of ``records/index.toml``, in file order.

    Raises
    ------
    InputError
        If the index is missing or malformed.
    """
    index = records_dir() / "index.toml"
    try:
        doc = tomllib.loads(index.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{index}: records index not found (set SHAKETEST_RECORDS to the "
                         "folder holding index.toml)") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{index}: malformed TOML ({exc})") from None
    entries = []
    for i, rec in enumerate(doc.get("record", []), start=1):
        try:
            entries.append(RecordEntry(**rec))
        except TypeError as exc:
            raise InputError(f"{index}: [[record]] #{i} is malformed ({exc})") from None
    return entries


def find_record(name: str) -> RecordEntry | None:
    """The library entry called ``name`` (case-insensitive, aliases too), or None."""
    key = name.strip().lower()
    for entry in list_records():
        if key == entry.name.lower() or key in (a.lower() for a in entry.aliases):
            return entry
    return None


def read_record(path_or_name, units: str | None = None) -> Trace:
    """Read a ground-motion record as acceleration in m/s².

    Parameters
    ----------
    path_or_name : str or path-like
        A library name (``"elcentro"``, see :func:`list_records`) or a file path.
    units : str, optional
        Unit of the file's acceleration (``g``, ``m/s^2``, ``cm/s^2``/``gal``, ``mm/s^2``).
        Needed only if the file does not state it; a file that states a different unit is
        refused rather than silently reinterpreted.

    Returns
    -------
    Trace
        ``name="acceleration"``, ``units="m/s^2"``, ``fs = 1/dt``; ``meta`` holds ``name``,
        ``source_file``, ``component``, ``format``, ``original_dt`` (s), ``original_npts``,
        ``original_units``, ``header`` (list of header lines) and, for columns, ``t0`` (s).

    Raises
    ------
    InputError
        Unknown name, missing/empty file, malformed header, npts mismatch, non-numeric or
        NaN/inf samples, wrong column count, irregular time step, unknown or conflicting units.
    """
    path, entry = _resolve(path_or_name)
    text = _read_text(path)
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise InputError(f"{path}, line 1: empty file (no samples)")
    if _looks_like_at2(path, lines):
        acc, dt, meta = _parse_at2(path, lines, units)
    else:
        acc, dt, meta = _parse_columns(path, lines, units)
    meta["source_file"] = str(path)
    meta["name"] = entry.name if entry else path.stem
    if entry:
        meta["component"] = entry.component
        meta["event"] = entry.event
        meta["station"] = entry.station
    return Trace(acc, 1.0 / dt, "m/s^2", "acceleration", meta)


def unit_factor(units: str, where: str) -> float:
    """Factor from ``units`` to m/s²; ``where`` (``"file, line n"``) names the culprit."""
    key = units.strip().lower().rstrip(".").replace(" ", "")
    if key not in UNIT_FACTORS:
        raise InputError(f"{where}: unknown acceleration units {units!r} "
                         f"(use one of g, m/s^2, cm/s^2, gal, mm/s^2)")
    return UNIT_FACTORS[key]


def _resolve(path_or_name) -> tuple[Path, RecordEntry | None]:
    p = Path(path_or_name)
    if p.is_file():
        return p, None
    entry = find_record(str(path_or_name))
    if entry is not None:
        path = records_dir() / entry.file
        if not path.is_file():
            raise InputError(f"{path}: file of record '{entry.name}' is missing "
                             "(check records/index.toml)")
        return path, entry
    if p.suffix or os.sep in str(path_or_name):
        raise InputError(f"{p}: no such record file")
    names = ", ".join(e.name for e in list_records())
    raise InputError(f"unknown record {str(path_or_name)!r}: give a file path or one of {names}")


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text record (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None


def _looks_like_at2(path: Path, lines: list[str]) -> bool:
    if path.suffix.lower() == ".at2":
        return True
    head = " ".join(lines[:3]).upper()
    return "PEER" in head or "STRONG-MOTION" in head or "STRONG MOTION" in head


def _at2_header(path: Path, lines: list[str]) -> tuple[int, int, float]:
    """(index of the NPTS/DT line, npts, dt) from the first 6 lines."""
    for i, line in enumerate(lines[:6]):
        m = _NGA_HEADER.search(line)
        if m is None and i >= 2:
            m = _OLD_HEADER.match(line)
        if m is None:
            continue
        npts = int(m.group(1))
        try:
            dt = float(m.group(2))
        except ValueError:
            raise InputError(f"{path}, line {i + 1}: DT {m.group(2)!r} is not a number") from None
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"{path}, line {i + 1}: DT must be a positive time step, s")
        if npts < 2:
            raise InputError(f"{path}, line {i + 1}: NPTS={npts}, need at least 2 samples")
        return i, npts, dt
    raise InputError(f"{path}, line 4: no 'NPTS=..., DT=...' or 'npts dt' header line found "
                     "in the first 6 lines (not a PEER AT2 file?)")


def _parse_at2(path: Path, lines: list[str], units: str | None):
    hline, npts, dt = _at2_header(path, lines)
    stated = None
    for i, line in enumerate(lines[:hline]):
        m = _AT2_UNITS.search(line)
        if m:
            stated = (m.group(1).rstrip(".,"), i + 1)
    factor, unit_name = _pick_units(path, stated, units, hline + 1)
    values, where = [], []
    for lineno, line in enumerate(lines[hline + 1:], start=hline + 2):
        for tok in line.split():
            values.append(_number(tok, path, lineno))
            where.append(lineno)
    if not values:
        raise InputError(f"{path}, line {hline + 2}: no samples after the header")
    acc = np.asarray(values)
    _check_finite(acc, path, where)
    if acc.size != npts:
        raise InputError(f"{path}, line {hline + 1}: header says NPTS={npts} but the file holds "
                         f"{acc.size} samples (last at line {where[-1]}); fix NPTS or the data")
    fmt = "peer-at2" if _NGA_HEADER.search(lines[hline]) else "peer-at2-old"
    component = lines[1].rsplit(",", 1)[-1].strip() if hline >= 2 and "," in lines[1] else ""
    meta = {"format": fmt, "original_dt": dt, "original_npts": npts,
            "original_units": unit_name, "header": [ln.rstrip() for ln in lines[:hline + 1]],
            "component": component}
    return acc * factor, dt, meta


def _pick_units(path, stated, given, lineno) -> tuple[float, str]:
    if stated is not None:
        stated_factor = unit_factor(stated[0], f"{path}, line {stated[1]}")
        if given is not None and not math.isclose(unit_factor(given, f"{path}"), stated_factor):
            raise InputError(f"{path}, line {stated[1]}: file states units {stated[0]!r} but "
                             f"{given!r} was given; drop the units argument or fix the file")
        return stated_factor, stated[0]
    if given is None:
        raise InputError(f"{path}, line {lineno}: acceleration units not stated in the file; "
                         "give them (--units g|m/s^2|cm/s^2) or add a '# units: g' line")
    return unit_factor(given, f"{path}"), given


def _number(tok: str, path: Path, lineno: int) -> float:
    try:
        return float(tok)
    except ValueError:
        raise InputError(f"{path}, line {lineno}: {tok!r} is not a number") from None


def _check_finite(x: np.ndarray, path: Path, where: list[int]) -> None:
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise InputError(f"{path}, line {where[bad[0]]}: NaN or inf sample "
                         f"({bad.size} in all); remove or interpolate it")


def _split(line: str) -> list[str]:
    for sep in (",", ";", "\t"):
        if sep in line:
            return [t.strip() for t in line.split(sep)]
    return line.split()


def _is_numeric_row(tokens: list[str]) -> bool:
    try:
        [float(t) for t in tokens]
    except ValueError:
        return False
    return bool(tokens)


def _parse_columns(path: Path, lines: list[str], units: str | None):
    stated, header, rows = None, [], []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line[0] in "#%!" or line.startswith("//"):
            header.append(raw.rstrip())
            m = _COMMENT_UNITS.search(line)
            if m:
                stated = (m.group(1), lineno)
            continue
        tokens = _split(line)
        if not rows and not _is_numeric_row(tokens):
            header.append(raw.rstrip())
            if len(tokens) != 2:
                raise InputError(f"{path}, line {lineno}: header has {len(tokens)} columns, "
                                 "expected 2 (time in s, acceleration)")
            m = _LABEL_UNITS.search(tokens[1])
            if m:
                stated = (m.group(1), lineno)
            continue
        if len(tokens) != 2:
            raise InputError(f"{path}, line {lineno}: {len(tokens)} columns, expected 2 "
                             "(time in s, acceleration)")
        rows.append((_number(tokens[0], path, lineno), _number(tokens[1], path, lineno),
                     lineno))
    if not rows:
        raise InputError(f"{path}, line {len(lines)}: no samples (only header or comments)")
    if len(rows) < 2:
        raise InputError(f"{path}, line {rows[0][2]}: a single sample, need at least 2")
    data = np.asarray([(t, a) for t, a, _ in rows])
    where = [n for *_, n in rows]
    _check_finite(data[:, 0], path, where)
    _check_finite(data[:, 1], path, where)
    dt = _regular_step(data[:, 0], path, where)
    factor, unit_name = _pick_units(path, stated, units, where[0])
    meta = {"format": "columns", "original_dt": dt, "original_npts": len(rows),
            "original_units": unit_name, "header": header, "component": "",
            "t0": float(data[0, 0])}
    return data[:, 1] * factor, dt, meta


def _regular_step(t: np.ndarray, path: Path, where: list[int], rtol: float = 1e-2) -> float:
    """Mean time step, s; refuses steps that differ from it by more than ``rtol``."""
    dt = (t[-1] - t[0]) / (t.size - 1)
    steps = np.diff(t)
    bad = np.flatnonzero((steps <= 0) | (np.abs(steps - dt) > rtol * abs(dt)))
    if bad.size:
        i = bad[0]
        raise InputError(f"{path}, line {where[i + 1]}: irregular time step {steps[i]:.6g} s "
                         f"(mean step {dt:.6g} s); resample the record to a uniform step")
    return float(dt)
