"""What a sweep measured: per-cycle amplitude, distortion and transmissibility, the resonances
found, and the ``sweep`` artifact (docs/qualification-sweep.md, docs/artifacts.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..artifacts import Artifact
from ..backends.interface import Backend, PlaybackInterrupted, Response
from ..defaults import RESONANCE_OUTSIDE_HALF_WIDTHS
from ..errors import InputError
from ..signals.trace import Trace
from ..signals.units import G
from .resonance import Resonance, find_resonances, spectral_transmissibility
from .sweep import SweepControl, SweepSpec, Timeline, play_sweep
from .tracking import fit_cycles

#: the simulator's specimen channel, used when no ``specimen_channel`` is named
DEFAULT_SPECIMEN_CHANNEL = "specimen_acceleration"
#: "outside the resonance": farther than this many half-power half-widths ζfₙ from every fₙ
RESONANCE_HALF_WIDTHS = RESONANCE_OUTSIDE_HALF_WIDTHS


@dataclass
class SweepCycles:
    """One row per whole cycle of the command (SI; ratios as fractions)."""

    frequency: np.ndarray          # Hz, instantaneous at the cycle's middle
    bounds: np.ndarray             # (cycles, 2) [start, stop) samples
    command: np.ndarray            # commanded acceleration amplitude, m/s² (A × envelope)
    amplitude: np.ndarray          # measured fundamental of the table acceleration, m/s²
    thd: np.ndarray                # harmonics 2–5 over the fundamental
    residual: np.ndarray           # all but the fundamental over it (the sine test's THD)
    ramp: np.ndarray               # bool: a ramp cycle, not the sweep proper
    transmissibility: np.ndarray | None = None  # complex specimen/table fundamental

    @property
    def amplitude_error(self) -> np.ndarray:
        """(measured − commanded)/commanded per cycle."""
        return self.amplitude / self.command - 1.0


@dataclass
class SweepResult:
    """A played sweep; ``resonances`` is empty without a specimen channel."""

    spec: SweepSpec
    control: SweepControl
    timeline: Timeline
    drive: Trace
    gain: np.ndarray
    response: Response
    cycles: SweepCycles
    specimen_channel: str | None = None
    spectral: tuple[np.ndarray, np.ndarray] | None = None
    resonances: list[Resonance] = field(default_factory=list)
    #: on a multi-axis table: every axis's response (:mod:`shaketest.chain.cross_axis`) and,
    #: per undriven translation, its fundamental over the driven axis's in every cycle
    cross_axis: dict | None = None
    cycle_coupling: dict[str, np.ndarray] | None = None

    def outside_resonance(self) -> np.ndarray:
        """Sweep cycles (not ramps) farther than :data:`RESONANCE_HALF_WIDTHS` ζfₙ from
        every resonance."""
        keep = ~self.cycles.ramp
        for r in self.resonances:
            keep &= np.abs(self.cycles.frequency - r.frequency_hz) > \
                RESONANCE_HALF_WIDTHS * r.damping_ratio * r.frequency_hz
        return keep

    def metrics(self) -> dict:
        """The summary: amplitude error outside the resonances and over the whole sweep,
        distortion, in %."""
        err = np.abs(self.cycles.amplitude_error)
        sweep = ~self.cycles.ramp
        out = self.outside_resonance()
        return {
            "amplitude_error_max_pct": float(100 * err[out].max()) if out.any() else None,
            "amplitude_error_max_all_pct": float(100 * err[sweep].max()),
            "amplitude_error_rms_pct": float(100 * np.sqrt(np.mean(err[sweep] ** 2))),
            "thd_max_pct": float(100 * self.cycles.thd[sweep].max()),
            "thd_median_pct": float(100 * np.median(self.cycles.thd[sweep])),
            "cycles": int(sweep.sum()),
            "duration_s": self.timeline.npts / self.timeline.fs,
        }

    def octave_rows(self, per_octave: int = 3) -> list[dict]:
        """Rows at ``per_octave`` steps per octave from the lower frequency (and the upper):
        the sweep cycle nearest each, with its amplitude error, distortion and tracked |T|,
        in % and Hz."""
        cyc, sweep = self.cycles, ~self.cycles.ramp
        lo, hi = sorted((self.spec.f_start, self.spec.f_stop))
        steps = int(np.floor(per_octave * np.log2(hi / lo) + 1e-9))
        marks = list(lo * 2.0 ** (np.arange(steps + 1) / per_octave))
        if marks[-1] < hi * (1 - 1e-9):
            marks.append(hi)
        idx = np.flatnonzero(sweep)
        rows = []
        for f in marks:
            i = idx[np.argmin(np.abs(cyc.frequency[idx] - f))]
            row = {"frequency_hz": float(cyc.frequency[i]),
                   "amplitude_error_pct": float(100 * cyc.amplitude_error[i]),
                   "thd_pct": float(100 * cyc.thd[i])}
            if cyc.transmissibility is not None:
                row["transmissibility"] = float(np.abs(cyc.transmissibility[i]))
            rows.append(row)
        return rows

    def summary(self) -> dict:
        """What ``shaketest sweep --json`` prints."""
        return {"resonances": [{"frequency_hz": r.frequency_hz,
                                "damping_ratio": r.damping_ratio,
                                "amplification": r.amplification} for r in self.resonances],
                **self.metrics(),
                **({} if self.cross_axis is None else {"cross_axis": self.cross_axis})}


def specimen_channel_of(backend: Backend, name: str | None) -> str | None:
    """The channel to search resonances on: ``name``, or the simulator's specimen channel
    when there is one, or None (no resonance search).

    Raises
    ------
    InputError
        If ``name`` is not a channel of the table, or not an acceleration.
    """
    channels = backend.info.channels
    if name is None:
        return DEFAULT_SPECIMEN_CHANNEL if DEFAULT_SPECIMEN_CHANNEL in channels else None
    if name not in channels:
        raise InputError(f"--specimen-channel {name}: {backend.info.name} has no such channel "
                         f"(it measures {', '.join(sorted(channels))})")
    if channels[name] != "m/s^2":
        raise InputError(f"--specimen-channel {name}: it is in {channels[name]}, the "
                         "transmissibility needs an acceleration in m/s^2")
    return name


def measure_cycles(timeline: Timeline, spec: SweepSpec, response: Response,
                   specimen_channel: str | None) -> SweepCycles:
    """Per-cycle fundamentals of the table acceleration, of the command (A e(t) sin φ) and,
    with ``specimen_channel``, the tracked transmissibility (:mod:`.tracking`)."""
    target = spec.amplitude * timeline.envelope * np.sin(timeline.phase)
    cols = [response.channels["acceleration"], target]
    if specimen_channel is not None:
        cols.append(response.channels[specimen_channel])
    fit = fit_cycles(np.column_stack(cols), timeline.phase, timeline.cycles)
    mid = (timeline.cycles[:, 0] + timeline.cycles[:, 1]) // 2
    trans = None if specimen_channel is None else fit.phasor[:, 2] / fit.phasor[:, 0]
    return SweepCycles(timeline.frequency[mid], timeline.cycles, fit.amplitude[:, 1],
                       fit.amplitude[:, 0], fit.thd[:, 0], fit.residual[:, 0], timeline.ramp,
                       trans)


def run_sweep(backend: Backend, spec: SweepSpec, control: SweepControl = SweepControl(),
              specimen_channel: str | None = None, on_frame=None) -> SweepResult:
    """Play the closed-loop sweep on an open backend and search it for resonances.

    ``specimen_channel`` names a measured absolute acceleration of the specimen (m/s²); by
    default the simulator's ``specimen_acceleration`` when the plant carries a specimen. Without
    one the sweep is measured but no resonance is searched for.
    """
    channel = specimen_channel_of(backend, specimen_channel)
    played = play_sweep(backend, spec, control, on_frame, specimen_channel=channel)
    timeline, response = played.timeline, played.response
    cycles = measure_cycles(timeline, spec, response, channel)
    result = SweepResult(spec, control, timeline, played.drive, played.drive_gain, response,
                         cycles, channel)
    if channel is not None:
        band = (min(spec.f_start, spec.f_stop), max(spec.f_start, spec.f_stop))
        result.spectral = spectral_transmissibility(response.channels["acceleration"],
                                                    response.channels[channel], timeline.fs,
                                                    band)
        sweep = ~cycles.ramp
        result.resonances = find_resonances(*result.spectral, cycles.frequency[sweep],
                                            cycles.transmissibility[sweep])
    _add_coupling(result, backend.info)
    return result


def _add_coupling(result: SweepResult, info) -> None:
    """On a multi-axis table: every axis's response, and per undriven translation its
    fundamental over the driven axis's in each cycle (the coupling against frequency), its
    largest over the sweep's cycles in the summary."""
    from ..chain.cross_axis import cross_axis

    summary = cross_axis(result.response, info)
    if summary is None:
        return
    tl, sweep = result.timeline, ~result.cycles.ramp
    per_cycle = {}
    for dof, row in summary["axes"].items():
        if dof == summary["driven"] or "rms_ratio" not in row:
            continue
        fit = fit_cycles(np.asarray(result.response.channels[row["channel"]])[:, None],
                         tl.phase, tl.cycles, harmonics=1)
        per_cycle[dof] = fit.amplitude[:, 0] / result.cycles.amplitude
        row["cycle_fundamental_ratio_max"] = float(per_cycle[dof][sweep].max())
        row["cycle_fundamental_ratio_max_hz"] = float(
            result.cycles.frequency[sweep][np.argmax(per_cycle[dof][sweep])])
    result.cross_axis, result.cycle_coupling = summary, per_cycle


