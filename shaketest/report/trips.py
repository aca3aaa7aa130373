"""A tripped or stopped run in the report: what stopped it, when, and how the table was brought
to rest (the ``interlock_trip`` attribute and ``interlock_trip/ramp_down/*``, docs/safety.md).
"""

from __future__ import annotations

import numpy as np

from ..artifacts import Artifact
from . import style
from .runs import Run
from .style import Plot

RAMP = "interlock_trip/ramp_down"


def stage_of(art: Artifact) -> str:
    """Where the run stopped: the pretest, pass k, or the test itself (sine, pretest)."""
    if art.kind != "iterate":
        return art.kind
    if not art.has("impedance/initial/frequency"):
        return "pretest"
    cut = [e for e in art.attrs.get("iterations") or [] if not e.get("complete")]
    return f"pass {cut[-1]['index']}" if cut else "between passes"


def _ramp(art: Artifact) -> dict:
    return {k.rsplit("/", 1)[1]: art.array(k) for k in art.datasets if k.startswith(RAMP + "/")}


def rest_text(art: Artifact) -> str:
    """How the table was brought to rest, from what it measured during the ramp-down."""
    ramp = _ramp(art)
    if "displacement" not in ramp:
        return ("no ramp-down recorded (the state was no longer finite: the table was put "
                "back at rest)" if art.attrs.get("interlock_trip") else "—")
    fs = float(art.attrs.get("fs") or 1000.0)
    d = ramp["displacement"]
    parts = [f"ramped down over {d.size / fs:.2f} s by the fallback loop",
             f"ending at {1e3 * d[-1]:+.2f} mm"]
    if "velocity" in ramp:
        v = ramp["velocity"]
        parts.append(f"{1e3 * abs(v[-1]):.2f} mm/s (peak {1e3 * np.max(np.abs(v)):.0f} mm/s)")
    if "acceleration" in ramp:
        parts.append(f"peak {np.max(np.abs(ramp['acceleration'])) / 9.80665:.3f} g")
    return ", ".join(parts)


def trip_summary(art: Artifact) -> tuple[str, str, str, str]:
    """(stage, what stopped it, when, how the table came to rest)."""
    trip = art.attrs.get("interlock_trip")
    if trip:
        limit, value = trip.get("limit"), trip.get("value")
        value = f"{value:.4g}" if isinstance(value, (int, float)) else str(value)
        what = (f"interlock {trip.get('detector')}: {value} {trip.get('units')}"
                + (f" > {limit:.4g} {trip.get('units')}" if isinstance(limit, (int, float))
                   else ""))
        when = f"t = {float(trip.get('time', 0.0)):.4f} s into the {stage_of(art)}"
    else:
        what = str(art.attrs.get("incomplete_reason") or art.attrs.get("stop_reason") or "—")
        when = f"during the {stage_of(art)}"
    return stage_of(art), what, when, rest_text(art)


def trip_lines(art: Artifact) -> list[str]:
    """The report's findings for a run stopped by an interlock (or before any pass)."""
    stage, what, when, rest = trip_summary(art)
    head = "TRIPPED" if art.attrs.get("interlock_trip") else "STOPPED"
    return [f"{head} in the {stage}: {what}, {when}; the table: {rest}."]


def trip_json(art: Artifact) -> dict:
    stage, what, when, rest = trip_summary(art)
    return {"stage": stage, "what": what, "when": when, "rest": rest,
            "interlock_trip": art.attrs.get("interlock_trip"),
            "incomplete_reason": art.attrs.get("incomplete_reason")}


def trip_figures(run: Run, prefix: str) -> list[Plot]:
    """The ramp-down the table measured after the trip (none recorded: no figure)."""
    ramp = _ramp(run.art)
    if not ramp:
        return []
    fs = float(run.art.attrs.get("fs") or 1000.0)
    trip = run.art.attrs.get("interlock_trip") or {}
    t0 = float(trip.get("time", 0.0))
    shown = [(k, lab, sc) for k, lab, sc in (("displacement", "displacement (mm)", 1e3),
                                            ("velocity", "velocity (mm/s)", 1e3),
                                            ("acceleration", "acceleration (g)", 1 / 9.80665))
             if k in ramp]
    fig, axes = style.new_figure(len(shown), 1, f"{run.title}: brought to rest after the trip",
                                 sharex=True)
    for ax, (key, label, scale) in zip(axes[:, 0], shown, strict=True):
        y = ramp[key]
        ax.plot(t0 + np.arange(y.size) / fs, scale * y, color=style.ACHIEVED, lw=1.0)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(label)
    axes[-1, 0].set_xlabel("time (s)")
    stage, what, when, rest = trip_summary(run.art)
    return [Plot(f"{prefix}-ramp-down", (
        f"{run.title}: what the table measured from the trip ({what}, {when}) until it was at "
        f"rest: {rest}."), fig)]
