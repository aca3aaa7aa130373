"""How closely an achieved acceleration reproduces its reference; PSD and response spectra.

Used by ``iterate``, ``report`` and campaigns. Inputs are :class:`~shaketest.signals.trace.Trace`
objects in SI (acceleration m/s², displacement m) at the same sample rate and length; outputs are
small dataclasses with an ``as_dict()`` whose keys carry their units.

The response spectrum is the 5 %-damped pseudo-acceleration spectrum of a linear SDOF oscillator
``u'' + 2 ζ ω u' + ω² u = -a_g(t)``, ``PSA(f) = ω² max|u|``, computed with the exact recurrence
for piecewise-linear excitation (Nigam & Jennings 1969; Chopra, *Dynamics of Structures*,
Sec. 5.2 and Table 5.2.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import (
    BAND_HZ,
    SPECTRUM_BAND_HZ,
    SPECTRUM_DAMPING,
    SPECTRUM_POINTS,
    SPECTRUM_TOLERANCE,
)
from ..errors import InputError
from ..memory import release_free_memory
from .band_metrics import BandMetrics, band_metrics
from .trace import Trace
from .units import G


@dataclass(frozen=True)
class ResponseSpectrum:
    """Pseudo-acceleration response spectrum.

    Parameters
    ----------
    frequencies : ndarray
        Oscillator natural frequencies, Hz.
    psa : ndarray
        Pseudo-acceleration ω² max|u|, m/s².
    damping : float
        Damping ratio ζ (0.05 = 5 %).
    """

    frequencies: np.ndarray
    psa: np.ndarray
    damping: float


@dataclass(frozen=True)
class Metrics:
    """Achieved-versus-reference figures of merit (fractions, not percent).

    Parameters
    ----------
    peak_error : float
        The PGA error ``|max|a| - max|r|| / max|r|``.
    rms_error : float
        ``rms(a - r) / rms(r)``.
    correlation : float
        Pearson correlation coefficient of ``a`` and ``r``.
    psd_deviation : float
        ``max |S_a(f) - S_r(f)|`` over the PSD band, g²/Hz (Welch estimates).
    displacement_peak_error : float or None
        ``|max|d_a| - max|d_r|| / max|d_r|`` when displacements were given.
    trs_rrs_min, trs_rrs_max : float
        Extremes of PSA_achieved / PSA_reference over :data:`shaketest.defaults.SPECTRUM_BAND_HZ`.
    psd_band : tuple of float
        Band of the PSD deviation, Hz.
    spectrum_band : tuple of float
        Band of the TRS/RRS ratio, Hz.
    damping : float
        Damping ratio of the response spectra.
    bands : BandMetrics or None
        In-band, out-of-band and high-band figures (:mod:`shaketest.signals.band_metrics`).
    instantaneous_peak_error : float or None
        ``max|a - r| / max|r|``: the largest instantaneous error over the reference's peak
        (distinct from the PGA error, which compares two peaks that need not coincide).
    trs_given : (float, float) or None
        When the stroke fit changed the record: extremes of PSA_achieved over the PSA of the
        record as given (its requested band), judged against the same tolerance as TRS/RRS.
    """

    peak_error: float
    rms_error: float
    correlation: float
    psd_deviation: float
    displacement_peak_error: float | None
    trs_rrs_min: float
    trs_rrs_max: float
    psd_band: tuple
    spectrum_band: tuple
    damping: float
    bands: BandMetrics | None = None
    instantaneous_peak_error: float | None = None
    trs_given: tuple | None = None

    @property
    def trs_given_passed(self) -> bool:
        """Whether the TRS against the record as given is within
        :data:`~shaketest.defaults.SPECTRUM_TOLERANCE` (True when the record was not changed)."""
        from .spectrum_judge import extremes_comply

        if self.trs_given is None:
            return True
        return extremes_comply(self.trs_given[0], self.trs_given[1], SPECTRUM_TOLERANCE)

    @property
    def passed(self) -> bool:
        """False when the out-of-band error exceeds its threshold, or the TRS against the record
        as given (when conditioning changed it) is outside its tolerance (docs/acceptance.md)."""
        return (self.bands is None or self.bands.out_of_band_passed) and self.trs_given_passed

    def as_dict(self) -> dict:
        """JSON-ready dict with units in the keys."""
        bands = self.bands.as_dict() if self.bands is not None else {}
        return {
            "peak_error_fraction": self.peak_error,
            "rms_error_fraction": self.rms_error,
            "correlation": self.correlation,
            "psd_deviation_g2_per_hz": self.psd_deviation,
            "displacement_peak_error_fraction": self.displacement_peak_error,
            "trs_rrs_ratio_min": self.trs_rrs_min,
            "trs_rrs_ratio_max": self.trs_rrs_max,
            "psd_band_hz": list(self.psd_band),
            "spectrum_band_hz": list(self.spectrum_band),
            "damping_ratio": self.damping,
            **bands,
            **({} if self.instantaneous_peak_error is None else
               {"instantaneous_peak_error_fraction": self.instantaneous_peak_error}),
            **({} if self.trs_given is None else {"trs_given": {
                "ratio_min": self.trs_given[0], "ratio_max": self.trs_given[1],
                "tolerance": list(SPECTRUM_TOLERANCE), "passed": self.trs_given_passed}}),
        }


def nigam_jennings(omega, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact one-step recurrence of a unit-mass SDOF under piecewise-linear force.

    ``[u, v]_{i+1} = Φ [u, v]_i + Γ [p_i, p_{i+1}]`` for ``u'' + 2ζωu' + ω²u = p(t)`` with ``p``
    linear between samples (Chopra, Table 5.2.1, with ``k = ω²``), valid for ``0 <= ζ < 1``.

    Parameters
    ----------
    omega : array_like
        Natural circular frequencies, rad/s.
    zeta : float
        Damping ratio.
    dt : float
        Time step, s.

    Returns
    -------
    phi, gamma : ndarray
        Shapes ``(..., 2, 2)``: state matrix and input matrix (columns for ``p_i``, ``p_{i+1}``).
    """
    a, b, cc, d, a1, b1, c1, d1 = _nigam_jennings_terms(omega, zeta, dt)
    phi = np.stack([np.stack([a, b], -1), np.stack([a1, b1], -1)], -2)
    gamma = np.stack([np.stack([cc, d], -1), np.stack([c1, d1], -1)], -2)
    return phi, gamma


