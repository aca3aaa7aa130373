"""The table's performance envelope and the check every drive passes before it is played.

A drive is always checked joined to what the table was last commanded (``held``): at rest that
is :data:`AT_REST`, so a drive that starts away from the table's position (a step) is refused
by the same check, in the simulator as on a rig; a frame in the middle of a run is checked
joined to the end of the frame before it.

The actuator force is the rigid-body demand of the moving mass plus the largest friction; with
a :class:`Specimen` on the table the specimen's part is its own (resonant) absolute
acceleration, not the table's, because near its natural frequency it can be many times larger.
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
class Specimen:
    """A single-degree-of-freedom specimen carried by the table, for the force estimate.

    Parameters
    ----------
    mass : float
        kg (part of the backend's ``moving_mass``).
    frequency : float
        Fixed-base natural frequency, Hz.
    damping : float
        Ratio of critical, in [0, 1].
    """

    mass: float
    frequency: float
    damping: float

    def as_dict(self) -> dict:
        return {"mass": self.mass, "frequency": self.frequency, "damping": self.damping}

    @classmethod
    def from_dict(cls, d: dict | None) -> Specimen | None:
        return None if d is None else cls(float(d["mass"]), float(d["frequency"]),
                                          float(d["damping"]))

    def memory_seconds(self) -> float:
        """How long its past motion matters: five decay time constants 1/(ζωn), s."""
        return 5.0 / (max(self.damping, 1e-3) * 2.0 * np.pi * self.frequency)


def specimen_acceleration(table_acceleration: np.ndarray, fs: float,
                          specimen: Specimen) -> np.ndarray:
    """Absolute acceleration of the specimen mass, m/s², for a table acceleration (m/s²).

    Base-excited SDOF from rest: ẍr + 2ζωn ẋr + ωn² xr = −a, specimen acceleration
    a + ẍr = −2ζωn ẋr − ωn² xr (transmissibility (2ζωn s + ωn²)/(s² + 2ζωn s + ωn²)),
    discretised with a first-order hold, exact for a piecewise-linear ``a``.
    """
    from scipy.signal import cont2discrete, lfilter, ss2tf

    wn, zeta = 2.0 * np.pi * specimen.frequency, specimen.damping
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
    b = np.array([[0.0], [-1.0]])
    c = np.array([[-wn * wn, -2.0 * zeta * wn]])
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.zeros((1, 1))), 1.0 / fs, "foh")
    num, den = ss2tf(ad, bd, cd, dd)  # 2nd order: as a filter it runs in C, from rest
    return lfilter(num[0], den, np.asarray(table_acceleration, dtype=float))


def actuator_force(acceleration: np.ndarray, fs: float, moving_mass: float,
                   friction_force: float = 0.0, specimen: Specimen | None = None) -> np.ndarray:
    """Estimated actuator force magnitude, N, for a table acceleration (m/s²) from rest.

    ``|(M − m_s) a + m_s a_s| + F_friction`` with M the moving mass and a_s the specimen's
    absolute acceleration (:func:`specimen_acceleration`); ``|M a| + F_friction`` when rigid.
    """
    if specimen is None:
        return moving_mass * np.abs(acceleration) + friction_force
    a_s = specimen_acceleration(acceleration, fs, specimen)
    return (np.abs((moving_mass - specimen.mass) * acceleration + specimen.mass * a_s)
            + friction_force)


def held_samples(fs: float, specimen: Specimen | None = None) -> int:
    """Past commands a check needs: two for the central differences, plus the specimen's
    memory (:meth:`Specimen.memory_seconds`) when there is one."""
    if specimen is None:
        return HELD_SAMPLES
    return HELD_SAMPLES + int(np.ceil(specimen.memory_seconds() * fs))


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
                      friction_force: float = 0.0, held=(),
                      specimen: Specimen | None = None) -> list[Exceedance]:
    """Exceedances of a displacement drive (m) against the table's limits.

    Velocity and acceleration are estimated by central differences of the drive; the actuator
    force by :func:`actuator_force` (rigid-body demand, or with the specimen's own response).
    ``held`` (m) are the commands played just before the drive (e.g. :data:`AT_REST`); they are
    joined to it so that a jump at its start counts (and, with a specimen, so that it starts
    moving as it was; :func:`held_samples` says how many matter). Only the drive's own samples
    are judged, and times are from its first sample.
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
        ("force", actuator_force(a, drive.fs, moving_mass, friction_force, specimen),
         limits.force, "N"),
    ):
        peak, t = _peak(sig[held.size:], dt)  # the held samples were played already
        if peak > lim:
            found.append(Exceedance(name, peak, lim, units, t))
    return found


def require_within_limits(drive: Trace, limits: TableLimits, moving_mass: float,
                          friction_force: float = 0.0, what: str = "drive",
                          held=AT_REST, specimen: Specimen | None = None) -> None:
    """Raise :class:`LimitError` listing every exceedance, before anything is played.

    By default the drive is taken to start from a table at rest (``held`` = :data:`AT_REST`).
    """
    found = drive_exceedances(drive, limits, moving_mass, friction_force, held, specimen)
    if found:
        raise LimitError(f"{what} refused, it would exceed the table's limits: "
                         + "; ".join(str(e) for e in found), found)
