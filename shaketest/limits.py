"""The table's performance envelope and the check every drive passes before it is played.

A drive is always checked joined to what the table was last commanded (``held``): at rest that
is :data:`AT_REST`, so a drive that starts away from the table's position (a step) is refused
by the same check, in the simulator as on a rig; a frame in the middle of a run is checked
joined to the end of the frame before it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import LimitError
from .trace import Trace
from .units import G

HELD_SAMPLES = 2  # previous commands joined to a drive: enough for its 2nd central difference
AT_REST = np.zeros(HELD_SAMPLES)  # m: the commands of a table at rest in its centre
AT_REST.setflags(write=False)  # a shared default: never to be changed in place


@dataclass(frozen=True)
class TableLimits:
    """Peak values the table may reach (all SI, symmetric ±).

    Parameters
    ----------
    stroke : float
        Displacement, m.
    velocity : float
        m/s.
    acceleration : float
        m/s².
    force : float
        Actuator force, N.
    """

    stroke: float
    velocity: float
    acceleration: float
    force: float

    def as_dict(self) -> dict:
        return {"stroke": self.stroke, "velocity": self.velocity,
                "acceleration": self.acceleration, "force": self.force}


@dataclass(frozen=True)
class Exceedance:
    """One limit a signal would break: which, by how much, and when."""

    quantity: str
    peak: float
    limit: float
    units: str
    time: float

    def __str__(self) -> str:
        over = 100.0 * (self.peak / self.limit - 1.0)
        if self.units == "m/s^2":
            peak, limit, units = self.peak / G, self.limit / G, "g"
        elif self.units == "m":
            peak, limit, units = self.peak * 1e3, self.limit * 1e3, "mm"
        elif self.units == "N":
            peak, limit, units = self.peak / 1e3, self.limit / 1e3, "kN"
        else:
            peak, limit, units = self.peak, self.limit, self.units
        return (f"{self.quantity} {peak:.4g} {units} exceeds {limit:.4g} {units} "
                f"by {over:.1f} % at t = {self.time:.3f} s")


def _peak(x: np.ndarray, dt: float) -> tuple[float, float]:
    i = int(np.argmax(np.abs(x)))
    return float(abs(x[i])), i * dt


def drive_exceedances(drive: Trace, limits: TableLimits, moving_mass: float,
                      friction_force: float = 0.0, held=()) -> list[Exceedance]:
    """Exceedances of a displacement drive (m) against the table's limits.

    Velocity and acceleration are estimated by central differences of the drive; the actuator
    force is estimated as ``moving_mass * |a| + friction_force`` (N), the rigid-body demand.
    ``held`` (m) are the commands played just before the drive (e.g. :data:`AT_REST`); they are
    joined to it so that a jump at its start counts; only the drive's own samples are judged,
    and times are from its first sample.
    """
    if drive.npts == 0:
        return []
    if not np.all(np.isfinite(drive.data)):
        return [Exceedance("drive (NaN/inf samples)", float("inf"), 0.0, "m", 0.0)]
    held = np.asarray(held, dtype=float)
    x = np.concatenate([held, drive.data])
    dt = drive.dt
    v = np.gradient(x, dt) if x.size > 1 else np.zeros_like(x)
    a = np.gradient(v, dt) if x.size > 1 else np.zeros_like(x)
    found = []
    for name, sig, lim, units in (
        ("displacement", x, limits.stroke, "m"),
        ("velocity", v, limits.velocity, "m/s"),
        ("acceleration", a, limits.acceleration, "m/s^2"),
        ("force", moving_mass * np.abs(a) + friction_force, limits.force, "N"),
    ):
        peak, t = _peak(sig[held.size:], dt)  # the held samples were played already
        if peak > lim:
            found.append(Exceedance(name, peak, lim, units, t))
    return found


def require_within_limits(drive: Trace, limits: TableLimits, moving_mass: float,
                          friction_force: float = 0.0, what: str = "drive",
                          held=AT_REST) -> None:
    """Raise :class:`LimitError` listing every exceedance, before anything is played.

    By default the drive is taken to start from a table at rest (``held`` = :data:`AT_REST`).
    """
    found = drive_exceedances(drive, limits, moving_mass, friction_force, held)
    if found:
        raise LimitError(f"{what} refused, it would exceed the table's limits: "
                         + "; ".join(str(e) for e in found), found)
