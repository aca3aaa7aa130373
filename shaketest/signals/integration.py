"""Integrating a record to displacement and bringing it to rest.

Plain functions on arrays of acceleration (m/s²) at a sample interval ``dt`` (s): the exact
inverse of the central second difference, a baseline correction that ends the motion at rest,
and the cosine ramps that start and end a drive smoothly. :mod:`shaketest.chain.conditioning`
uses them in steps 1, 4 and 5 of the conditioning its docstring lists.
"""

from __future__ import annotations

import numpy as np


def cosine_taper(n: int, nramp: int) -> np.ndarray:
    """Ones with raised-cosine ramps of ``nramp`` samples at both ends (0 at the ends)."""
    w = np.ones(n)
    nramp = min(nramp, n // 2)
    if nramp > 0:
        r = 0.5 * (1 - np.cos(np.pi * np.arange(nramp) / nramp))
        w[:nramp] = r
        w[n - nramp:] = r[::-1]
    return w


def leapfrog_integral(a: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(d, v_half), m and m/s: ``d[n+1] - 2d[n] + d[n-1] = a[n] dt²``, ``d[0] = 0``, at rest
    before the first sample; ``v_half[n]`` is the velocity between samples n and n+1."""
    v_half = np.cumsum(a) * dt  # velocity between samples n and n+1
    d = np.concatenate([[0.0], np.cumsum(v_half[:-1]) * dt])
    return d, v_half


def baseline_correct(a: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
    """``a`` less c1 sin(πs) + c2 sin(2πs) (s = 0..1 over the record) with c1, c2 chosen so the
    final velocity and displacement of :func:`leapfrog_integral` are zero; and the correction's
    peak over ``a``'s peak (dimensionless, 0 for a zero record)."""
    n = a.size
    s = np.arange(n) / (n - 1)
    basis = [np.sin(np.pi * s), np.sin(2 * np.pi * s)]

    def ends(x):
        d, vh = leapfrog_integral(x, dt)
        return np.array([vh[-1], d[-1] + vh[-1] * dt])  # final velocity, next displacement

    m = np.column_stack([ends(b) for b in basis])
    c = np.linalg.solve(m, ends(a))
    corr = c[0] * basis[0] + c[1] * basis[1]
    peak = np.max(np.abs(a))
    return a - corr, float(np.max(np.abs(corr)) / peak) if peak > 0 else 0.0
