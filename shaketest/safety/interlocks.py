"""Interlocks: the feedback limit detectors and error detectors that stop a table in trouble.

A drive is checked against :class:`~shaketest.safety.limits.TableLimits` before it is played; the
interlocks watch what the table *does* while it plays (a controller gone unstable, a diverging
loop, a specimen resonating harder than foreseen). Each detector compares one measured quantity
with its threshold; the first one over trips: the table is ramped down within
``ramp_down_seconds``, the run stops, and :class:`InterlockTrip` reports the detector, the value,
the threshold and the time.

Thresholds come from the table's declaration (:class:`~shaketest.backends.interface.BackendInfo`,
``interlocks``); :meth:`Interlocks.for_limits` gives the documented defaults for a table that
declares none.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from ..defaults import INTERLOCK_HIGH_FREQUENCY_CORNER_HZ, INTERLOCK_HIGH_FREQUENCY_WINDOW_S
from ..errors import BackendError
from .limits import TableLimits

#: detector name -> SI units of its threshold (one place for the names every backend uses)
DETECTOR_UNITS = {
    "displacement": "m",
    "velocity": "m/s",
    "acceleration": "m/s^2",
    "force": "N",
    "tracking_error": "m",
    "high_frequency_acceleration": "m/s^2",
}
#: the detectors in the order backends number them
DETECTORS = tuple(DETECTOR_UNITS)
#: the backstop detector: a measured or simulated state that is NaN or inf (no threshold)
NON_FINITE = "non_finite"
#: a yielding specimen's storey drift reached its trip threshold (m; the storey is named)
STOREY_DRIFT = "storey_drift"


@dataclass(frozen=True)
class Interlocks:
    """Detector thresholds (SI, symmetric ±) and how fast a trip brings the table to rest.

    Parameters
    ----------
    displacement : float
        Measured displacement, m.
    velocity : float
        Measured velocity, m/s.
    acceleration : float
        Measured acceleration, m/s².
    force : float
        Actuator force (load pressure × piston area), N.
    tracking_error : float
        |reference − measured displacement|, m: the error detector.
    high_frequency_acceleration : float
        RMS acceleration above the control band, m/s²: the error detector for ringing.
    ramp_down_seconds : float
        Time a trip takes to bring the table to rest, s.
    high_frequency_corner : float
        Corner of the high-pass filter (2nd-order Butterworth) in front of the ringing
        detector, Hz: the top of the control band.
    high_frequency_window : float
        Time constant of the running mean square of the ringing detector, s.
    """

    displacement: float
    velocity: float
    acceleration: float
    force: float
    tracking_error: float
    high_frequency_acceleration: float
    ramp_down_seconds: float
    high_frequency_corner: float = INTERLOCK_HIGH_FREQUENCY_CORNER_HZ
    high_frequency_window: float = INTERLOCK_HIGH_FREQUENCY_WINDOW_S

    def thresholds(self) -> dict:
        """Detector name -> threshold (SI, see :data:`DETECTOR_UNITS`)."""
        return {name: getattr(self, name) for name in DETECTORS}

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def for_limits(cls, limits: TableLimits) -> Interlocks:
        """Default thresholds for a table that declares only its limits (see docs/safety.md).

        A drive is already checked to stay within ``limits``; the detectors sit a little beyond
        them so that a healthy run never trips, while a loop in trouble is caught before the
        table goes far past its envelope.
        """
        return cls(displacement=1.05 * limits.stroke, velocity=1.1 * limits.velocity,
                   acceleration=1.25 * limits.acceleration, force=1.1 * limits.force,
                   tracking_error=0.2 * limits.stroke,
                   high_frequency_acceleration=0.2 * limits.acceleration,
                   ramp_down_seconds=0.5)

    @classmethod
    def from_dict(cls, d: dict | None) -> Interlocks | None:
        """Inverse of :meth:`as_dict`; the two filter settings may be absent (defaults)."""
        if d is None:
            return None
        return cls(**{k: float(d[k]) for k in cls.__dataclass_fields__ if k in d})


def ringing_filter(il: Interlocks, fs: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The ringing detector's filters at sample rate ``fs``: high-pass (b, a) and α.

    A 2nd-order Butterworth high-pass at ``il.high_frequency_corner`` (bilinear transform), and
    the smoothing α = min(1, 1/(fs τ)) of the running mean square m ← m + α (h² − m),
    τ = ``il.high_frequency_window`` (docs/safety.md).
    """
    b, a = _highpass(float(il.high_frequency_corner), float(fs))
    return b.copy(), a.copy(), min(1.0, 1.0 / (fs * il.high_frequency_window))


