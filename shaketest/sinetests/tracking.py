"""Tracking filter: the fundamental and harmonics of a signal, cycle by cycle, at a known phase.

A sweep or a sine-beat is generated from a known phase φ(t), so each cycle (φ from 2πk to
2π(k + 1)) of a measured channel can be fitted by least squares with

    x(t) ≈ m + Σₕ (aₕ sin hφ(t) + bₕ cos hφ(t)),   h = 1 … H,

exactly as a controller's tracking filter does (docs/qualification-sweep.md §2). The complex
fundamental p = a₁ + i b₁ (x₁ = Im(p e^{iφ})) gives the amplitude |p| and, divided between
two channels fitted on the same cycles, their ratio with its phase: the transmissibility.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import TRACKING_HARMONICS

#: harmonics fitted by default (the fundamental and 2…5)
HARMONICS = TRACKING_HARMONICS


@dataclass(frozen=True)
class CycleFit:
    """Per-cycle fit of one or more channels (arrays of shape (cycles,) or (cycles, channels)).

    Attributes
    ----------
    phasor : ndarray of complex
        Fundamental a₁ + i b₁, channel units.
    thd : ndarray
        Harmonic distortion √(Σₕ₌₂ᴴ |pₕ|²) / |p₁| (ratio).
    residual : ndarray
        RMS of everything but the mean and the fundamental over the fundamental's RMS
        (ratio): the "THD re fundamental" of :mod:`shaketest.chain.sine`, noise and spikes included.
    """

    phasor: np.ndarray
    thd: np.ndarray
    residual: np.ndarray

    @property
    def amplitude(self) -> np.ndarray:
        """Fundamental amplitude |p₁|, channel units."""
        return np.abs(self.phasor)


def cycle_bounds(phase: np.ndarray) -> np.ndarray:
    """(cycles, 2) [start, stop) samples of each whole cycle of ``phase`` (rad, rising).

    A cycle starts at the first sample with φ ≥ 2πk; a partial cycle at the end is left out.
    """
    k = np.arange(int(np.floor(phase[-1] / (2 * np.pi) + 1e-9)) + 1)
    edges = np.searchsorted(phase, 2 * np.pi * k - 1e-9)
    edges = np.unique(edges)
    return np.column_stack([edges[:-1], edges[1:]])


def fit_window(x: np.ndarray, phase: np.ndarray, harmonics: int = HARMONICS) -> CycleFit:
    """Least-squares fit of mean and harmonics 1…``harmonics`` of ``x`` at ``phase``.

    Parameters
    ----------
    x : ndarray
        Samples, (n,) or (n, channels), any units.
    phase : ndarray
        Phase φ of the fundamental at the same samples, rad.
    """
    cols = [np.ones_like(phase)]
    for h in range(1, harmonics + 1):
        cols += [np.sin(h * phase), np.cos(h * phase)]
    basis = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    p = coef[1::2] + 1j * coef[2::2]  # (harmonics, ...) complex
    fund = p[0]
    mag = np.maximum(np.abs(fund), np.finfo(float).tiny)
    thd = np.sqrt(np.sum(np.abs(p[1:]) ** 2, axis=0)) / mag
    resid = x - coef[0] - np.multiply.outer(np.sin(phase), coef[1]) \
        - np.multiply.outer(np.cos(phase), coef[2])
    residual = np.sqrt(np.mean(resid**2, axis=0)) / (mag / np.sqrt(2))
    return CycleFit(fund, thd, residual)


def fit_cycles(x: np.ndarray, phase: np.ndarray, bounds: np.ndarray,
               harmonics: int = HARMONICS) -> CycleFit:
    """:func:`fit_window` over each [start, stop) row of ``bounds``; arrays by cycle first."""
    fits = [fit_window(x[s:e], phase[s:e], harmonics) for s, e in bounds]
    return CycleFit(np.array([f.phasor for f in fits]), np.array([f.thd for f in fits]),
                    np.array([f.residual for f in fits]))
