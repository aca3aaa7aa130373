"""Required response spectra (RRS): the ICC-ES AC156 and IEEE 693 shapes, and RRS files.

An :class:`RRS` is a table of pseudo-acceleration against oscillator frequency at one damping
ratio, read between its points on log-log axes. :func:`ac156` builds the AC156 shape from S_DS
and z/h, :func:`ieee693` the IEEE 693-2005 levels; :func:`read_rrs` and :func:`write_rrs`
read and write the CSV form (``frequency [Hz],psa [g]`` with a ``# damping: 0.05`` line).
docs/qualification-spectra.md states the formulas, what was confirmed from published sources,
and what was assumed.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..defaults import IEEE693_DAMPING, IEEE693_LEVEL, IEEE693_LOW_HZ
from ..errors import InputError
from ..signals.units import G

#: AC156 corner frequencies, Hz: the flexible plateau runs from the first to the second, the
#: spectrum falls to the rigid level (the zero-period acceleration) at the third.
AC156_CORNERS = (1.3, 8.3, 33.0)
#: AC156 band of the TRS/RRS judgement, Hz.
AC156_BAND = (1.3, 33.0)
#: Points per octave of the RRS tables this module writes, and of the compliance check.
POINTS_PER_OCTAVE = 12
HEADER = "frequency [Hz],psa [g]"
_DAMPING = re.compile(r"^#\s*damping\s*[:=]\s*(.+?)\s*$", re.IGNORECASE)
_PSA_UNITS = {"g": G, "m/s^2": 1.0, "m/s2": 1.0}


@dataclass(frozen=True)
class RRS:
    """A required response spectrum.

    Parameters
    ----------
    frequencies : ndarray
        Oscillator frequencies, Hz, strictly increasing.
    psa : ndarray
        Pseudo-acceleration at each frequency, m/s², positive.
    damping : float
        Damping ratio the spectrum is defined at (0.05 = 5 %).
    source : str
        Where it came from (the standard and its parameters, or the file).
    meta : dict
        Parameters of the standard's shape (levels in g, S_DS, z/h), if any.
    """

    frequencies: np.ndarray
    psa: np.ndarray
    damping: float
    source: str
    meta: dict = field(default_factory=dict)

    @property
    def band(self) -> tuple[float, float]:
        """First and last frequency, Hz."""
        return float(self.frequencies[0]), float(self.frequencies[-1])

    def at(self, frequencies) -> np.ndarray:
        """PSA (m/s²) at ``frequencies`` (Hz), straight lines between points on log-log axes;
        NaN outside :attr:`band`."""
        f = np.asarray(frequencies, dtype=float)
        lo, hi = self.band
        inside = (f >= lo * (1 - 1e-12)) & (f <= hi * (1 + 1e-12))
        logs = np.interp(np.log(np.clip(f, lo, hi)), np.log(self.frequencies), np.log(self.psa))
        return np.where(inside, np.exp(logs), np.nan)

    def scaled(self, factor: float) -> RRS:
        """The same shape times ``factor`` (> 0)."""
        return RRS(self.frequencies, self.psa * factor, self.damping,
                   f"{self.source}, scaled by {factor:g}", dict(self.meta, scale=factor))

    def as_dict(self) -> dict:
        """JSON-ready summary, units in the keys."""
        return {"source": self.source, "damping_ratio": self.damping,
                "band_hz": list(self.band), "points": int(self.frequencies.size),
                "psa_max_g": float(np.max(self.psa)) / G, **self.meta}


@dataclass(frozen=True)
class AC156Levels:
    """The two spectral levels of AC156, g: flexible plateau and rigid (ZPA)."""

    flexible: float
    rigid: float


def ac156_levels(sds_g: float, z_over_h: float, vertical: bool = False) -> AC156Levels:
    """AC156 spectral levels for S_DS (g) and the relative height z/h of the attachment.

    Horizontal: ``A_FLX-H = S_DS (1 + 2 z/h) <= 1.6 S_DS``, ``A_RIG-H = 0.4 S_DS (1 + 2 z/h)
    <= 1.2 S_DS``. Vertical: ``A_FLX-V = 0.67 S_DS``, ``A_RIG-V = 0.27 S_DS`` (no height
    factor). docs/qualification-spectra.md, section 1.

    Raises
    ------
    InputError
        ``S_DS`` not positive or over 5 g, ``z/h`` outside [0, 1].
    """
    if not (math.isfinite(sds_g) and 0 < sds_g <= 5):
        raise InputError(f"--sds: {sds_g:g} g is not a design spectral acceleration; give S_DS "
                         "in g, in (0, 5]")
    if not (math.isfinite(z_over_h) and 0 <= z_over_h <= 1):
        raise InputError(f"--z-over-h: {z_over_h:g} is outside [0, 1]; give the attachment "
                         "height over the roof height (0 at grade, 1 at the roof)")
    if vertical:
        return AC156Levels(0.67 * sds_g, 0.27 * sds_g)
    amp = 1 + 2 * z_over_h
    return AC156Levels(min(sds_g * amp, 1.6 * sds_g), min(0.4 * sds_g * amp, 1.2 * sds_g))


def ac156(sds_g: float, z_over_h: float, vertical: bool = False,
          points_per_octave: int = POINTS_PER_OCTAVE) -> RRS:
    """The AC156 RRS (5 % damping) from 1.3 to 33 Hz.

    Flat at the flexible level from 1.3 to 8.3 Hz, then a straight line on log-log axes down to
    the rigid level at 33 Hz (docs/qualification-spectra.md, section 1), tabulated at
    ``points_per_octave`` points per octave from 1.3 Hz plus the three corners.
    """
    lv = ac156_levels(sds_g, z_over_h, vertical)
    f1, f2, f3 = AC156_CORNERS
    f = np.union1d(octave_points(f1, f3, points_per_octave), AC156_CORNERS)
    slope = math.log(lv.rigid / lv.flexible) / math.log(f3 / f2)
    psa_g = np.where(f <= f2, lv.flexible, lv.flexible * (f / f2) ** slope)
    axis = "vertical" if vertical else "horizontal"
    return RRS(f, psa_g * G, 0.05,
               f"ICC-ES AC156 {axis}, S_DS = {sds_g:g} g, z/h = {z_over_h:g}",
               {"standard": "ICC-ES AC156", "axis": axis, "sds_g": sds_g,
                "z_over_h": z_over_h, "flexible_g": lv.flexible, "rigid_g": lv.rigid})


#: IEEE 693-2005 moderate qualification level, g (docs/qualification-spectra.md, section 1b):
#: ``c0 β f`` below 1.1 Hz, ``c1 β`` to 8 Hz, ``(c2 β - c3)/f - c4 β + c5`` to 33 Hz, ``c6``
#: (the ZPA) above; the high level is twice these.
IEEE693_MODERATE = (0.572, 0.625, 6.6, 2.64, 0.2, 0.33, 0.25)
IEEE693_CORNERS = (1.1, 8.0, 33.0)
IEEE693_BAND = (IEEE693_LOW_HZ, 50.0)  # Hz: the extent the published shape is drawn over
IEEE693_LEVELS = {"moderate": 1.0, "high": 2.0}


def ieee693_beta(damping: float) -> float:
    """IEEE 693 damping adjustment ``β = (3.21 - 0.68 ln(100 ζ)) / 2.1156`` (1 at 5 %)."""
    if not (math.isfinite(damping) and 0.005 <= damping <= 0.2):
        raise InputError(f"--damping: {damping:g} is outside 0.005-0.2; give a ratio such as "
                         "0.02 for 2 %")
    return (3.21 - 0.68 * math.log(100 * damping)) / 2.1156


def ieee693(level: str = IEEE693_LEVEL, damping: float = IEEE693_DAMPING, vertical: bool = False,
            performance: bool = False, low: float = IEEE693_BAND[0],
            points_per_octave: int = POINTS_PER_OCTAVE) -> RRS:
    """The IEEE 693-2005 RRS of ``level`` ('high' or 'moderate') at ``damping``, from ``low``
    to 50 Hz; the vertical one is 0.8 times the horizontal, the performance level twice the
    qualification level (docs/qualification-spectra.md, section 1b).
    """
    if level not in IEEE693_LEVELS:
        raise InputError(f"--level: {level!r}; use high or moderate")
    if not IEEE693_BAND[0] <= low < IEEE693_CORNERS[2]:
        raise InputError(f"--low: {low:g} Hz is outside {IEEE693_BAND[0]:g}-"
                         f"{IEEE693_CORNERS[2]:g} Hz")
    beta = ieee693_beta(damping)
    scale = IEEE693_LEVELS[level] * (2.0 if performance else 1.0) * (0.8 if vertical else 1.0)
    f = np.union1d(octave_points(low, IEEE693_BAND[1], points_per_octave),
                   [c for c in IEEE693_CORNERS if c > low])
    c0, c1, c2, c3, c4, c5, c6 = IEEE693_MODERATE
    f1, f2, f3 = IEEE693_CORNERS
    psa_g = np.select([f < f1, f <= f2, f <= f3],
                      [c0 * beta * f, np.full_like(f, c1 * beta), (c2 * beta - c3) / f
                       - c4 * beta + c5], c6) * scale
    axis = "vertical" if vertical else "horizontal"
    kind = "performance" if performance else "qualification"
    return RRS(f, psa_g * G, damping,
               f"IEEE 693-2005 {level} {kind} level, {axis}, damping {damping:g}",
               {"standard": "IEEE 693-2005", "level": level, "performance": performance,
                "axis": axis, "beta": beta, "zpa_g": c6 * scale})


def octave_points(lo: float, hi: float, per_octave: int = POINTS_PER_OCTAVE) -> np.ndarray:
    """``lo · 2^(k/n)`` for k = 0, 1, … up to ``hi``, and ``hi`` itself (Hz)."""
    if not 0 < lo < hi:
        raise InputError(f"band: need 0 < low < high, got {lo:g} {hi:g} Hz")
    k = np.arange(int(math.floor(per_octave * math.log2(hi / lo) + 1e-9)) + 1)
    f = lo * 2.0 ** (k / per_octave)
    return f if math.isclose(f[-1], hi, rel_tol=1e-9) else np.append(f, hi)


def write_rrs(rrs: RRS, path) -> Path:
    """Write ``rrs`` as CSV (``# damping:`` line, header ``frequency [Hz],psa [g]``).

    Written to a temporary file and renamed, so no partial file is left.
    """
    path = Path(path)
    lines = [f"# required response spectrum: {rrs.source}", f"# damping: {rrs.damping:g}",
             HEADER]
    lines += [f"{f:.6g},{a / G:.6g}" for f, a in zip(rrs.frequencies, rrs.psa, strict=True)]
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc}); choose another "
                         "--output") from None
    finally:
        tmp.unlink(missing_ok=True)


def read_rrs(path) -> RRS:
    """Read an RRS file: ``# damping: ζ``, a header naming the units, then rows ``f, psa``.

    The header is ``frequency [Hz],psa [g]`` (``psa [m/s^2]`` also accepted); other ``#``
    lines are comments.

    Raises
    ------
    InputError
        Missing file, damping line or header; damping outside (0, 1); non-numeric, non-finite
        or non-positive values; frequencies not strictly increasing; fewer than two points.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"{path}: no such RRS file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the RRS file ({exc})") from None
    damping, factor, rows, comments = None, None, [], []
    for n, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            m = _DAMPING.match(line)
            if m:
                damping = _damping(path, n, m.group(1))
            else:
                comments.append(line.lstrip("# "))
            continue
        if factor is None:
            factor = _header(path, n, line)
            continue
        rows.append((n, *_row(path, n, line)))
    if damping is None:
        raise InputError(f"{path}: damping: no '# damping: 0.05' line; state the damping ratio "
                         "the spectrum is defined at")
    if factor is None or not rows:
        raise InputError(f"{path}: no data rows; give '{HEADER}' then one 'f, psa' row per "
                         "point")
    _check_rows(path, rows)
    f = np.array([r[1] for r in rows])
    psa = np.array([r[2] for r in rows]) * factor
    source = next((c.split(":", 1)[1].strip() for c in comments
                   if c.lower().startswith("required response spectrum:")), "")
    return RRS(f, psa, damping, f"{source} (file {path})" if source else f"file {path}",
               {"file": str(path)})


