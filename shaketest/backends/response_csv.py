"""CSV files exchanged with table controllers that only import and export files.

Drive files are written by shaketest (``time_s,displacement_m`` with a commented header giving
rate, units and what to do). Response files come from the controller: a header row naming each
column with its unit (``acceleration_m/s^2``, ``displacement [mm]``, ``acc (g)``), optional
``#`` comment lines (``# fs_hz = 1000`` is read), comma, semicolon or tab separated. Values are
converted to SI; a time column, if present, must be uniform and agree with the drive rate.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..signals.units import G
from .codes import MAX_QUANTITY, channel_name_problem

#: unit as written -> (SI unit, factor to SI)
UNITS = {
    "s": ("s", 1.0), "ms": ("s", 1e-3),
    "m": ("m", 1.0), "mm": ("m", 1e-3), "cm": ("m", 1e-2),
    "m/s": ("m/s", 1.0), "mm/s": ("m/s", 1e-3), "cm/s": ("m/s", 1e-2),
    "m/s^2": ("m/s^2", 1.0), "m/s2": ("m/s^2", 1.0), "m/s²": ("m/s^2", 1.0),
    "mm/s^2": ("m/s^2", 1e-3), "cm/s^2": ("m/s^2", 1e-2), "cm/s2": ("m/s^2", 1e-2),
    "gal": ("m/s^2", 1e-2), "g": ("m/s^2", G),
    "n": ("N", 1.0), "kn": ("N", 1e3),
    "pa": ("Pa", 1.0), "kpa": ("Pa", 1e3), "mpa": ("Pa", 1e6), "bar": ("Pa", 1e5),
    "v": ("V", 1.0), "mv": ("V", 1e-3),
    "rad": ("rad", 1.0), "mrad": ("rad", 1e-3), "rad/s": ("rad/s", 1.0),
    "rad/s^2": ("rad/s^2", 1.0), "rad/s2": ("rad/s^2", 1.0),
}
ALIASES = {
    "t": "time", "time": "time",
    "a": "acceleration", "acc": "acceleration", "accel": "acceleration",
    "acceleration": "acceleration", "table_acceleration": "acceleration",
    "x": "displacement", "disp": "displacement", "displacement": "displacement",
    "table_displacement": "displacement",
    "v": "velocity", "vel": "velocity", "velocity": "velocity",
}
REQUIRED = {"acceleration": "m/s^2", "displacement": "m"}
DELIMITERS = (",", ";", "\t")
DT_TOLERANCE = 1e-3  # relative spread of time steps, and of file vs drive rate
_BRACKETED = re.compile(r"\s*(.+?)\s*[\[(]\s*(.+?)\s*[\])]\s*")
_META = re.compile(r"#\s*([A-Za-z_]+)\s*[=:]\s*(\S+)")


@dataclass
class ResponseTable:
    """Channels read from a response CSV, SI (``channels``), their ``units``, and ``fs`` (Hz)."""

    channels: dict
    units: dict
    fs: float
    path: Path


def parse_column(text: str, where: str, aliases: bool = True) -> tuple[str, str, float]:
    """``"displacement [mm]"`` → ``("displacement", "m", 1e-3)``.

    ``aliases=False`` keeps the name as written (lower case): the axis names of a drive of
    several channels (``x_m`` is the channel ``x``, not ``displacement``).

    Raises
    ------
    InputError
        If no known unit is attached to the column name.
    """
    text = text.strip().strip('"')
    m = _BRACKETED.fullmatch(text)
    if m and m.group(2).lower() in UNITS:
        name, unit = m.group(1), m.group(2)
    else:
        name, unit = _split_suffix(text)
    if unit is None:
        raise InputError(f"{where}: column '{text}' has no known unit; name it like "
                         f"'acceleration_m/s^2' or 'displacement [mm]' (units: "
                         f"{', '.join(sorted(UNITS))})")
    key = re.sub(r"[\s-]+", "_", name.strip().lower())
    si, factor = UNITS[unit.lower()]
    if not aliases:
        return key, si, factor
    axis, dot, quantity = key.rpartition(".")  # "x.acc": an axis of a multi-axis table
    return (f"{axis}.{ALIASES.get(quantity, quantity)}" if dot else ALIASES.get(key, key),
            si, factor)


def _split_suffix(text: str) -> tuple[str, str | None]:
    for i in range(len(text) - 1, 0, -1):
        if text[i] in "_ " and text[i + 1:].lower() in UNITS:
            return text[:i], text[i + 1:]
    return text, None


def _rows(path: Path, text: str | None = None) -> tuple[list[tuple[int, str]], dict]:
    if text is None:
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: cannot read ({exc})") from None
    lines = text.splitlines()
    meta, rows = {}, []
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if stripped.startswith("#"):
            m = _META.match(stripped)
            if m:
                meta[m.group(1).lower()] = m.group(2)
        elif stripped:
            rows.append((number, stripped))
    if len(rows) < 2:
        raise InputError(f"{path}: needs a header row and at least one data row")
    return rows, meta


def _split(line: str) -> list[str]:
    sep = next((d for d in DELIMITERS if d in line), ",")
    return [cell.strip() for cell in line.split(sep)]


def _values(path: Path, rows: list[tuple[int, str]], width: int) -> np.ndarray:
    data = np.empty((len(rows), width))
    for i, (number, line) in enumerate(rows):
        cells = _split(line)
        if len(cells) != width:
            raise InputError(f"{path}, line {number}: {len(cells)} columns, header has {width}")
        try:
            data[i] = [float(c) for c in cells]
        except ValueError:
            raise InputError(f"{path}, line {number}: not a number in '{line[:60]}'") from None
        if not np.all(np.isfinite(data[i])):
            raise InputError(f"{path}, line {number}: NaN or inf value")
    return data


def _rate(path: Path, time: np.ndarray | None, meta: dict, fs: float | None) -> float:
    found = None
    if time is not None and time.size > 1:
        steps = np.diff(time)
        dt = float(np.median(steps))
        if dt <= 0 or np.max(np.abs(steps - dt)) > DT_TOLERANCE * dt:
            raise InputError(f"{path}: time column is not uniformly increasing")
        found = 1.0 / dt
    elif "fs_hz" in meta:
        try:
            found = float(meta["fs_hz"])
        except ValueError:
            raise InputError(f"{path}: '# fs_hz = {meta['fs_hz']}' is not a number") from None
    if found is None and fs is None:
        raise InputError(f"{path}: no time column and no '# fs_hz = ...' line; add one")
    if found is not None and fs is not None and abs(found / fs - 1.0) > DT_TOLERANCE:
        raise InputError(f"{path}: sampled at {found:.6g} Hz, the drive at {fs:.6g} Hz; "
                         "export the response at the drive's rate")
    return fs if fs is not None else found


def read_response_csv(path, fs: float | None = None, n_samples: int | None = None,
                      text: str | None = None, required: dict | None = None) -> ResponseTable:
    """Read a controller's response export, in SI units.

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Drive rate, Hz, the file must agree with.
    n_samples : int, optional
        Samples the file must hold (the drive's length).
    text : str, optional
        The file's content, already read (and checked complete) by the caller; ``path`` then
        only names it in messages.
    required : dict, optional
        Channel name -> SI unit the file must hold (default :data:`REQUIRED`; a multi-axis
        table: ``x.acceleration``, ``x.displacement``, … of every drive channel).

    Raises
    ------
    InputError
        Naming the file and line: unreadable, no units, wrong column count, non-numbers,
        NaN, a non-uniform time column, another rate or length, a missing required channel.
    """
    path = Path(path)
    rows, meta = _rows(path, text)
    columns = [parse_column(c, f"{path}, line {rows[0][0]}") for c in _split(rows[0][1])]
    names = [c[0] for c in columns]
    if len(set(names)) != len(names):
        raise InputError(f"{path}, line {rows[0][0]}: repeated column names {names}")
    for column in names:
        problem = channel_name_problem(column)
        if problem:  # it would become a channel, and an HDF5 path, under this name
            raise InputError(f"{path}, line {rows[0][0]}: column name {column[:64]!r} "
                             f"{problem}; rename the column")
    data = _values(path, rows[1:], len(columns))
    table = {name: data[:, i] * factor for i, (name, _, factor) in enumerate(columns)}
    for name, values in table.items():  # before anything computes with them (the rate, SI)
        if values.size and not np.max(np.abs(values)) <= MAX_QUANTITY:
            raise InputError(f"{path}: column '{name}' has a value of magnitude "
                             f"{np.max(np.abs(values)):.3g}, beyond {MAX_QUANTITY:g} (SI); "
                             "export the measured values")
    units = {name: si for name, si, _ in columns}
    rate = _rate(path, table.pop("time", None), meta, fs)
    units.pop("time", None)
    for name, si in (REQUIRED if required is None else required).items():
        if units.get(name) != si:
            raise InputError(f"{path}: needs a '{name}' column in a {si}-compatible unit")
    if n_samples is not None and data.shape[0] != n_samples:
        raise InputError(f"{path}: {data.shape[0]} samples, the drive has {n_samples}; "
                         "export exactly the drive's duration")
    return ResponseTable(table, units, rate, path)


def _drive_columns(path: Path, rows, units: str | None) -> tuple[list[str], float, list]:
    """(column names, factor of the displacement to m, data rows) of a drive CSV."""
    first = _split(rows[0][1])
    given = None
    if units is not None:
        given = UNITS.get(units.strip().lower())
        if given is None or given[0] != "m":
            raise InputError(f"{path}: --units {units!r} is not a length unit; use m, mm or cm")
    if all(_is_number(c) for c in first):  # no header: time_s and/or displacement in --units
        if given is None:
            raise InputError(f"{path}: the displacement's unit is not stated; give --units m "
                             "(or mm, cm) or a header row like 'time_s,displacement_mm'")
        names = ["displacement"] if len(first) == 1 else ["time", "displacement"]
        return names, given[1], rows
    columns = [parse_column(c, f"{path}, line {rows[0][0]}") for c in first]
    names = [c[0] for c in columns]
    if names not in (["displacement"], ["time", "displacement"]) or columns[-1][1] != "m":
        raise InputError(f"{path}, line {rows[0][0]}: a drive has columns 'time_s,"
                         f"displacement_m' or 'displacement_m' alone (units m, mm or cm), not "
                         f"{first}")
    if given is not None and not np.isclose(given[1], columns[-1][2]):
        raise InputError(f"{path}, line {rows[0][0]}: the header states '{first[-1]}' but "
                         f"--units {units} was given; drop --units or fix the header")
    return names, columns[-1][2], rows[1:]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_drive_csv(path, units: str | None = None, fs: float | None = None):
    """Read a prepared displacement drive: ``time_s,displacement_m`` or one column.

    The displacement's unit comes from the header (``displacement_mm``, ``disp [cm]`` ...) or
    ``units``; the rate from a uniform time column, a ``# fs_hz = ...`` line or ``fs`` (which
    must agree with either). Files written by :func:`write_drive_csv` read back bit for bit.

    Returns
    -------
    Trace
        Displacement drive, m, named ``drive``; ``meta`` has ``source_file`` and ``format``.

    Raises
    ------
    InputError
        Naming the file (and line): unreadable, no unit, other columns, non-numbers, NaN,
        a non-uniform time column, no rate, or a rate other than ``fs``.
    """
    from ..signals.trace import Trace

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such drive file")
    rows, meta = _rows(path)
    axes = _axis_columns(path, rows, units)
    if axes is not None:
        return _read_axes(path, rows, meta, axes, fs)
    names, factor, body = _drive_columns(path, rows, units)
    if not body:
        raise InputError(f"{path}: no samples after the header")
    data = _values(path, body, len(names))
    rate = _drive_rate(path, data, meta, names[0] == "time", fs)
    return Trace(data[:, -1] * factor, float(rate), "m", "drive",
                 {"source_file": str(path), "format": "csv"})


def _drive_rate(path: Path, data: np.ndarray, meta: dict, timed: bool, fs: float | None) -> float:
    """Sample rate of a drive file, Hz: its ``# fs_hz`` line (exact), checked against its time
    column (first column when ``timed``) and ``--rate``; its ``# samples`` line is checked too."""
    declared = meta.get("samples")
    if declared is not None and declared != str(data.shape[0]):
        raise InputError(f"{path}: '# samples = {declared}' but {data.shape[0]} rows; the "
                         "file is truncated or was edited, write it again")
    stated = _rate(path, None, meta, None) if "fs_hz" in meta else None  # exact
    found = _rate(path, data[:, 0], {}, stated) if timed else stated  # agrees with it
    if found is not None and fs is not None and abs(found / fs - 1.0) > DT_TOLERANCE:
        raise InputError(f"{path}: sampled at {found:.6g} Hz but --rate {fs:g} was given; "
                         "drop --rate or fix the file")
    rate = found if found is not None else fs
    if rate is None:
        raise InputError(f"{path}: no time column and no '# fs_hz = ...' line; give --rate HZ")
    return float(rate)