def _nigam_jennings_terms(omega, zeta: float, dt: float) -> tuple:
    """Φ's and Γ's entries (a, b, a', b'; C, D, C', D' of Chopra's Table 5.2.1) as arrays of
    ``omega``'s shape: :func:`nigam_jennings` before they are arranged."""
    w = np.asarray(omega, dtype=float)
    if not 0 <= zeta < 1:
        raise ValueError(f"damping ratio must be in [0, 1), got {zeta}")
    k = w * w
    r = np.sqrt(1.0 - zeta * zeta)
    wd = w * r
    e = np.exp(-zeta * w * dt)
    s, c = np.sin(wd * dt), np.cos(wd * dt)
    a = e * (zeta / r * s + c)
    b = e * s / wd
    cc = (2 * zeta / (w * dt) + e * (((1 - 2 * zeta**2) / (wd * dt) - zeta / r) * s
                                      - (1 + 2 * zeta / (w * dt)) * c)) / k
    d = (1 - 2 * zeta / (w * dt) + e * ((2 * zeta**2 - 1) / (wd * dt) * s
                                        + 2 * zeta / (w * dt) * c)) / k
    a1 = -e * w / r * s
    b1 = e * (c - zeta / r * s)
    c1 = (-1 / dt + e * ((w / r + zeta / (dt * r)) * s + c / dt)) / k
    d1 = (1 - e * (zeta / r * s + c)) / (k * dt)
    return a, b, cc, d, a1, b1, c1, d1


def _sdof_filter(frequency: float, damping: float, dt: float) -> tuple[list, list]:
    """(b, a) of :func:`sdof_displacement`'s filter, as :func:`_iir` forms them from
    :func:`nigam_jennings`, without building Φ and Γ."""
    p11, p12, cc, d, p21, p22, c1, d1 = _nigam_jennings_terms(2 * np.pi * frequency, damping,
                                                              dt)
    num = [d, cc - p22 * d + p12 * d1, -p22 * cc + p12 * c1]
    den = [1.0, -(p11 + p22), p11 * p22 - p12 * p21]
    return num, den


