"""The judgement of a qualification run on one axis: TRS against RRS at 1/12 and 1/6 octave,
the ZPA at the rigid frequency, the PGA, the durations of the motion and of the table motion
(D5-95), the margin the TRS keeps inside its bounds, and the shift of the specimen's resonances
between the searches before and after the test, with what a reviewer should look at listed as
anomalies (docs/qualification-sequence.md, section 4).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..defaults import RIGID_FREQUENCY_HZ, SPECTRUM_TOLERANCE, TRS_MARGIN
from ..signals.metrics import response_spectrum
from ..signals.spectrum_judge import bounds, side
from ..signals.trace import Trace
from ..signals.units import G
from ..sinetests.resonance import Resonance
from .anomalies import axis_anomalies
from .compliance import BOUNDS, SpectrumCompliance, spectrum_compliance
from .duration import DurationCheck, durations_of
from .rrs import RRS

#: the sixth-octave TRS reported and judged beside the suite's twelfth-octave one
SIXTH_OCTAVE = 6


@dataclass(frozen=True)
class ResonanceShift:
    """A resonance of the search before the test and the nearest one after it (None if the
    search after the test found none within ``2 × threshold``)."""

    before: Resonance
    after: Resonance | None
    threshold: float

    @property
    def shift(self) -> float | None:
        """(f_after − f_before)/f_before, or None if it was not found again."""
        if self.after is None:
            return None
        return self.after.frequency_hz / self.before.frequency_hz - 1.0

    @property
    def damage_suspected(self) -> bool:
        """A shift larger than the threshold, or the resonance lost."""
        return self.shift is None or abs(self.shift) > self.threshold

    def as_dict(self) -> dict:
        after = self.after
        return {"before_hz": self.before.frequency_hz,
                "after_hz": None if after is None else after.frequency_hz,
                "damping_before": self.before.damping_ratio,
                "damping_after": None if after is None else after.damping_ratio,
                "shift_pct": None if self.shift is None else 100 * self.shift,
                "threshold_pct": 100 * self.threshold,
                "damage_suspected": self.damage_suspected}


def resonance_shifts(before: list[Resonance], after: list[Resonance],
                     threshold: float) -> list[ResonanceShift]:
    """Pair every resonance found before the test with the nearest found after it."""
    out = []
    for r in before:
        near = [a for a in after
                if abs(a.frequency_hz / r.frequency_hz - 1.0) <= 2 * threshold]
        best = min(near, key=lambda a: abs(a.frequency_hz - r.frequency_hz), default=None)
        out.append(ResonanceShift(r, best, threshold))
    return out


@dataclass(frozen=True)
class PGACheck:
    """Peak table acceleration against the RRS's zero-period acceleration (its value at its
    highest frequency), which it must reach less the lower tolerance (m/s²)."""

    pga: float
    zpa: float
    lower: float = BOUNDS[0]

    @property
    def passed(self) -> bool:
        return self.pga >= self.lower * self.zpa

    def as_dict(self) -> dict:
        return {"pga_g": self.pga / G, "zpa_g": self.zpa / G, "required_g":
                self.lower * self.zpa / G, "ratio": self.pga / self.zpa, "passed": self.passed}


@dataclass(frozen=True)
class ZPACheck:
    """The TRS at the rigid frequency (the test's zero-period acceleration) against the RRS
    there, within the spectrum's tolerance (fractions, judged by
    :func:`shaketest.signals.spectrum_judge.side`); the table's PGA beside it, since a rigid
    oscillator reads the peak of its base's motion (m/s², Hz)."""

    frequency: float
    trs: float
    rrs: float
    pga: float
    tolerance: tuple = SPECTRUM_TOLERANCE

    @property
    def ratio(self) -> float:
        return self.trs / self.rrs

    @property
    def rigidity(self) -> float:
        """TRS at the rigid frequency over the PGA: 1 for a motion rigid there."""
        return self.trs / self.pga

    @property
    def bounds(self) -> tuple[float, float]:
        """(lower, upper) bounds of TRS/RRS: 1 plus the tolerance."""
        return bounds(self.tolerance)

    @property
    def passed(self) -> bool:
        return int(side(self.ratio, self.tolerance)) == 0

    def as_dict(self) -> dict:
        return {"frequency_hz": self.frequency, "trs_g": self.trs / G, "rrs_g": self.rrs / G,
                "ratio": self.ratio, "tolerance": list(self.tolerance),
                "bounds": list(self.bounds), "pga_g": self.pga / G,
                "trs_over_pga": self.rigidity, "passed": self.passed}


