"""Turn a recorded accelerogram into a drive the table can play.

:func:`condition` band-passes, scales, integrates and ramps a record and checks that the resulting
displacement drive fits the table. The steps, in order:

1. remove the mean and taper both ends of the record (cosine, ``ramp_s``);
2. resample to ``fs_out`` (:func:`scipy.signal.resample_poly`);
3. pad with ``0.75 n / f_lo`` s of zeros at each end (Boore 2005: ``1.5 n / f_c`` in all, ``n`` the
   Butterworth order) and band-pass with a zero-phase Butterworth filter
   (:func:`scipy.signal.sosfiltfilt`, order ``n`` per pass, so ``|H|² `` is -6 dB at the
   corners); the padded edges are checked to be quiet, so the filter transients are kept whole;
4. integrate to displacement with the exact inverse of the central second difference
   (``d[n+1] - 2 d[n] + d[n-1] = a[n] dt²``), then baseline-correct: subtract from the
   acceleration the combination of ``sin(π t/T)`` and ``sin(2π t/T)`` (T the padded length,
   content below ``1/T``) that makes the final velocity and displacement exactly zero;
5. drop the quiet padding (where both ``|d|`` and ``|a|`` stay below 1e-3 of their peaks), taper the
   displacement's first and last ``ramp_s`` with a cosine and add ``ramp_s`` of zeros at both ends;
   acceleration and velocity are then recomputed from the displacement (second and central
   differences), so ``d'' = a`` holds to rounding and the drive starts and ends at rest;
6. scale everything to the target PGA.

If the displacement (or velocity) exceeds ``margin`` times the table's stroke (velocity), the
high-pass corner is raised to the lowest value whose drive fits (a log-spaced scan, then
bisection), and the change of the 5 %-damped response spectrum over 1–20 Hz is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..defaults import (
    BAND_HZ,
    CONDITION_RAMP_S,
    CONDITIONING_SPECTRUM_TOLERANCE,
    DRIVE_RATE_HZ,
    FIT_STROKE,
    SPECTRUM_BAND_HZ,
    STROKE_MARGIN,
)
from ..errors import InputError, LimitError
from ..safety.limits import Specimen, TableLimits, drive_exceedances
from ..signals.trace import Trace
from ..signals.units import G
from .record_checks import check_record_span
from .record_shaping import BandDesign, design_band, prepare


@dataclass(frozen=True)
class Conditioned:
    """A conditioned record, ready to be played as a displacement drive.

    Parameters
    ----------
    acceleration, velocity, displacement : Trace
        At ``fs_out``; m/s², m/s, m. ``displacement`` is the drive. Their ``meta`` holds the
        record name, source file, bands, scale factor and ``record_start_s``, the time (s) in
        these traces of the record's first sample.
    band : tuple of float
        Band actually used, Hz.
    band_requested : tuple of float
        Band asked for, Hz.
    corner_raised : bool
        Whether the high-pass corner was raised to fit the stroke.
    pga, pgv, pgd : float
        Peaks of the three traces: m/s², m/s, m.
    scale_factor : float
        Factor applied to the filtered record to reach the target PGA.
    spectrum_ratio_min, spectrum_ratio_max : float
        Extremes over 1–20 Hz of the 5 %-damped PSA of this drive's acceleration over that of
        the requested band at the same PGA (both 1.0 when the corner was not raised).
    notes : list of str
        What was done, in words.
    given_spectrum : (ndarray, ndarray) or None
        When the corner was raised: the oscillator frequencies (Hz) and the 5 %-damped PSA
        (m/s²) of the record as given (its requested band, at the same PGA), which the
        achieved motion's TRS is also judged against.
    """

    acceleration: Trace
    velocity: Trace
    displacement: Trace
    band: tuple
    band_requested: tuple
    corner_raised: bool
    pga: float
    pgv: float
    pgd: float
    scale_factor: float
    spectrum_ratio_min: float = 1.0
    spectrum_ratio_max: float = 1.0
    notes: list = field(default_factory=list)
    given_spectrum: tuple | None = None

    @property
    def within_tolerance(self) -> bool:
        """Whether the stroke fit changed the response spectrum by at most
        :data:`~shaketest.defaults.CONDITIONING_SPECTRUM_TOLERANCE`."""
        return self.spectrum_change <= CONDITIONING_SPECTRUM_TOLERANCE
    @property
    def spectrum_change(self) -> float:
        """Largest relative change of the response spectrum over 1–20 Hz (fraction)."""
        return max(abs(self.spectrum_ratio_min - 1.0), abs(self.spectrum_ratio_max - 1.0))

    def judgement(self, accepted: bool = False) -> dict:
        """What the stroke fit changed, against its tolerance (empty when it changed nothing):
        ``spectrum_tolerance_fraction``, ``within_tolerance``, ``accepted_by_user`` and the
        record-as-given spectrum ``given_psa_frequency_hz``/``given_psa_m_per_s2``."""
        if not self.corner_raised or self.given_spectrum is None:
            return {}
        f, psa = self.given_spectrum
        return {"spectrum_tolerance_fraction": CONDITIONING_SPECTRUM_TOLERANCE,
                "within_tolerance": self.within_tolerance,
                "accepted_by_user": bool(accepted and not self.within_tolerance),
                "given_psa_frequency_hz": [float(x) for x in f],
                "given_psa_m_per_s2": [float(x) for x in psa]}

    def as_dict(self, accepted: bool = False) -> dict:
        """JSON-ready summary (no time series), units in the keys; ``judgement``
        (:meth:`judgement`) when the stroke fit raised the corner."""
        judged = self.judgement(accepted)
        out = {"band_hz": list(self.band), "band_requested_hz": list(self.band_requested),
                "corner_raised": self.corner_raised, "highpass_corner_hz": self.band[0],
                "pga_g": self.pga / G, "pgv_m_per_s": self.pgv, "pgd_mm": self.pgd * 1e3,
                "scale_factor": self.scale_factor, "duration_s": self.displacement.duration,
                "fs_hz": self.displacement.fs,
                "spectrum_ratio_min_1_20hz": self.spectrum_ratio_min,
                "spectrum_ratio_max_1_20hz": self.spectrum_ratio_max,
                "spectrum_change_fraction": self.spectrum_change, "notes": list(self.notes)}
        if judged:
            out["judgement"] = judged
        return out


def condition_record(record: str, pga_g: float | None, band, fs_out: float,
                     limits: TableLimits, moving_mass: float, friction_force: float,
                     fit_stroke: bool = FIT_STROKE, units: str | None = None,
                     specimen: Specimen | None = None, dt: float | None = None) -> Conditioned:
    """Read a record (name or file, :func:`shaketest.signals.records.read_record`, with its
    ``units`` and ``dt`` where the file does not state them) and condition it for a table; ``pga_g``
    None keeps the record's own (mean-removed) peak."""
    from ..signals.records import read_record

    raw = read_record(record, units=units, dt=dt)
    pga = float(np.max(np.abs(raw.data - np.mean(raw.data)))) / G if pga_g is None else pga_g
    return condition(raw, pga, band=band, fs_out=fs_out, limits=limits, fit_stroke=fit_stroke,
                     moving_mass=moving_mass, friction_force=friction_force, specimen=specimen)


