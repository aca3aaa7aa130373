"""Spectrum-compatible acceleration time histories for a required response spectrum.

:func:`synthesize` makes a motion whose response spectrum matches an :class:`~.rrs.RRS`:

1. a start: Gaussian noise with random phases shaped by the RRS and multiplied by a
   strong-motion envelope (:class:`Envelope`), or a seed record (its own phases and envelope);
2. iterative frequency-domain matching: the Fourier amplitudes are multiplied by
   ``aim · RRS(f) / PSA(f)`` (interpolated between matching points) while the phases and the
   envelope are kept, until every matching point is within 5 % of the aim or the largest
   error stops improving;
3. the table fit of ``iterate`` (:func:`shaketest.chain.conditioning.condition`): band-pass,
   baseline correction (zero final velocity and displacement), ramps, resampling to the
   table's rate, and a raised high-pass corner if the stroke or velocity would be exceeded;
4. further matching passes on the fitted motion, the best kept; if the corner had to be
   raised, points below twice the corner are not pushed up (the table, not the matching,
   limits them there);
5. the TRS/RRS judgement (:func:`.compliance.spectrum_compliance`) and the duration rules.

docs/qualification-spectra.md, sections 2-4, gives the method and the numbers it reaches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .. import numbers
from ..chain.conditioning import Conditioned, condition
from ..defaults import (
    DRIVE_RATE_HZ,
    SEED,
    STRONG_MOTION_MARGIN_S,
    SYNTHESIS_DURATION_S,
    SYNTHESIS_HIGHPASS_HZ,
    SYNTHESIS_ITERATIONS,
    SYNTHESIS_MATCH_TOP_HZ,
    SYNTHESIS_RATE_HZ,
    SYNTHESIS_REFINEMENTS,
    SYNTHESIS_STRONG_S,
)
from ..errors import InputError
from ..safety.limits import Specimen, TableLimits
from ..signals.trace import Trace
from ..signals.units import G
from .compliance import SpectrumCompliance
from .duration import (
    MIN_STRONG_S,
    MIN_TOTAL_S,
    DurationCheck,
    Envelope,
    durations_of,
    envelope_for,
)
from .matching import AIM, held_peak, match, refine
from .rrs import RRS, octave_points

__all__ = ["MIN_STRONG_S", "MIN_TOTAL_S", "DurationCheck", "Envelope", "Synthesis",
           "envelope_for", "synthesize", "write_motion"]

_DURATION_ATTEMPTS = 3  # syntheses with a widened envelope before a short D5-95 is reported
SYNTHESIS_FS = SYNTHESIS_RATE_HZ  # Hz: rate of the matching (content up to 50 Hz)
MATCH_TOP_HZ = SYNTHESIS_MATCH_TOP_HZ  # matching holds the RRS's last value (its ZPA) up to here


@dataclass(frozen=True)
class Synthesis:
    """A spectrum-compatible motion fitted to a table.

    Parameters
    ----------
    motion : Trace
        Acceleration the table is to play, m/s², at the table's rate (``conditioned``'s).
    conditioned : Conditioned
        The table fit (band, corner raised or not, peaks, drive).
    compliance : SpectrumCompliance
        TRS of ``motion`` against the RRS.
    duration : DurationCheck
        Durations against AC156's rules.
    iterations : int
        Matching iterations run (inner and on the fitted motion).
    notes : list of str
        What was done, in words.
    """

    motion: Trace
    conditioned: Conditioned
    compliance: SpectrumCompliance
    duration: DurationCheck
    iterations: int
    rrs: RRS
    seed: int
    seed_record: str | None = None
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        """JSON-ready summary (no time series), units in the keys."""
        return {"rrs": self.rrs.as_dict(), "seed": self.seed, "seed_record": self.seed_record,
                "iterations": self.iterations, "compliance": self.compliance.as_dict(),
                "duration": self.duration.as_dict(), "conditioned": self.conditioned.as_dict(),
                "notes": list(self.notes)}


def synthesize(rrs: RRS, duration: float = SYNTHESIS_DURATION_S,
               strong: float = SYNTHESIS_STRONG_S, seed: int = SEED,
               seed_record: str | None = None, limits: TableLimits | None = None,
               fs_out: float = DRIVE_RATE_HZ, moving_mass: float | None = None,
               friction_force: float = 0.0, specimen: Specimen | None = None,
               highpass: float = SYNTHESIS_HIGHPASS_HZ, iterations: int = SYNTHESIS_ITERATIONS,
               refinements: int = SYNTHESIS_REFINEMENTS) -> Synthesis:
    """A motion compatible with ``rrs`` that the table can play (module docstring, steps 1-5).

    Parameters
    ----------
    rrs : RRS
        Required response spectrum; matched at its own damping.
    duration, strong : float
        Total length and strong motion (D5-95) of the random-phase motion, s: its envelope's
        plateau is solved for so that the motion's own D5-95 reaches ``strong``, and widened
        if it falls short (a seed record keeps its own shape inside ``duration``).
    seed : int
        Seed of the random phases.
    seed_record : str, optional
        Record name or file (:func:`shaketest.signals.records.read_record`) to match instead.
    limits, fs_out, moving_mass, friction_force, specimen
        The table (as for :func:`shaketest.chain.conditioning.condition`); limits and mass
        default to the paper's table (:mod:`shaketest.plant.paper`).
    highpass : float
        High-pass corner of the table fit, Hz (raised by the fit if the stroke requires).
    iterations : int
        Most matching iterations before the table fit.
    refinements : int
        Most matching passes on the fitted motion.

    Raises
    ------
    InputError
        Bad durations, an RRS outside the matchable band, or a bad seed record.
    LimitError
        The motion cannot be made to fit the table at all.
    """
    if limits is None or moving_mass is None:
        from ..plant.paper import paper_limits, paper_moving_mass

        limits = paper_limits() if limits is None else limits
        moving_mass = paper_moving_mass() if moving_mass is None else moving_mass
    lo, hi = rrs.band
    if lo < 2 * highpass or hi > MATCH_TOP_HZ:
        raise InputError(f"RRS band {lo:g}-{hi:g} Hz: synthesis matches from "
                         f"{2 * highpass:g} Hz (twice the high-pass corner) to "
                         f"{MATCH_TOP_HZ:g} Hz; trim the RRS file to that band (for "
                         "IEEE 693: shaketest rrs ieee693 --low 1)")
    numbers.seed(seed)
    duration = numbers.positive(duration, "--duration", "s")
    numbers.require_memory(duration * fs_out, numbers.PLAYED_ARRAYS, f"--duration "
                           f"{duration:g} s: the motion", "shorten --duration")
    table = (fs_out, highpass, limits, moving_mass, friction_force, specimen)
    margin = STRONG_MOTION_MARGIN_S
    for attempt in range(_DURATION_ATTEMPTS):
        syn = _synthesize_once(rrs, duration, strong, margin, seed, seed_record, table,
                               iterations, refinements)
        short = strong - syn.duration.d5_95
        if seed_record is not None or short <= 0 or syn.duration.plateau >= duration:
            break
        # the phases put less of the Arias intensity in the plateau than the envelope alone
        # would: widen it by what was missing, plus the margin again
        margin += short + STRONG_MOTION_MARGIN_S
        if attempt + 1 < _DURATION_ATTEMPTS:
            syn.notes.append(f"D5-95 {syn.duration.d5_95:.2f} s < {strong:g} s: "
                             f"envelope widened (aim {strong + margin:.2f} s)")
    return syn


def _synthesize_once(rrs, duration, strong, margin, seed, seed_record, table, iterations,
                     refinements) -> Synthesis:
    """One synthesis whose envelope aims at a D5-95 of ``strong + margin`` s."""
    fs_out, highpass, limits, moving_mass, friction_force, specimen = table
    lo, hi = rrs.band
    fs = SYNTHESIS_FS
    shape, spectrum, env, notes = _start(rrs, duration, strong, margin, seed, seed_record, fs)
    freqs = _matching_points(lo)
    target = AIM * rrs.at(np.clip(freqs, lo, hi))
    fb = np.fft.rfftfreq(shape.size, 1 / fs)
    cap = AIM * float(rrs.psa[-1])  # the peak a rigid oscillator reads: the aim at the ZPA
    window = _band_window(fb, lo)

    def hold(sp):
        return held_peak(sp, shape, window, cap)

    spectrum, count = match(spectrum, shape, fs, freqs, target, rrs.damping, iterations,
                            cap, window)
    notes.append(f"frequency-domain matching: {count} iterations at {freqs.size} points "
                 f"({freqs[0]:.3g}-{freqs[-1]:.3g} Hz), aim {AIM:g} x RRS, peak held at "
                 f"{AIM:g} x ZPA")

    def fit_of(sp):
        return _fit(sp, shape, fs, fs_out, highpass, limits, moving_mass, friction_force,
                    specimen)

    fit, judged, passes = refine(fit_of, spectrum, fb, freqs, target, rrs, refinements, hold)
    notes += fit.notes
    motion = Trace(fit.acceleration.data, fit.acceleration.fs, "m/s^2", "acceleration",
                   dict(fit.acceleration.meta, rrs=rrs.source, seed=seed,
                        seed_record=seed_record or "", damping=rrs.damping))
    return Synthesis(motion, fit, judged, _durations(env, shape.size / fs, motion),
                     count + passes, rrs, seed, seed_record, notes)


def _start(rrs, duration, strong, margin, seed, seed_record, fs):
    """(envelope samples, rfft, Envelope or None, notes) of the motion matching starts from."""
    if seed_record is not None:
        shape, spectrum, note = _record_start(seed_record, duration, fs, rrs.band[0])
        return shape, spectrum, None, [note]
    env = envelope_for(duration, strong, margin)
    n = int(round(duration * fs))
    spectrum = _random_start(rrs, n, fs, np.random.default_rng(seed))
    return env(np.arange(n) / fs), spectrum, env, [
        f"random-phase start (seed {seed}), envelope rise {env.rise:.1f} s, plateau "
        f"{env.strong:.1f} s, decay {env.decay:.1f} s (its D5-95: {env.d5_95:.2f} s)"]


def _durations(env: Envelope | None, total: float, motion: Trace) -> DurationCheck:
    """The motion's durations: its own D5-95 as the strong motion, with the designed
    envelope's plateau beside it (none for a seed record)."""
    return durations_of(motion, total, None if env is None else env.strong)


