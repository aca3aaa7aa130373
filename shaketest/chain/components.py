"""Multi-component records on a multi-axis table: which record drives which axis, conditioned
per axis on one time base (docs/multiaxis-chain.md §3).

- ``--record elcentro`` on a multi-axis table puts the event's horizontal components on X and
  Y (the library's ``-hor1`` file on X, ``-hor2`` on Y: El Centro 180 → X, 270 → Y) and its
  vertical (``-UP``) on Z where the table has one (``triaxial``);
- ``--components x=elcentro-270,y=elcentro`` names the record of each axis;
- ``--axes x`` keeps only those axes driven, with a zero reference on the others.

Each component is conditioned on its own (:func:`shaketest.chain.conditioning.condition`: band,
baseline, scaling to the PGA, and one stroke fit against the limits of the actuators of that
axis, so each actuator's corner is raised only as far as its own stroke needs), then all are
placed on one time base: the record's first sample at the same time on every axis, the shorter
ones padded with rest. The components of one event share their time origin in the library, so
this keeps them in phase. A vertical component recorded positive downwards (the library's
``DWN``, San Fernando Pacoima) is played with its sign turned, so that +Z is up on every record.
"""

from __future__ import annotations

import re

import numpy as np

from ..defaults import FIT_STROKE
from ..errors import InputError
from ..safety.limits import TableLimits
from ..signals.records import find_record, list_records
from ..signals.trace import Trace

#: the library's file suffix of each component direction -> table axis
SUFFIX_AXIS = {"hor1": "x", "hor2": "y", "up": "z", "dwn": "z"}


def _component_axis(file: str) -> str | None:
    m = re.search(r"-([a-z0-9]+)\.at2$", file.lower())
    return SUFFIX_AXIS.get(m.group(1)) if m else None


def event_components(record: str) -> dict[str, str]:
    """Axis -> record name of the event's components in the library (``x``, ``y``, ``z``).

    A record that is not in the library, or has no sibling components, drives X alone.
    """
    entry = find_record(record)
    if entry is None:
        return {"x": record}
    out = {}
    for e in list_records():
        if e.event == entry.event and e.station == entry.station:
            axis = _component_axis(e.file)
            if axis is not None:
                out.setdefault(axis, e.name)
    return out or {"x": record}


def parse_components(text: str, dofs) -> dict[str, str]:
    """``"x=elcentro-270,y=elcentro"`` -> {"x": "elcentro-270", "y": "elcentro"}."""
    out = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        axis, sep, name = part.partition("=")
        axis, name = axis.strip().lower(), name.strip()
        if not sep or not name:
            raise InputError(f"--components {text!r}: write AXIS=RECORD pairs separated by "
                             "commas, e.g. x=elcentro-270,y=elcentro")
        _check_axis(axis, dofs, "--components")
        out[axis] = name
    if not out:
        raise InputError("--components is empty; give e.g. x=elcentro-270,y=elcentro")
    return out


def _check_axis(axis: str, dofs, option: str) -> None:
    from ..plant.multiaxis_model import ROTATIONS

    if axis not in dofs or axis in ROTATIONS:
        raise InputError(f"{option}: axis {axis!r} is not a translation of this table "
                         f"({', '.join(d for d in dofs if d not in ROTATIONS)})")


def select_components(record: str, dofs, components: str | None = None,
                      axes: str | None = None) -> dict[str, str]:
    """Axis -> record for a table with ``dofs``: the event's (or ``components``), restricted
    to ``axes`` (comma-separated); axes the table lacks (Z) are dropped."""
    chosen = parse_components(components, dofs) if components else {
        a: r for a, r in event_components(record).items() if a in dofs}
    if axes:
        keep = [a.strip().lower() for a in axes.split(",") if a.strip()]
        for a in keep:
            _check_axis(a, dofs, "--axes")
            if a not in chosen:
                raise InputError(f"--axes {axes}: no record for axis {a!r} "
                                 f"(records: {', '.join(f'{k}={v}' for k, v in chosen.items())})")
        chosen = {a: chosen[a] for a in keep}
    if not chosen:
        raise InputError(f"no record for any axis of this table ({', '.join(dofs)})")
    return chosen


