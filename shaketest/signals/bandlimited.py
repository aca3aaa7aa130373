"""The band-limited reconstruction of a sampled drive, and its derivatives between samples.

A drive is a sequence of displacement commands; what the table is asked to do between them is
taken to be their band-limited reconstruction (docs/limit-check.md, section 2): each sample
weighted by a Kaiser-windowed sinc kernel of half-width :data:`HALF_WIDTH` samples, corrected so
that polynomials up to degree :data:`MOMENTS` (and their derivatives) are reproduced exactly.
This module evaluates that reconstruction and its first two derivatives at ``points`` evenly
spaced instants per sample interval, and states how far the largest of those values can lie
below the true peak (:func:`underestimate`). It computes with the samples as given: the
caller keeps them small enough not to overflow (``shaketest.safety.limits.LARGEST_COMMAND``).
"""

from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np

HALF_WIDTH = 32  # K: samples each side of an instant that its reconstruction depends on
BETA = 14.0  # Kaiser window shape: sidelobes below -100 dB
MOMENTS = 4  # polynomials up to this degree are reproduced exactly, with their derivatives
_SERIES = 60  # terms of the I0 power series (z/4 <= BETA²/4 = 25 converges well before)


def bandwidth() -> float:
    """Band of the reconstruction, cycles per sample: 1/2 widened by the window's main lobe."""
    return 0.5 + np.sqrt(BETA**2 + np.pi**2) / (2.0 * np.pi * HALF_WIDTH)


def underestimate(points: int) -> float:
    """Largest relative amount by which the peak over ``points`` instants per sample can lie
    below the true peak: π² B² / (2 L²) with B = :func:`bandwidth` (docs/limit-check.md, 3)."""
    return float(np.pi**2 * bandwidth() ** 2 / (2.0 * points**2))


def _sinc_derivatives(s: np.ndarray) -> list[np.ndarray]:
    """sinc(s) = sin(πs)/(πs) and its first two derivatives in s."""
    small = np.abs(s) < 1e-6
    t = np.where(small, 1.0, s)
    s0 = np.sinc(s)
    s1 = np.where(small, 0.0, (np.cos(np.pi * t) - s0) / t)
    s2 = np.where(small, -np.pi**2 / 3.0, -np.pi**2 * s0 - 2.0 * s1 / t)
    return [s0, s1, s2]


def _kaiser_derivatives(s: np.ndarray) -> list[np.ndarray]:
    """Kaiser window I0(β√(1 − (s/K)²))/I0(β) on |s| < K and its first two derivatives.

    I0(√z) is a power series in z = β²(1 − s²/K²), so the window is smooth inside and its
    derivatives come from the series without a square root.
    """
    inside = np.abs(s) < HALF_WIDTH
    q = np.where(inside, BETA**2 * (1.0 - (s / HALF_WIDTH) ** 2), 0.0) / 4.0
    f0, f1, f2 = np.zeros_like(s), np.zeros_like(s), np.zeros_like(s)
    for k in range(_SERIES):
        c = 1.0 / factorial(k) ** 2
        f0 += c * q**k
        if k >= 1:
            f1 += k * c * q ** (k - 1) / 4.0
        if k >= 2:
            f2 += k * (k - 1) * c * q ** (k - 2) / 16.0
    norm = sum((BETA**2 / 4.0) ** k / factorial(k) ** 2 for k in range(_SERIES))
    z1, z2 = -2.0 * BETA**2 * s / HALF_WIDTH**2, -2.0 * BETA**2 / HALF_WIDTH**2
    w = [f0, f1 * z1, f2 * z1**2 + f1 * z2]
    return [np.where(inside, x / norm, 0.0) for x in w]


@lru_cache(maxsize=8)
def phase_taps(points: int) -> np.ndarray:
    """Weights, shape (3, 2K + 1, points): ``taps[k, i, j]`` multiplies sample ``m − K + i``
    in the k-th derivative (per sample interval^k) at instant ``m + j / points``."""
    taps = np.empty((3, 2 * HALF_WIDTH + 1, points))
    i = np.arange(2 * HALF_WIDTH + 1)
    for j in range(points):
        s = j / points + HALF_WIDTH - i  # instant minus sample, in samples
        sd, wd = _sinc_derivatives(s), _kaiser_derivatives(s)
        kernel = [sd[0] * wd[0], sd[1] * wd[0] + sd[0] * wd[1],
                  sd[2] * wd[0] + 2.0 * sd[1] * wd[1] + sd[0] * wd[2]]
        a = np.vstack([s**q for q in range(MOMENTS + 1)])
        for k in range(3):
            # smallest change of the weights that makes sum_i g_i s_i^q = (-1)^k k! [q == k]:
            # then every polynomial of degree <= MOMENTS has exact k-th derivatives
            target = np.array([(-1.0) ** k * factorial(k) if q == k else 0.0
                               for q in range(MOMENTS + 1)])
            g = kernel[k]
            taps[k, :, j] = g - a.T @ np.linalg.solve(a @ a.T, a @ g - target)
    taps.setflags(write=False)
    return taps


def evaluate(z: np.ndarray, first: int, count: int, points: int, fs: float) -> np.ndarray:
    """Displacement, velocity and acceleration of the reconstruction of ``z``.

    Parameters
    ----------
    z : ndarray
        Samples, m, at ``fs``; needs ``z[first − K : first + count + K]``.
    first, count : int
        Instants ``first + j / points`` for j = 0 … count·points − 1 (index units of ``z``).
    points : int
        Instants per sample interval.
    fs : float
        Sample rate, Hz.

    Returns
    -------
    ndarray, shape (3, count · points)
        m, m/s, m/s².
    """
    window = z[first - HALF_WIDTH:first + count + HALF_WIDTH]
    taps = phase_taps(points)
    out = np.empty((3, count, points))
    for k in range(3):
        for j in range(points):
            if k == 0 and j == 0:  # the kernel interpolates: at a sample it is the sample
                out[0, :, 0] = window[HALF_WIDTH:HALF_WIDTH + count]
            else:
                out[k, :, j] = np.convolve(window, taps[k, ::-1, j], mode="valid")
        out[k] *= fs**k
    return out.reshape(3, count * points)


def continuation(u: np.ndarray) -> np.ndarray:
    """K samples after the end of ``u`` (len ≥ K + 1): its point reflection about the last
    sample plus the quadratic of its last second difference, so that value, slope and
    curvature carry on (docs/limit-check.md, section 2)."""
    k = np.arange(1, HALF_WIDTH + 1)
    curvature = u[-1] - 2.0 * u[-2] + u[-3]
    return 2.0 * u[-1] - u[-1 - k] + curvature * k.astype(float) ** 2