def _matching_points(lo: float) -> np.ndarray:
    """1/24-octave points from the RRS's first frequency to :data:`MATCH_TOP_HZ`, Hz."""
    return octave_points(lo, MATCH_TOP_HZ, 24)


def _random_start(rrs: RRS, n: int, fs: float, rng) -> np.ndarray:
    """rfft of a stationary start: amplitudes following the RRS, random phases."""
    fb = np.fft.rfftfreq(n, 1 / fs)
    lo, hi = rrs.band
    amp = rrs.at(np.clip(fb, lo, hi)) * _band_window(fb, lo)
    return amp * np.exp(2j * np.pi * rng.random(fb.size))


def _band_window(fb: np.ndarray, lo: float) -> np.ndarray:
    """1 from ``lo/√2`` to :data:`MATCH_TOP_HZ`, cosine tapers over half an octave outside,
    0 beyond: content below the RRS only costs stroke, above it only costs acceleration."""
    w = np.ones_like(fb)
    a, b = lo / 2, lo / math.sqrt(2)
    c, d = MATCH_TOP_HZ, MATCH_TOP_HZ * math.sqrt(2)
    low = (fb > a) & (fb < b)
    w[fb <= a] = 0.0
    w[low] = 0.5 * (1 - np.cos(np.pi * np.log(fb[low] / a) / np.log(b / a)))
    high = (fb > c) & (fb < d)
    w[high] = 0.5 * (1 + np.cos(np.pi * np.log(fb[high] / c) / np.log(d / c)))
    w[fb >= d] = 0.0
    return w