def _add_channels(art: Artifact, response: Response | None) -> None:
    if response is not None:
        for name, data in response.channels.items():
            art.add(f"response/{name}", data, response.units[name])


def sweep_artifact(result: SweepResult, info, parameters: dict) -> Artifact:
    """The ``sweep`` artifact: command, drive, every measured channel, the per-cycle table,
    both transmissibility estimates and the resonances (docs/artifacts.md)."""
    spec, tl, cyc = result.spec, result.timeline, result.cycles
    art = Artifact("sweep", attrs={
        "fs": float(info.fs), "parameters": parameters, "source": info.provenance,
        "rate_oct_per_min": spec.rate, "f_start_hz": spec.f_start, "f_stop_hz": spec.f_stop,
        "amplitude_g": spec.amplitude / G, "control": result.control.as_dict(),
        "specimen_channel": result.specimen_channel, "metrics": result.metrics(),
        "resonances": [r.as_dict() for r in result.resonances]})
    art.add_trace("drive", result.drive)
    art.add("drive_gain", result.gain, "1")
    art.add("command/phase", tl.phase, "rad")
    art.add("command/frequency", tl.frequency, "Hz")
    art.add("command/acceleration", spec.amplitude * tl.envelope * np.sin(tl.phase), "m/s^2")
    _add_channels(art, result.response)
    art.add("cycles/frequency", cyc.frequency, "Hz")
    art.add("cycles/bounds", cyc.bounds, "samples")
    art.add("cycles/command_amplitude", cyc.command, "m/s^2")
    art.add("cycles/amplitude", cyc.amplitude, "m/s^2")
    art.add("cycles/amplitude_error", cyc.amplitude_error, "1")
    art.add("cycles/thd", cyc.thd, "1")
    art.add("cycles/residual", cyc.residual, "1")
    art.add("cycles/ramp", cyc.ramp.astype(np.int8), "1")
    if result.cross_axis is not None:  # a multi-axis table: every axis, the coupling
        art.attrs["cross_axis"] = result.cross_axis
        for dof, ratio in result.cycle_coupling.items():
            art.add(f"cycles/coupling/{dof}", ratio, "1")
    if cyc.transmissibility is not None:
        art.add("cycles/transmissibility_magnitude", np.abs(cyc.transmissibility), "1")
        art.add("cycles/transmissibility_phase", np.angle(cyc.transmissibility), "rad")
        f, h = result.spectral
        art.add("transmissibility/frequency", f, "Hz")
        art.add("transmissibility/magnitude", np.abs(h), "1")
        art.add("transmissibility/phase", np.angle(h), "rad")
    return art