def condition(record: Trace, pga_g: float, band=BAND_HZ, fs_out: float = DRIVE_RATE_HZ,
              limits: TableLimits | None = None, fit_stroke: bool = FIT_STROKE,
              margin: float = STROKE_MARGIN, ramp_s: float = CONDITION_RAMP_S,
              moving_mass: float | None = None,
              friction_force: float = 0.0, order: int = 4,
              specimen: Specimen | None = None, remedy: str = "lower --pga") -> Conditioned:
    """Band-pass, scale, integrate and ramp a record into a drive that fits the table.

    Parameters
    ----------
    record : Trace
        Ground acceleration, m/s² (from :func:`shaketest.signals.records.read_record`).
    pga_g : float
        Target peak acceleration, g.
    band : tuple of float
        Requested pass band (high-pass, low-pass corners), Hz.
    fs_out : float
        Sample rate of the result (the drive rate), Hz.
    limits : TableLimits, optional
        Envelope of the table; default the paper's (:func:`shaketest.plant.paper.paper_limits`).
    fit_stroke : bool
        Raise the high-pass corner when the drive exceeds ``margin`` × stroke or velocity limit;
        if False, refuse a drive that exceeds the limits instead.
    margin : float
        Fraction of the stroke and velocity limits the fitted drive may use.
    ramp_s : float
        Length of the cosine ramps and of the still padding at each end, s.
    moving_mass, friction_force : float
        For the force estimate of :func:`shaketest.safety.limits.drive_exceedances`: kg, N;
        ``moving_mass`` None: the paper's table's.
    specimen : Specimen, optional
        An SDOF specimen on the table, for the same force estimate.
    order : int
        Butterworth order per pass.
    remedy : str
        The fix a refusal names: the caller's way to ask for less (``iterate``'s ``--pga``;
        a synthesis's RRS).

    Returns
    -------
    Conditioned
        Acceleration, velocity (central differences) and displacement drive at ``fs_out``, the
        band used and what changed.

    Raises
    ------
    InputError
        Bad PGA, band, rate, margin or record.
    LimitError
        The drive exceeds the limits and ``fit_stroke`` is False, or cannot be made to fit.
    """
    if limits is None or moving_mass is None:
        from ..plant.paper import paper_limits, paper_moving_mass

        limits = paper_limits() if limits is None else limits
        moving_mass = paper_moving_mass() if moving_mass is None else moving_mass
    lo, hi = _check_inputs(record, pga_g, band, fs_out, margin, ramp_s, limits, remedy)
    name = record.meta.get("name", record.name or "record")
    base = prepare(record, fs_out, ramp_s)
    pga = pga_g * G

    def design(f_lo):
        return design_band(base, fs_out, (f_lo, hi), pga, order, ramp_s)

    def fits(x):
        return (np.max(np.abs(x.d)) <= margin * limits.stroke
                and np.max(np.abs(x.v)) <= margin * limits.velocity)

    requested = design(lo)
    notes = [f"resampled {record.fs:g} Hz -> {fs_out:g} Hz; zero-phase Butterworth band-pass "
             f"order {order}, {lo:g}-{hi:g} Hz requested"]
    chosen, f_used = requested, lo
    if not fit_stroke:
        _refuse_if_exceeding(requested, fs_out, limits, moving_mass, friction_force,
                             f"record '{name}' at {pga_g:g} g, band {lo:g}-{hi:g} Hz", specimen)
    elif not fits(requested):
        f_used, chosen = _raise_corner(design, fits, lo, hi, name, pga_g, margin, limits,
                                       remedy)
        notes.append(f"high-pass corner raised from {lo:g} Hz to {f_used:.3g} Hz: peak "
                     f"displacement {1e3 * np.max(np.abs(requested.d)):.1f} mm -> "
                     f"{1e3 * np.max(np.abs(chosen.d)):.1f} mm, within {margin:.0%} of the "
                     f"±{1e3 * limits.stroke:g} mm stroke")
    notes.append(f"baseline correction peak {chosen.correction:.2e} of the PGA "
                 "(final velocity and displacement zero)")
    _refuse_if_exceeding(chosen, fs_out, limits, moving_mass, friction_force,
                         f"record '{name}' at {pga_g:g} g", specimen)
    ratio_min = ratio_max = 1.0
    given = None
    if f_used != lo:
        ratio_min, ratio_max, given = _spectrum_change(chosen, requested, fs_out)
    meta = {"record": name, "source_file": record.meta.get("source_file", ""),
            "band_hz": [f_used, hi], "band_requested_hz": [lo, hi], "pga_g": pga_g,
            "scale_factor": chosen.scale, "filter": f"butterworth order {order} sosfiltfilt",
            "record_start_s": chosen.offset / fs_out}
    history = record.history + (f"conditioned: band-pass {f_used:.4g}-{hi:g} Hz, baseline "
                                f"corrected, scaled x{chosen.scale:.6g} to {pga_g:g} g",)
    return Conditioned(
        Trace(chosen.a, fs_out, "m/s^2", "acceleration", meta, history=history),
        Trace(chosen.v, fs_out, "m/s", "velocity", meta, history=history),
        Trace(chosen.d, fs_out, "m", "displacement", meta, history=history),
        (f_used, hi), (lo, hi), f_used != lo, float(np.max(np.abs(chosen.a))),
        float(np.max(np.abs(chosen.v))), float(np.max(np.abs(chosen.d))), chosen.scale,
        ratio_min, ratio_max, notes, given)


