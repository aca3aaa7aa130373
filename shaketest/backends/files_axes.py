"""The multi-axis part of a ``files:DIR`` declaration (docs/rig-protocol.md, "File exchange",
"Several axes"): the drive channels, values given once or per channel, and each axis's
interlocks.

``rig.toml`` declares a multi-axis table with ``drive_channels = [["x", "m"], ["y", "m"]]``
(units ``m`` or ``rad``); each ``[limits]`` value, ``moving_mass`` and ``friction_force`` is
then one number for every axis or a list of one per axis. The response files hold
``<axis>.acceleration`` and ``<axis>.displacement`` of every axis.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import InputError
from ..safety.limits import TableLimits
from .codes import MAX_FS, MAX_QUANTITY, channel_name_problem
from .declaration import DRIVE_UNITS, axis_channels
from .files_response import parse_interlocks

LIMIT_KEYS = ("stroke", "velocity", "acceleration", "force")
MULTI_EXAMPLE = """\
drive_channels = [["x", "m"], ["y", "m"]]   # one column per axis in drive files
moving_mass = 300.0                        # kg, or one per axis: [300.0, 300.0]

[limits]                                   # one number for every axis, or one per axis
stroke = [0.05, 0.04]                      # m
velocity = 0.6
acceleration = 58.84
force = 22200.0
"""


def is_size(value, allow_zero: bool) -> bool:
    """True for a finite positive number (or non-negative with ``allow_zero``) of at most
    :data:`~.codes.MAX_QUANTITY`, not a bool: a declared ``stroke = 1e308`` would overflow
    the limit check's arithmetic, and no table has a quantity near 10⁹ SI."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
            and value <= MAX_QUANTITY)


def size_kind(allow_zero: bool) -> str:
    """How :func:`is_size` is said in an error."""
    return f"{'non-negative' if allow_zero else 'positive'} number up to {MAX_QUANTITY:g}"


def declared_rate(decl: dict, path: Path, positive) -> float:
    """``fs`` of a declaration: positive (``positive`` says how) and at most MAX_FS."""
    fs = positive(decl, "fs", str(path))
    if fs > MAX_FS:
        raise InputError(f"{path}: 'fs' = {fs:g} Hz is above {MAX_FS:g} Hz; give the rate of "
                         "the drive and response files")
    return fs


def _number(value, where: str, allow_zero: bool) -> float:
    if not is_size(value, allow_zero):
        raise InputError(f"{where} must be a {size_kind(allow_zero)}, got {value!r}; "
                         f"example:\n{MULTI_EXAMPLE}")
    return float(value)


def axis_values(table: dict, key: str, where: str, n_axes: int, default=None,
                allow_zero: bool = False) -> float | tuple[float, ...]:
    """``table[key]``: one number, or a list of one per axis (returned as a tuple)."""
    value = table.get(key, default)
    if isinstance(value, list):
        if len(value) != n_axes:
            raise InputError(f"{where}: '{key}' has {len(value)} values for {n_axes} drive "
                             "channels; give one per drive channel or a single number")
        return tuple(_number(v, f"{where}: '{key}'", allow_zero) for v in value)
    return _number(value, f"{where}: '{key}'", allow_zero)


def drive_axes(decl: dict, path: Path) -> list[tuple[str, str]] | None:
    """``[(name, units)]`` of the declared drive channels, or None for one displacement axis.

    Raises
    ------
    InputError
        Not a list of at least two ``[name, units]`` pairs with unique names and units ``m``
        or ``rad``.
    """
    raw = decl.get("drive_channels")
    if raw is None:
        return None
    ok = (isinstance(raw, list) and len(raw) >= 2 and all(
        isinstance(c, list) and len(c) == 2 and all(isinstance(v, str) and v for v in c)
        for c in raw))
    axes = [tuple(c) for c in raw] if ok else []
    if not ok or len({n for n, _ in axes}) != len(axes) or any(
            u not in DRIVE_UNITS or "." in n or channel_name_problem(n) for n, u in axes):
        raise InputError(f"{path}: 'drive_channels' must list two or more [name, units] "
                         f"pairs, names unique ASCII letters, digits, '_' or '-' starting "
                         f"with a letter, units "
                         f"{' or '.join(DRIVE_UNITS)}; example:\n{MULTI_EXAMPLE}")
    return axes


def axes_limits(limits: dict, where: str, n_axes: int) -> TableLimits:
    return TableLimits(*(axis_values(limits, k, where, n_axes) for k in LIMIT_KEYS))


def response_channels(axes: list[tuple[str, str]]) -> dict:
    """The channels every response of a multi-axis table must hold, SI."""
    out = {}
    for name, units in axes:
        out.update(axis_channels(name, units))
    return out


def axes_interlocks(table, limits: TableLimits, axes: list[tuple[str, str]], where: str,
                    example: str) -> dict:
    """axis -> (Interlocks, units): each axis's thresholds default from its own limits
    (:meth:`~shaketest.safety.interlocks.Interlocks.for_limits`), ``[interlocks]`` values
    apply to every axis."""
    return {name: (parse_interlocks(table, limits.channel(k), where, example), units)
            for k, (name, units) in enumerate(axes)}
