"""Closed-loop logarithmic sine sweep: the table's acceleration amplitude held per cycle.

The command is a logarithmic sweep at ``rate`` octaves per minute, f(t) = f₀ 2^{±t/T₈}
(T₈ = 60/rate s per octave), framed by ramps of whole cycles at f₀ and f₁. The drive is the
displacement that would give the commanded acceleration on a rigid table, scaled by a drive
gain c that a compression loop corrects frame by frame from the measured fundamental of the
table acceleration (docs/qualification-sweep.md §1–3), as sine controllers do (amplitude
control, compression). Each frame is whole cycles lasting at least ``frame_seconds`` (one
cycle at low frequency), is checked against the table's limits joined to what was played before
it, and is played through the :class:`~shaketest.backends.interface.Backend` like the frames of
``iterate``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .. import numbers
from ..backends.interface import Backend, PlaybackInterrupted, Response, play_frames
from ..defaults import (
    AMPLITUDE_OVERSHOOT,
    STROKE_MARGIN,
    SWEEP_CONTROL_GAIN,
    SWEEP_FALLING_LEAD,
    SWEEP_FRAME_S,
    SWEEP_HOLD_TIME_CONSTANTS,
    SWEEP_MAX_CORRECTION,
    SWEEP_MAX_STEP,
    SWEEP_RAMP_CYCLES,
    SWEEP_RISE_MARGIN,
)
from ..errors import InputError
from ..safety.limits import AT_REST, held_samples, require_within_limits
from ..signals.trace import Trace
from ..signals.units import G
from .tracking import cycle_bounds, fit_window


@dataclass(frozen=True)
class SweepSpec:
    """A sweep from ``f_start`` to ``f_stop`` (Hz) at ``rate`` octaves per minute, holding the
    table acceleration at ``amplitude`` (m/s²); ``ramp_cycles`` whole cycles ramp it in at
    ``f_start`` and out at ``f_stop``."""

    f_start: float
    f_stop: float
    rate: float
    amplitude: float
    ramp_cycles: int = SWEEP_RAMP_CYCLES

    def check(self, fs: float) -> None:
        """Refuse a sweep that cannot be played at the data rate ``fs``, naming the option."""
        for name, f in (("--from", self.f_start), ("--to", self.f_stop)):
            if not (math.isfinite(f) and f > 0):
                raise InputError(f"{name} must be a positive frequency in Hz, got {f}")
            if f > fs / 10:
                raise InputError(f"{name} {f:g} Hz is above a tenth of the {fs:g} Hz data "
                                 f"rate; choose at most {fs / 10:g} Hz")
        if self.f_start == self.f_stop:
            raise InputError("--from and --to are the same frequency; a sweep needs two")
        if not (math.isfinite(self.rate) and 0 < self.rate <= 60):
            raise InputError(f"--rate {self.rate:g}: the sweep rate must be in (0, 60] "
                             "octaves per minute")
        if not (math.isfinite(self.amplitude) and self.amplitude > 0):
            raise InputError(f"--amplitude must be a positive acceleration in g, got "
                             f"{self.amplitude / G:g}")
        if self.ramp_cycles < 1:
            raise InputError(f"ramp of {self.ramp_cycles} cycles: need at least 1")
        seconds = self.sweep_seconds + self.ramp_cycles * (1 / self.f_start + 1 / self.f_stop)
        numbers.require_memory(seconds * fs, numbers.PLAYED_ARRAYS,
                               f"--rate {self.rate:g}: the {seconds:.3g} s sweep",
                               "raise --rate or narrow --from/--to")

    @property
    def octave_seconds(self) -> float:
        """T₈ = 60 / rate, s per octave."""
        return 60.0 / self.rate

    @property
    def sweep_seconds(self) -> float:
        """Duration of the sweep between the ramps, s: T₈ |log₂(f₁/f₀)|."""
        return self.octave_seconds * abs(math.log2(self.f_stop / self.f_start))


@dataclass(frozen=True)
class SweepControl:
    """The compression loop (docs/qualification-sweep.md §3).

    ``gain`` γ: a rising drive gain moves by (target/measured)^γ per frame (1: all at once);
    a falling one (the table's gain climbing) moves all the way at once; ``max_step``: by at
    most this factor per frame; ``max_correction``: c stays within [1/max_correction,
    max_correction] of the rigid-table drive; ``frame_seconds``: the shortest frame (whole
    cycles), s; ``predict``: carry the correction on along its trend to where the next frame
    ends, a falling one ``lead`` times as far; ``hold`` (resonance time constants 1/(ζωₙ) of
    the specimen the table declares) and ``margin``: the gain may not rise above (1 + margin)
    times the smallest c* measured within the hold, so a dip of the table's response that its
    specimen's free vibration will fill again is not boosted (§3a); ``specimen_margin``: nor
    may it take a measured specimen acceleration above this share of its limit.
    """

    gain: float = SWEEP_CONTROL_GAIN
    max_step: float = SWEEP_MAX_STEP
    overshoot: float = AMPLITUDE_OVERSHOOT
    max_correction: float = SWEEP_MAX_CORRECTION
    frame_seconds: float = SWEEP_FRAME_S
    predict: bool = True
    lead: float = SWEEP_FALLING_LEAD
    hold: float = SWEEP_HOLD_TIME_CONSTANTS
    margin: float = SWEEP_RISE_MARGIN
    specimen_margin: float = STROKE_MARGIN

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Timeline:
    """The command's phase φ (rad), instantaneous frequency (Hz) and envelope at each sample,
    the whole cycles and which of them are ramps."""

    phase: np.ndarray
    frequency: np.ndarray
    envelope: np.ndarray
    cycles: np.ndarray       # (cycles, 2) [start, stop) samples
    ramp: np.ndarray         # bool per cycle: in a ramp, not the sweep proper
    fs: float

    @property
    def npts(self) -> int:
        return int(self.phase.size)

    def window(self, start: int, stop: int) -> Timeline:
        """Samples ``start:stop`` (without the cycles)."""
        return Timeline(self.phase[start:stop], self.frequency[start:stop],
                        self.envelope[start:stop], self.cycles[:0], self.ramp[:0], self.fs)


def sweep_timeline(spec: SweepSpec, fs: float) -> Timeline:
    """Phase, frequency and envelope of ramp-in, sweep and ramp-out at ``fs`` (Hz).

    Sweep: f(t) = f₀ 2^{st/T₈} (s = ±1, up or down), φ(t) = 2π T₈ (f(t) − f₀)/(s ln 2);
    ramps: ``ramp_cycles`` cycles at constant f₀ (at f₁ the fraction of a cycle more that makes
    the whole a whole number of cycles) under a raised-cosine envelope, so the command starts
    and ends at rest with zero slope.
    """
    spec.check(fs)
    f0, f1, n_r = spec.f_start, spec.f_stop, spec.ramp_cycles
    s = 1.0 if f1 > f0 else -1.0
    t_in, t_sw = n_r / f0, spec.sweep_seconds
    t_out = t_in + t_sw
    sweep_cycles = spec.octave_seconds * abs(f1 - f0) / math.log(2)
    n_out = n_r + (-sweep_cycles) % 1.0  # the ramp-out completes the last cycle: ends at 2πN
    total = t_out + n_out / f1
    # uniform samples; the last one, after the command's end, holds it (phase 2πN, at rest)
    t = np.minimum(np.arange(int(math.ceil(total * fs)) + 1) / fs, total)
    tau = np.clip(t - t_in, 0.0, t_sw)
    f_sw = f0 * 2.0 ** (s * tau / spec.octave_seconds)
    phase_sw = 2 * np.pi * spec.octave_seconds * (f_sw - f0) / (s * math.log(2))
    phase = 2 * np.pi * f0 * np.minimum(t, t_in) + phase_sw \
        + 2 * np.pi * f1 * np.maximum(t - t_out, 0.0)
    freq = np.where(t < t_in, f0, np.where(t > t_out, f1, f_sw))
    env = np.ones_like(t)
    up, down = t < t_in, t > t_out
    env[up] = 0.5 * (1 - np.cos(np.pi * t[up] / t_in))
    env[down] = 0.5 * (1 + np.cos(np.pi * (t[down] - t_out) * f1 / n_out))
    env[-1] = 0.0
    cycles = cycle_bounds(phase)
    mid = t[(cycles[:, 0] + cycles[:, 1]) // 2]
    ramp = (mid < t_in) | (mid > t_out)
    return Timeline(phase, freq, env, cycles, ramp, fs)


def frame_bounds(timeline: Timeline, frame_seconds: float) -> list[tuple[int, int]]:
    """Frames of whole cycles, each at least ``frame_seconds`` long (the last takes the rest)."""
    n_min = max(1, int(round(frame_seconds * timeline.fs)))
    bounds, start = [], 0
    for _, stop in timeline.cycles:
        if stop - start >= n_min:
            bounds.append((start, int(stop)))
            start = int(stop)
    if start < timeline.npts:
        if bounds and timeline.npts - start < n_min:
            bounds[-1] = (bounds[-1][0], timeline.npts)
        else:
            bounds.append((start, timeline.npts))
    return bounds


def rigid_drive(timeline: Timeline, amplitude: float, gain: np.ndarray) -> np.ndarray:
    """Displacement (m) giving acceleration ≈ c A e(t) sin φ on a rigid table: −c A e sin φ/ω²."""
    omega = 2 * np.pi * timeline.frequency
    return -gain * amplitude * timeline.envelope * np.sin(timeline.phase) / omega**2


def gain_ramp(c0: float, c1: float, n: int) -> np.ndarray:
    """Raised cosine from c0 to c1 over n samples: the drive's slope stays continuous."""
    k = (np.arange(n) + 1.0) / n
    return c0 + (c1 - c0) * 0.5 * (1 - np.cos(np.pi * k))


class SweepPlayer:
    """Produces the sweep's frames and corrects the drive gain from each frame's response."""

    def __init__(self, timeline: Timeline, spec: SweepSpec, control: SweepControl, info,
                 on_frame=None, specimen_channel: str | None = None):
        from ..safety.specimen import SpecimenLimits

        self.timeline, self.spec, self.control = timeline, spec, control
        self.info, self.on_frame = info, on_frame
        self.specimen_channel = specimen_channel
        self.specimen_limit = (None if specimen_channel is None else
                               (info.specimen_limits or SpecimenLimits()).acceleration)
        sp = info.specimen_model  # its resonance's time constant 1/(ζωₙ) sets the hold (§3a)
        self.tau = 0.0 if sp is None else 1.0 / (2 * np.pi * sp.frequency * sp.damping)
        self.hold_seconds = control.hold * self.tau
        self._history: list[tuple[float, float]] = []  # (t, c*) of every update
        self._specimen_peak = 0.0  # the last frame's measured specimen peak, m/s²
        self.bounds = frame_bounds(timeline, control.frame_seconds)
        self.base = nominal_drive(timeline, spec).data  # the rigid-table drive, c = 1
        self.gain = np.ones(timeline.npts)  # drive gain c at each sample, as played
        self.c_end = 1.0     # the gain at the end of the last frame produced
        self.c_next = 1.0    # the gain the next frame ramps to
        self.n_held = held_samples(info.fs, info.specimen)
        self.held = AT_REST
        self.played: list[np.ndarray] = []
        self._last: tuple[float, float] | None = None  # (log c*, t) of the last update
        self._slope: float | None = None  # smoothed d(log c*)/dt, 1/s

    def frames(self):
        tl = self.timeline
        for j, (s, e) in enumerate(self.bounds):
            self.gain[s:e] = gain_ramp(self.c_end, self.c_next, e - s)
            self.c_end = self.c_next
            seg = self.base[s:e] * self.gain[s:e]
            require_within_limits(Trace(seg, self.info.fs, "m", "drive"), self.info.limits,
                                  self.info.moving_mass, self.info.friction_force,
                                  what=f"sweep frame {j + 1} (from t = {s / tl.fs:.2f} s, "
                                       f"{tl.frequency[s]:.3g} Hz)",
                                  held=self.held, specimen=self.info.specimen)
            self.held = np.concatenate([self.held, seg])[-self.n_held:]
            self.played.append(seg)
            yield seg

    def observe(self, j: int, n: int, response: Response) -> None:
        """Compression from the frame's fundamentals (§3): measured M, command T and the
        command times the gain played U give c̄ = U/T and the gain that would have been
        right, c* = U/M; with a specimen channel, the gain is also kept where the measured
        specimen acceleration stays within ``specimen_margin`` of its limit (§3a)."""
        s, e = self.bounds[j]
        tl, a = self.timeline, self.spec.amplitude
        phase = tl.phase[s:e]
        target = a * tl.envelope[s:e] * np.sin(phase)
        x = np.column_stack([response.channels["acceleration"][:e - s], target,
                             self.gain[s:e] * target])
        m, t, u = fit_window(x, phase, harmonics=1).amplitude
        if t >= 0.25 * a and m > 0:  # a frame deep in a ramp says little about the plant
            self.c_next = self._corrected(u / t, u / m, 0.5 * (s + e) / tl.fs,
                                          steady=t >= 0.999 * a)
        if self.specimen_channel is not None and self.specimen_limit is not None:
            peak = float(np.max(np.abs(response.channels[self.specimen_channel][:e - s]),
                                initial=0.0))
            # the specimen's response scales with the drive gain, but follows it only over its
            # time constant τ: a growing one is carried on along its growth for τ and a frame
            # (at full amplitude: in a ramp the envelope, not the specimen, grows it)
            frames = 1.0 + self.tau / max((e - s) / tl.fs, 1e-9)
            grow = max(1.0, peak / self._specimen_peak) if self._specimen_peak else 1.0
            ahead = peak * grow**frames
            self._specimen_peak = peak if t >= 0.999 * a else 0.0
            if ahead > 0:
                self.c_next = min(self.c_next, self.control.specimen_margin
                                  * self.specimen_limit / ahead * u / max(t, 1e-300))
        if self.on_frame is not None:
            self.on_frame(j, n, response)

    def _corrected(self, c_bar: float, c_ideal: float, t_mid: float, steady: bool) -> float:
        """The gain the next frame ramps to (§3, §3a).

        Rising (c* > c̄): c̄ (c*/c̄)^γ moved on along the trend of log c* to the next frame's
        end (the gain lags the frame it was measured in by about one and a half frames), but
        never above (1 + margin) times the smallest steady c* within the hold. Falling: c* at once,
        moved on ``lead`` times as far along a falling trend. Both by at most ``max_step`` and
        within ``max_correction``. The trend is taken from frames at full amplitude only
        (``steady``): in a ramp the table's transient, not the plant, moves c*."""
        ctl = self.control
        if steady:  # in a ramp the table's transient, not the plant, moves c*
            self._history.append((t_mid, c_ideal))
        if not steady:
            self._last = self._slope = None
        elif self._last is not None:
            slope = (np.log(c_ideal) - self._last[0]) / (t_mid - self._last[1])
            self._slope = slope if self._slope is None else 0.5 * (self._slope + slope)
        if steady:
            self._last = (float(np.log(c_ideal)), t_mid)
        j = len(self.played)  # the frame this gain ends
        ahead = (self.bounds[j][1] / self.timeline.fs - t_mid) if j < len(self.bounds) else 0.0
        slope = self._slope if ctl.predict and self._slope is not None else 0.0
        # c* carried along its trend to the next frame's end, a falling one `lead` times as far
        ahead_c = c_ideal * np.exp(slope * ahead * (ctl.lead if slope < 0 else 1.0))
        if ahead_c < c_bar and ctl.gain > 0:  # the table's gain climbs: follow it at once
            c = ahead_c  # (γ = 0 is the open loop, both ways)
        else:
            c = c_bar * (c_ideal / c_bar) ** ctl.gain * np.exp(slope * ahead)
            held = [ci for ti, ci in self._history if ti >= t_mid - self.hold_seconds]
            if self.hold_seconds > 0 and held:
                c = min(c, (1.0 + ctl.margin) * min(held))
        step = np.clip(c / c_bar, 1 / ctl.max_step, ctl.max_step)
        return float(np.clip(c_bar * step, 1 / ctl.max_correction, ctl.max_correction))

    @property
    def drive(self) -> np.ndarray:
        return np.concatenate(self.played) if self.played else np.zeros(0)


def nominal_drive(timeline: Timeline, spec: SweepSpec) -> Trace:
    """The rigid-table drive (c = 1): checked as a whole before anything moves."""
    return Trace(rigid_drive(timeline, spec.amplitude, np.ones(timeline.npts)), timeline.fs,
                 "m", "drive")


def fitted_spec(spec: SweepSpec, info) -> SweepSpec:
    """``spec`` with its amplitude lowered, where needed, to what the table and its specimen
    can take with a margin (:func:`shaketest.chain.amplitude.fitted_amplitude`): for the
    default amplitude, not one the user gave."""
    from dataclasses import replace

    from ..chain.amplitude import fitted_amplitude

    timeline = sweep_timeline(spec, info.fs)
    command = spec.amplitude * timeline.envelope * np.sin(timeline.phase)
    a = fitted_amplitude(nominal_drive(timeline, spec), command, info, spec.amplitude,
                         f"sweep {spec.f_start:g}-{spec.f_stop:g} Hz at "
                         f"{spec.amplitude / G:.3g} g")
    return spec if a >= spec.amplitude else replace(spec, amplitude=a)


@dataclass(frozen=True)
class PlayedSweep:
    """What :func:`play_sweep` played and measured: the command's timeline, the drive (m),
    the drive gain c per sample and every measured channel."""

    timeline: Timeline
    drive: Trace
    drive_gain: np.ndarray
    response: Response


def play_sweep(backend: Backend, spec: SweepSpec, control: SweepControl = SweepControl(),
               on_frame=None, specimen_channel: str | None = None) -> PlayedSweep:
    """Play the closed-loop sweep on an open backend.

    The rigid-table drive of the whole sweep is checked first, and the specimen's predicted response
    against its limits (:func:`shaketest.safety.specimen.require_specimen_within`): a sweep
    the table or the specimen cannot take is refused before anything moves; then every frame
    as it is made. While it plays, the table's fundamental more than the bound over the
    command, or a specimen above its limit, stops it (:class:`shaketest.chain.amplitude.
    OvershootGuard`).

    Raises
    ------
    PlaybackInterrupted
        With the frames measured so far (``partial``) and, as its ``sweep_drive`` attribute,
        the drive of the frames produced.
    """
    from ..backends.axis_view import require_table_accepts
    from ..chain.amplitude import OvershootGuard
    from ..safety.specimen import SpecimenLimits, require_specimen_within

    info = backend.info
    timeline = sweep_timeline(spec, info.fs)
    what = f"sweep {spec.f_start:g}-{spec.f_stop:g} Hz at {spec.amplitude / G:.3g} g"
    require_table_accepts(backend, nominal_drive(timeline, spec), what)  # every actuator
    require_within_limits(nominal_drive(timeline, spec), info.limits, info.moving_mass,
                          info.friction_force, what=what, specimen=info.specimen)
    command = spec.amplitude * timeline.envelope * np.sin(timeline.phase)
    require_specimen_within((1 + AMPLITUDE_OVERSHOOT) * command, info.fs, info.specimen_model,
                            info.specimen_limits, what, spec.amplitude, storeys=info.storeys)
    player = SweepPlayer(timeline, spec, control, info, on_frame, specimen_channel)
    from ..live import channel as live

    if live.active():
        live.stage("sweep", fs=info.fs, reference=command, frequency=timeline.frequency,
                   phase=timeline.phase, amplitude=spec.amplitude,
                   specimen_channel=specimen_channel)
    guard = OvershootGuard(command, timeline.phase, spec.amplitude, what, specimen_channel,
                           (info.specimen_limits or SpecimenLimits()).acceleration,
                           player.observe, bound=control.overshoot, fs=info.fs)
    try:
        response = play_frames(backend, player.frames(), len(player.bounds), guard)
    except PlaybackInterrupted as exc:
        exc.sweep_drive = Trace(player.drive, info.fs, "m", "drive")
        raise
    return PlayedSweep(timeline, Trace(player.drive, info.fs, "m", "drive"), player.gain,
                       response)
