"""H⁻¹ carried onto a finer frequency grid, for an inverse FIR longer than its identification.

:func:`shaketest.chain.invert.design_inverse` needs H⁻¹ on the rfft grid of its FIR's length;
when the FIR is longer than the identification's segments, :func:`refine_inverse` interpolates
H⁻¹ onto the finer grid, exactly for the power laws that dominate it (docs/theory.md §5).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .regularize import band_weight


def _loglog_interp(f_new: np.ndarray, f: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Complex interpolation: log|z| linear in log f (exact for power laws), phase in f."""
    mag = np.abs(z)
    phase = np.interp(f_new, f, np.unwrap(np.angle(z)))
    lin = np.interp(f_new, f, mag)
    k = np.clip(np.searchsorted(f, f_new, side="right") - 1, 0, f.size - 2)
    m0, m1, f0, f1 = mag[k], mag[k + 1], f[k], f[k + 1]
    ok = (m0 > 0) & (m1 > 0) & (f0 > 0) & (f_new > 0)
    safe = np.where(ok, 1.0, 0.0)
    t = np.log(np.where(ok, f_new, 2.0) / np.where(ok, f0, 1.0)) / np.log(
        np.where(ok, f1, 2.0) / np.where(ok, f0, 1.0))
    logmag = np.log(np.where(ok, m0, 1.0)) + t * np.log(np.where(ok, m1, 1.0) /
                                                         np.where(ok, m0, 1.0))
    return np.where(ok, np.exp(logmag * safe), lin) * np.exp(1j * phase)


def refine_inverse(frequency: np.ndarray, H_inv: np.ndarray, fs: float,
                   band: tuple[float, float], nfft: int) -> np.ndarray:
    """``H_inv`` on the finer rfft grid k·fs/nfft.

    The band taper w_band (:func:`shaketest.chain.regularize.band_weight`) is divided out, the rest
    q = H⁻¹/w_band (continued into the stop bands as the power law of its two outermost pass
    bins) is interpolated with log|q| linear
    in log f, exact for power laws such as the double integration H⁻¹ ≈ −1/(2πf)² that
    dominates the low band (a linear interpolation would be off by several % there), and
    its unwrapped phase linearly in f; w_band is then evaluated on the fine grid. On the
    original grid points the result equals ``H_inv`` (to rounding).
    """
    f_old = np.asarray(frequency, dtype=float)
    w_old = band_weight(f_old, band)
    pas = np.flatnonzero(w_old > 0)
    if pas.size == 0:
        raise InputError(f"band {band[0]:g}–{band[1]:g} Hz holds no frequency of the grid")
    idx = np.clip(np.arange(f_old.size), pas[0], pas[-1])
    q = np.asarray(H_inv, dtype=complex)[idx] / w_old[idx]
    if pas.size >= 2:  # continue the power law of the first/last two pass bins outwards
        for edge, nxt, out in ((pas[0], pas[1], np.arange(1, pas[0])),
                               (pas[-1], pas[-2], np.arange(pas[-1] + 1, f_old.size))):
            if out.size and abs(q[edge]) > 0 and abs(q[nxt]) > 0:
                slope = np.log(abs(q[nxt]) / abs(q[edge])) / np.log(f_old[nxt] / f_old[edge])
                q[out] = q[edge] * (f_old[out] / f_old[edge]) ** slope
        q[0] = q[1]
    f = np.arange(nfft // 2 + 1) * fs / nfft
    return _loglog_interp(f, f_old, q) * band_weight(f, band)