def sdof_displacement(acc: Trace, frequency: float,
                      damping: float = SPECTRUM_DAMPING) -> np.ndarray:
    """Relative displacement ``u(t)`` (m) of an SDOF oscillator on base acceleration ``acc``.

    Runs the Nigam–Jennings recurrence (:func:`nigam_jennings`, force ``p = -a_g``) as the
    equivalent second-order IIR filter with :func:`scipy.signal.lfilter`, which is exact for
    excitation linear between samples. The oscillator is at rest one step before the first
    sample, where the excitation is taken as zero. A trace of several channels gives one
    response per channel, (n × channels), all filtered in one call.
    """
    from .scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import lfilter

    phi, gamma = nigam_jennings(2 * np.pi * frequency, damping, acc.dt)
    b, a = _iir(phi, gamma)
    p = -np.concatenate([np.zeros((1,) + acc.data.shape[1:]), acc.data])
    return lfilter(b, a, p, axis=0)[1:]


def _iir(phi: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``U(z)/P(z)`` of ``x_{i+1} = Φ x_i + Γ[:, 0] p_i + Γ[:, 1] p_{i+1}``, ``u = x[0]``."""
    (p11, p12), (p21, p22) = phi
    g0, g1 = gamma[:, 0], gamma[:, 1]
    num = [g1[0], g0[0] - p22 * g1[0] + p12 * g1[1], -p22 * g0[0] + p12 * g0[1]]
    den = [1.0, -(p11 + p22), p11 * p22 - p12 * p21]
    return np.asarray(num), np.asarray(den)


def response_spectrum(acc: Trace, frequencies=None,
                      damping: float = SPECTRUM_DAMPING) -> ResponseSpectrum:
    """Pseudo-acceleration spectrum ``PSA(f) = (2πf)² max|u|`` of base acceleration ``acc``.

    Parameters
    ----------
    acc : Trace
        Base acceleration, m/s².
    frequencies : array_like, optional
        Oscillator frequencies, Hz; default :data:`shaketest.defaults.SPECTRUM_POINTS` (60)
        log-spaced points over :data:`shaketest.defaults.SPECTRUM_BAND_HZ` (1–20 Hz).
    damping : float
        Damping ratio (default :data:`shaketest.defaults.SPECTRUM_DAMPING`, 5 %).
    """
    f = (np.geomspace(*SPECTRUM_BAND_HZ, SPECTRUM_POINTS) if frequencies is None
         else np.asarray(frequencies, dtype=float))
    if acc.data.ndim != 1 or not np.all(np.isfinite(acc.data)):
        psa = np.array([(2 * np.pi * fi) ** 2
                        * np.max(np.abs(sdof_displacement(acc, fi, damping))) for fi in f])
        return ResponseSpectrum(f, psa, damping)
    from .sdof_peaks import peak_displacements

    # every oscillator through the record at once: the peaks of sdof_displacement, to the bit
    filters = [_sdof_filter(fi, damping, acc.dt) for fi in f]
    peaks = peak_displacements(np.array([b for b, _ in filters], dtype=float).reshape(-1, 3),
                               np.array([a for _, a in filters], dtype=float).reshape(-1, 3),
                               -np.concatenate([np.zeros(1), acc.data]))
    psa = np.array([(2 * np.pi * fi) ** 2 * peak for fi, peak in zip(f, peaks, strict=True)])
    return ResponseSpectrum(f, psa, damping)


def spectrum_ratio(achieved: Trace, reference: Trace, band=SPECTRUM_BAND_HZ,
                   n: int = SPECTRUM_POINTS,
                   damping: float = SPECTRUM_DAMPING) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies in Hz, PSA_achieved / PSA_reference) over ``band``, log-spaced."""
    f = np.geomspace(band[0], band[1], n)
    ra = response_spectrum(achieved, f, damping).psa
    rr = response_spectrum(reference, f, damping).psa
    return f, ra / rr


def welch_psd(acc: Trace, nperseg: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD of an acceleration: (frequencies in Hz, PSD in g²/Hz).

    Hann window, 50 % overlap, mean removed per segment, one-sided density. ``nperseg`` defaults
    to the power of two nearest 8 s of samples (8192 at 1 kHz: 0.12 Hz resolution), at most the
    trace length.
    """
    from .welch import Segments

    if nperseg is None:
        nperseg = int(2 ** round(np.log2(8.0 * acc.fs)))
    nperseg = min(nperseg, acc.npts)
    # scipy.signal.welch(acc / G, fs, "hann", nperseg), to the bit (signals/welch.py)
    segments = Segments(acc.fs, nperseg, nperseg // 2, "hann", "constant")
    return segments.frequencies, segments.auto(segments.transform(acc.data / G))


def compute_metrics(reference: Trace, achieved: Trace, band=BAND_HZ,
                    reference_displacement: Trace | None = None,
                    achieved_displacement: Trace | None = None,
                    spectrum_band=SPECTRUM_BAND_HZ, damping: float = SPECTRUM_DAMPING,
                    nperseg: int | None = None, signal_band=None,
                    acceleration_noise: float = 0.0, cache: dict | None = None) -> Metrics:
    """Compare an achieved acceleration with its reference.

    Parameters
    ----------
    reference, achieved : Trace
        Accelerations, m/s², same ``fs`` and length.
    band : tuple of float
        Band of the PSD deviation, Hz (inclusive).
    reference_displacement, achieved_displacement : Trace, optional
        Displacements, m, for the displacement peak error.
    spectrum_band : tuple of float
        Band of the TRS/RRS ratio, Hz.
    damping : float
        Damping ratio of the response spectra.
    nperseg : int, optional
        Welch segment length (see :func:`welch_psd`).
    signal_band : tuple of float, optional
        The reference's band, Hz, of the in-band and out-of-band figures (default ``band``).
    acceleration_noise : float
        Declared acceleration sensor noise, m/s² RMS at the data rate (0: not declared).
    cache : dict, optional
        Kept by a caller that compares many achieved traces with one reference (the passes of
        an iterate run): the reference's Welch PSD and response spectrum are computed once.

    Raises
    ------
    InputError
        If the traces differ in rate, length or units, or the reference is identically zero.
    """
    _same_shape(reference, achieved, "m/s^2")
    r, a = reference.data, achieved.data
    r_peak, r_rms = np.max(np.abs(r)), np.sqrt(np.mean(r * r))
    if r_peak == 0:
        raise InputError("metrics: the reference acceleration is identically zero")
    peak_err = abs(np.max(np.abs(a)) - r_peak) / r_peak
    inst_err = float(np.max(np.abs(a - r)) / r_peak)
    rms_err = np.sqrt(np.mean((a - r) ** 2)) / r_rms
    corr = float(np.corrcoef(r, a)[0, 1]) if np.std(a) > 0 else 0.0
    cache = {} if cache is None else cache
    key = (reference.fs, nperseg, tuple(spectrum_band), damping)
    if cache.get("reference") is not reference.data or cache.get("key") != key:
        f_sp = np.geomspace(spectrum_band[0], spectrum_band[1], 60)  # spectrum_ratio's grid
        cache.update(reference=reference.data, key=key, psd=welch_psd(reference, nperseg),
                     spectrum_frequencies=f_sp,
                     psa=response_spectrum(reference, f_sp, damping).psa)
    f, pr = cache["psd"]
    _, pa = welch_psd(achieved, nperseg)
    inband = (f >= band[0]) & (f <= band[1])
    psd_dev = float(np.max(np.abs(pa[inband] - pr[inband]))) if inband.any() else float("nan")
    d_err = None
    if reference_displacement is not None and achieved_displacement is not None:
        _same_shape(reference_displacement, achieved_displacement, "m")
        dr = np.max(np.abs(reference_displacement.data))
        d_err = float(abs(np.max(np.abs(achieved_displacement.data)) - dr) / dr)
    ratio = (response_spectrum(achieved, cache["spectrum_frequencies"], damping).psa
             / cache["psa"])  # as spectrum_ratio(achieved, reference, spectrum_band)
    release_free_memory()  # the temporaries above, under band_metrics' whole-record FFTs
    return Metrics(float(peak_err), float(rms_err), corr, psd_dev, d_err,
                   float(ratio.min()), float(ratio.max()), tuple(band), tuple(spectrum_band),
                   damping, band_metrics(r, a, reference.fs,
                                         band if signal_band is None else signal_band,
                                         acceleration_noise), inst_err)


def _same_shape(ref: Trace, ach: Trace, units: str) -> None:
    for t, what in ((ref, "reference"), (ach, "achieved")):
        if t.units != units:
            raise InputError(f"metrics: {what} trace {t.name!r} is in {t.units!r}, "
                             f"expected {units!r}")
    if not np.isclose(ref.fs, ach.fs):
        raise InputError(f"metrics: reference at {ref.fs} Hz, achieved at {ach.fs} Hz; "
                         "resample one of them")
    if ref.npts != ach.npts:
        raise InputError(f"metrics: reference has {ref.npts} samples, achieved {ach.npts}; "
                         "compare traces of equal length")
