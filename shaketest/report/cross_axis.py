"""Every axis of a one-axis test on a multi-axis table in the report: the sine, sweep, beat or
played drive's ``cross_axis`` summary (:mod:`shaketest.chain.cross_axis`) recomputed from the
stored series, its table and a figure of every translation's acceleration (docs/multiaxis.md
§11). An artifact without the summary (a single-axis table's) shows nothing here."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from . import style
from .acceptance import REL_TOL  # the report's one tolerance of a stored figure
from .style import Plot
from .tables import Table

COMPARED = ("rms", "peak", "fundamental", "rms_ratio", "peak_ratio", "fundamental_ratio",
            "peak_of_limit")


def stored(art) -> dict | None:
    """The artifact's summary, or None."""
    summary = art.attrs.get("cross_axis")
    return summary if isinstance(summary, dict) and summary.get("axes") else None


def _table_provenance(art) -> dict:
    source = art.attrs.get("source") or {}
    return source.get("provenance", source) if art.kind == "play" else source


def recomputed(art) -> dict | None:
    """The summary recomputed from the stored ``response/*`` series (None without one)."""
    from ..backends.interface import Response
    from ..chain.cross_axis import cross_axis

    summary = stored(art)
    if summary is None:
        return None
    names = {row["channel"] for row in summary["axes"].values()}
    channels = {n: art.array(f"response/{n}") for n in names}
    units = {n: row["units"] for row in summary["axes"].values() for n in [row["channel"]]}
    freq = (art.attrs.get("parameters") or {}).get("freq_hz") if art.kind == "sine" else None
    window = tuple(summary["window"])
    noise = summary.get("acceleration_noise", 0.0)
    return cross_axis(Response(channels, float(art.attrs["fs"]), units),
                      SimpleNamespace(provenance=_table_provenance(art),
                                      acceleration_noise=noise), window, freq)


def disagreements(art) -> list[str]:
    """Figures of the stored summary its recomputation does not reproduce."""
    want, got = stored(art), recomputed(art)
    if want is None:
        return []
    out = []
    for dof, row in want["axes"].items():
        again = (got or {"axes": {}})["axes"].get(dof, {})
        for q in COMPARED:
            if q in row and not np.isclose(again.get(q, np.nan), row[q], rtol=REL_TOL,
                                           atol=1e-300):
                out.append(f"{dof} {q}: stored {row[q]:.6g}, recomputed "
                           f"{again.get(q, float('nan')):.6g}")
    return out


def findings(art) -> list[str]:
    """One line on what the undriven axes did (empty on a single-axis table)."""
    summary = stored(art)
    if summary is None:
        return []
    from ..chain.cross_axis import coupling_lines

    bad = disagreements(art)
    return ([f"Driven axis {summary['driven']} of {', '.join(summary['dofs'])}; every other "
             "DOF commanded to zero. " + "; ".join(coupling_lines(summary)) + "."]
            + ([f"DISAGREEMENT: {d}" for d in bad] if bad else
               ["The every-axis summary is reproduced from the stored series."]))


def table(art) -> Table | None:
    """Every axis: channel and units, RMS and peak (and a sine's fundamental), over the
    driven axis's (%) or, for a held rotation, its peak over its limit (%)."""
    summary = stored(art)
    if summary is None:
        return None
    rows = []
    for dof, row in summary["axes"].items():
        driven = dof == summary["driven"]
        rel = ("driven" if driven else
               style.pct(row["peak_of_limit"]) + " of limit" if "peak_of_limit" in row else
               style.pct(row.get("fundamental_ratio", row.get("rms_ratio", np.nan)))
               if ("fundamental_ratio" in row or "rms_ratio" in row) else "—")
        rows.append([dof, row["channel"], row["units"], f"{row.get('rms', np.nan):.4g}",
                     f"{row['peak']:.4g}", f"{row.get('fundamental', np.nan):.4g}", rel])
    return Table(f"Every axis (driven {summary['driven']}, the others commanded to zero)",
                 ["axis", "channel", "units", "RMS", "peak", "fundamental",
                  "over the driven axis"], rows, [False] * len(rows),
                 note="over the driven axis: the fundamental's ratio (a sine), else the RMS's; "
                      "a held rotation's peak over its limit")


def figures(run, prefix: str) -> list[Plot]:
    """Every translation's acceleration (g) against time (none on a single-axis table)."""
    art = run.art
    summary = stored(art)
    if summary is None:
        return []
    rows = [(d, r) for d, r in summary["axes"].items() if r["units"] == "m/s^2"]
    fs = float(art.attrs["fs"])
    fig, axes = style.new_figure(len(rows), 1, run.title, sharex=True)
    for k, (dof, row) in enumerate(rows):
        x = art.array(f"response/{row['channel']}")
        axes[k, 0].plot(np.arange(x.size) / fs, style.to_g(x), color=style.ACHIEVED, lw=0.6)
        axes[k, 0].set_ylabel(f"{dof} acceleration (g)"
                              + (" (driven)" if dof == summary["driven"] else ""))
    axes[-1, 0].set_xlabel("time (s)")
    return [Plot(f"{prefix}-axes", (
        f"{run.title}: the acceleration of every translation of the table, the driven one "
        f"({summary['driven']}) and those commanded to zero (their motion is the table's "
        "cross-axis coupling)."), fig)]
