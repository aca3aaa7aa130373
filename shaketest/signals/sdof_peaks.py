"""Peak responses of many SDOF oscillators to one excitation, compiled (the response spectrum).

:func:`shaketest.signals.metrics.response_spectrum` needs, for each of its oscillators, only the
largest ``|u|`` of the Nigam–Jennings recurrence run as a second-order IIR filter
(:func:`shaketest.signals.metrics.sdof_displacement`). Running that filter with
``scipy.signal.lfilter`` costs a call, an output array and a pass over it per oscillator; here
all oscillators advance together through the excitation, one sample at a time, and only each
one's running peak is kept.

The arithmetic is that of ``lfilter``'s direct form II transposed, operation for operation
(with ``a[0] = 1``: ``y = z₀ + b₀x``, ``z₀ ← (z₁ + x b₁) − y a₁``, ``z₁ ← x b₂ − y a₂``),
so the peaks are bit-identical to ``max|lfilter(b, a, p)[1:]|`` (tests/test_metrics.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _peaks(b: np.ndarray, a: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    n_osc = b.shape[0]
    b0, b1, b2 = b[:, 0].copy(), b[:, 1].copy(), b[:, 2].copy()
    a1, a2 = a[:, 1].copy(), a[:, 2].copy()
    z0 = np.zeros(n_osc)
    z1 = np.zeros(n_osc)
    x = p[0]  # sample 0, the rest before the record: its output is not a peak
    for j in range(n_osc):
        y = z0[j] + b0[j] * x
        z0[j] = z1[j] + x * b1[j] - y * a1[j]
        z1[j] = x * b2[j] - y * a2[j]
    for k in range(1, p.size):
        x = p[k]
        for j in range(n_osc):
            y = z0[j] + b0[j] * x
            z0[j] = z1[j] + x * b1[j] - y * a1[j]
            z1[j] = x * b2[j] - y * a2[j]
            out[j] = max(out[j], abs(y))


def peak_displacements(b: np.ndarray, a: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``max |u|`` (units of ``p`` times s²) of each oscillator ``u = lfilter(b[j], a[j], p)``,
    over ``u[1:]``.

    Parameters
    ----------
    b, a : ndarray
        (oscillators × 3) second-order IIR coefficients, ``a[:, 0]`` all 1.
    p : ndarray
        The excitation, finite, one channel; its sample 0 is the rest before the record.
    """
    out = np.zeros(b.shape[0])
    _peaks(np.ascontiguousarray(b, dtype=float), np.ascontiguousarray(a, dtype=float),
           np.ascontiguousarray(p, dtype=float), out)
    return out
