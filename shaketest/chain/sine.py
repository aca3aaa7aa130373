"""Sine test: a steady sinusoid on the table and its waveform distortion (paper Figs. 7–9).

Distortion is reported under both conventions used in shaking-table practice:

* ``thd_fundamental``: RMS of everything but the fundamental, relative to the fundamental's RMS
  (the usual THD);
* ``thd_total``: the same residual relative to the total RMS of the (mean-removed) signal.

The residual is the measured signal minus a least-squares fit of the fundamental (sine, cosine
and mean) over a whole number of cycles at steady state, so harmonics, friction spikes and noise
all count.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..artifacts import Artifact
from ..backends.axis_view import require_table_accepts
from ..backends.interface import Backend, PlaybackInterrupted, Response, play_drive
from ..defaults import (
    AMPLITUDE_OVERSHOOT,
    SINE_FEEDFORWARD_DEADBAND,
    SINE_MEASURE_S,
    SINE_RAMP_CYCLES,
    SINE_SETTLE_S,
)
from ..errors import InputError
from ..safety.limits import require_within_limits
from ..safety.specimen import require_specimen_within
from ..signals.trace import Trace
from ..signals.units import G

RAMP_CYCLES = SINE_RAMP_CYCLES  # cycles of cosine ramp in and out
SETTLE_SECONDS = SINE_SETTLE_S  # steady state is measured after this
MEASURE_SECONDS = SINE_MEASURE_S  # at least this long, whole cycles


@dataclass(frozen=True)
class SineSpec:
    """A sine test: frequency (Hz) and table-acceleration amplitude (m/s²)."""

    freq: float
    amplitude: float

    @property
    def displacement_amplitude(self) -> float:
        """Displacement amplitude of the command, m (a/ω²)."""
        return self.amplitude / (2 * math.pi * self.freq) ** 2


@dataclass(frozen=True)
class Distortion:
    """Waveform quality of one steady-state channel."""

    thd_fundamental: float   # residual RMS / fundamental RMS
    thd_total: float         # residual RMS / total RMS
    fundamental: float       # fundamental amplitude (SI units of the channel)
    peak: float              # largest |x| over the window
    peak_error: float        # (peak − target)/target
    phase_deg: float         # phase of the fundamental relative to the command sine


@dataclass
class SineResult:
    """A played sine; ``response`` None and distortions None when playback stopped early."""

    spec: SineSpec
    drive: Trace
    response: Response | None
    window: tuple[int, int]
    acceleration: Distortion | None
    displacement: Distortion | None
    #: the drive's correction by the predicted table response (complex), None: rigid drive
    feedforward: complex | None = None
    #: every axis's response on a multi-axis table (:mod:`shaketest.chain.cross_axis`)
    cross_axis: dict | None = None

    def metrics(self) -> dict:
        acc, disp = self.acceleration, self.displacement
        return {
            "freq_hz": self.spec.freq,
            "amplitude_g": self.spec.amplitude / G,
            "acc_thd_fundamental_pct": 100 * acc.thd_fundamental,
            "acc_thd_total_pct": 100 * acc.thd_total,
            "acc_peak_error_pct": 100 * acc.peak_error,
            "acc_fundamental_g": acc.fundamental / G,
            "acc_peak_g": acc.peak / G,
            "disp_thd_fundamental_pct": 100 * disp.thd_fundamental,
            "disp_thd_total_pct": 100 * disp.thd_total,
            "disp_peak_error_pct": 100 * disp.peak_error,
            "disp_fundamental_mm": 1e3 * disp.fundamental,
        }


def sine_drive(spec: SineSpec, fs: float, feedforward: complex | None = None,
               ramp_seconds: float | None = None) -> tuple[Trace, tuple[int, int]]:
    """Displacement command y*(t) = (a/ω²) sin ωt with cosine ramps, and the steady window.

    With ``feedforward`` g (complex, :mod:`shaketest.chain.amplitude`) the drive is
    |g| (a/ω²) sin(ωt + arg g), so that a table whose response is R = 1/g follows the command.
    The ramps last :data:`RAMP_CYCLES` cycles, or ``ramp_seconds`` where that is longer
    (:func:`sine_ramp_seconds`: a resonant specimen's), the settling twice the ramp then.
    Returns the drive (m, at ``fs``) and the (start, stop) samples of the measuring window.
    """
    if not (spec.freq > 0 and math.isfinite(spec.freq)):
        raise InputError(f"--freq must be a positive frequency in Hz, got {spec.freq}")
    if spec.freq > fs / 10:
        raise InputError(f"--freq {spec.freq} Hz is above a tenth of the {fs} Hz data rate; "
                         f"choose at most {fs / 10} Hz")
    if not (spec.amplitude > 0 and math.isfinite(spec.amplitude)):
        raise InputError(f"--amplitude must be a positive acceleration in g, got "
                         f"{spec.amplitude / G}")
    period = 1.0 / spec.freq
    ramp = RAMP_CYCLES * period
    n_meas = max(4, math.ceil(MEASURE_SECONDS / period))
    settle = max(SETTLE_SECONDS, ramp + 2 * period)
    if ramp_seconds is not None and ramp_seconds > ramp:
        ramp = ramp_seconds
        settle = max(SETTLE_SECONDS, 2 * ramp)
    steady = settle + n_meas * period
    total = steady + ramp
    t = np.arange(int(round(total * fs)) + 1) / fs
    env = np.ones_like(t)
    up = t < ramp
    env[up] = 0.5 * (1 - np.cos(np.pi * t[up] / ramp))
    down = t > steady
    env[down] = 0.5 * (1 + np.cos(np.pi * (t[down] - steady) / ramp))
    if feedforward is None:
        drive = spec.displacement_amplitude * env * np.sin(2 * np.pi * spec.freq * t)
    else:
        drive = (abs(feedforward) * spec.displacement_amplitude * env
                 * np.sin(2 * np.pi * spec.freq * t + np.angle(feedforward)))
    start = int(round(settle * fs))
    stop = start + int(round(n_meas * period * fs))
    return Trace(drive, fs, "m", "drive"), (start, stop)


def sine_ramp_seconds(info) -> float | None:
    """The ramps of a sine on a table that declares a specimen: three of its time constants
    1/(ζωₙ) (docs/qualification-sweep.md §3a), so it builds up and dies out with the
    envelope and its free vibration neither overshoots the table at the start nor shakes it
    after the end; None on a rigid table (the ramps of :data:`RAMP_CYCLES` cycles)."""
    from ..defaults import SINE_HOLD_TIME_CONSTANTS

    sp = info.specimen_model  # a multi-axis table's 2-DOF specimen: its mode most excited
    return None if sp is None else SINE_HOLD_TIME_CONSTANTS / (
        2 * np.pi * sp.frequency * sp.damping)


def distortion(x: np.ndarray, fs: float, freq: float, target: float,
               t0: float = 0.0) -> Distortion:
    """Distortion of ``x`` (whole cycles of a sine at ``freq`` Hz) against amplitude ``target``.

    ``t0`` is the time of the first sample, s, so the phase refers to the command sine.
    """
    t = t0 + np.arange(x.size) / fs
    w = 2 * np.pi * freq
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    fit = basis @ coef
    residual = x - fit
    amp = math.hypot(coef[0], coef[1])
    res_rms = float(np.sqrt(np.mean(residual**2)))
    total_rms = float(np.sqrt(np.mean((x - coef[2]) ** 2)))
    peak = float(np.max(np.abs(x)))
    return Distortion(thd_fundamental=res_rms / (amp / math.sqrt(2)),
                      thd_total=res_rms / total_rms, fundamental=amp, peak=peak,
                      peak_error=(peak - target) / target,
                      phase_deg=math.degrees(math.atan2(coef[1], coef[0])))


def sine_feedforward(backend: Backend, spec: SineSpec) -> tuple[complex | None, complex]:
    """(feedforward or None, predicted table response R) at the sine's frequency.

    The rigid drive is kept unless the predicted amplitude |R| is more than
    :data:`~shaketest.defaults.SINE_FEEDFORWARD_DEADBAND` above 1; then the drive is divided
    by |R| (:func:`shaketest.chain.amplitude.feedforward_gain`, refused beyond its bound; the
    phase is left alone, the sine holds an amplitude). A table that falls short is not
    boosted: a larger drive would be judged by the limit check as the rigid motion it asks
    for, and a table short of its command is on the safe side.
    """
    from .amplitude import feedforward_gain, table_ratio

    ratio = complex(table_ratio(backend, [spec.freq])[0])
    if abs(ratio) <= 1.0 + SINE_FEEDFORWARD_DEADBAND:
        return None, ratio
    what = f"sine {spec.freq:g} Hz at {spec.amplitude / G:.3g} g"
    return complex(abs(feedforward_gain(np.array([ratio]), what)[0])), ratio


def fitted_spec(spec: SineSpec, info) -> SineSpec:
    """``spec`` with its amplitude lowered, where needed, to what the table and its specimen
    can take with a margin (:func:`shaketest.chain.amplitude.fitted_amplitude`): for the
    default amplitude, not one the user gave."""
    from .amplitude import fitted_amplitude

    drive, _ = sine_drive(spec, info.fs, ramp_seconds=sine_ramp_seconds(info))
    command = sine_guard(spec, info, drive.npts).command
    a = fitted_amplitude(drive, command, info, spec.amplitude,
                         f"sine {spec.freq:g} Hz at {spec.amplitude / G:.3g} g")
    return spec if a >= spec.amplitude else SineSpec(spec.freq, a)


def sine_guard(spec: SineSpec, info, window_npts: int, on_frame=None):
    """The :class:`~shaketest.chain.amplitude.OvershootGuard` of a sine of ``window_npts``
    samples (its command A e(t) sin ωt rebuilt from the drive's envelope)."""
    from .amplitude import OvershootGuard

    t = np.arange(window_npts) / info.fs
    unit, _ = sine_drive(SineSpec(spec.freq, (2 * np.pi * spec.freq) ** 2), info.fs,
                         ramp_seconds=sine_ramp_seconds(info))
    command = spec.amplitude * unit.data  # A e(t) sin ωt: the drive's envelope and carrier
    limit = None if info.specimen_model is None else _specimen_limit(info)
    return OvershootGuard(command, 2 * np.pi * spec.freq * t, spec.amplitude,
                          f"sine {spec.freq:g} Hz at {spec.amplitude / G:.3g} g",
                          "specimen_acceleration" if "specimen_acceleration" in info.channels
                          else None, limit, on_frame, fs=info.fs)


def _specimen_limit(info) -> float:
    from ..safety.specimen import SpecimenLimits

    return (info.specimen_limits or SpecimenLimits()).acceleration


def planned_drive(backend: Backend, spec: SineSpec, what: str):
    """The drive the sine will play, as (drive, (start, stop) of its steady window, gain):
    corrected by the predicted table response (:func:`sine_feedforward`), with the ramps the
    table asks for (:func:`sine_ramp_seconds`), and checked against the table's limits
    (:func:`shaketest.safety.limits.require_within_limits`), so that a check made before a
    run (a campaign's) judges the drive the run plays.

    Raises
    ------
    LimitError
        Naming ``what``: the drive exceeds the table's stroke, velocity, acceleration or force
        (on a multi-axis table, naming the actuator, :mod:`shaketest.backends.axis_view`).
    """
    info = backend.info
    gain, _ = sine_feedforward(backend, spec)
    drive, window = sine_drive(spec, info.fs, gain, sine_ramp_seconds(info))
    require_table_accepts(backend, drive, what)  # each actuator of a multi-axis table
    require_within_limits(drive, info.limits, info.moving_mass, info.friction_force,
                          what=what, specimen=info.specimen)
    return drive, window, gain


def run_sine(backend: Backend, spec: SineSpec, on_frame=None) -> SineResult:
    """Play the sine on an open backend and measure its steady-state distortion.

    Before anything moves the drive is corrected by the predicted table response where that
    is more than a deadband off (:func:`sine_feedforward`), checked against the table's limits
    and the specimen's (:func:`shaketest.safety.specimen.require_specimen_within`); while it
    plays, a table that overshoots the command by more than the bound, or a specimen above its
    limit, stops it (:class:`shaketest.chain.amplitude.OvershootGuard`).
    """
    info = backend.info
    what = f"sine {spec.freq} Hz at {spec.amplitude / G:.3g} g"
    drive, (start, stop), gain = planned_drive(backend, spec, what)
    guard = sine_guard(spec, info, drive.npts)
    from ..live import channel as live

    if live.active():
        live.stage("sine", fs=info.fs, reference=-guard.command, freq=spec.freq,  # ÿ = −ω²y
                   amplitude=spec.amplitude, window=[start, stop])
    table = guard.command * (1.0 + AMPLITUDE_OVERSHOOT)  # the most the guard lets through
    require_specimen_within(table, info.fs, info.specimen_model, info.specimen_limits, what,
                            spec.amplitude, storeys=info.storeys)
    if info.specimen_model is not None:  # a resonant specimen: the amplitude loop (§3a)
        drive, response = _closed_loop(backend, spec, gain, what, on_frame)
    else:  # a rigid table plays the drive as made (and as the golden artifacts hold it)
        from .amplitude import GUARD_FRAME_SECONDS

        response = play_drive(backend, drive, on_frame=sine_guard(spec, info, drive.npts,
                                                                  on_frame),
                              frame_samples=int(round(GUARD_FRAME_SECONDS * info.fs)),
                              what=what)
    t0 = start / info.fs
    acc = distortion(response.channels["acceleration"][start:stop], info.fs, spec.freq,
                     spec.amplitude, t0)
    disp = distortion(response.channels["displacement"][start:stop], info.fs, spec.freq,
                      spec.displacement_amplitude, t0)
    from .cross_axis import cross_axis

    return SineResult(spec, drive, response, (start, stop), acc, disp, gain,
                      cross_axis(response, info, (start, stop), spec.freq))


def _closed_loop(backend: Backend, spec: SineSpec, gain: complex | None, what: str,
                 on_frame) -> tuple[Trace, Response]:
    """Play the sine through :class:`~shaketest.chain.amplitude.SineLoop` from the gain the
    prediction asks for (the rigid drive times |feedforward|), watched by the guard."""
    from ..backends.interface import play_frames
    from ..defaults import SINE_HOLD_TIME_CONSTANTS
    from .amplitude import SineLoop

    info = backend.info
    rigid, _ = sine_drive(spec, info.fs, ramp_seconds=sine_ramp_seconds(info))
    guard = sine_guard(spec, info, rigid.npts)
    sp = info.specimen_model
    loop = SineLoop(rigid.data, guard.command, guard.phase, abs(gain) if gain else 1.0, info,
                    frame_s=0.2, hold_s=SINE_HOLD_TIME_CONSTANTS / (
                        2 * np.pi * sp.frequency * sp.damping),
                    specimen_channel=guard.specimen_channel, specimen_limit=guard.specimen_limit,
                    on_frame=on_frame)
    guard.on_frame = loop.observe
    try:
        response = play_frames(backend, loop.frames(what), len(loop.bounds), guard)
    except PlaybackInterrupted as exc:
        exc.sine_drive = rigid.with_data(loop.drive)
        raise
    return rigid.with_data(loop.drive), response


def sine_artifact(result: SineResult, info, parameters: dict) -> Artifact:
    """The ``sine`` artifact: drive, every measured channel, window and metrics.

    A result cut short (no distortion measured: ``acceleration`` None) stores what was
    measured and no metrics.
    """
    art = Artifact("sine", attrs={"fs": float(info.fs), "parameters": parameters,
                                  "source": info.provenance,
                                  "window": list(result.window)})
    if result.feedforward is not None:
        art.attrs["feedforward"] = {"gain": abs(result.feedforward),
                                    "phase_deg": math.degrees(np.angle(result.feedforward))}
    if result.acceleration is not None:  # measured to the end
        art.attrs.update(metrics=result.metrics(),
                         distortion_acceleration=asdict(result.acceleration),
                         distortion_displacement=asdict(result.displacement))
    if result.cross_axis is not None:  # a multi-axis table: every axis, the coupling
        art.attrs["cross_axis"] = result.cross_axis
    art.add_trace("drive", result.drive)
    if result.response is not None:
        for name, data in result.response.channels.items():
            art.add(f"response/{name}", data, result.response.units[name])
    return art


def sine_stage(backend: Backend, spec: SineSpec, parameters: dict, output,
               on_frame=None) -> SineResult:
    """Run the sine on an open backend and write its artifact to ``output``.

    Raises
    ------
    BackendError
        If playback stopped early (an interlock trip, a failure, Ctrl-C), after writing the
        ``incomplete`` artifact with the finite measured samples and the trip
        (:mod:`shaketest.chain.stopped`).
    """
    from ..artifacts import write_artifact
    from ..artifacts.outputs import require_room, series_bytes
    from .stopped import mark_stopped, measured, stop_error

    drive, _ = sine_drive(spec, backend.info.fs, ramp_seconds=sine_ramp_seconds(backend.info))
    # the drive and every channel are stored
    require_room(output, series_bytes(drive.npts, len(backend.info.channels) + 1))
    try:
        result = run_sine(backend, spec, on_frame)
    except PlaybackInterrupted as exc:
        gain, _ = sine_feedforward(backend, spec)
        drive, window = sine_drive(spec, backend.info.fs, gain,
                                   sine_ramp_seconds(backend.info))
        drive = getattr(exc, "sine_drive", drive)  # the amplitude loop's, as far as it went
        art = sine_artifact(SineResult(spec, drive, measured(exc), window, None, None, gain),
                            backend.info, parameters)
        mark_stopped(art, exc)
        write_artifact(output, art)
        raise stop_error(exc, output) from exc
    write_artifact(output, sine_artifact(result, backend.info, parameters))
    return result