def sweep_stage(backend: Backend, spec: SweepSpec, parameters: dict, output,
                control: SweepControl = SweepControl(), specimen_channel: str | None = None,
                on_frame=None) -> SweepResult:
    """Run the sweep on an open backend and write its artifact to ``output``.

    Raises
    ------
    BackendError
        If playback stopped early, after writing the ``incomplete`` artifact with the drive
        played and the finite samples measured (:mod:`shaketest.chain.stopped`).
    """
    from ..artifacts import write_artifact
    from ..artifacts.outputs import require_room, series_bytes
    from ..chain.stopped import mark_stopped, measured, stop_error

    spec.check(backend.info.fs)  # a sweep that cannot be played has no size
    seconds = spec.sweep_seconds + spec.ramp_cycles * (1 / spec.f_start + 1 / spec.f_stop)
    # drive, gain, phase, frequency and command beside every channel measured
    require_room(output, series_bytes(int(seconds * backend.info.fs) + 1,
                                      len(backend.info.channels) + 5))
    try:
        result = run_sweep(backend, spec, control, specimen_channel, on_frame)
    except PlaybackInterrupted as exc:
        art = Artifact("sweep", attrs={"fs": float(backend.info.fs), "parameters": parameters,
                                       "source": backend.info.provenance,
                                       "rate_oct_per_min": spec.rate})
        drive, response = getattr(exc, "sweep_drive", None), measured(exc)
        n = 0 if response is None else response.npts
        if drive is not None and n:  # the drive of the frames measured, as iterate keeps it
            art.add_trace("drive", drive.slice(0, n))
        _add_channels(art, response)
        mark_stopped(art, exc)
        write_artifact(output, art)
        raise stop_error(exc, output) from exc
    write_artifact(output, sweep_artifact(result, backend.info, parameters))
    return result


def read_resonances(path) -> list[Resonance]:
    """The resonances stored in a ``sweep`` artifact (to compare a search before and after a
    test)."""
    from ..artifacts import read_artifact

    return [Resonance(**r) for r in read_artifact(path, "sweep").attrs["resonances"]]
