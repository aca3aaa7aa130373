"""A level fitted to the table's envelope: the largest scale of a drive that fits a margin.

A stage whose level the user did not choose (the pretest noise, a default sine or sweep
amplitude) plays its default where it fits, and otherwise the default scaled down until every
peak of the drive's band-limited reconstruction (:func:`shaketest.safety.limits.
drive_exceedances`: displacement, velocity, acceleration and actuator force, a specimen's
resonance included) is within ``margin`` of its limit (docs/safety.md, "Levels that fit the
table"). Displacement, velocity, acceleration and the inertial force scale with the drive; the
friction force does not, so for the force the scale is (m·F_lim − F_fr)/(F_peak − F_fr).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..errors import LimitError
from ..signals.trace import Trace
from .limits import AT_REST, Specimen, TableLimits, drive_exceedances


@dataclass(frozen=True)
class FittedScale:
    """``scale`` (≤ 1) of the drive that fits, and the limit that set it (None: it fits as it
    is)."""

    scale: float
    limiting: str | None = None

    @property
    def fitted(self) -> bool:
        return self.scale < 1.0


def margin_limits(limits: TableLimits, margin: float) -> TableLimits:
    """Every limit times ``margin``."""
    return replace(limits, stroke=limits.stroke * margin, velocity=limits.velocity * margin,
                   acceleration=limits.acceleration * margin, force=limits.force * margin)


def fit_scale(drive: Trace, limits: TableLimits, moving_mass: float, friction_force: float,
              margin: float, what: str, specimen: Specimen | None = None,
              held=AT_REST) -> FittedScale:
    """The largest scale ≤ 1 at which ``drive`` (m) stays within ``margin`` × every limit.

    Raises
    ------
    LimitError
        Naming ``what`` (the stage) and the limit, when no scale fits: the friction alone
        needs more than ``margin`` of the force limit.
    """
    found = drive_exceedances(drive, margin_limits(limits, margin), moving_mass,
                              friction_force, held, specimen)
    best = FittedScale(1.0)
    for e in found:
        if e.quantity.endswith("force"):
            room, need = e.limit - friction_force, e.peak - friction_force
            if room <= 0:
                raise LimitError(f"{what} refused: the friction ({friction_force:g} N) alone "
                                 f"needs more than {margin:.0%} of the {limits.force:g} N force "
                                 f"limit", found)
            scale = room / need
        else:
            scale = e.limit / e.peak
        if scale < best.scale:
            best = FittedScale(scale, e.quantity)
    return best