def _axis_columns(path: Path, rows, units: str | None) -> list | None:
    """The columns of a drive of several channels (``time_s,x_m,y_m``, units m or rad,
    :func:`write_drive_csv`), as ``(name, SI unit, factor)`` of each column; None for any
    other header (a one-channel drive)."""
    first = _split(rows[0][1])
    if all(_is_number(c) for c in first):
        return None
    try:
        columns = [parse_column(c, f"{path}, line {rows[0][0]}", aliases=False)
                   for c in first]
    except InputError:
        return None  # the one-channel reader names what is wrong
    columns = [("time", *c[1:]) if c[0] in ("t", "time") else c for c in columns]
    axes = [c for c in columns if c[0] != "time"]
    if len(axes) < 2 or any(c[1] not in ("m", "rad") for c in axes):
        return None
    if units is not None:
        raise InputError(f"{path}, line {rows[0][0]}: the header states each column's unit; "
                         "drop --units")
    if len({c[0] for c in columns}) != len(columns) or (columns[0][0] != "time"
                                                         and len(axes) != len(columns)):
        raise InputError(f"{path}, line {rows[0][0]}: a drive of several channels has columns "
                         f"'time_s,x_m,y_m' (one per channel, names unique), not {first}")
    return columns


def _read_axes(path: Path, rows, meta: dict, columns: list, fs: float | None):
    """The (n × channels) drive of a file :func:`_axis_columns` recognised."""
    from ..signals.trace import Trace

    body = rows[1:]
    if not body:
        raise InputError(f"{path}: no samples after the header")
    data = _values(path, body, len(columns))
    timed = columns[0][0] == "time"
    rate = _drive_rate(path, data, meta, timed, fs)
    axes = columns[1:] if timed else columns
    values = data[:, 1:] if timed else data
    return Trace(values * np.array([f for _, _, f in axes]), float(rate),
                 tuple(u for _, u, _ in axes), "drive", {"source_file": str(path),
                                                         "format": "csv"},
                 channel_names=tuple(n for n, _, _ in axes))