def _record_start(name: str, duration: float, fs: float, lo: float):
    """(envelope of ones, rfft, note) of a seed record resampled to ``fs`` in ``duration`` s."""
    from scipy.signal import resample_poly

    from ..signals.records import read_record

    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration: {duration:g} s must be positive")
    rec = read_record(name)
    ratio = Fraction(fs / rec.fs).limit_denominator(1000)
    x = rec.data - np.mean(rec.data)
    x = resample_poly(x, ratio.numerator, ratio.denominator)
    n = int(round(duration * fs))
    if x.size > n:  # cut to the duration, with a 1 s cosine fade rather than a step
        x = x[:n] * np.concatenate([np.ones(n - int(fs)),
                                    0.5 * (1 + np.cos(np.pi * np.arange(int(fs)) / fs))])
    x = np.pad(x, (0, n - x.size))
    fb = np.fft.rfftfreq(n, 1 / fs)
    spectrum = np.fft.rfft(x) * _band_window(fb, lo)
    note = (f"seed record '{rec.meta.get('name', name)}' ({rec.duration:.1f} s at "
            f"{rec.fs:g} Hz), resampled to {fs:g} Hz in {duration:g} s")
    return np.ones(n), spectrum, note


#: what a synthesis that no table fit can hold asks for: its PGA comes from the RRS, not --pga
SYNTHESIS_REMEDY = "lower the RRS (e.g. its S_DS) or use a table with more stroke and velocity"


