"""The friction force from what a table measures, and its constant-velocity windows.

Newton on the moving mass M (rigid payload): A_p p_L − F_f − B_p v = M a, so the force the
seals and bearings take is F_f = A_p p_L − M a (docs/friction-identification.md, section 1);
B_p v, if the hydraulics have any, is counted as viscous friction. A table that measures the
actuator force with a load cell gives A_p p_L directly. A commissioning, which has fitted the
specimen on the table, passes it: F_f = A_p p_L − (M − m_s) a − m_s a_s, a_s the specimen's
absolute acceleration from the table's through its transmissibility
(docs/commissioning.md §3.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..backends.interface import REQUIRED_CHANNELS
from ..errors import InputError
from ..safety.limits import Specimen, specimen_acceleration

#: channels that give the actuator's force, in the order tried: name -> SI units
FORCE_CHANNELS = {"actuator_force": "N", "pressure": "Pa"}


@dataclass(frozen=True)
class ForceSource:
    """How the actuator force is obtained: channel, its units, and A_p (m², pressure only)."""

    channel: str
    piston_area: float | None
    moving_mass: float
    #: a fitted specimen (part of ``moving_mass``) whose inertia follows its resonance
    specimen: Specimen | None = None

    def describe(self) -> str:
        inertia = f"M a with M = {self.moving_mass:.6g} kg"
        if self.specimen is not None:
            sp = self.specimen
            inertia = (f"(M - m_s) a - m_s a_s with M = {self.moving_mass:.6g} kg, m_s = "
                       f"{sp.mass:.6g} kg at {sp.frequency:.4g} Hz, ζ {sp.damping:.3g}")
        if self.channel == "pressure":
            return f"A_p p_L - {inertia}, A_p = {self.piston_area:.6g} m²"
        return f"{self.channel} - {inertia}"


def force_source(info, piston_area: float | None) -> ForceSource:
    """Choose the force measurement from what the table declares, before anything moves.

    Parameters
    ----------
    info : BackendInfo
        The table's declaration (channels, moving mass, specimen).
    piston_area : float or None
        A_p, m², needed when the force comes from the load pressure.

    Raises
    ------
    InputError
        A specimen on the table, no force or pressure channel, channels in other units, or a
        pressure channel without a piston area.
    """
    if info.specimen is not None:
        raise InputError(f"{info.name}: friction identify needs a rigid payload, but the table "
                         f"declares an SDOF specimen; take the specimen off (payload.type = "
                         f"\"rigid\") and identify the bare table")
    for name, units in REQUIRED_CHANNELS.items():
        if info.channels.get(name) != units:
            declared = ", ".join(sorted(info.channels)) or "none"
            raise InputError(f"{info.name}: friction identify needs the '{name}' channel in "
                             f"{units}; the table declares {declared}")
    for name, units in FORCE_CHANNELS.items():
        if name not in info.channels:
            continue
        if info.channels[name] != units:
            raise InputError(f"{info.name}: channel '{name}' is in {info.channels[name]}, "
                             f"friction identify needs it in {units}")
        if name == "pressure" and not (piston_area and piston_area > 0):
            raise InputError(f"{info.name}: the force comes from the 'pressure' channel but "
                             f"the piston area is unknown; pass --piston-area M2 (A_p, m², from "
                             f"the actuator's data sheet)")
        return ForceSource(name, piston_area if name == "pressure" else None,
                           float(info.moving_mass))
    raise InputError(f"{info.name}: friction identify needs the load pressure ('pressure', Pa) "
                     f"or the actuator force ('actuator_force', N); the table declares "
                     f"{', '.join(sorted(info.channels))}")


def friction_force(response, source: ForceSource) -> np.ndarray:
    """F_f = A_p p_L − M a (or F_act − M a), N, sample by sample; with a specimen,
    A_p p_L − (M − m_s) a − m_s a_s."""
    ch = response.channels
    actuator = (source.piston_area * ch["pressure"] if source.channel == "pressure"
                else ch[source.channel])
    acc = ch["acceleration"]
    sp = source.specimen
    if sp is None:
        return actuator - source.moving_mass * acc
    a_s = specimen_acceleration(acc, response.fs, sp)
    return actuator - (source.moving_mass - sp.mass) * acc - sp.mass * a_s


@dataclass
class StribeckWindows:
    """One row per constant-velocity window (all arrays of equal length, SI).

    ``velocity`` is the slope of a straight line through the measured displacement (m/s),
    ``force`` the window's mean friction (N) and ``force_sem`` its standard error (N, from the
    sample scatter; it assumes independent samples), ``drift`` the mean force of the second
    half minus the first (N): a window still settling shows it.
    """

    level: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    command_velocity: np.ndarray
    velocity: np.ndarray
    force: np.ndarray
    force_std: np.ndarray
    force_sem: np.ndarray
    acceleration: np.ndarray
    drift: np.ndarray

    def __len__(self) -> int:
        return int(self.level.size)


def stribeck_windows(response, segments, force: np.ndarray) -> StribeckWindows:
    """Measure every ``"stribeck"`` segment of the drive (:mod:`shaketest.friction.drives`)."""
    x, acc, fs = response.channels["displacement"], response.channels["acceleration"], response.fs
    rows = []
    for s in segments:
        if s.kind != "stribeck":
            continue
        sl = slice(s.start, s.stop)
        n = s.stop - s.start
        t = np.arange(n) / fs
        slope = np.polyfit(t, x[sl], 1)[0]
        f = force[sl]
        half = n // 2
        rows.append((s.level, s.start, s.stop, s.velocity, slope, f.mean(), f.std(ddof=1),
                     f.std(ddof=1) / np.sqrt(n), acc[sl].mean(),
                     f[half:].mean() - f[:half].mean()))
    cols = np.array(rows, dtype=float).T if rows else np.zeros((10, 0))
    return StribeckWindows(cols[0].astype(int), cols[1].astype(int), cols[2].astype(int),
                           *cols[3:])


@dataclass(frozen=True)
class Harmonic:
    """Lock-in amplitudes of one pre-sliding sine: complex phasors X (m) and F (N) at ``freq``.

    ``x = Re(X e^{jωt})``-style: the projections of the window on sin and cos of ωt. The
    ``*_sem`` are standard errors of each phasor component (from the fit residuals).
    """

    freq: float
    displacement: complex
    force: complex
    displacement_sem: float
    force_sem: float
    force_mean: float
    samples: int

    @property
    def stiffness(self) -> complex:
        """Dynamic stiffness K(ω) = F/X, N/m."""
        return self.force / self.displacement


def _lock_in(y: np.ndarray, t: np.ndarray, w: float) -> tuple[complex, float, float]:
    """(phasor, its per-component standard error, mean) of y over whole cycles at ω rad/s.

    y ≈ a cos ωt − b sin ωt + c is fitted by least squares; the phasor is a + jb, so that
    a derivative multiplies it by jω.
    """
    basis = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    resid = y - basis @ coef
    sem = float(np.sqrt(np.sum(resid**2) / max(y.size - 3, 1) * 2.0 / y.size))
    return complex(coef[0], coef[1]), sem, float(coef[2])


def presliding_harmonics(response, segments, force: np.ndarray) -> list[Harmonic]:
    """Lock-in of displacement and friction force for every ``"presliding"`` segment."""
    x, fs = response.channels["displacement"], response.fs
    out = []
    for s in segments:
        if s.kind != "presliding":
            continue
        t = np.arange(s.start, s.stop) / fs
        w = 2 * np.pi * s.freq
        xp, xs, _ = _lock_in(x[s.start:s.stop], t, w)
        fp, fsem, fmean = _lock_in(force[s.start:s.stop], t, w)
        out.append(Harmonic(s.freq, xp, fp, xs, fsem, fmean, s.stop - s.start))
    return out
