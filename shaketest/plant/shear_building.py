"""A hysteretic specimen as the kernel sees it: storeys, their parameters and state layout.

The Bouc–Wen–Baber–Noori storeys with Foliente pinching (docs/theory.md §8) are integrated in
the kernel (:mod:`shaketest.plant.hysteresis`); this module turns a plant's
:class:`~shaketest.plant.model.Hysteresis` into the numbers it needs (masses, initial
stiffnesses, stiffness-proportional dampers of a uniform shear building whose first fixed-base
mode is the payload's ``specimen_frequency`` and ``specimen_damping``), packs them after the
table's parameters, and turns the kernel's per-storey secant stiffnesses into a frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..defaults import STOREY_DRIFT_TRIP_FRACTION
from ..safety.storey_drift import StoreyModel
from . import hysteresis as H
from .model import PlantParams


@dataclass(frozen=True)
class Storeys:
    """Per-storey masses (kg), initial stiffnesses (N/m) and damper coefficients (N·s/m),
    bottom storey first."""

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray

    @property
    def count(self) -> int:
        return int(self.mass.size)


def unit_stiffness(n: int) -> np.ndarray:
    """Stiffness matrix of ``n`` storeys of unit stiffness (tridiagonal, top storey free)."""
    k = np.zeros((n, n))
    for i in range(n):
        k[i, i] = 2.0 if i < n - 1 else 1.0
        if i > 0:
            k[i, i - 1] = k[i - 1, i] = -1.0
    return k


def uniform_storey_stiffness(payload, n: int) -> float:
    """Storey stiffness, N/m, of ``n`` equal storeys sharing ``payload.specimen_mass`` whose
    first fixed-base mode is ``payload.specimen_frequency``: ω₁² = λ₁ k/m, λ₁ the smallest
    eigenvalue of :func:`unit_stiffness`."""
    w1 = 2.0 * math.pi * payload.specimen_frequency
    lam1 = float(np.linalg.eigvalsh(unit_stiffness(n))[0])
    return payload.specimen_mass / n * w1 * w1 / lam1


def storeys_of(plant: PlantParams) -> Storeys:
    """Uniform storeys whose first fixed-base mode is ``specimen_frequency`` (Hz) with
    ``specimen_damping`` (stiffness-proportional dampers, c = (2ζ/ω₁) k; docs/theory.md §8)."""
    pl, n = plant.payload, plant.hysteresis.storeys
    k = uniform_storey_stiffness(pl, n)
    c = 2.0 * pl.specimen_damping / (2.0 * math.pi * pl.specimen_frequency) * k
    return Storeys(np.full(n, pl.specimen_mass / n), np.full(n, k), np.full(n, c))


def storey_drift_threshold(plant: PlantParams) -> float:
    """The storey drift at which the interlock trips, m: ``STOREY_DRIFT_TRIP_FRACTION`` of a
    yielding specimen's ``storey_drift_limit`` (docs/safety.md, "Storey drift"); inf for any
    other specimen."""
    if plant.hysteresis is None:
        return math.inf
    return STOREY_DRIFT_TRIP_FRACTION * plant.hysteresis.storey_drift_limit


def storey_model_of(plant: PlantParams) -> StoreyModel | None:
    """A yielding specimen's storeys as the lab declares them (the controllers' payload, the
    truth's hysteresis) for the drift check before a drive plays; None for any other."""
    if plant.hysteresis is None:
        return None
    from dataclasses import replace

    st = storeys_of(replace(plant, payload=plant.controller_payload))
    h = plant.hysteresis
    return StoreyModel(tuple(map(float, st.mass)), tuple(map(float, st.stiffness)),
                       tuple(map(float, st.damping)), h.yield_drift,
                       h.storey_drift_limit, h.post_yield_ratio,
                       plant.controller_payload.specimen_damping)


def specimen_table(plant: PlantParams) -> dict:
    """What a yielding specimen is, for ``shaketest plant show``: name -> (value, units);
    empty for any other plant."""
    if plant.hysteresis is None:
        return {}
    st, h = storeys_of(plant), plant.hysteresis
    return {"specimen storeys": (st.count, "-"), "storey mass": (st.mass[0], "kg"),
            "storey initial stiffness": (st.stiffness[0], "N/m"),
            "storey damper": (st.damping[0], "N·s/m"),
            "storey yield drift": (h.yield_drift, "m"),
            "storey yield force": (st.stiffness[0] * h.yield_drift, "N"),
            "post-yield ratio": (h.post_yield_ratio, "-"),
            "storey drift limit": (h.storey_drift_limit, "m")}


