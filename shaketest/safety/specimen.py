"""What a specimen may be asked to take, and its predicted response to a table motion.

A specimen on the table (:class:`~shaketest.safety.limits.Specimen`) has limits of its own: a
peak absolute acceleration and a peak drift (displacement relative to the table), declared in
a plant file's ``[specimen.limits]`` (or by the table) and otherwise the documented defaults
(:data:`~shaketest.defaults.SPECIMEN_ACCELERATION_LIMIT_G`,
:data:`~shaketest.defaults.SPECIMEN_DRIFT_LIMIT_M`). Before a sine, a beat or a sweep moves, its
commanded table acceleration is passed through the specimen's base-excited SDOF model from rest
and the peaks are compared with them (docs/safety.md, "Resonant specimens").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import SPECIMEN_ACCELERATION_LIMIT_G, SPECIMEN_DRIFT_LIMIT_M
from ..errors import LimitError
from ..signals.units import G
from .limits import Specimen, specimen_acceleration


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
    :func:`~shaketest.safety.limits.specimen_acceleration`), first-order hold, so that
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


def predict_specimen(table_acceleration: np.ndarray, fs: float,
                     specimen: Specimen) -> SpecimenPrediction:
    """The specimen's peak response to a table acceleration (m/s², from rest, at ``fs``)."""
    acc = np.abs(specimen_acceleration(table_acceleration, fs, specimen))
    drift = np.abs(specimen_drift(table_acceleration, fs, specimen))
    i, j = int(np.argmax(acc)), int(np.argmax(drift))
    return SpecimenPrediction(float(acc[i]), i / fs, float(drift[j]), j / fs)


def require_specimen_within(table_acceleration: np.ndarray, fs: float,
                            specimen: Specimen | None, limits: SpecimenLimits | None,
                            what: str, amplitude: float) -> SpecimenPrediction | None:
    """Refuse, before anything moves, a test whose specimen would exceed its limits.

    ``table_acceleration`` is the commanded (or predicted) table acceleration, m/s², whose
    amplitude is ``amplitude`` (m/s²); the response scales with it, so the refusal says the
    largest amplitude that keeps the specimen within its limits.

    Raises
    ------
    LimitError
        Naming ``what`` (the stage), the limit and the largest amplitude that fits.
    """
    if specimen is None:
        return None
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
        raise LimitError(f"{what} refused: the specimen ({specimen.frequency:g} Hz, "
                         f"{100 * specimen.damping:g} % damping) would exceed "
                         f"[specimen.limits]: " + "; ".join(t for _, t in over)
                         + f"; lower the amplitude to at most "
                           f"{0.999 * scale * amplitude / G:.3g} g")
    return p
