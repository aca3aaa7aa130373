"""MIMO identification: the H1 matrix from Welch cross-spectral matrices, and its inverse H⁺.

With the drive vector x (inputs) and the response vector y (outputs) of a pretest, and their
averaged one-sided cross-spectral matrices (docs/theory.md, "MIMO identification")

    G_xx = <X Xᴴ>  (inputs × inputs),  G_yx = <Y Xᴴ>  (outputs × inputs),  G_yy = <Y Yᴴ>
    H1 = G_yx G_xx⁻¹                                  (per frequency)
    γ²_o = (G_yx G_xx⁻¹ G_yxᴴ)_oo / (G_yy)_oo         (multiple coherence of output o)
    γ²_oi = |(G_yx)_oi|² / ((G_xx)_ii (G_yy)_oo)       (ordinary coherence of a pair)
    κ = σ_max(H) / σ_min(H)                           (condition number)

and the regularised inverse is the Tikhonov pseudo-inverse H⁺ = (HᴴH + λI)⁻¹Hᴴ, times the
band taper, with λ(f) from the coherence and the condition number (:func:`tikhonov_inverse`).

With one input and one output every function here reduces to the single-axis identification:
:func:`identify_mimo` then calls :func:`shaketest.chain.identify.identify` itself, so the 1×1
result is the single-axis one bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..signals.frf import Frf
from ..signals.trace import Trace
from .identify import (
    COHERENCE_MIN,
    Impedance,
    SpectraConfig,
    default_nperseg,
    identify,
    second_difference,
    second_difference_response,
    welch_parameters,
)
from .regularize import band_weight, check_band

#: condition number of H above which H⁺ is Tikhonov-regularised (docs/theory.md)
CONDITION_MAX = 100.0


@dataclass(frozen=True)
class MimoSpectra:
    """Averaged one-sided cross-spectral matrices, per frequency.

    ``G_xx`` (f × inputs × inputs), ``G_yx`` (f × outputs × inputs), ``G_yy``
    (f × outputs × outputs); element [a, b] is <A_a B_b*> (so G_yx[o, i] = csd(x_i, y_o)).
    """

    frequency: np.ndarray
    G_xx: np.ndarray
    G_yx: np.ndarray
    G_yy: np.ndarray
    fs: float
    nperseg: int
    noverlap: int
    n_segments: int
    window: str
    detrend: str | bool
    prewhiten: bool

    def parameters(self) -> dict:
        return welch_parameters(self)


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
        The regularisation's thresholds (:func:`tikhonov_inverse`).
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


def _check_pair(drive: Trace, response: Trace) -> None:
    if not np.isclose(drive.fs, response.fs):
        raise InputError(f"drive at {drive.fs} Hz and response at {response.fs} Hz differ")
    if drive.npts != response.npts:
        raise InputError(f"drive has {drive.npts} samples, response {response.npts}")
    for t in (drive, response):
        if not np.all(np.isfinite(t.data)):
            raise InputError(f"{t.name or 'signal'} contains NaN or inf samples")


def _csd_matrix(a: np.ndarray, b: np.ndarray, kw: dict, hermitian: bool) -> tuple:
    """(f, G) with G[:, p, q] = csd(b_q, a_p) = <A_p B_q*> for columns of a and b."""
    from scipy import signal

    n_a, n_b = a.shape[1], b.shape[1]
    G = None
    for p in range(n_a):
        for q in range(n_b):
            if hermitian and q < p:
                continue
            f, g = signal.csd(b[:, q], a[:, p], **kw)
            if G is None:
                G = np.zeros((f.size, n_a, n_b), dtype=complex)
            G[:, p, q] = g
            if hermitian:
                G[:, q, p] = np.conj(g)
    return f, G


def require_enough_segments(npts: int, fs: float, band: tuple[float, float], n_inputs: int,
                            config: SpectraConfig = SpectraConfig()) -> None:
    """Refuse a pretest too short for H1 of ``n_inputs`` DOF (docs/multiaxis.md §9.6).

    G_xx is a sum of one rank-1 term per Welch segment, so with fewer segments than inputs it
    is singular and H1 = G_yx G_xx⁺ is the regulariser's, not the table's.

    Raises
    ------
    InputError
        Naming the pretest's length, its segments and the length it needs.
    """
    nperseg = config.nperseg or default_nperseg(fs, band, npts)
    step = nperseg - int(round(config.overlap * nperseg))
    n_seg = 1 + (npts - nperseg) // step if npts >= nperseg else 0
    if n_seg < n_inputs:
        need = (nperseg + (n_inputs - 1) * step) / fs
        raise InputError(f"pretest: {npts / fs:.3g} s gives {n_seg} spectral segments of "
                         f"{nperseg / fs:.3g} s, fewer than the {n_inputs} DOF it identifies "
                         f"(G_xx would be singular); lengthen the pretest (duration) to at "
                         f"least {need:.3g} s")


def cross_spectral_matrices(drive: Trace, response: Trace, band: tuple[float, float],
                            config: SpectraConfig = SpectraConfig()) -> MimoSpectra:
    """G_xx, G_yx, G_yy of ``drive`` (n × inputs) → ``response`` (n × outputs), Welch.

    The segment, window, overlap and prewhitening of :class:`SpectraConfig` are those of the
    single-axis :func:`shaketest.chain.identify.cross_spectra`: with prewhitening the drive's
    spectra are estimated from its second difference and the known factor D2(f) (real) undone,
    G_xx = G_x″x″/D2², G_yx = G_yx″/D2, except at DC.

    Raises
    ------
    InputError
        On mismatched rates or lengths, non-finite samples or a record too short for the band.
    """
    _check_pair(drive, response)
    require_enough_segments(drive.npts, drive.fs, band, drive.n_channels, config)
    nperseg = config.nperseg or default_nperseg(drive.fs, band, drive.npts)
    if nperseg < 16 or nperseg % 2 or nperseg > drive.npts:
        raise InputError(f"nperseg {nperseg}: need an even segment of at least 16 samples, "
                         f"at most the record's {drive.npts}")
    noverlap = int(round(config.overlap * nperseg))
    kw = dict(fs=drive.fs, window=config.window, nperseg=nperseg, noverlap=noverlap,
              detrend=config.detrend)
    x, y = drive.as_2d(), response.as_2d()
    f, G_xx = _csd_matrix(x, x, kw, hermitian=True)
    _, G_yx = _csd_matrix(y, x, kw, hermitian=False)
    _, G_yy = _csd_matrix(y, y, kw, hermitian=True)
    if config.prewhiten:
        xw = np.column_stack([second_difference(drive.channel(k)).data
                              for k in range(drive.n_channels)])
        _, W_xx = _csd_matrix(xw, xw, kw, hermitian=True)
        _, W_yx = _csd_matrix(y, xw, kw, hermitian=False)
        g = second_difference_response(f, drive.fs)
        nz = g != 0
        G_xx[nz] = W_xx[nz] / (g[nz] ** 2)[:, None, None]
        G_yx[nz] = W_yx[nz] / g[nz][:, None, None]
    n_seg = 1 + (drive.npts - nperseg) // (nperseg - noverlap)
    return MimoSpectra(f, G_xx, G_yx, G_yy, float(drive.fs), nperseg, noverlap, n_seg,
                       config.window, config.detrend, config.prewhiten)


def h1_matrix(spectra: MimoSpectra) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H1, multiple coherence, ordinary coherence) of the spectra.

    H1 = G_yx G_xx⁻¹ (f × outputs × inputs; a pseudo-inverse where G_xx is singular, e.g. at
    DC); γ²_o = Re Σ_i H_oi conj(G_yx)_oi / (G_yy)_oo; γ²_oi = |G_yx,oi|²/(G_xx,ii G_yy,oo).
    Coherences are clipped to 0..1 and 0 where a spectrum is 0.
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


def tikhonov_lambda(H: np.ndarray, coherence: np.ndarray, coherence_min: float = COHERENCE_MIN,
                    condition_max: float = CONDITION_MAX) -> np.ndarray:
    """λ(f) = max(λ_coh, λ_cond) of H⁺ = (HᴴH + λI)⁻¹Hᴴ (docs/theory.md).

    λ_coh = σ_max² (γ²_min/γ²_w − 1)₊ with γ²_w the worst multiple coherence of the outputs
    (the single-axis rule when H is 1×1: H⁺ = H⁻¹ · min(1, γ²/γ²_min)); λ_cond =
    (σ_max²/κ_max² − σ_min²)₊, which keeps the weakest direction's gain σ_min/(σ_min² + λ) of
    H⁺ at most κ_max²·σ_min/σ_max² when κ > κ_max. λ = inf where γ²_w = 0 (H⁺ = 0 there).
    """
    s = np.linalg.svd(H, compute_uv=False)
    smax2, smin2 = s[:, 0] ** 2, s[:, -1] ** 2
    worst = np.min(coherence, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_coh = np.where(worst > 0, smax2 * np.maximum(coherence_min / worst - 1.0, 0.0),
                           np.inf)
    lam_cond = np.maximum(smax2 / condition_max ** 2 - smin2, 0.0)
    return np.maximum(lam_coh, lam_cond)


def tikhonov_inverse(H: np.ndarray, lam: np.ndarray, frequency: np.ndarray,
                     band: tuple[float, float]) -> np.ndarray:
    """H⁺ = w_band (HᴴH + λI)⁻¹Hᴴ per frequency, (f × inputs × outputs); 0 where λ = inf.

    ``w_band`` is the single-axis band taper (:func:`shaketest.chain.regularize.band_weight`).
    With λ = 0 it is the Moore–Penrose pseudo-inverse of H.
    """
    Hh = np.conj(np.swapaxes(H, 1, 2))
    finite = np.isfinite(lam)
    eye = np.eye(H.shape[2])
    gram = Hh @ H + np.where(finite, lam, 0.0)[:, None, None] * eye
    out = np.linalg.pinv(gram, rcond=1e-12, hermitian=True) @ Hh
    out[~finite] = 0.0
    return out * band_weight(frequency, band)[:, None, None]


def identify_mimo(drive: Trace, response: Trace, band: tuple[float, float],
                  config: SpectraConfig = SpectraConfig(),
                  coherence_min: float = COHERENCE_MIN,
                  condition_max: float = CONDITION_MAX) -> MimoImpedance:
    """Identify the FRF matrix from drives (n × inputs, m) and responses (n × outputs).

    With one drive and one response channel this is
    :func:`shaketest.chain.identify.identify` (``h1``), bit for bit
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