def pack(pp: np.ndarray, plant: PlantParams) -> np.ndarray:
    """The table's parameter vector ``pp`` extended with the specimen's (``hysteresis.P_*``;
    the caller marks the specimen hysteretic in the table's part, ``kernel.P_SDOF``)."""
    from ..defaults import SECANT_REVERSAL_FRACTION, SECANT_SPAN_FRACTION

    h, st = plant.hysteresis, storeys_of(plant)
    out = np.zeros(H.P_STOREY0 + H.P_STRIDE * st.count)
    out[:pp.size] = pp
    out[H.P_STOREYS] = st.count
    out[H.P_N] = h.sharpness
    out[H.P_BETA] = h.beta_fraction
    out[H.P_GAMMA] = 1.0 - h.beta_fraction
    out[H.P_DNU], out[H.P_DETA] = h.strength_degradation, h.stiffness_degradation
    out[H.P_ZS], out[H.P_P], out[H.P_Q] = h.pinching, h.pinching_rate, h.pinching_level
    out[H.P_PSI], out[H.P_DPSI] = h.pinching_width, h.pinching_width_growth
    out[H.P_LAMBDA] = h.pinching_lambda
    out[H.P_REVERSAL], out[H.P_SPAN] = SECANT_REVERSAL_FRACTION, SECANT_SPAN_FRACTION
    for i in range(st.count):
        q = H.P_STOREY0 + H.P_STRIDE * i
        out[q + H.Q_M], out[q + H.Q_INV_M] = st.mass[i], 1.0 / st.mass[i]
        out[q + H.Q_K], out[q + H.Q_C] = st.stiffness[i], st.damping[i]
        out[q + H.Q_ALPHA] = h.post_yield_ratio
        out[q + H.Q_UY], out[q + H.Q_INV_UY] = h.yield_drift, 1.0 / h.yield_drift
    return out


def state_size(n_storeys: int) -> int:
    """Plant states with ``n_storeys`` hysteretic storeys (the table's, then the specimen's)."""
    return H.X_STOREY0 + H.X_STRIDE * n_storeys + H.X_ENERGIES


def loop_size(base: int, n_storeys: int) -> int:
    """Loop slots: the kernel's ``base`` and each storey's secant tracker."""
    return base + H.L_STRIDE * n_storeys


def initial_loop(base: int, plant: PlantParams) -> np.ndarray:
    """Loop state at rest: each storey's secant stiffness is its initial stiffness."""
    st = storeys_of(plant)
    loop = np.zeros(loop_size(base, st.count))
    for i in range(st.count):
        loop[base + H.L_STRIDE * i + H.T_KSEC] = st.stiffness[i]
    return loop


