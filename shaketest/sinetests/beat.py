"""The sine-beat test (IEEE Std 693): beats of a sinusoid under a half-sine envelope.

Each beat is a(t) = A sin(Ωt) sin(ωt) for 0 ≤ t ≤ T_b, ω = 2πf, T_b = n/f (n cycles),
Ω = π/T_b; ``beats`` beats follow one another with ``pause`` seconds between them (and after
the last). The drive is the exact double integral of the beat from rest (docs/qualification-
sweep.md §6): a beat ends at rest in velocity but displaced by δ = 1/ω₁² − 1/ω₂² times A/2
(ω₁,₂ = ω ∓ Ω), which the pause takes back to the centre with a quintic smoothstep
(continuous in displacement, velocity and acceleration). The whole drive is checked against
the table's limits before anything moves (:func:`~shaketest.backends.interface.play_drive`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .. import numbers
from ..artifacts import Artifact
from ..backends.interface import Backend, PlaybackInterrupted, Response
from ..defaults import BEAT_COUNT, BEAT_CYCLES, BEAT_PAUSE_S, BEAT_TAIL
from ..errors import InputError
from ..signals.trace import Trace
from ..signals.units import G
from .beat_control import beat_amplitude


@dataclass(frozen=True)
class BeatSpec:
    """``beats`` beats of ``cycles`` cycles at ``freq`` (Hz), envelope peak ``amplitude``
    (table acceleration, m/s²), ``pause`` s after each."""

    freq: float
    amplitude: float
    cycles: int = BEAT_CYCLES
    beats: int = BEAT_COUNT
    pause: float = BEAT_PAUSE_S

    def check(self, fs: float) -> None:
        """Refuse a beat that cannot be played at ``fs`` (Hz), naming the option."""
        if not (math.isfinite(self.freq) and 0 < self.freq <= fs / 10):
            raise InputError(f"--freq {self.freq:g}: need a frequency in (0, {fs / 10:g}] Hz "
                             f"(a tenth of the {fs:g} Hz data rate)")
        if not (math.isfinite(self.amplitude) and self.amplitude > 0):
            raise InputError(f"--amplitude must be a positive acceleration in g, got "
                             f"{self.amplitude / G:g}")
        if self.cycles < 2:
            raise InputError(f"--cycles {self.cycles}: a beat needs at least 2 cycles")
        if self.beats < 1:
            raise InputError(f"--beats {self.beats}: need at least 1")
        if not (math.isfinite(self.pause) and self.pause >= 1.0 / self.freq):
            raise InputError(f"--pause {self.pause:g} s: the table returns to its centre "
                             f"during the pause; use at least one period, "
                             f"{1.0 / self.freq:.3g} s")
        seconds = self.beats * (self.beat_seconds + self.pause)
        numbers.require_memory(seconds * fs, numbers.PLAYED_ARRAYS,
                               f"--cycles {self.cycles} --beats {self.beats}: the "
                               f"{seconds:.3g} s beat test", "lower --cycles or --beats")

    @property
    def beat_seconds(self) -> float:
        """T_b = cycles / freq, s."""
        return self.cycles / self.freq


def beat_acceleration(t: np.ndarray, spec: BeatSpec) -> np.ndarray:
    """A sin(Ωt) sin(ωt) on 0 ≤ t ≤ T_b, 0 elsewhere (m/s²)."""
    tb = spec.beat_seconds
    inside = (t >= 0) & (t <= tb)
    return np.where(inside, spec.amplitude * np.sin(np.pi * t / tb)
                    * np.sin(2 * np.pi * spec.freq * t), 0.0)


def beat_displacement(t: np.ndarray, spec: BeatSpec) -> np.ndarray:
    """Double integral of one beat from rest, m, for 0 ≤ t ≤ T_b (§6):

    d(t) = (A/2)[1/ω₁² − 1/ω₂² − cos(ω₁t)/ω₁² + cos(ω₂t)/ω₂²],  ω₁,₂ = ω ∓ Ω.
    """
    w = 2 * np.pi * spec.freq
    om = np.pi / spec.beat_seconds
    w1, w2 = w - om, w + om
    return 0.5 * spec.amplitude * (1 / w1**2 - 1 / w2**2 - np.cos(w1 * t) / w1**2
                                   + np.cos(w2 * t) / w2**2)


def smoothstep(u: np.ndarray) -> np.ndarray:
    """10u³ − 15u⁴ + 6u⁵: 0 → 1 with zero slope and curvature at both ends."""
    return u**3 * (10 - 15 * u + 6 * u**2)


@dataclass(frozen=True)
class BeatDrive:
    """The drive (m), the command acceleration of the beats (m/s²) and each beat's
    [start, stop) samples."""

    drive: Trace
    command: Trace
    windows: np.ndarray


def beat_drive(spec: BeatSpec, fs: float) -> BeatDrive:
    """Beats and pauses at ``fs`` (Hz): each beat from rest, each pause back to the centre."""
    spec.check(fs)
    tb, period = spec.beat_seconds, spec.beat_seconds + spec.pause
    n = int(math.ceil(spec.beats * period * fs)) + 1
    t = np.arange(n) / fs
    k = np.minimum((t // period).astype(int), spec.beats - 1)
    local = t - k * period
    offset = float(beat_displacement(np.array([tb]), spec)[0])
    in_beat = local <= tb
    d = np.where(in_beat, beat_displacement(np.minimum(local, tb), spec),
                 offset * (1 - smoothstep(np.clip((local - tb) / spec.pause, 0, 1))))
    d[-1] = 0.0
    a = beat_acceleration(local, spec)
    starts = np.round(np.arange(spec.beats) * period * fs).astype(int)
    stops = np.minimum(starts + int(round(tb * fs)) + 1, n)
    return BeatDrive(Trace(d, fs, "m", "drive"), Trace(a, fs, "m/s^2", "command"),
                     np.column_stack([starts, stops]))


@dataclass(frozen=True)
class BeatMeasure:
    """One beat as measured (SI): peaks of command, table and (if any) specimen, and the
    beat's amplitude fitted to the table acceleration (its envelope's peak, harmonics and
    friction spikes left out)."""

    index: int
    command_peak: float
    peak: float
    amplitude: float
    specimen_peak: float | None

    @property
    def peak_error(self) -> float:
        """(measured − command)/command peak."""
        return self.peak / self.command_peak - 1.0


@dataclass
class BeatResult:
    """A played sine-beat (``beats`` empty when playback stopped early)."""

    spec: BeatSpec
    drive: BeatDrive
    response: Response | None
    specimen_channel: str | None
    beats: list[BeatMeasure]
    #: the drive gain each beat was played at (docs/qualification-sweep.md §6a), None: unknown
    gains: np.ndarray | None = None
    #: every axis's response on a multi-axis table (:mod:`shaketest.chain.cross_axis`)
    cross_axis: dict | None = None

    def metrics(self) -> dict:
        """Peak per beat against the command, in g and %."""
        return {"freq_hz": self.spec.freq, "amplitude_g": self.spec.amplitude / G,
                "beats": [{"beat": b.index + 1, "command_peak_g": b.command_peak / G,
                           "peak_g": b.peak / G, "peak_error_pct": 100 * b.peak_error,
                           "amplitude_g": b.amplitude / G,
                           "amplitude_error_pct": 100 * (b.amplitude / self.spec.amplitude - 1),
                           **({"specimen_peak_g": b.specimen_peak / G}
                              if b.specimen_peak is not None else {})}
                          for b in self.beats],
                "peak_error_max_pct": max(100 * abs(b.peak_error) for b in self.beats),
                "amplitude_error_max_pct": max(100 * abs(b.amplitude / self.spec.amplitude - 1)
                                               for b in self.beats)}


#: a beat's response is looked at until this share of a beat after its command ends (lag)
TAIL = BEAT_TAIL


def measure_beats(bd: BeatDrive, spec: BeatSpec, response: Response,
                  specimen_channel: str | None) -> list[BeatMeasure]:
    """Peak |a| of the table (and specimen) in each beat's window, against the command's
    true peak (the envelope's peak falls between two carrier peaks)."""
    fine = np.linspace(0.0, spec.beat_seconds, 200 * spec.cycles + 1)
    command_peak = float(np.max(np.abs(beat_acceleration(fine, spec))))
    tail = int(round(TAIL * spec.beat_seconds * response.fs))
    acc = response.channels["acceleration"]
    spec_acc = None if specimen_channel is None else response.channels[specimen_channel]
    out = []
    for i, (s, e) in enumerate(bd.windows):
        w = slice(s, min(e + tail, acc.size))
        fit = beat_amplitude(acc[s:e], np.arange(e - s) / response.fs, spec)
        out.append(BeatMeasure(i, command_peak, float(np.max(np.abs(acc[w]))), fit,
                               None if spec_acc is None else float(np.max(np.abs(spec_acc[w])))))
    return out


def beat_guard(backend: Backend, spec: BeatSpec, bd: BeatDrive, channel: str | None,
               on_frame=None):
    """Before anything moves: refuse a beat whose specimen would exceed its limits (its
    command times the overshoot bound), or whose predicted table response asks for a cut
    beyond :data:`~shaketest.defaults.FEEDFORWARD_MAX_GAIN`; then the
    :class:`~shaketest.chain.amplitude.OvershootGuard` that watches it play and the player
    that sets each beat's drive gain (docs/safety.md, docs/qualification-sweep.md §6a).
    Returns (guard, player)."""
    from ..backends.axis_view import require_table_accepts
    from ..chain.amplitude import GUARD_FRAME_SECONDS, OvershootGuard
    from ..defaults import AMPLITUDE_OVERSHOOT
    from ..safety.limits import require_within_limits
    from ..safety.specimen import SpecimenLimits, require_specimen_within
    from .beat_control import BeatPlayer, first_beat_gain

    info = backend.info
    what = f"beat {spec.freq:g} Hz at {spec.amplitude / G:.3g} g"
    c0 = first_beat_gain(backend, spec.freq, what)
    require_table_accepts(backend, bd.drive.with_data(c0 * bd.drive.data), what)
    require_within_limits(bd.drive.with_data(c0 * bd.drive.data), info.limits,
                          info.moving_mass, info.friction_force, what=what,
                          specimen=info.specimen)
    command = bd.command.data
    require_specimen_within((1 + AMPLITUDE_OVERSHOOT) * command, info.fs, info.specimen_model,
                            info.specimen_limits, what, spec.amplitude, storeys=info.storeys)
    limit = (info.specimen_limits or SpecimenLimits()).acceleration
    player = BeatPlayer(spec, bd, info, c0, int(round(GUARD_FRAME_SECONDS * info.fs)), channel,
                        limit, on_frame)
    phase = 2 * np.pi * spec.freq * np.arange(command.size) / info.fs
    guard = OvershootGuard(command, phase, spec.amplitude, what, channel, limit,
                           player.observe, fs=info.fs)
    return guard, player


def run_beat(backend: Backend, spec: BeatSpec, specimen_channel: str | None = None,
             on_frame=None) -> BeatResult:
    """Play the sine-beat on an open backend (limit-checked first) and measure each beat.

    ``specimen_channel``: as for the sweep (:func:`.sweep_result.specimen_channel_of`). The
    prediction and the specimen's limits are checked first, each beat's drive gain is set from
    the beat before and the table is watched while it plays (:func:`beat_guard`).
    """
    from .beat_control import play_beats
    from .sweep_result import specimen_channel_of

    channel = specimen_channel_of(backend, specimen_channel)
    bd = beat_drive(spec, backend.info.fs)
    guard, player = beat_guard(backend, spec, bd, channel, on_frame)
    from ..live import channel as live

    if live.active():
        live.stage("beat", fs=backend.info.fs, reference=bd.command.data, freq=spec.freq,
                   amplitude=spec.amplitude)
    response = play_beats(backend, spec, bd, guard, player)
    from ..chain.cross_axis import cross_axis

    played = BeatDrive(bd.drive.with_data(player.drive), bd.command, bd.windows)
    return BeatResult(spec, played, response, channel,
                      measure_beats(played, spec, response, channel), player.gains,
                      cross_axis(response, backend.info))


def beat_artifact(result: BeatResult, info, parameters: dict) -> Artifact:
    """The ``beat`` artifact: drive, command, every measured channel, beat windows, peaks."""
    art = Artifact("beat", attrs={"fs": float(info.fs), "parameters": parameters,
                                  "source": info.provenance, "spec": asdict(result.spec),
                                  "specimen_channel": result.specimen_channel})
    art.add_trace("drive", result.drive.drive)
    art.add_trace("command/acceleration", result.drive.command)
    art.add("beats/windows", result.drive.windows, "samples")
    if result.gains is not None:
        art.add("beats/drive_gain", result.gains, "1")
    if result.cross_axis is not None:  # a multi-axis table: every axis, the coupling
        art.attrs["cross_axis"] = result.cross_axis
    if result.beats:
        art.attrs["metrics"] = result.metrics()
        art.add("beats/peak", [b.peak for b in result.beats], "m/s^2")
        art.add("beats/command_peak", [b.command_peak for b in result.beats], "m/s^2")
    if result.response is not None:
        for name, data in result.response.channels.items():
            art.add(f"response/{name}", data, result.response.units[name])
    return art


def beat_stage(backend: Backend, spec: BeatSpec, parameters: dict, output,
               specimen_channel: str | None = None, on_frame=None) -> BeatResult:
    """Run the sine-beat on an open backend and write its artifact to ``output``.

    Raises
    ------
    BackendError
        If playback stopped early, after writing the ``incomplete`` artifact.
    """
    from ..artifacts import write_artifact
    from ..artifacts.outputs import require_room, series_bytes
    from ..chain.stopped import mark_stopped, measured, stop_error

    spec.check(backend.info.fs)  # a beat that cannot be played has no size
    n = int(spec.beats * (spec.beat_seconds + spec.pause) * backend.info.fs) + 1
    # the drive and its command beside every channel measured
    require_room(output, series_bytes(n, len(backend.info.channels) + 2))
    try:
        result = run_beat(backend, spec, specimen_channel, on_frame)
    except PlaybackInterrupted as exc:
        bd = beat_drive(spec, backend.info.fs)
        art = beat_artifact(BeatResult(spec, bd, measured(exc), None, []), backend.info,
                            parameters)
        mark_stopped(art, exc)
        write_artifact(output, art)
        raise stop_error(exc, output) from exc
    write_artifact(output, beat_artifact(result, backend.info, parameters))
    return result
