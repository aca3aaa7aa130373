"""Identification of the table's impedance from drives and responses (paper Step 1, Eq. 32).

The forward frequency response H runs from the drive (displacement command, m) to the table
acceleration (m/s²); its inverse H⁻¹ maps a reference acceleration straight to a drive. With
averaged (Welch) spectra of drive i and output o (:mod:`.spectra`),

    S_ii = <|I|²>,  S_oo = <|O|²>,  S_io = <I* O>          (one-sided densities)
    H1 = S_io / S_ii,   H⁻¹ = S_ii / S_io                    (Eq. 32, the default)
    H2 = S_oo / S_oi,   Hv = sqrt(H1 H2)                      (options)
    γ² = |S_io|² / (S_ii S_oo)                               (ordinary coherence)

H⁻¹ is regularised, never inverted blindly: it is multiplied by a weight
w(f) = w_band(f) · w_coh(f) in [0, 1], equal to exactly 1 in the band where γ² ≥ γ²_min, so
there H⁻¹ is Eq. 32 to the bit (see :func:`regularize`).

A table of several DOF is the same estimate on matrices (docs/theory.md §4.1): drives x
(inputs) and responses y (outputs), H1 = G_yx G_xx⁻¹ (f × outputs × inputs), the multiple
coherence of each output, the condition number, and the Tikhonov pseudo-inverse H⁺
(:func:`.regularize.tikhonov_inverse`): :func:`identify_mimo`. With one drive and one response
it is :func:`identify` itself, so the 1 × 1 result is the single-axis one bit for bit.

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

from ..defaults import IDENTIFY_METHOD
from ..errors import InputError
from ..signals.frf import Frf
from ..signals.trace import Trace
from .regularize import (  # noqa: F401  (re-exported: the regularisation belongs to H⁻¹)
    COHERENCE_MIN,
    CONDITION_MAX,
    TAPER_ABOVE,
    TAPER_BELOW,
    band_weight,
    check_band,
    coherence_weight,
    regularize,
    tikhonov_inverse,
    tikhonov_lambda,
)
from .spectra import (  # noqa: F401  (re-exported: the spectra an identification is made of)
    MimoSpectra,
    Spectra,
    SpectraConfig,
    cross_spectra,
    cross_spectral_matrices,
    default_nperseg,
    require_enough_segments,
    second_difference,
    second_difference_response,
    welch_parameters,
)

METHODS = ("h1", "h2", "hv")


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


@dataclass(frozen=True)
class MimoImpedance:
    """An identified FRF matrix and its regularised pseudo-inverse on one frequency grid.

    Parameters
    ----------
    frf : Frf
        H (f × outputs × inputs) with coherences and condition number.
    inverse : Frf
        H⁺ (f × inputs × outputs), regularised and band-tapered: what the matrix FIR is made
        of. Its inputs are ``frf``'s outputs (the reference channels), its outputs the drives.
    inverse_raw : ndarray, complex
        The unregularised pseudo-inverse pinv(H), (f × inputs × outputs).
    lam : ndarray
        Tikhonov λ(f), in (output/input units)² (0 where H⁺ = pinv(H) in the band).
    band : (float, float)
        Hz.
    coherence_min, condition_max : float
        The regularisation's thresholds (:func:`.regularize.tikhonov_lambda`).
    fs : float
        Data rate, Hz.
    spectra : MimoSpectra or None
        The spectra it came from (None for the 1×1 case, whose spectra are ``siso``'s).
    siso : Impedance or None
        The single-axis impedance the 1×1 case was made from, bit for bit.
    """

    frf: Frf
    inverse: Frf
    inverse_raw: np.ndarray
    lam: np.ndarray
    band: tuple[float, float]
    coherence_min: float
    condition_max: float
    fs: float
    spectra: MimoSpectra | None = None
    siso: Impedance | None = None

    @property
    def frequency(self) -> np.ndarray:
        return self.frf.frequency

    @property
    def H_inv(self) -> np.ndarray:
        """H⁺, (f × inputs × outputs)."""
        return self.inverse.H

    def in_band(self) -> np.ndarray:
        return self.frf.in_band(self.band)

    @classmethod
    def from_impedance(cls, imp: Impedance, input: str = "drive",
                       output: str = "acceleration") -> MimoImpedance:
        """The 1×1 case of a single-axis impedance (H, H⁻¹ and coherence unchanged)."""
        frf = imp.frf(input, output)
        inverse = Frf(frf.frequency, imp.H_inv[:, None, None], frf.outputs, frf.inputs,
                      frf.output_units, frf.input_units, fs=imp.fs)
        h2 = np.abs(imp.H) ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(imp.coherence > 0, h2 * np.maximum(
                imp.coherence_min / imp.coherence - 1.0, 0.0), np.inf)
        return cls(frf, inverse, imp.H_inv_raw[:, None, None], lam, imp.band,
                   imp.coherence_min, np.inf, imp.fs, None, imp)


def h1_matrix(spectra: MimoSpectra) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H1, multiple coherence, ordinary coherence) of the spectra.

    H1 = G_yx G_xx⁻¹ (f × outputs × inputs; a pseudo-inverse where G_xx is singular, e.g. at
    DC); γ²_o = Re Σ_i H_oi conj(G_yx)_oi / (G_yy)_oo; γ²_oi = |G_yx,oi|²/(G_xx,ii G_yy,oo).
    Coherences are clipped to 0..1 and 0 where a spectrum is 0. For 1 × 1 spectra H1 is
    S_io/S_ii and both coherences the ordinary γ² of :func:`coherence`, to rounding.
    """
    H = spectra.G_yx @ np.linalg.pinv(spectra.G_xx, rcond=1e-12, hermitian=True)
    s_xx = np.real(np.diagonal(spectra.G_xx, axis1=1, axis2=2))  # (f, inputs)
    s_yy = np.real(np.diagonal(spectra.G_yy, axis1=1, axis2=2))  # (f, outputs)
    explained = np.real(np.sum(H * np.conj(spectra.G_yx), axis=2))
    den = s_yy[:, :, None] * s_xx[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        multiple = np.where(s_yy > 0, explained / s_yy, 0.0)
        ordinary = np.where(den > 0, np.abs(spectra.G_yx) ** 2 / den, 0.0)
    return H, np.clip(multiple, 0.0, 1.0), np.clip(ordinary, 0.0, 1.0)


def condition_number(H: np.ndarray) -> np.ndarray:
    """σ_max/σ_min of each H[f] (2-norm), inf where H[f] is rank-deficient."""
    s = np.linalg.svd(H, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)


def identify_mimo(drive: Trace, response: Trace, band: tuple[float, float],
                  config: SpectraConfig = SpectraConfig(),
                  coherence_min: float = COHERENCE_MIN,
                  condition_max: float = CONDITION_MAX) -> MimoImpedance:
    """Identify the FRF matrix from drives (n × inputs, m) and responses (n × outputs).

    With one drive and one response channel this is :func:`identify` (``h1``), bit for bit
    (:meth:`MimoImpedance.from_impedance`).

    Raises
    ------
    InputError
        On mismatched traces, a record too short for the band, or a drive without power in it.
    """
    if drive.n_channels == 1 and response.n_channels == 1:
        imp = identify(drive.channel(0), response.channel(0), band, "h1", config,
                       coherence_min)
        return MimoImpedance.from_impedance(imp, drive.channels[0], response.channels[0])
    spectra = cross_spectral_matrices(drive, response, band, config)
    band = check_band(band, spectra.fs)
    f = spectra.frequency
    inb = (f >= band[0]) & (f <= band[1])
    s_xx = np.real(np.diagonal(spectra.G_xx, axis1=1, axis2=2))
    if not inb.any() or np.any(s_xx[inb] <= 0):
        raise InputError("a drive channel has no power somewhere in the band; re-run the "
                         "pretest with band-limited noise on every input covering --band")
    H, multiple, ordinary = h1_matrix(spectra)
    frf = Frf(f, H, drive.channels, response.channels, drive.channel_units,
              response.channel_units, multiple, ordinary, condition_number(H), spectra.fs)
    lam = tikhonov_lambda(H, multiple, coherence_min, condition_max)
    inverse = Frf(f, tikhonov_inverse(H, lam, f, band), frf.outputs, frf.inputs,
                  frf.output_units, frf.input_units, fs=spectra.fs)
    raw = np.linalg.pinv(H, rcond=1e-12)
    return MimoImpedance(frf, inverse, raw, lam, band, coherence_min, condition_max,
                         spectra.fs, spectra)


from ..callable_module import make_callable  # noqa: E402  (docs/api.md)

make_callable(__name__, "shaketest.chain.identify:identify")