def first_mode_frequency(stiffness: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """First fixed-base frequency, Hz, of storeys of ``stiffness`` (rows × n, N/m) and
    ``mass`` (n, kg): the smallest eigenvalue of M^{-1/2} K M^{-1/2} (docs/theory.md §8.4)."""
    k = np.atleast_2d(np.asarray(stiffness, dtype=float))
    rows, n = k.shape
    if n == 1:
        return np.sqrt(np.maximum(k[:, 0], 0.0) / mass[0]) / (2.0 * math.pi)
    full = np.zeros((rows, n, n))
    for i in range(n):
        full[:, i, i] += k[:, i]
        if i + 1 < n:
            full[:, i, i] += k[:, i + 1]
            full[:, i, i + 1] = full[:, i + 1, i] = -k[:, i + 1]
    scale = 1.0 / np.sqrt(mass)
    lam = np.linalg.eigvalsh(full * scale[None, :, None] * scale[None, None, :])[:, 0]
    return np.sqrt(np.maximum(lam, 0.0)) / (2.0 * math.pi)


def elastic_apparent_mass(plant: PlantParams, s: np.ndarray) -> np.ndarray:
    """The specimen's part of M(s), kg, at small amplitude (z = drift/u_y: the initial
    stiffness): −S₁/(s² Y) with S₁ the first storey's force (docs/theory.md §8.5)."""
    st = storeys_of(plant)
    n = st.count
    out = np.empty(s.shape, dtype=complex)
    for j, sj in enumerate(np.ravel(s)):
        kc = st.stiffness + sj * st.damping  # storey impedances k_i + c_i s
        a = np.diag(st.mass * sj * sj).astype(complex)
        for i in range(n):
            a[i, i] += kc[i] + (kc[i + 1] if i + 1 < n else 0.0)
            if i + 1 < n:
                a[i, i + 1] = a[i + 1, i] = -kc[i + 1]
        b = np.zeros(n, dtype=complex)
        b[0] = kc[0]
        x = np.linalg.solve(a, b)  # storey motions per unit table motion
        out.flat[j] = -kc[0] * (x[0] - 1.0) / (sj * sj)
    return out


def _unload_rates(zb: float, eb: float, sign: float, pp: np.ndarray) -> tuple[float, float]:
    """dz̄/dū and dε̄/dū of a storey moving quasi-statically in direction ``sign``
    (ū = u/u_y; eq. 8.2 with w = ±1, so the rate per second is the rate per unit ū)."""
    return float(H.zbar_rate(sign, zb, eb, pp)) * sign, zb


def storey_at_rest(drift: float, zb: float, eb: float, q: int, pp: np.ndarray,
                   steps: int = 8, newton: int = 30) -> tuple[float, float, float]:
    """The storey's drift (m), z̄ and ε̄ once it has come to rest: moved quasi-statically along
    its own hysteresis (eq. 8.2, RK4 in ū) until its restoring force is zero (docs/theory.md
    §8.6). A storey at rest carries no shear, so each storey settles on its own."""
    alpha, uy = pp[q + H.Q_ALPHA], pp[q + H.Q_UY]
    ub = drift / uy

    def force(u, z):  # F / (k u_y)
        return alpha * u + (1.0 - alpha) * z

    for _ in range(newton):
        f = force(ub, zb)
        if abs(f) < 1e-12:
            break
        sign = -1.0 if f > 0 else 1.0
        slope = alpha + (1.0 - alpha) * _unload_rates(zb, eb, sign, pp)[0]
        du = -f / max(slope, alpha)  # the tangent never falls below the post-yield one
        h = du / steps
        for _ in range(steps):  # RK4 of (z̄, ε̄) over ū
            k1 = _unload_rates(zb, eb, sign, pp)
            k2 = _unload_rates(zb + 0.5 * h * k1[0], eb + 0.5 * h * k1[1], sign, pp)
            k3 = _unload_rates(zb + 0.5 * h * k2[0], eb + 0.5 * h * k2[1], sign, pp)
            k4 = _unload_rates(zb + h * k3[0], eb + h * k3[1], sign, pp)
            zb += h * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]) / 6
            eb += h * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]) / 6
            ub += h
    return ub * uy, zb, eb


def specimen_at_rest(x: np.ndarray, loop: np.ndarray, loop_base: int,
                     pp: np.ndarray) -> dict:
    """The specimen's state to carry into the next session, at rest on a table at zero
    (docs/theory.md §8.6): per storey drift m, z̄, ε̄ after :func:`storey_at_rest`, and the
    secant trackers' slots (their excursion restarted at the rest drift)."""
    from . import kernel as K

    n = int(pp[H.P_STOREYS])
    drifts, zs, es = [], [], []
    below = x[K.X_Y]
    for i in range(n):
        b, q = H.X_STOREY0 + H.X_STRIDE * i, H.P_STOREY0 + H.P_STRIDE * i
        d, z, e = storey_at_rest(x[b + H.S_X] - below, x[b + H.S_Z], x[b + H.S_E], q, pp)
        below = x[b + H.S_X]
        drifts.append(d)
        zs.append(z)
        es.append(e)
    trackers = loop[loop_base:loop_base + H.L_STRIDE * n].reshape(n, H.L_STRIDE).copy()
    trackers[:, H.T_DIR] = 0.0
    trackers[:, H.T_EXT_U] = drifts
    trackers[:, H.T_EXT_F] = 0.0
    return {"drift_m": drifts, "zbar": zs, "epsbar": es, "trackers": trackers.tolist()}


def place_specimen(state: dict, x: np.ndarray, loop: np.ndarray, loop_base: int) -> None:
    """Put a carried specimen (:func:`specimen_at_rest`) on a table at rest at zero: storeys
    at their rest drifts, still, with their z̄ and ε̄; the session's energy sums start at 0."""
    n = len(state["drift_m"])
    level = 0.0
    for i in range(n):
        b = H.X_STOREY0 + H.X_STRIDE * i
        level += state["drift_m"][i]
        x[b + H.S_X], x[b + H.S_V] = level, 0.0
        x[b + H.S_Z], x[b + H.S_E] = state["zbar"][i], state["epsbar"][i]
    loop[loop_base:loop_base + H.L_STRIDE * n] = np.asarray(state["trackers"]).ravel()