@lru_cache(maxsize=16)
def _highpass(corner: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """The 2nd-order Butterworth high-pass of :func:`ringing_filter`, designed once per corner
    and rate (a run makes a backend per pass)."""
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import butter

    return butter(2, corner, "highpass", fs=fs)


def check_measured(channels: dict, fs: float, il: Interlocks, reference=None,
                   t0: float = 0.0) -> InterlockTrip | None:
    """The first detector a measured response trips, judged sample by sample, or None.

    For a table whose own loop cannot run the detectors (a response that comes back after the
    fact, as from the files backend): the same detectors as in the simulator's kernel, on
    the measured channels at ``fs``. ``displacement`` (m) and ``acceleration`` (m/s²) are
    required; ``velocity`` (m/s) and ``force`` (N) are judged when present, the tracking error
    when ``reference`` (the displacement command, m) is given, and the ringing detector when
    its corner is below fs/2. A sample that is NaN or inf in any channel trips
    :data:`NON_FINITE`. ``t0`` is the time of sample 0, s.
    """
    names = [n for n in ("displacement", "velocity", "acceleration", "force") if n in channels]
    series = {n: np.abs(np.asarray(channels[n], dtype=float)) for n in names}
    if reference is not None:
        series["tracking_error"] = np.abs(np.asarray(reference, dtype=float)
                                          - np.asarray(channels["displacement"], dtype=float))
    if il.high_frequency_corner < 0.5 * fs:
        from ..signals.scipy_signal import load as load_scipy_signal

        load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
        from scipy.signal import lfilter

        b, a, alpha = ringing_filter(il, fs)
        acc = np.nan_to_num(np.asarray(channels["acceleration"], dtype=float))
        ms = lfilter([alpha], [1.0, alpha - 1.0], lfilter(b, a, acc) ** 2)
        series["high_frequency_acceleration"] = np.sqrt(ms)
    n = min(len(v) for v in series.values())
    first, trip = n, None
    bad = np.flatnonzero(~np.all([np.isfinite(v[:n]) for v in series.values()], axis=0))
    if bad.size:
        first = int(bad[0])
        trip = InterlockTrip(NON_FINITE, math.nan, math.inf, "", t0 + first / fs)
    for name in DETECTORS:  # the kernel's order decides between two on the same sample
        if name not in series:
            continue
        over = np.flatnonzero(series[name][:first] > getattr(il, name))
        if over.size and over[0] < first:
            first = int(over[0])
            trip = InterlockTrip(name, float(series[name][first]), getattr(il, name),
                                 DETECTOR_UNITS[name], t0 + first / fs)
    return trip


class InterlockTrip(BackendError):
    """A detector tripped while the table played: the run stopped and the table was ramped down.

    Parameters
    ----------
    detector : str
        One of :data:`DETECTOR_UNITS`, or :data:`NON_FINITE`.
    value, limit : float
        The measured value that tripped and the threshold, in ``units`` (for
        :data:`NON_FINITE`: the non-finite value, and no threshold).
    units : str
        SI units of ``value`` and ``limit``.
    time : float
        When it tripped, s from the start of the drive.
    storey : int or None
        For :data:`STOREY_DRIFT`: the storey (1 = bottom) whose drift tripped.
    declared : float or None
        For :data:`STOREY_DRIFT`: the specimen's declared ``storey_drift_limit``, m (``limit``
        is the trip threshold, a fraction of it).

    Attributes
    ----------
    partial : Response or None
        What the table measured in the tripped frame up to the trip (finite samples only).
    ramp_down : Response or None
        What the table measured while the trip brought it to rest.
    """

    def __init__(self, detector: str, value: float, limit: float, units: str, time: float,
                 storey: int | None = None, declared: float | None = None):
        if detector == NON_FINITE:
            what = "the table's state is no longer finite (the loop diverged)"
        elif detector == STOREY_DRIFT:
            what = (f"storey {storey} drift {1e3 * value:.2f} mm reached {1e3 * limit:.2f} mm "
                    f"({limit / declared:.2g} of its {1e3 * declared:.4g} mm "
                    f"storey_drift_limit)")
        else:
            what = f"{detector} {value:.4g} {units} exceeds {limit:.4g} {units}"
        super().__init__(f"interlock tripped: {what} at t = {time:.4f} s; the table was "
                         "ramped down")
        self.detector = detector
        self.value = value
        self.limit = limit
        self.units = units
        self.time = time
        self.storey = storey
        self.declared = declared
        self.partial = None
        self.ramp_down = None

    def as_dict(self) -> dict:
        """The trip as artifact attributes: never NaN or inf (a non-finite value is a string)."""
        limit = None if self.detector == NON_FINITE else _finite_or_text(self.limit)
        out = {"detector": self.detector, "value": _finite_or_text(self.value),
               "limit": limit, "units": self.units, "time": float(self.time)}
        if self.storey is not None:
            out.update(storey=int(self.storey), storey_drift_limit=float(self.declared))
        return out


def _finite_or_text(x: float):
    return float(x) if math.isfinite(x) else str(x)
