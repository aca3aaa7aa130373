"""What the axes a one-axis test does not drive did: the coupling of a multi-axis table.

A sine, sweep, beat or played drive on one axis of a multi-axis table
(:class:`~shaketest.backends.axis_view.AxisView`) commands every other DOF to zero; what they
do anyway is the table's cross-axis coupling (docs/multiaxis.md §11). Per undriven
translation: its acceleration's RMS, peak and (for a sine) fundamental at the test frequency,
each over the driven axis's (a fraction); per held rotation: its peak angle over its limit.
Nothing here runs on a single-axis table (its artifacts stay as they were).
"""

from __future__ import annotations

import math

import numpy as np

ROTATIONS = ("roll", "pitch", "yaw")


def axes_of(info) -> tuple[str, list[str]] | None:
    """(driven axis, every DOF) of a one-axis view's ``info``, or None on a single-axis table."""
    prov = info.provenance
    if prov.get("axis") is None or not prov.get("dofs"):
        return None
    return prov["axis"], list(prov["dofs"])


def fundamental(x: np.ndarray, fs: float, freq: float, t0: float = 0.0) -> float:
    """Least-squares amplitude of the ``freq`` Hz sine in ``x`` (with its mean), units of x."""
    t = t0 + np.arange(x.size) / fs
    w = 2 * np.pi * freq
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return math.hypot(coef[0], coef[1])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def cross_axis(response, info, window: tuple[int, int] | None = None,
               freq: float | None = None) -> dict | None:
    """Every axis's response over ``window`` (samples; None: all), against the driven one's.

    Returns None on a single-axis table; else ``{"driven", "dofs", "window", "axes": {dof:
    {...}}}`` (and where the table declares accelerometer noise, ``acceleration_noise``, m/s² RMS,
    and ``noise_rms_ratio``, it over the driven axis's RMS: the floor of an RMS ratio): for every
    translation its acceleration channel and units, RMS and peak
    (m/s²), with ``freq`` its fundamental, and for an undriven one each over the driven
    axis's (``rms_ratio``, ``peak_ratio``, ``fundamental_ratio``); for a rotation its peak
    angle (rad) and, where the table declares it, that over its limit (``peak_of_limit``).
    """
    axes = axes_of(info)
    if axes is None or response is None:
        return None
    driven, dofs = axes
    s, e = window if window is not None else (0, response.npts)
    limits = info.provenance.get("dof_limits", {})
    out = {}
    for dof in dofs:
        if dof in ROTATIONS:
            angle = np.asarray(response.channels.get(f"{dof}.displacement", []))[s:e]
            peak = float(np.max(np.abs(angle), initial=0.0))
            row = {"channel": f"{dof}.displacement", "units": "rad", "peak": peak}
            if dof in limits and limits[dof] > 0:
                row["peak_of_limit"] = peak / limits[dof]
            out[dof] = row
            continue
        name = f"{dof}.acceleration"
        if name not in response.channels:
            continue
        x = np.asarray(response.channels[name], dtype=float)[s:e]
        row = {"channel": name, "units": response.units[name], "rms": _rms(x),
               "peak": float(np.max(np.abs(x), initial=0.0))}
        if freq is not None:
            row["fundamental"] = fundamental(x, response.fs, freq, s / response.fs)
        out[dof] = row
    ref = out.get(driven, {})
    for dof, row in out.items():
        if dof == driven or dof in ROTATIONS:
            continue
        for q in ("rms", "peak", "fundamental"):
            if q in row and ref.get(q):
                row[f"{q}_ratio"] = row[q] / ref[q]
    summary = {"driven": driven, "dofs": dofs, "window": [int(s), int(e)], "axes": out}
    noise = float(getattr(info, "acceleration_noise", 0.0) or 0.0)
    if noise > 0 and ref.get("rms"):  # what the accelerometer's noise alone gives an RMS ratio
        summary.update(acceleration_noise=noise, noise_rms_ratio=noise / ref["rms"])
    return summary


def coupling_lines(summary: dict | None) -> list[str]:
    """One line per undriven axis of a :func:`cross_axis` summary, for the CLI (empty on a
    single-axis table)."""
    if not summary:
        return []
    lines = []
    for dof, row in summary["axes"].items():
        if dof == summary["driven"]:
            continue
        if "peak_of_limit" in row:
            lines.append(f"{dof} (held): peak {row['peak']:.3g} rad, "
                         f"{100 * row['peak_of_limit']:.3g} % of its limit")
        elif "rms_ratio" in row:
            fund = ("" if "fundamental_ratio" not in row
                    else f"fundamental {100 * row['fundamental_ratio']:.3g} %, ")
            lines.append(f"{dof} coupling ({dof}/{summary['driven']}): {fund}"
                         f"RMS {100 * row['rms_ratio']:.3g} %, peak "
                         f"{100 * row['peak_ratio']:.3g} %")
    if lines and "noise_rms_ratio" in summary:
        lines.append(f"(one accelerometer's declared noise alone is "
                     f"{100 * summary['noise_rms_ratio']:.3g} % of the driven axis's RMS)")
    return lines