def _damping(path: Path, n: int, text: str) -> float:
    compact = text.replace(" ", "")
    try:
        value = float(compact.rstrip("%")) / (100 if compact.endswith("%") else 1)
    except ValueError:
        value = float("nan")
    if not 0 < value < 1:
        raise InputError(f"{path}, line {n}: damping: {text!r} is not a damping ratio in (0, 1);"
                         " write it as a fraction, e.g. '# damping: 0.05' for 5 %")
    return value


def _header(path: Path, n: int, line: str) -> float:
    cols = [c.strip().lower() for c in line.split(",")]
    units = [re.search(r"\[([^\]]+)\]", c) for c in cols]
    if (len(cols) != 2 or not cols[0].startswith("frequency") or not cols[1].startswith("psa")
            or units[0] is None or units[0].group(1) != "hz" or units[1] is None
            or units[1].group(1) not in _PSA_UNITS):
        raise InputError(f"{path}, line {n}: header: expected '{HEADER}' (or 'psa [m/s^2]'), "
                         f"got {line!r}")
    return _PSA_UNITS[units[1].group(1)]


def _row(path: Path, n: int, line: str) -> tuple[float, float]:
    cells = [c.strip() for c in line.split(",")]
    try:
        f, a = (float(c) for c in cells)
    except ValueError:
        raise InputError(f"{path}, line {n}: row: expected two numbers 'frequency, psa', got "
                         f"{line!r}") from None
    if not (math.isfinite(f) and math.isfinite(a) and f > 0 and a > 0):
        raise InputError(f"{path}, line {n}: row: frequency and psa must be positive and "
                         f"finite, got {line!r}")
    return f, a


def _check_rows(path: Path, rows: list) -> None:
    if len(rows) < 2:
        raise InputError(f"{path}: only one point; give at least two 'frequency, psa' rows")
    for (_, f0, _), (n, f1, _) in zip(rows, rows[1:], strict=False):
        if f1 <= f0:
            raise InputError(f"{path}, line {n}: frequency: {f1:g} Hz does not increase (after "
                             f"{f0:g} Hz); sort the rows by frequency, without repeats")
