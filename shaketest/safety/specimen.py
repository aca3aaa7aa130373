"""A specimen on the table: its model, what it may be asked to take, and its predicted
response to a table motion.

A specimen on the table (:class:`Specimen`, whose absolute acceleration also enters the
limit check's force estimate, :func:`shaketest.safety.limits.actuator_force`) has limits of its
own: a peak absolute acceleration and a peak drift (displacement relative to the table),
declared in a plant file's ``[specimen.limits]`` (or by the table) and otherwise the documented
defaults (:data:`~shaketest.defaults.SPECIMEN_ACCELERATION_LIMIT_G`,
:data:`~shaketest.defaults.SPECIMEN_DRIFT_LIMIT_M`). Before a sine, a beat or a sweep moves, its
commanded table acceleration is passed through the specimen's base-excited SDOF model from rest
and the peaks are compared with them (docs/safety.md, "Resonant specimens").
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..defaults import SPECIMEN_ACCELERATION_LIMIT_G, SPECIMEN_DRIFT_LIMIT_M
from ..errors import LimitError
from ..signals.units import G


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
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import lfilter

    num, den = _specimen_filter(float(specimen.frequency), float(specimen.damping), float(fs))
    return lfilter(num, den, np.asarray(table_acceleration, dtype=float))


@lru_cache(maxsize=32)
def _specimen_filter(frequency: float, damping: float, fs: float):
    """(num, den) of :func:`specimen_acceleration`'s first-order-hold discretisation, made once
    per specimen and rate (every frame's limit check of a sweep uses the same)."""
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import cont2discrete, ss2tf

    wn, zeta = 2.0 * np.pi * frequency, damping
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
    b = np.array([[0.0], [-1.0]])
    c = np.array([[-wn * wn, -2.0 * zeta * wn]])
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.zeros((1, 1))), 1.0 / fs, "foh")
    num, den = ss2tf(ad, bd, cd, dd)  # 2nd order: as a filter it runs in C, from rest
    num, den = num[0].copy(), den.copy()
    num.setflags(write=False)
    den.setflags(write=False)
    return num, den


@dataclass(frozen=True)
class SpecimenLimits:
    """Peak absolute acceleration (m/s²) and peak drift relative to the table (m)."""

    acceleration: float = SPECIMEN_ACCELERATION_LIMIT_G * G
    relative_displacement: float = SPECIMEN_DRIFT_LIMIT_M

    def as_dict(self) -> dict:
        return {"acceleration": self.acceleration,
                "relative_displacement": self.relative_displacement}


def specimen_drift(table_acceleration: np.ndarray, fs: float, specimen: Specimen) -> np.ndarray:
    """Displacement of the specimen relative to the table, m, from rest.

    ẍr + 2ζωn ẋr + ωn² xr = −a (the same SDOF as
    :func:`specimen_acceleration`), first-order hold, so that
    a_specimen = a + ẍr.
    """
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import cont2discrete, lfilter, ss2tf

    wn, zeta = 2.0 * np.pi * specimen.frequency, specimen.damping
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
    b = np.array([[0.0], [-1.0]])
    c = np.array([[1.0, 0.0]])
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.zeros((1, 1))), 1.0 / fs, "foh")
    num, den = ss2tf(ad, bd, cd, dd)
    return lfilter(num[0], den, np.asarray(table_acceleration, dtype=float))


@dataclass(frozen=True)
class SpecimenPrediction:
    """Peaks of the specimen's predicted response: acceleration (m/s²) and drift (m), and the
    times (s) at which they occur."""

    acceleration: float
    acceleration_time: float
    drift: float
    drift_time: float


