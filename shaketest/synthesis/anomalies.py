"""The anomaly log of a qualification axis: every failed check and every near miss a reviewer
should look at, in words with its numbers (docs/qualification-sequence.md, section 4).

A near miss is not a failure: the TRS keeping less than its margin inside a bound, a motion
that is not rigid at the rigid frequency, a resonance that moved more than half the damage
threshold. Each line names the quantity, its value and the limit it is read against.
"""

from __future__ import annotations

from ..defaults import QUALIFY_RIGIDITY_LIMIT
from ..signals.units import G

#: TRS at the rigid frequency over the table's PGA above which the motion is not rigid there:
#: a rigid oscillator reads its base's peak, so 10 % more is content resonating it
RIGIDITY_LIMIT = QUALIFY_RIGIDITY_LIMIT


def _trs(name: str, c) -> list[str]:
    if c.passed:
        return []
    lo, hi = c.bounds
    bad = ", ".join(f"{f:.3g}" for f in c.frequencies[~c.within])
    return [f"{name}: {int((~c.within).sum())} of {c.frequencies.size} points outside "
            f"{lo:g}-{hi:g} x RRS (at {bad} Hz), needs {100 * c.required_share:g} % within"]


def _durations(name: str, d) -> list[str]:
    out = []
    if not d.total_passed:
        out.append(f"{name}: total duration {d.total:.1f} s < {d.required_total:g} s")
    if not d.strong_passed:
        out.append(f"{name}: strong motion (D5-95) {d.d5_95:.2f} s < {d.required_strong:g} s")
    return out


def axis_anomalies(v) -> list[str]:
    """The anomaly lines of an :class:`~.verdict.AxisVerdict`."""
    out = _trs("TRS at 1/12 octave", v.trs) + _trs("TRS at 1/6 octave", v.trs_sixth)
    if v.trs.passed and not v.margin_met:
        out.append(f"TRS/RRS keeps only {100 * v.trs.margin:.1f} % inside the nearer bound at "
                   f"{v.trs.margin_hz:.3g} Hz (margin aimed at: {100 * v.margin:g} %)")
    z = v.zpa
    if not z.passed:
        out.append(f"ZPA: TRS at {z.frequency:g} Hz is {z.ratio:.3f} x the RRS's "
                   f"{z.rrs / G:.3f} g, outside {z.bounds[0]:g}-{z.bounds[1]:g}")
    if z.rigidity > RIGIDITY_LIMIT:
        out.append(f"the TRS at {z.frequency:g} Hz is {100 * (z.rigidity - 1):.1f} % above the "
                   "table's PGA: the table motion has content there that resonates the rigid "
                   f"oscillator (more than {100 * (RIGIDITY_LIMIT - 1):.0f} %)")
    if not v.pga.passed:
        p = v.pga
        out.append(f"PGA {p.pga / G:.3f} g < {p.lower:g} x ZPA = {p.lower * p.zpa / G:.3f} g")
    out += _durations("motion", v.duration) + _durations("table motion", v.table_duration)
    for s in v.shifts:
        if s.shift is None:
            out.append(f"resonance at {s.before.frequency_hz:.3f} Hz not found after the test: "
                       "possible damage")
        elif abs(s.shift) > s.threshold:
            out.append(f"resonance at {s.before.frequency_hz:.3f} Hz moved "
                       f"{100 * s.shift:+.2f} % (over {100 * s.threshold:g} %): possible damage")
        elif abs(s.shift) > s.threshold / 2:
            out.append(f"resonance at {s.before.frequency_hz:.3f} Hz moved "
                       f"{100 * s.shift:+.2f} %, more than half the {100 * s.threshold:g} % "
                       "threshold")
    return out
