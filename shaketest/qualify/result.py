"""What a qualification leaves: one :class:`AxisRun` per axis and the :class:`QualifyResult`
of the whole sequence (docs/qualification-sequence.md), axis by axis on a single-axis table or
all axes at once on a multi-axis one (``simultaneous``: the axes' interplay judged)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..synthesis.rrs import RRS
from ..synthesis.verdict import AxisVerdict
from .plan import QualifyPlan


@dataclass
class AxisRun:
    """What one axis's steps left: the verdict and the artifacts the report reads."""

    axis: str
    verdict: AxisVerdict
    rrs: RRS
    files: dict
    notes: list = field(default_factory=list)
    stop_reason: str = ""
    synthesis: dict = field(default_factory=dict)
    #: what the sequence could not do on this table, for the reviewer (a multi-axis table's
    #: resonance search, docs/qualification-sequence.md §5)
    omitted: list = field(default_factory=list)

    @property
    def anomalies(self) -> list[str]:
        """The verdict's anomalies and the run's own: the motion, its table fit and how the
        passes stopped."""
        out = list(self.verdict.anomalies) + list(self.omitted)
        fit = self.synthesis.get("conditioned", {})
        if fit.get("corner_raised"):
            out.append(f"synthesis: the table's stroke or velocity raised the high-pass corner "
                       f"to {fit.get('highpass_corner_hz', 0):.3g} Hz")
        margin = self.synthesis.get("compliance", {}).get("margin")
        if margin is not None and margin < self.verdict.margin:
            out.append(f"synthesis: the motion's TRS keeps only {100 * margin:.1f} % inside the "
                       f"nearer bound (margin aimed at: {100 * self.verdict.margin:g} %)")
        if not self.stop_reason.startswith("qualified"):
            out.append(f"iteration stopped without the TRS margin: {self.stop_reason or '?'}")
        return out


@dataclass
class QualifyResult:
    """The whole sequence: one :class:`AxisRun` per axis, the steps run and skipped."""

    plan: QualifyPlan
    output: Path
    axes: list
    ran: list
    skipped: list
    report: dict = field(default_factory=dict)
    #: the axes played at once on a multi-axis table: their interplay's criteria
    #: (:class:`~shaketest.signals.criteria.CriterionResult`), the independence of the motions
    simultaneous: dict | None = None

    @property
    def passed(self) -> bool:
        together = self.simultaneous is None or all(
            c.passed for c in self.simultaneous["criteria"])
        return all(a.verdict.passed for a in self.axes) and together

    def simultaneous_summary(self) -> dict | None:
        """The ``simultaneous`` part of ``--json``: the interplay judged, the motions'
        independence (None axis by axis)."""
        if self.simultaneous is None:
            return None
        crit = self.simultaneous["criteria"]
        return {"axes": list(self.simultaneous["axes"]), "passed": all(c.passed for c in crit),
                "criteria": [c.as_dict() for c in crit],
                "motions_independence": self.simultaneous.get("motions"),
                "achieved_independence": self.simultaneous.get("achieved")}

    def summary(self) -> dict:
        """The ``--json`` object."""
        return {"passed": self.passed, "verdict": "PASS" if self.passed else "FAIL",
                "plan": str(self.plan.path), "table": self.plan.table, "rrs": self.plan.rrs,
                "sweep": self.plan.sweep,
                "output": str(self.output),
                "axes": {a.axis: dict(a.verdict.as_dict(), anomalies=a.anomalies)
                         for a in self.axes},
                "axis_by_axis": len(self.axes) > 1 and self.simultaneous is None,
                "simultaneous": self.simultaneous_summary(), "steps_run": self.ran,
                "steps_skipped": self.skipped, "report": self.report}


def qualifies(c, judge: dict) -> bool:
    """The passes may stop: the TRS complies, and keeps the plan's margin inside both bounds
    (when every point must comply; with a smaller share the worst points are allowed out)."""
    return c.passed and (c.margin >= judge["margin"] or judge["share"] < 1.0)


def motion_durations(path, summary: dict):
    """The durations of the motion file as measured on it (its D5-95, not the envelope's),
    its designed total and plateau from the synthesis step."""
    from ..signals.records import read_record
    from ..synthesis.duration import durations_of

    d = summary["duration"]
    return durations_of(read_record(path), d["total"], d.get("plateau"))


class Complied(Exception):
    """Raised from a pass callback once the TRS envelops the RRS on every axis: no further
    pass is played."""


def mark_complete(path, kind: str, reason: str) -> None:
    """The passes stopped because the TRS complies: the ``kind`` artifact at ``path``, written
    after that pass as incomplete (passes were still due), is complete with that stop reason."""
    from ..artifacts import read_artifact, write_artifact

    art = read_artifact(path, kind, allow_incomplete=True)
    art.status = "complete"
    art.attrs.pop("incomplete_reason", None)
    art.attrs["stop_reason"] = reason
    write_artifact(path, art, command="shaketest qualify")
