"""Identification of the table's impedance from a drive and its response (paper Step 1, Eq. 32).

The forward frequency response H runs from the drive (displacement command, m) to the table
acceleration (m/s²); its inverse H⁻¹ maps a reference acceleration straight to a drive. With
averaged (Welch) spectra of drive i and output o,

    S_ii = <|I|²>,  S_oo = <|O|²>,  S_io = <I* O>          (one-sided densities)
    H1 = S_io / S_ii,   H⁻¹ = S_ii / S_io                    (Eq. 32, the default)
    H2 = S_oo / S_oi,   Hv = sqrt(H1 H2)                      (options)
    γ² = |S_io|² / (S_ii S_oo)                               (ordinary coherence)

H⁻¹ is regularised, never inverted blindly: it is multiplied by a weight
w(f) = w_band(f) · w_coh(f) in [0, 1], equal to exactly 1 in the band where γ² ≥ γ²_min, so
there H⁻¹ is Eq. 32 to the bit (see :func:`regularize`).

Spectral defaults (:class:`SpectraConfig`): Hann window, 50 % overlap, mean removed per segment,
segments of about 2 cycles of the band's lower edge (rounded up to a power of two: 8192 samples
= 8.2 s at 1 kHz for 0.25 Hz, so a 60 s pretest gives 13 averages), and the drive prewhitened by
its exact second difference (see :class:`SpectraConfig`), without which the window's leakage on
the steep drive spectrum and on H ≈ −(2πf)² costs several % in H and ~0.05 in coherence below
1 Hz. On the simulated ``paper`` table with backstepping this gives γ² > 0.9999 over 0.25–20 Hz
and H within 0.2 % / 0.1° of the friction-free analytic loop.

The iteration stage calls :func:`identify` on one frame and :func:`.impedance_merge.merge` with
the previous estimate: frequencies where the new coherence is low keep the previous estimate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import numbers
from ..defaults import IDENTIFY_METHOD
from ..errors import InputError
from ..signals.frf import Frf
from ..signals.trace import Trace
from .regularize import (  # noqa: F401  (re-exported: the regularisation belongs to H⁻¹)
    COHERENCE_MIN,
    TAPER_ABOVE,
    TAPER_BELOW,
    band_weight,
    check_band,
    coherence_weight,
    regularize,
)

METHODS = ("h1", "h2", "hv")


@dataclass(frozen=True)
class SpectraConfig:
    """How the averaged spectra are estimated (scipy.signal.welch / csd).

    Parameters
    ----------
    nperseg : int, optional
        Segment length, samples. Default :func:`default_nperseg` (≈ 2 cycles of the band's lower
        edge, a power of two, at most the record length).
    overlap : float
        Fraction of a segment shared with the next one (0.5 for Hann).
    window : str
        Window name for scipy.signal.get_window.
    detrend : str or False
        Per-segment detrending (``"constant"`` removes sensor offsets).
    prewhiten : bool
        Estimate the drive's spectra from its second difference i″ (:func:`second_difference`)
        and undo the known factor exactly: S_ii = S_i″i″/|D2|², S_io = S_i″o/D2. In
        expectation this is the plain estimate; but the window then averages T = H/D2, which
        is nearly flat, instead of H ≈ −(2πf)² T, which is not, so the leakage bias of H at the
        band's lower edge drops from ≈ 7σ²/f² (σ² = 1/(3·segment²), Hann) to well under 0.1 %.
    """

    nperseg: int | None = None
    overlap: float = 0.5
    window: str = "hann"
    detrend: str | bool = "constant"
    prewhiten: bool = True


def welch_parameters(spectra) -> dict:
    """The Welch settings a set of spectra (single- or multi-channel) was estimated with."""
    return {"nperseg": spectra.nperseg, "noverlap": spectra.noverlap,
            "n_segments": spectra.n_segments, "window": spectra.window,
            "detrend": spectra.detrend, "prewhiten": spectra.prewhiten, "fs": spectra.fs}


@dataclass(frozen=True)
class Spectra:
    """Averaged one-sided auto- and cross-spectral densities of a drive i and output o.

    ``s_ii`` in i_units²/Hz, ``s_oo`` in o_units²/Hz, ``s_io`` = <I* O> in i_units·o_units/Hz.
    """

    frequency: np.ndarray
    s_ii: np.ndarray
    s_oo: np.ndarray
    s_io: np.ndarray
    fs: float
    nperseg: int
    noverlap: int
    n_segments: int
    window: str
    detrend: str | bool
    input_units: str
    output_units: str
    prewhiten: bool = False

    def parameters(self) -> dict:
        return welch_parameters(self)


@dataclass(frozen=True)
class Impedance:
    """An identified forward FRF and its regularised inverse on one frequency grid.

    Parameters
    ----------
    frequency : ndarray
        Hz, the rfft grid ``k fs / nperseg``.
    H : ndarray, complex
        Drive (m) → table acceleration (m/s²), (m/s²)/m, by ``method``.
    H_inv_raw : ndarray, complex
        Unregularised inverse, m/(m/s²); for ``h1`` exactly S_ii/S_io (Eq. 32).
    H_inv : ndarray, complex
        ``weight · H_inv_raw``, what the inverse filter is made from.
    coherence : ndarray
        Ordinary coherence γ², 0..1.
    weight : ndarray
        Regularisation weight w(f), 0..1 (:func:`regularize`).
    band : tuple of float
        (lo, hi), Hz, where the inverse is trusted.
    method : str
        ``h1`` | ``h2`` | ``hv``.
    coherence_min : float
        γ² below which H⁻¹ is Tikhonov-weighted.
    spectra : Spectra or None
        The spectra it came from (None after :func:`.impedance_merge.merge`).
    fs : float
        Data rate of the drive and response, Hz.
    """

    frequency: np.ndarray
    H: np.ndarray
    H_inv_raw: np.ndarray
    H_inv: np.ndarray
    coherence: np.ndarray
    weight: np.ndarray
    band: tuple[float, float]
    method: str
    coherence_min: float
    spectra: Spectra | None
    fs: float
    meta: dict = field(default_factory=dict)

    def in_band(self) -> np.ndarray:
        """Boolean mask of grid frequencies inside ``band``."""
        return (self.frequency >= self.band[0]) & (self.frequency <= self.band[1])

    def frf(self, input: str = "drive", output: str = "acceleration") -> Frf:
        """H as the (f × 1 × 1) :class:`~shaketest.signals.frf.Frf` (its coherence both ways)."""
        units = (self.spectra.input_units, self.spectra.output_units) if self.spectra else (
            "m", "m/s^2")
        return Frf.siso(self.frequency, self.H, self.coherence, input, output, *units,
                        fs=self.fs, meta=self.meta)

    def summary(self) -> dict:
        """Band, mean and worst in-band coherence (and where), plain floats."""
        m = self.in_band()
        coh = self.coherence[m]
        i = int(np.argmin(coh))
        return {"band_hz": list(self.band), "method": self.method,
                "mean_coherence": float(coh.mean()), "min_coherence": float(coh[i]),
                "worst_frequency_hz": float(self.frequency[m][i]),
                "fraction_regularized": float(np.mean(self.weight[m] < 1.0)),
                "n_frequencies": int(m.sum())}


def default_nperseg(fs: float, band: tuple[float, float], npts: int, cycles: float = 2.0) -> int:
    """Segment length, samples: the power of two ≥ ``cycles · fs / lo``, capped at ``npts``.

    Raises
    ------
    InputError
        If the record cannot hold one segment of 2 cycles of the lower band edge.
    """
    want = int(2 ** np.ceil(np.log2(cycles * fs / band[0])))
    n = want
    while n > npts:
        n //= 2
    if n < 2.0 * fs / band[0]:
        raise InputError(f"record of {npts / fs:.3g} s is too short to identify down to "
                         f"{band[0]:g} Hz (a segment needs ≥ {2.0 / band[0]:.3g} s); lengthen "
                         "--duration or raise the band's lower edge")
    return n


def cross_spectra(drive: Trace, response: Trace, band: tuple[float, float],
                  config: SpectraConfig = SpectraConfig()) -> Spectra:
    """Averaged spectra S_ii, S_oo, S_io of ``drive`` → ``response`` (Welch's method).

    ``S_io = scipy.signal.csd(drive, response)`` = <I* O>, so H1 = S_io/S_ii (each signal
    transformed once: :class:`shaketest.signals.welch.Segments`).

    Raises
    ------
    InputError
        On mismatched rates or lengths, non-finite samples or a record too short for the band.
    """
    from ..signals.welch import Segments

    if not np.isclose(drive.fs, response.fs):
        raise InputError(f"drive at {drive.fs} Hz and response at {response.fs} Hz differ")
    if drive.npts != response.npts:
        raise InputError(f"drive has {drive.npts} samples, response {response.npts}")
    for t in (drive, response):
        if not np.all(np.isfinite(t.data)):
            raise InputError(f"{t.name or 'signal'} contains NaN or inf samples")
    if config.nperseg is None:
        nperseg = default_nperseg(drive.fs, band, drive.npts)
    else:  # 0 is a bad segment, not the default
        nperseg = numbers.nperseg(config.nperseg, "nperseg")
    if nperseg > drive.npts:
        raise InputError(f"nperseg {nperseg} exceeds the record's {drive.npts} samples")
    noverlap = int(round(config.overlap * nperseg))
    # each signal transformed once, the spectra those of welch and csd (signals/welch.py)
    segments = Segments(drive.fs, nperseg, noverlap, config.window, config.detrend)
    f = segments.frequencies
    s_response, s_drive = segments.transform(response.data), segments.transform(drive.data)
    s_oo, s_ii = segments.auto(s_response), segments.auto(s_drive)
    s_io = segments.cross(s_drive, s_response)
    if config.prewhiten:
        s_d2 = segments.transform(second_difference(drive).data)
        s_dd, s_do = segments.auto(s_d2), segments.cross(s_d2, s_response)
        g = second_difference_response(f, drive.fs)
        nz = g != 0  # every bin but DC, which keeps the plain estimate
        s_ii[nz] = s_dd[nz] / g[nz] ** 2
        s_io[nz] = s_do[nz] / g[nz]
    n_seg = 1 + (drive.npts - nperseg) // (nperseg - noverlap)
    return Spectra(f, s_ii, s_oo, s_io, float(drive.fs), nperseg, noverlap, n_seg,
                   config.window, config.detrend, drive.units, response.units,
                   config.prewhiten)


def second_difference(x: Trace) -> Trace:
    """(x[n+1] − 2x[n] + x[n−1]) fs², zeros outside the record (units/s²)."""
    y = np.convolve(x.data, [1.0, -2.0, 1.0], mode="same") * x.fs ** 2
    return x.processed("second difference", y, units=f"{x.units}/s^2", name=f"{x.name}''")


def second_difference_response(frequency: np.ndarray, fs: float) -> np.ndarray:
    """FRF of :func:`second_difference`: D2(f) = −4 fs² sin²(πf/fs) (real, zero-phase), 1/s²."""
    return -4.0 * fs ** 2 * np.sin(np.pi * np.asarray(frequency, dtype=float) / fs) ** 2


def coherence(spectra: Spectra) -> np.ndarray:
    """Ordinary coherence γ² = |S_io|² / (S_ii S_oo), 0..1 (0 where a spectrum is 0)."""
    den = spectra.s_ii * spectra.s_oo
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(den > 0, np.abs(spectra.s_io) ** 2 / den, 0.0)
    return np.clip(g, 0.0, 1.0)


def _safe_div(num, den):
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / den
    return np.where(np.isfinite(out), out, 0.0)


def forward_frf(spectra: Spectra, method: str = IDENTIFY_METHOD) -> np.ndarray:
    """Forward FRF, output/input units (here (m/s²)/m).

    ``h1``: S_io/S_ii (unbiased by output noise); ``h2``: S_oo/S_oi with S_oi = conj(S_io)
    (unbiased by input noise); ``hv``: the total-least-squares Hv estimator with noise-ratio
    scale κ = S_oo/S_ii, which reduces to |H| = sqrt(|H1| |H2|) with the phase of S_io (its
    bias is split between input and output noise). Bins with a zero spectrum give 0.
    """
    s_ii, s_oo, s_io = spectra.s_ii, spectra.s_oo, spectra.s_io
    if method == "h1":
        return _safe_div(s_io, s_ii)
    if method == "h2":
        return _safe_div(s_oo, np.conj(s_io))
    if method == "hv":
        return np.sqrt(_safe_div(s_oo, s_ii)) * np.exp(1j * np.angle(s_io))
    raise InputError(f"unknown FRF method {method!r} (choose {', '.join(METHODS)})")


def inverse_frf(spectra: Spectra, method: str = IDENTIFY_METHOD) -> np.ndarray:
    """Unregularised inverse FRF, input/output units (m/(m/s²)).

    ``h1``: H⁻¹ = S_ii/S_io, exactly the paper's Eq. 32; ``h2``: S_oi/S_oo; ``hv``: 1/Hv.
    Bins with a zero cross-spectrum give 0.
    """
    s_ii, s_oo, s_io = spectra.s_ii, spectra.s_oo, spectra.s_io
    if method == "h1":
        return _safe_div(s_ii, s_io)
    if method == "h2":
        return _safe_div(np.conj(s_io), s_oo)
    if method == "hv":
        return _safe_div(1.0, forward_frf(spectra, "hv"))
    raise InputError(f"unknown FRF method {method!r} (choose {', '.join(METHODS)})")


def impedance_from_spectra(spectra: Spectra, band: tuple[float, float],
                           method: str = IDENTIFY_METHOD,
                           coherence_min: float = COHERENCE_MIN) -> Impedance:
    """H, H⁻¹ (Eq. 32 for ``h1``), coherence and regularisation from averaged spectra.

    Raises
    ------
    InputError
        If a spectrum holds NaN/inf or the drive has no power in the band.
    """
    if method not in METHODS:
        raise InputError(f"unknown FRF method {method!r} (choose {', '.join(METHODS)})")
    for name in ("s_ii", "s_oo", "s_io"):
        if not np.all(np.isfinite(getattr(spectra, name))):
            raise InputError(f"spectrum {name.upper()} contains NaN or inf; check the drive "
                             "and response for invalid samples")
    band = check_band(band, spectra.fs)
    f = spectra.frequency
    inb = (f >= band[0]) & (f <= band[1])
    if not inb.any():
        raise InputError(f"band {band[0]:g}–{band[1]:g} Hz holds no frequency of the "
                         f"{spectra.fs / spectra.nperseg:.3g} Hz grid; widen --band")
    if np.any(spectra.s_ii[inb] <= 0) or np.any(spectra.s_io[inb] == 0):
        raise InputError("the drive has no power somewhere in the band; re-run the pretest "
                         "with a band-limited noise covering --band")
    coh = coherence(spectra)
    H = forward_frf(spectra, method)
    H_inv_raw = inverse_frf(spectra, method)
    H_inv, w = regularize(H_inv_raw, f, coh, band, coherence_min)
    return Impedance(f, H, H_inv_raw, H_inv, coh, w, band, method, coherence_min, spectra,
                     spectra.fs)


def identify(drive: Trace, response: Trace, band: tuple[float, float],
             method: str = IDENTIFY_METHOD, config: SpectraConfig = SpectraConfig(),
             coherence_min: float = COHERENCE_MIN) -> Impedance:
    """Identify the impedance from a drive (m) and the table acceleration (m/s²) (Eq. 32).

    Parameters
    ----------
    drive : Trace
        Displacement command, m.
    response : Trace
        Measured table acceleration, m/s², same rate and length.
    band : (float, float)
        Hz, where H⁻¹ is trusted; outside it H⁻¹ is tapered to 0 (:func:`regularize`).
    method : {"h1", "h2", "hv"}
        FRF estimator; ``h1`` gives H⁻¹ = S_ii/S_io (Eq. 32).
    config : SpectraConfig
        Welch parameters.
    coherence_min : float
        γ² below which H⁻¹ is Tikhonov-weighted.
    """
    spectra = cross_spectra(drive, response, band, config)
    return impedance_from_spectra(spectra, band, method, coherence_min)


from ..callable_module import make_callable  # noqa: E402  (docs/api.md)

make_callable(__name__, "shaketest.chain.identify:identify")