def _fit(spectrum, shape, fs, fs_out, highpass, limits, moving_mass, friction_force,
         specimen) -> Conditioned:
    """The table fit of ``iterate`` applied to the motion the spectrum and envelope describe."""
    a = np.fft.irfft(spectrum, shape.size) * shape
    rec = Trace(a, fs, "m/s^2", "acceleration", {"name": "synthetic"})
    return condition(rec, float(np.max(np.abs(a))) / G, band=(highpass, MATCH_TOP_HZ),
                     fs_out=fs_out, limits=limits, fit_stroke=True,
                     moving_mass=moving_mass, friction_force=friction_force,
                     specimen=specimen, remedy=SYNTHESIS_REMEDY)


def write_motion(syn: Synthesis, path, notes=()) -> None:
    """Write the motion as ``time [s],acceleration [g]`` CSV with provenance comments (and
    ``notes``, one comment line each: a component's independence), through a temporary file
    (readable by ``--record``)."""
    from pathlib import Path

    from .. import __version__
    from .rrs import write_text_atomic

    m = syn.motion
    t = np.arange(m.npts) / m.fs
    c = syn.compliance
    head = [f"# spectrum-compatible motion made by shaketest {__version__} synthesize",
            f"# rrs: {syn.rrs.source}; damping {syn.rrs.damping:g}",
            f"# seed: {syn.seed}; seed record: {syn.seed_record or 'none (random phase)'}",
            f"# sample rate: {m.fs:g} Hz; units: g",
            f"# trs/rrs within {c.bounds[0]:g}-{c.bounds[1]:g}: "
            f"{100 * c.share_within:.1f} % of {c.frequencies.size} points "
            f"{c.frequencies[0]:g}-{c.frequencies[-1]:g} Hz",
            *(f"# {line}" for line in notes),
            "time [s],acceleration [g]"]
    rows = [f"{ti:.6f},{ai:.8g}" for ti, ai in zip(t, m.data / G, strict=True)]
    write_text_atomic(Path(path), "\n".join(head + rows) + "\n")