def zpa_check(acc: Trace, rrs: RRS, frequency: float = RIGID_FREQUENCY_HZ) -> ZPACheck:
    """The ZPA check of ``acc`` (m/s²) at ``frequency`` (Hz), or at the RRS's top if lower."""
    f = min(frequency, float(rrs.band[1]))
    trs = float(response_spectrum(acc, np.array([f]), rrs.damping).psa[0])
    return ZPACheck(f, trs, float(rrs.at(np.array([f]))[0]),
                    float(np.max(np.abs(acc.data))))


@dataclass(frozen=True)
class AxisVerdict:
    """Everything judged on one axis: ``duration`` is the synthesised motion's,
    ``table_duration`` the achieved table motion's; ``margin`` the margin the TRS should keep
    inside both bounds (reported, and an anomaly when short; not a criterion of the
    standard)."""

    axis: str
    trs: SpectrumCompliance
    pga: PGACheck
    duration: DurationCheck
    table_duration: DurationCheck
    trs_sixth: SpectrumCompliance
    zpa: ZPACheck
    shifts: list = field(default_factory=list)
    iterations: int = 0
    margin: float = TRS_MARGIN

    @property
    def achieved_d5_95(self) -> float:
        return self.table_duration.d5_95

    @property
    def damage_suspected(self) -> bool:
        return any(s.damage_suspected for s in self.shifts)

    @property
    def margin_met(self) -> bool:
        return self.trs.margin >= self.margin

    @property
    def passed(self) -> bool:
        return (self.trs.passed and self.trs_sixth.passed and self.zpa.passed
                and self.pga.passed and self.duration.passed and self.table_duration.passed
                and not self.damage_suspected)

    @property
    def anomalies(self) -> list[str]:
        """What a reviewer should look at, in words: failed checks and near misses."""
        return axis_anomalies(self)

    def as_dict(self) -> dict:
        def brief(c):
            return {k: v for k, v in c.as_dict().items()
                    if k not in ("trs_g", "rrs_g", "frequencies_hz")}

        return {"axis": self.axis, "passed": self.passed, "trs": brief(self.trs),
                "trs_sixth_octave": brief(self.trs_sixth),
                "margin": {"value": self.trs.margin, "at_hz": self.trs.margin_hz,
                           "target": self.margin, "met": self.margin_met},
                "zpa": self.zpa.as_dict(), "pga": self.pga.as_dict(),
                "duration": dict(self.duration.as_dict(), achieved_d5_95_s=self.achieved_d5_95),
                "table_duration": self.table_duration.as_dict(),
                "resonances": [s.as_dict() for s in self.shifts],
                "damage_suspected": self.damage_suspected, "iterations": self.iterations,
                "anomalies": self.anomalies}


def judge_axis(axis: str, achieved: Trace, rrs: RRS, duration: DurationCheck,
               before: list[Resonance], after: list[Resonance], threshold: float,
               share: float = 1.0, iterations: int = 0,
               margin: float = TRS_MARGIN) -> AxisVerdict:
    """Judge the achieved table acceleration (m/s²) of one axis.

    ``duration`` is the synthesised motion's; ``share`` the share of judged points that must
    lie within −10/+30 % of the RRS (1.0: every point), at 1/12 and at 1/6 octave;
    ``threshold`` the relative frequency shift flagged as possible damage; ``margin`` the
    margin the TRS should keep inside both bounds.
    """
    trs = spectrum_compliance(achieved, rrs, required_share=share)
    sixth = spectrum_compliance(achieved, rrs, per_octave=SIXTH_OCTAVE, required_share=share)
    pga = PGACheck(float(np.max(np.abs(achieved.data))), float(rrs.psa[-1]))
    table = durations_of(achieved, required_total=duration.required_total,
                         required_strong=duration.required_strong)
    return AxisVerdict(axis, trs, pga, duration, table, sixth, zpa_check(achieved, rrs),
                       resonance_shifts(before, after, threshold), iterations, margin)
