"""Text and CSV records: two columns (time in s, acceleration) or one column with a known step.

Free-text header lines (station, source, units) may precede the numbers; ``#``, ``%``, ``!`` and
``//`` lines are comments anywhere. The acceleration unit comes from, first, a ``units: g``
comment or header line, or the column label (``acc_g``, ``acc [cm/s2]``, ``acceleration (g)``),
and otherwise from the user; a one-column file takes its step from ``--dt`` or a ``dt: 0.01``
line. Recognised by structure: the first run of numeric rows decides the column count.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...errors import InputError
from .common import Parsed, check_finite, is_number, is_unit, number, pick_units, positive_step

NAME = "columns"
_STATED_UNITS = re.compile(r"\bunits?\s*[:=]\s*(\S+)", re.IGNORECASE)
_STATED_DT = re.compile(r"\b(?:dt|time\s*step|sampling\s+interval)\s*[:=]\s*([0-9.eE+-]+)",
                        re.IGNORECASE)
_LABELLED_ACCELERATION = re.compile(r"\bacc\w*\s*(?:in\s+)?[\[(]\s*([^\])]+?)\s*[\])]",
                                    re.IGNORECASE)
_BRACKETED = re.compile(r"[\[(]\s*([^\])]+?)\s*[\])]")
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3}
_COMMENT = ("#", "%", "!", "//")


def sniff(path: Path, lines: list[str]) -> bool:
    """The fallback reader: any file whose data rows are numbers."""
    return True


def split(line: str) -> list[str]:
    for sep in (",", ";", "\t"):
        if sep in line:
            return [t.strip() for t in line.split(sep)]
    return line.split()


def _numeric(tokens: list[str]) -> bool:
    return bool(tokens) and all(is_number(t) for t in tokens)


def label_units(label: str) -> str | None:
    """``acc [cm/s2]``, ``acceleration (g)``, ``acc_g``, ``acc_cm/s^2`` -> the unit, or None.

    A bracketed unit is returned as written, known or not (the caller refuses an unknown one);
    an underscore suffix counts only when it is a unit (``acc_ns`` says nothing about units).
    """
    m = _BRACKETED.search(label)
    if m:
        return m.group(1)
    if "_" in label:
        tail = label.split("_", 1)[1].strip()
        if is_unit(tail):
            return tail
    return None


def _time_factor(label: str, path: Path, lineno: int) -> float:
    m = _BRACKETED.search(label)
    if m is None:  # ``time_s`` or a bare ``time``: seconds unless the suffix says ms
        return 1e-3 if label.lower().endswith("_ms") else 1.0
    unit = m.group(1)
    key = unit.strip().lower()
    if key not in _TIME_UNITS:
        raise InputError(f"{path}, line {lineno}: time column in {unit!r}; give it in s or ms")
    return _TIME_UNITS[key]


class _Header:
    """What the lines before (and among) the numbers state."""

    def __init__(self):
        self.lines: list[str] = []
        self.units: tuple[str, int] | None = None
        self.dt: tuple[float, int] | None = None
        self.labels: tuple[list[str], int] | None = None

    def read(self, raw: str, lineno: int, path: Path, comment: bool) -> None:
        self.lines.append(raw.rstrip())
        u = _STATED_UNITS.search(raw)
        if u and is_unit(u.group(1).rstrip(".,;")):
            self.units = (u.group(1).rstrip(".,;"), lineno)
        elif u:  # free text: "Units: time [s], acceleration [g]"
            labelled = _LABELLED_ACCELERATION.search(raw)
            if labelled and is_unit(labelled.group(1)):
                self.units = (labelled.group(1).strip(), lineno)
        d = _STATED_DT.search(raw)
        if d:
            self.dt = (number(d.group(1), path, lineno), lineno)
        if not comment:
            self.labels = (split(raw.strip()), lineno)


def _rows(path: Path, lines: list[str]):
    header, rows = _Header(), []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith(_COMMENT):
            header.read(raw, lineno, path, comment=True)
            continue
        tokens = split(line)
        if not rows and not _numeric(tokens):
            header.read(raw, lineno, path, comment=False)
            continue
        rows.append(([number(t, path, lineno) for t in tokens], lineno))
    return header, rows


def parse(path: Path, lines: list[str], units: str | None, dt: float | None) -> Parsed:
    header, rows = _rows(path, lines)
    if not rows:
        raise InputError(f"{path}, line {len(lines)}: no samples (only header or comments)")
    ncols = len(rows[0][0])
    for values, lineno in rows:
        if len(values) != ncols or ncols not in (1, 2):
            raise InputError(f"{path}, line {lineno}: {len(values)} columns, expected 2 "
                             "(time in s, acceleration) or 1 (acceleration, with --dt)")
    if len(rows) < 2:
        raise InputError(f"{path}, line {rows[0][1]}: a single sample, need at least 2")
    where = [n for _, n in rows]
    data = np.asarray([v for v, _ in rows])
    labels = header.labels if header.labels and len(header.labels[0]) == ncols else None
    stated = header.units
    if stated is None and labels is not None:
        found = label_units(labels[0][-1])
        stated = (found, labels[1]) if found else None
    # the samples are checked before the units are asked for: a bad file is named as such
    # first, not after the user has been sent to find its units
    check_finite(data[:, -1], path, where)
    extra = {}
    if ncols == 1:
        step = _one_column_step(path, header, dt, where[0])
    else:
        tfac = _time_factor(labels[0][0], path, labels[1]) if labels else 1.0
        t = data[:, 0] * tfac
        check_finite(t, path, where)
        step = regular_step(t, path, where)
        if dt is not None and abs(dt - step) > 1e-6 * step:
            raise InputError(f"{path}, line {where[0]}: the time column's step is {step:.6g} s "
                             f"but --dt {dt} was given; drop --dt")
        extra["t0"] = float(t[0])
    factor, unit_name = pick_units(path, stated, units, where[0])
    return Parsed(data[:, -1] * factor, step, NAME, unit_name, header.lines, extra)


def _one_column_step(path: Path, header: _Header, dt: float | None, first: int) -> float:
    if dt is not None and header.dt is not None and abs(dt - header.dt[0]) > 1e-9 * dt:
        raise InputError(f"{path}, line {header.dt[1]}: file states dt {header.dt[0]} s but "
                         f"--dt {dt} was given; drop --dt")
    if dt is not None:
        return positive_step(dt, f"{path}: --dt")
    if header.dt is not None:
        return positive_step(header.dt[0], f"{path}, line {header.dt[1]}")
    raise InputError(f"{path}, line {first}: one column of samples and no time step; give it "
                     "with --dt SECONDS or a '# dt: 0.01' line")


def regular_step(t: np.ndarray, path: Path, where: list[int], rtol: float = 1e-2) -> float:
    """Mean time step, s; refuses steps that differ from it by more than ``rtol``."""
    step = (t[-1] - t[0]) / (t.size - 1)
    steps = np.diff(t)
    bad = np.flatnonzero((steps <= 0) | (np.abs(steps - step) > rtol * abs(step)))
    if bad.size and steps[bad[0]] <= 0:
        i = bad[0]
        raise InputError(f"{path}, line {where[i + 1]}: time does not increase (t = "
                         f"{t[i + 1]:.6g} s after {t[i]:.6g} s); sort the rows by time or fix "
                         "the time column")
    if bad.size:
        i = bad[0]
        raise InputError(f"{path}, line {where[i + 1]}: irregular time step {steps[i]:.6g} s "
                         f"(mean step {step:.6g} s); resample the record to a uniform step")
    return float(step)