def write_drive_csv(path, drive: np.ndarray, fs: float, notes: list[str],
                    channels: list[tuple[str, str]] | None = None) -> Path:
    """Write a drive frame as ``time_s,displacement_m`` with a commented header; a drive of
    several channels (n × channels, ``channels`` their ``(name, units)``) as
    ``time_s,x_m,y_m,…``, one column per channel named ``<name>_<units>``.

    Values are written with 17 significant digits, so they read back bit for bit.
    """
    path = Path(path)
    drive = np.asarray(drive, dtype=float)
    if drive.ndim == 1:
        columns, units = ["displacement_m"], "displacement_m (displacement command) in m"
    else:
        columns = [f"{n}_{u}" for n, u in channels]
        units = ", ".join(f"{n}_{u} ({n} displacement command) in {u}" for n, u in channels)
    header = [f"fs_hz = {fs:.17g}", f"samples = {drive.shape[0]}",
              f"units: time_s in s, {units}", *notes]
    time = np.arange(drive.shape[0]) / fs
    body = np.column_stack([time, drive])
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write("".join(f"# {line}\n" for line in header))
        f.write(",".join(["time_s", *columns]) + "\n")
        np.savetxt(f, body, fmt="%.17g", delimiter=",")
    tmp.replace(path)
    return path