def _check_inputs(record, pga_g, band, fs_out, margin, ramp_s, limits,
                  remedy) -> tuple[float, float]:
    if record.units != "m/s^2":
        raise InputError(f"record {record.name!r} is in {record.units!r}; expected an "
                         "acceleration in m/s^2 (read it with read_record)")
    if record.npts < 4:
        raise InputError(f"record {record.name!r} has {record.npts} samples, too short")
    check_record_span(record, band)
    if not (math.isfinite(pga_g) and pga_g > 0):
        raise InputError(f"pga: {pga_g} g is not a positive peak acceleration")
    if pga_g * G > limits.acceleration:
        raise LimitError(f"conditioning: pga {pga_g:g} g exceeds the table's "
                         f"{limits.acceleration / G:.3g} g "
                         f"acceleration limit; {remedy}")
    lo, hi = (float(b) for b in band)
    nyq = min(record.fs, fs_out) / 2
    if not (0 < lo < hi):
        raise InputError(f"band: need 0 < low < high, got {lo:g} {hi:g} Hz")
    if hi >= 0.95 * nyq:
        raise InputError(f"band: high corner {hi:g} Hz must be below 95 % of the Nyquist "
                         f"frequency {nyq:g} Hz of the record (or fs_out); lower it")
    if not 0 < margin <= 1:
        raise InputError(f"margin: {margin} must be in (0, 1]")
    if not ramp_s > 0:
        raise InputError(f"ramp_s: {ramp_s} s must be positive")
    return lo, hi


