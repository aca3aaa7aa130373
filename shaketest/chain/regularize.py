"""Regularisation of the inverse FRF H⁻¹ (used by :mod:`shaketest.chain.identify`).

H⁻¹ is never inverted blindly. It is multiplied by a weight w(f) = w_band(f) · w_coh(f) in
[0, 1]: a raised-cosine taper outside the identification band, and a Tikhonov weighting where
the ordinary coherence γ² is below γ²_min. Where w = 1 the inverse is left bit for bit as
estimated (Eq. 32 for the default estimator). An FRF matrix (f × outputs × inputs) gets the
same band taper and the Tikhonov pseudo-inverse H⁺ = (HᴴH + λI)⁻¹Hᴴ, with λ(f) from the
coherence and the condition number (:func:`tikhonov_lambda`, docs/theory.md §4.1); for a 1 × 1
H that is the scalar rule above.
"""

from __future__ import annotations

import numpy as np

from ..defaults import REGULARIZE_COHERENCE_MIN as COHERENCE_MIN
from ..defaults import REGULARIZE_CONDITION_MAX as CONDITION_MAX
from ..errors import InputError

#: band taper: raised cosine from the band edge to lo/2 below and 1.5·hi above
TAPER_BELOW, TAPER_ABOVE = 0.5, 1.5


def raised_cosine(x: np.ndarray) -> np.ndarray:
    """0 for x ≤ 0, 1 for x ≥ 1, (1 − cos πx)/2 between."""
    x = np.clip(x, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def band_weight(frequency: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """1 on [lo, hi], raised-cosine to 0 at lo·TAPER_BELOW and hi·TAPER_ABOVE, 0 beyond."""
    lo, hi = band
    f = np.asarray(frequency, dtype=float)
    below = raised_cosine((f - lo * TAPER_BELOW) / (lo * (1.0 - TAPER_BELOW)))
    above = raised_cosine((hi * TAPER_ABOVE - f) / (hi * (TAPER_ABOVE - 1.0)))
    return np.where(f < lo, below, np.where(f > hi, above, 1.0))


def coherence_weight(coh: np.ndarray, coherence_min: float = COHERENCE_MIN) -> np.ndarray:
    """Tikhonov weight |H|²/(|H|² + λ) with λ = |H|² (γ²_min/γ² − 1)₊, i.e. min(1, γ²/γ²_min)."""
    return np.minimum(1.0, np.asarray(coh, dtype=float) / coherence_min)


def regularize(H_inv_raw: np.ndarray, frequency: np.ndarray, coh: np.ndarray,
               band: tuple[float, float], coherence_min: float = COHERENCE_MIN) -> tuple:
    """Regularised inverse H⁻¹ = w · H⁻¹_raw and the weight w, 0..1.

    w = w_band · w_coh. ``w_band`` (:func:`band_weight`) is 1 in the band and a raised cosine
    down to 0 over [lo/2, lo] and [hi, 1.5 hi]. ``w_coh`` is the Tikhonov weighting
    H⁻¹_reg = conj(H)/(|H|² + λ) with λ(f) = |H|² (γ²_min/γ² − 1) where γ² < γ²_min (else 0),
    which equals H⁻¹_raw · min(1, γ²/γ²_min): the inverse shrinks toward 0 in proportion to how
    little of the output the drive explains. Where w = 1, H⁻¹ is H⁻¹_raw bit for bit.

    Returns
    -------
    (H_inv, weight) : tuple of ndarray
    """
    w = band_weight(frequency, band) * coherence_weight(coh, coherence_min)
    return w * H_inv_raw, w


def check_band(band: tuple[float, float], fs: float) -> tuple[float, float]:
    """Refuse a band that is empty, non-positive or whose upper taper passes Nyquist."""
    lo, hi = float(band[0]), float(band[1])
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
        raise InputError(f"--band {lo:g} {hi:g}: need 0 < LO < HI (Hz)")
    if hi * TAPER_ABOVE >= fs / 2.0:
        raise InputError(f"--band {lo:g} {hi:g}: upper edge {hi:g} Hz needs a data rate above "
                         f"{2 * TAPER_ABOVE * hi:g} Hz but the table runs at {fs:g} Hz; "
                         f"use HI below {fs / (2 * TAPER_ABOVE):.4g} Hz")
    return lo, hi


def tikhonov_lambda(H: np.ndarray, coherence: np.ndarray, coherence_min: float = COHERENCE_MIN,
                    condition_max: float = CONDITION_MAX) -> np.ndarray:
    """λ(f) = max(λ_coh, λ_cond) of H⁺ = (HᴴH + λI)⁻¹Hᴴ (docs/theory.md §4.1).

    ``H`` is (f × outputs × inputs), ``coherence`` the outputs' multiple coherence (f ×
    outputs). λ_coh = σ_max² (γ²_min/γ²_w − 1)₊ with γ²_w the worst multiple coherence of the
    outputs (the single-axis rule when H is 1×1: H⁺ = H⁻¹ · min(1, γ²/γ²_min)); λ_cond =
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

    ``w_band`` is the scalar band taper (:func:`band_weight`). With λ = 0 it is the
    Moore–Penrose pseudo-inverse of H.
    """
    Hh = np.conj(np.swapaxes(H, 1, 2))
    finite = np.isfinite(lam)
    eye = np.eye(H.shape[2])
    gram = Hh @ H + np.where(finite, lam, 0.0)[:, None, None] * eye
    out = np.linalg.pinv(gram, rcond=1e-12, hermitian=True) @ Hh
    out[~finite] = 0.0
    return out * band_weight(frequency, band)[:, None, None]
