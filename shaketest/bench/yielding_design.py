"""A yielding benchmark specimen designed to a target ductility: its storeys integrated on a
rigid base moving as the conditioned record (the kernel's own Bouc–Wen rates,
:func:`shaketest.plant.hysteresis.storey_rates`, RK4), and the yield drift found by bisection so
that the largest storey drift is the target ductility times it (bench/yielding.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..plant import hysteresis as H

#: RK4 steps per data sample of the rigid-base integration (0.25 ms at 1 kHz: well inside the
#: stable step of a 4 Hz storey and of the knee of n = 2)
SUBSTEPS = 4
#: bisection steps on log(u_y): 2^-40 of the bracket
BISECTIONS = 40


@njit(cache=True, error_model="numpy")
def peak_drift(pp, y, v, dt, substeps):
    """Largest |storey drift|, m, of the specimen packed in ``pp`` on a base at ``y`` (m) and
    ``v`` (m/s) per sample (``dt`` s), held linearly between samples."""
    n = int(pp[H.P_STOREYS])
    size = H.X_STOREY0 + H.X_STRIDE * n + H.X_ENERGIES
    x = np.zeros(size)
    k1, k2, k3, k4, tmp = (np.zeros(size), np.zeros(size), np.zeros(size), np.zeros(size),
                           np.zeros(size))
    h = dt / substeps
    peak = 0.0
    for i in range(y.size - 1):
        for s in range(substeps):
            f0 = s / substeps
            fm = (s + 0.5) / substeps
            f1 = (s + 1.0) / substeps
            ya, va = y[i] + f0 * (y[i + 1] - y[i]), v[i] + f0 * (v[i + 1] - v[i])
            ym, vm = y[i] + fm * (y[i + 1] - y[i]), v[i] + fm * (v[i + 1] - v[i])
            yb, vb = y[i] + f1 * (y[i + 1] - y[i]), v[i] + f1 * (v[i + 1] - v[i])
            H.storey_rates(x, ya, va, pp, k1)
            tmp[:] = x + 0.5 * h * k1
            H.storey_rates(tmp, ym, vm, pp, k2)
            tmp[:] = x + 0.5 * h * k2
            H.storey_rates(tmp, ym, vm, pp, k3)
            tmp[:] = x + h * k3
            H.storey_rates(tmp, yb, vb, pp, k4)
            for j in range(H.X_STOREY0, size):
                x[j] += h * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]) / 6.0
        below = y[i + 1]
        for j in range(n):
            b = H.X_STOREY0 + H.X_STRIDE * j
            d = abs(x[b + H.S_X] - below)
            if d > peak:
                peak = d
            below = x[b + H.S_X]
    return peak


def packed(plant) -> np.ndarray:
    """The specimen's parameters as the kernel packs them."""
    from ..backends.sim_pack import plant_vector
    from ..plant.shear_building import pack

    return pack(plant_vector(plant), plant)


def with_yield_drift(pp: np.ndarray, uy: float) -> np.ndarray:
    """``pp`` with every storey's yield drift ``uy`` (m)."""
    out = pp.copy()
    for i in range(int(pp[H.P_STOREYS])):
        q = H.P_STOREY0 + H.P_STRIDE * i
        out[q + H.Q_UY], out[q + H.Q_INV_UY] = uy, 1.0 / uy
    return out


def yield_drift_for(plant, displacement: np.ndarray, velocity: np.ndarray, fs: float,
                    ductility: float, bracket=(1e-4, 0.1)) -> tuple[float, float]:
    """The yield drift (m) at which the largest storey drift on a rigid base is ``ductility``
    times it, and that drift (m); bisection on log u_y (the ductility falls as u_y grows)."""
    pp = packed(plant)
    lo, hi = np.log(bracket[0]), np.log(bracket[1])
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        uy = float(np.exp(mid))
        mu = peak_drift(with_yield_drift(pp, uy), displacement, velocity, 1.0 / fs,
                        SUBSTEPS) / uy
        lo, hi = (mid, hi) if mu > ductility else (lo, mid)
    uy = float(np.exp(0.5 * (lo + hi)))
    return uy, peak_drift(with_yield_drift(pp, uy), displacement, velocity, 1.0 / fs, SUBSTEPS)
