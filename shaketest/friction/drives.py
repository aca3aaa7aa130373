"""The drives of the friction identification (docs/friction-identification.md, sections 2–3).

Two tests, played one after the other as one displacement drive (m):

* **Stribeck runs**: at each velocity level the table travels back and forth across part of its
  stroke with a smooth point-to-point profile (sin² acceleration pulses, so the second
  difference of the drive is continuous and the limit check sees a bounded acceleration); the
  cruise of every pass, less a settling length, is a constant-velocity window.
* **Pre-sliding**: a decaying sine relieves the bristles (their deflection ends near zero),
  then small sines of a few µm at a low and a higher frequency stay well inside the pre-sliding
  range.

Every function returns samples plus :class:`Segment` records that say which samples are
measured windows, so the measuring code never guesses where a window is.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..defaults import (
    FRICTION_ACCELERATION,
    FRICTION_CRUISE_S,
    FRICTION_LEVELS,
    FRICTION_MIN_WINDOW_S,
    FRICTION_PRESLIDING_AMPLITUDE_UM,
    FRICTION_PRESLIDING_FREQS_HZ,
    FRICTION_PRESLIDING_S,
    FRICTION_RELIEF_AMPLITUDE,
    FRICTION_REPOSITION_VELOCITY,
    FRICTION_SETTLE_DISTANCE,
    FRICTION_SETTLE_S,
    FRICTION_STROKE_FRACTION,
    FRICTION_V_MIN,
)
from ..errors import InputError
from ..safety.limits import TableLimits

#: speed of the slow moves between levels, m/s (capped by the level's own velocity)
REPOSITION_VELOCITY = FRICTION_REPOSITION_VELOCITY


@dataclass(frozen=True)
class FrictionTestConfig:
    """What the identification plays (SI units).

    Parameters
    ----------
    levels : int
        Number of velocity levels, 10–20, log-spaced from ``v_min`` to ``v_max``.
    v_min, v_max : float or None
        Lowest and highest cruise velocity, m/s; ``v_max`` defaults to 0.8 × the table's
        velocity limit.
    stroke_fraction : float
        Share of the ± stroke the runs may use.
    acceleration : float
        Peak acceleration of the moves, m/s² (capped at half the table's limit).
    cruise_time : float
        Constant-velocity time wanted per pass, s (the stroke caps it at high velocity).
    min_window_time : float
        Measured time wanted per level and direction, s: fast levels repeat their passes.
    settle_distance, settle_time : float
        Left out at the start of each cruise, m and s (whichever is longer): the bristles and
        the loop settle after the acceleration.
    relief_amplitude : float
        Start amplitude of the decaying sine that relieves the bristles, m.
    presliding_amplitude : float
        Amplitude of the pre-sliding sines, m (a few µm).
    presliding_freqs : tuple of float
        Their frequencies, Hz.
    presliding_seconds : float
        Measured time of each pre-sliding sine, s (rounded up to whole cycles).
    """

    levels: int = FRICTION_LEVELS
    v_min: float = FRICTION_V_MIN
    v_max: float | None = None
    stroke_fraction: float = FRICTION_STROKE_FRACTION
    acceleration: float = FRICTION_ACCELERATION
    cruise_time: float = FRICTION_CRUISE_S
    min_window_time: float = FRICTION_MIN_WINDOW_S
    settle_distance: float = FRICTION_SETTLE_DISTANCE
    settle_time: float = FRICTION_SETTLE_S
    relief_amplitude: float = FRICTION_RELIEF_AMPLITUDE
    presliding_amplitude: float = FRICTION_PRESLIDING_AMPLITUDE_UM * 1e-6
    presliding_freqs: tuple = FRICTION_PRESLIDING_FREQS_HZ
    presliding_seconds: float = FRICTION_PRESLIDING_S

    def as_dict(self) -> dict:
        d = asdict(self)
        d["presliding_freqs"] = list(self.presliding_freqs)
        return d


@dataclass(frozen=True)
class Segment:
    """A measured window of the drive: samples [start, stop) of one test.

    ``kind`` is ``"stribeck"`` (``level`` index, ``velocity`` the commanded cruise, m/s, signed)
    or ``"presliding"`` (``freq`` Hz).
    """

    kind: str
    start: int
    stop: int
    level: int = -1
    velocity: float = 0.0
    freq: float = 0.0


def velocity_levels(config: FrictionTestConfig, limits: TableLimits) -> np.ndarray:
    """Log-spaced cruise velocities, m/s, after checking them against the table's limits.

    Raises
    ------
    InputError
        Fewer than 10 or more than 20 levels, or a range outside (0, velocity limit).
    """
    if not 10 <= config.levels <= 20:
        raise InputError(f"--levels {config.levels}: choose 10 to 20 velocity levels")
    v_max = 0.8 * limits.velocity if config.v_max is None else config.v_max
    if not (0 < config.v_min < v_max):
        raise InputError(f"--v-min {config.v_min:g} m/s must be positive and below --v-max "
                         f"{v_max:g} m/s")
    if v_max > 0.9 * limits.velocity:
        raise InputError(f"--v-max {v_max:g} m/s is above 90 % of the table's velocity limit "
                         f"({limits.velocity:g} m/s); choose at most {0.9 * limits.velocity:g}")
    return np.geomspace(config.v_min, v_max, config.levels)


def smooth_move(x0: float, x1: float, v: float, a_peak: float, fs: float
                ) -> tuple[np.ndarray, float, float]:
    """Point-to-point move x0 → x1 (m) with sin² acceleration pulses and a cruise at ``v``.

    The acceleration is a_peak sin²(π t/T_a) for T_a = 2v/a_peak, so each pulse changes the
    velocity by v and covers v T_a/2; a move too short to reach ``v`` lowers it to
    √(D a_peak/2). Returns the samples after x0 (the last one is x1) and the cruise's start and
    end, s from the first returned sample's predecessor (x0 at t = 0).
    """
    dist = abs(x1 - x0)
    if dist == 0.0:
        return np.zeros(0), 0.0, 0.0
    v = min(v, math.sqrt(dist * a_peak / 2.0))
    ta = 2.0 * v / a_peak
    tc = (dist - v * ta) / v
    total = 2.0 * ta + tc
    t = np.arange(1, int(math.ceil(total * fs)) + 1) / fs
    t = np.minimum(t, total)
    w = 2.0 * math.pi / ta

    def accel_phase(tt):
        return 0.5 * a_peak * (tt * tt / 2.0 + (np.cos(w * tt) - 1.0) / (w * w))

    d_acc = v * ta / 2.0
    s = np.where(t < ta, accel_phase(t),
                 np.where(t < ta + tc, d_acc + v * (t - ta),
                          dist - accel_phase(np.maximum(total - t, 0.0))))
    return x0 + math.copysign(1.0, x1 - x0) * s, ta, ta + tc


class _DriveBuilder:
    """Appends moves and holds, and records the measured windows."""

    def __init__(self, fs: float):
        self.fs = fs
        self.parts: list[np.ndarray] = []
        self.n = 0
        self.x = 0.0
        self.segments: list[Segment] = []

    def append(self, samples: np.ndarray) -> int:
        start = self.n
        if samples.size:
            self.parts.append(np.asarray(samples, dtype=float))
            self.n += samples.size
            self.x = float(samples[-1])
        return start

    def hold(self, seconds: float) -> None:
        self.append(np.full(int(round(seconds * self.fs)), self.x))

    def move(self, x1: float, v: float, a_peak: float) -> tuple[int, float, float]:
        samples, c0, c1 = smooth_move(self.x, x1, v, a_peak, self.fs)
        return self.append(samples), c0, c1

    def drive(self) -> np.ndarray:
        return np.concatenate(self.parts) if self.parts else np.zeros(0)


def _stribeck_level(b: _DriveBuilder, level: int, v: float, config: FrictionTestConfig,
                    half_span: float, a_peak: float) -> None:
    """Back-and-forth passes at ``v`` across ±``half`` (m), windows recorded in ``b``."""
    half = min(half_span, 0.5 * (v * config.cruise_time + v * v / a_peak))
    half = max(half, min(half_span, 2.0 * config.settle_distance))
    settle = max(config.settle_time, config.settle_distance / v)
    b.move(-half, min(v, REPOSITION_VELOCITY), a_peak)
    b.hold(0.1)
    measured = {1: 0.0, -1: 0.0}
    passes = 0
    while min(measured.values()) < config.min_window_time and passes < 12:
        for target in (half, -half):
            start, c0, c1 = b.move(target, v, a_peak)
            w0, w1 = start + int(math.ceil((c0 + settle) * b.fs)), start + int(c1 * b.fs)
            sign = 1 if target > 0 else -1
            if w1 - w0 >= 10:
                b.segments.append(Segment("stribeck", w0, w1, level, sign * v))
                measured[sign] += (w1 - w0) / b.fs
            b.hold(0.05)
            passes += 1
        if passes >= 2 and min(measured.values()) == 0.0:
            break  # too short to measure at all: recorded as missing, not looped forever
    b.move(0.0, min(v, REPOSITION_VELOCITY), a_peak)
    b.hold(0.1)


def presliding_freqs(config: FrictionTestConfig, fs: float) -> list[float]:
    """The pre-sliding frequencies the data rate can carry (at most fs/20), Hz.

    Raises
    ------
    InputError
        Fewer than two remain: σ1 and the bristles' hysteresis cannot be told apart.
    """
    freqs = [float(f) for f in config.presliding_freqs if 0 < f <= fs / 20]
    if len(freqs) < 2:
        raise InputError(f"the {fs:g} Hz data rate carries fewer than two of the pre-sliding "
                         f"frequencies {list(config.presliding_freqs)} Hz (each at most fs/20); "
                         f"run the table at a higher data rate")
    return freqs


def _presliding(b: _DriveBuilder, config: FrictionTestConfig) -> None:
    """Decaying relief sine, then the small sines; windows are their steady whole cycles."""
    f_relief, n_relief = 5.0, 25
    t = np.arange(1, int(round(n_relief / f_relief * b.fs)) + 1) / b.fs
    env = config.relief_amplitude * (1.0 - t * f_relief / n_relief)
    b.append(b.x + env * np.sin(2 * math.pi * f_relief * t))
    b.hold(0.2)
    for freq in presliding_freqs(config, b.fs):
        ramp, settle = 2, 2
        measured = math.ceil(config.presliding_seconds * freq)
        cycles = ramp + settle + measured + ramp
        t = np.arange(1, int(round(cycles / freq * b.fs)) + 1) / b.fs
        env = np.ones_like(t)
        up, down = t < ramp / freq, t > (cycles - ramp) / freq
        env[up] = 0.5 * (1 - np.cos(math.pi * t[up] * freq / ramp))
        env[down] = 0.5 * (1 + np.cos(math.pi * (t[down] * freq - cycles + ramp) / ramp))
        start = b.append(b.x + config.presliding_amplitude * env * np.sin(2 * math.pi * freq * t))
        w0 = start + int(round((ramp + settle) / freq * b.fs))
        w1 = w0 + int(round(measured / freq * b.fs))
        b.segments.append(Segment("presliding", w0, w1, freq=freq))
        b.hold(0.2)


def friction_drive(config: FrictionTestConfig, limits: TableLimits, fs: float
                   ) -> tuple[np.ndarray, list[Segment], np.ndarray]:
    """The whole identification drive, m at ``fs``, its measured windows and the levels (m/s).

    The table starts and ends at rest in its centre.

    Raises
    ------
    InputError
        If the levels or the pre-sliding settings do not fit the table (see
        :func:`velocity_levels`).
    """
    levels = velocity_levels(config, limits)
    if not 0 < config.presliding_amplitude <= 50e-6:
        raise InputError(f"--presliding-amplitude {config.presliding_amplitude * 1e6:g} µm: "
                         f"choose a few µm (0–50 µm), well inside the pre-sliding range")
    presliding_freqs(config, fs)
    a_peak = min(config.acceleration, 0.5 * limits.acceleration)
    half_span = config.stroke_fraction * limits.stroke
    b = _DriveBuilder(fs)
    b.hold(0.2)
    for i, v in enumerate(levels):
        _stribeck_level(b, i, float(v), config, half_span, a_peak)
    _presliding(b, config)
    b.hold(0.2)
    return b.drive(), b.segments, levels