def vertical_sign(record: str, axis: str) -> float:
    """−1 for a library component recorded positive downwards (``DWN``) played on Z, else 1."""
    entry = find_record(record)
    down = entry is not None and entry.component.strip().upper() in ("DWN", "DOWN")
    return -1.0 if axis == "z" and down else 1.0


def axis_limits(info, dof: str) -> TableLimits:
    """The envelope of one DOF of a multi-axis table (its ChannelLimits as TableLimits)."""
    c = info.dof_limits[dof]
    return TableLimits(c.stroke, c.velocity, c.acceleration, c.force)


def condition_components(chosen: dict[str, str], info, moving_mass: float, pga_g: float,
                         band, fit_stroke: bool = FIT_STROKE) -> tuple[Trace, Trace, dict]:
    """Reference acceleration and displacement (n × DOF; zero columns for undriven DOF) and the
    per-axis conditioning summaries (axis -> dict, as ``Conditioned.as_dict``)."""
    import warnings

    from ..errors import ShaketestWarning
    from ..plant.multiaxis_model import ROTATIONS
    from .conditioning import condition_record
    from .record_checks import judge_conditioning

    done = {}
    for axis, name in chosen.items():
        done[axis] = condition_record(name, pga_g, band, info.fs, axis_limits(info, axis),
                                      moving_mass, 0.0, fit_stroke)
        changed = judge_conditioning(done[axis], False, f"{name} on {axis}", can_accept=False)
        if changed is not None:  # stored too: the summaries' "judgement"
            warnings.warn(ShaketestWarning(changed), stacklevel=2)
    fs = info.fs
    starts = {a: int(round(c.acceleration.meta["record_start_s"] * fs)) for a, c in done.items()}
    lead = max(starts.values())
    n = max(lead - starts[a] + c.acceleration.npts for a, c in done.items())
    acc, disp = np.zeros((n, len(info.dofs))), np.zeros((n, len(info.dofs)))
    signs = {a: vertical_sign(chosen[a], a) for a in done}
    for a, c in done.items():
        k, s = info.dofs.index(a), lead - starts[a]
        acc[s:s + c.acceleration.npts, k] = signs[a] * c.acceleration.data
        disp[s:s + c.displacement.npts, k] = signs[a] * c.displacement.data
    summaries = {a: dict(c.as_dict(), record=chosen[a],
                         **({"sign": -1.0, "sign_why": "recorded positive down (DWN)"}
                            if signs[a] < 0 else {}))
                 for a, c in done.items()}
    meta = {"conditioning": summaries, "components": dict(chosen),
            "record_start_s": lead / fs}
    history = tuple(f"{a}: {c.acceleration.history[-1]}" for a, c in done.items())
    history += (f"components on one time base: record start at {lead / fs:.3f} s",)
    units = tuple("rad/s^2" if d in ROTATIONS else "m/s^2" for d in info.dofs)
    for line in component_dependence(acc, fs, info.dofs, chosen):
        warnings.warn(ShaketestWarning(line), stacklevel=2)
    r = Trace(acc, fs, units, "acceleration", meta, info.dofs, history=history)
    rd = Trace(disp, fs, tuple(info.drive_units), "displacement", meta, info.dofs,
               history=history)
    return r, rd, summaries


def component_dependence(acc: np.ndarray, fs: float, dofs, chosen: dict) -> list[str]:
    """A line for every pair of the conditioned components (n × DOF, one time base) that is
    not statistically independent (:mod:`shaketest.signals.independence`: |ρ| or the mean
    coherence over the judged band above their bounds), naming the records and the figures:
    a simultaneous test of such a pair is not one of independent motions."""
    from ..signals.independence import dependence_warnings, pairs_independence

    columns = {f"{a}={chosen[a]}": acc[:, dofs.index(a)] for a in chosen}
    return dependence_warnings(pairs_independence(columns, fs), "record pair")