def _raise_corner(design, fits, lo, hi, name, pga_g, margin, limits, remedy):
    """Lowest high-pass corner (±0.5 %) in (lo, hi/2] whose drive fits.

    The peak displacement is not monotonic in the corner, so a log-spaced scan upwards from
    ``lo`` (16 points up to ``hi/2``) finds the first corner that fits, then bisection in log
    frequency narrows the step below it.
    """
    top = hi / 2
    f_bad, f_good, best = lo, None, None
    for f in np.geomspace(lo, top, 16)[1:]:
        best = design(float(f))
        if fits(best):
            f_good = float(f)
            break
        f_bad = float(f)
    if f_good is None:
        raise LimitError(
            f"conditioning: record '{name}' at {pga_g:g} g does not fit {margin:.0%} of the "
            f"table's "
            f"±{1e3 * limits.stroke:g} mm / {limits.velocity:g} m/s even with a {top:g} Hz "
            f"high-pass corner (peak {1e3 * np.max(np.abs(best.d)):.1f} mm, "
            f"{np.max(np.abs(best.v)):.3g} m/s); {remedy}")
    while f_good / f_bad > 1.005:
        mid = math.sqrt(f_bad * f_good)
        trial = design(mid)
        if fits(trial):
            f_good, best = mid, trial
        else:
            f_bad = mid
    return f_good, best


def _refuse_if_exceeding(x: BandDesign, fs, limits, moving_mass, friction_force, what,
                         specimen=None) -> None:
    found = drive_exceedances(Trace(x.d, fs, "m", "drive"), limits, moving_mass, friction_force,
                              specimen=specimen)
    if found:
        raise LimitError(f"conditioning: {what} refused, the drive would exceed the table's "
                         "limits: "
                         + "; ".join(str(e) for e in found)
                         + " (let the high-pass corner be raised, lower the PGA or narrow the "
                         "band)", found)


def _spectrum_change(chosen: BandDesign, requested: BandDesign, fs: float):
    """min and max of PSA(chosen)/PSA(requested), 5 % damping, 1–20 Hz, and (frequencies,
    PSA(requested)): the record as given."""
    from ..signals.metrics import response_spectrum

    f = np.geomspace(*SPECTRUM_BAND_HZ, 40)
    ra = response_spectrum(Trace(chosen.a, fs, "m/s^2"), f).psa
    rr = response_spectrum(Trace(requested.a, fs, "m/s^2"), f).psa
    ratio = ra / rr
    return float(ratio.min()), float(ratio.max()), (f, rr)