@dataclass(frozen=True)
class ModalSpecimen:
    """A specimen of several modes driven along one direction of the table: a multi-axis
    table's 2-DOF specimen on one axis (docs/multiaxis.md §3, §11).

    Mode j is the base-excited SDOF ``modes[j]`` (its mass, fixed-base frequency and damping)
    along its shape φⱼ; the table's acceleration a(t) along the driven direction u reaches it
    as pⱼ a(t), ``participations[j]`` = u·φⱼ; ``rigid`` is the share of u along which no mode
    moves (the specimen follows the table there: 1 for a planar specimen driven vertically).
    The specimen's absolute acceleration is the vector Σⱼ φⱼ pⱼ aⱼ(t) + rigid a(t) û and its
    drift Σⱼ φⱼ pⱼ xⱼ(t), aⱼ and xⱼ the modes' responses to a(t); their magnitudes are judged.
    """

    modes: tuple[Specimen, ...]
    participations: tuple[float, ...]
    rigid: float = 0.0

    @property
    def frequency(self) -> float:
        """The mode most excited, Hz (for messages)."""
        return self.dominant.frequency

    @property
    def damping(self) -> float:
        return self.dominant.damping

    @property
    def dominant(self) -> Specimen:
        return self.modes[int(np.argmax(np.abs(self.participations)))]

    def describe(self) -> str:
        return ", ".join(f"{m.frequency:g} Hz at {100 * m.damping:g} % damping × {abs(p):.3g}"
                         for m, p in zip(self.modes, self.participations, strict=True))

    def as_dict(self) -> dict:
        return {"modes": [m.as_dict() for m in self.modes],
                "participations": list(self.participations), "rigid": self.rigid}

    def predict(self, table_acceleration: np.ndarray, fs: float) -> SpecimenPrediction:
        """Peaks of the magnitudes of the absolute acceleration (m/s²) and drift (m)."""
        a = np.asarray(table_acceleration, dtype=float)
        acc2, drift2 = (self.rigid * a) ** 2, np.zeros_like(a)
        for mode, p in zip(self.modes, self.participations, strict=True):
            if p != 0.0:
                acc2 = acc2 + (p * specimen_acceleration(a, fs, mode)) ** 2
                drift2 = drift2 + (p * specimen_drift(a, fs, mode)) ** 2
        return _peaks(np.sqrt(acc2), np.sqrt(drift2), fs)


def _peaks(acc: np.ndarray, drift: np.ndarray, fs: float) -> SpecimenPrediction:
    i, j = int(np.argmax(acc)), int(np.argmax(drift))
    return SpecimenPrediction(float(acc[i]), i / fs, float(drift[j]), j / fs)


def predict_specimen(table_acceleration: np.ndarray, fs: float,
                     specimen: Specimen | ModalSpecimen) -> SpecimenPrediction:
    """The specimen's peak response to a table acceleration (m/s², from rest, at ``fs``)."""
    if isinstance(specimen, ModalSpecimen):
        return specimen.predict(table_acceleration, fs)
    acc = np.abs(specimen_acceleration(table_acceleration, fs, specimen))
    drift = np.abs(specimen_drift(table_acceleration, fs, specimen))
    return _peaks(acc, drift, fs)


def require_specimen_within(table_acceleration: np.ndarray, fs: float,
                            specimen: Specimen | ModalSpecimen | None,
                            limits: SpecimenLimits | None,
                            what: str, amplitude: float,
                            storeys=None) -> SpecimenPrediction | None:
    """Refuse, before anything moves, a test whose specimen would exceed its limits.

    ``table_acceleration`` is the commanded (or predicted) table acceleration, m/s², whose
    amplitude is ``amplitude`` (m/s²); the response scales with it, so the refusal says the
    largest amplitude that keeps the specimen within its limits. With ``storeys`` (a yielding
    specimen's :class:`~shaketest.safety.storey_drift.StoreyModel`) its storey drifts are
    checked too (:func:`~shaketest.safety.storey_drift.require_storey_drift_within`).

    Raises
    ------
    LimitError
        Naming ``what`` (the stage), the limit and the largest amplitude that fits.
    """
    if specimen is None:
        return None
    if storeys is not None:
        from .storey_drift import require_storey_drift_within

        require_storey_drift_within(table_acceleration, fs, storeys, what)
    limits = limits or SpecimenLimits()
    p = predict_specimen(table_acceleration, fs, specimen)
    over = []
    if p.acceleration > limits.acceleration:
        over.append((limits.acceleration / p.acceleration,
                     f"acceleration {p.acceleration / G:.3g} g at t = {p.acceleration_time:.2f} s "
                     f"exceeds its {limits.acceleration / G:.3g} g limit"))
    if p.drift > limits.relative_displacement:
        over.append((limits.relative_displacement / p.drift,
                     f"drift {1e3 * p.drift:.3g} mm at t = {p.drift_time:.2f} s exceeds its "
                     f"{1e3 * limits.relative_displacement:.3g} mm limit"))
    if over:
        scale = min(s for s, _ in over)
        which = (specimen.describe() if isinstance(specimen, ModalSpecimen) else
                 f"{specimen.frequency:g} Hz, {100 * specimen.damping:g} % damping")
        raise LimitError(f"{what} refused: the specimen ({which}) would exceed "
                         f"[specimen.limits]: " + "; ".join(t for _, t in over)
                         + f"; lower the amplitude to at most "
                           f"{0.999 * scale * amplitude / G:.3g} g")
    return p
