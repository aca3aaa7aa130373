"""Backstepping integral control with dual LuGre observers (docs/theory.md §3.3).

The paper's printed law (Eqs. 18–29) cannot run; this is the corrected, Lyapunov-proven design
derived in docs/theory.md §3.3, sampled per §3.3.6. The controller knows only its own model:
mass m, hydraulic k2, k4, k5, k6 and LuGre σ0, σ1, σ2, F_c, F_s, v_s, which may differ from the
plant's. It runs on the estimates ŷ, v̂, p̂ of docs/control-design.md §2 and subtracts the load
estimate d̂ of §3 (both off, i.e. the raw sensors and no d̂, when their corners are 0, as on
``paper``).

    e1 = y − y*,  α1 = y*′ − c1 e1 − c2 χ,  e2 = v − α1
    φ1 = −(1+c2) e1 − c3 e2 − β0 ẑ0 − β1 v + β2 ψ ẑ1 − c1 (v − y*′) + y*″,   e3 = k2 p − φ1
    W  = e2 − (∂φ1/∂v) e3/λ²,   ι0 = −μ0 W,   ι1 = μ1 ψ W
    u  = [−c4 e3 − λ² e2 − k2 k4 v − k2 k5 p + φ2 + (∂φ1/∂v) v̂′] / (k2 k6)

with β0 = −σ0/m, β1 = −(σ1 + σ2 + B_p)/m, β2 = −σ1/m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import robust
from .jit_cache import configure as _configure_jit_cache
from .lugre import planar_psi_and_prime, psi, relax_factor, relax_with
from .robust import FilterCorners

_configure_jit_cache()  # before any @njit: numba picks its cache folder at decoration

ZH0, ZH1 = 1, 2
#: [χ (m·s), ẑ0 (m), ẑ1 (m)] then the estimator's state (``robust.S_*``)
EST = 3
STATE_SIZE = EST + robust.STATE_SIZE
#: first of the estimator's corners in the parameter vector
CP_FILTER = 21


@dataclass(frozen=True)
class BacksteppingGains:
    """The paper's c1..c4, λ², the observer gains μ0, μ1 (docs/theory.md §3.3.5) and the
    corners of the measurement filters and load observer (docs/control-design.md §2–3, §5)."""

    c1: float = 400.0      # 1/s
    c2: float = 500.0      # 1/s²
    c3: float = 300.0      # 1/s
    c4: float = 200.0      # 1/s
    lambda2: float = 3e5   # 1/s², λ² (e3 weight)
    mu0: float = 1.0       # observer gain ẑ0
    mu1: float = 1e-3      # observer gain ẑ1
    position_filter: float = 0.0   # Hz, docs/control-design.md §2 (0 = raw sensor)
    velocity_filter: float = 0.0   # Hz
    pressure_filter: float = 0.0   # Hz
    load_observer: float = 0.0     # Hz, §3 (0 = no load-force estimate)

    def corners(self) -> FilterCorners:
        return FilterCorners(self.position_filter, self.velocity_filter,
                             self.pressure_filter, self.load_observer)


def parameter_vector(gains: BacksteppingGains, plant) -> np.ndarray:
    """Packed gains and the controller's own model for :func:`backstepping_step`."""
    m = plant.controller_mass
    k = plant.controller_k_coefficients()
    f = plant.controller_friction
    s0, s1, s2 = (f.sigma0, f.sigma1, f.sigma2) if f.enabled else (0.0, 0.0, 0.0)
    bp = plant.controller_hydraulics.viscous_damping
    return np.array([gains.c1, gains.c2, gains.c3, gains.c4, gains.lambda2, gains.mu0,
                     gains.mu1, k["k2"], k["k4"], k["k5"], k["k6"],
                     -s0 / m, -(s1 + s2 + bp) / m, -s1 / m,
                     max(s0, 1e-300), f.coulomb, f.static, f.stribeck_velocity,
                     plant.controller_hydraulics.max_voltage, 1.0 / gains.lambda2,
                     1.0 / (k["k2"] * k["k6"]),
                     *gains.corners().vector()])


@njit(cache=True, error_model="numpy")
def backstepping_step(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, dt):
    """One control sample (docs/theory.md §3.3.6): returns u, V; advances χ, ẑ0, ẑ1 in ``cs``.

    ``ym, vm, pm, am`` are the measured displacement, velocity, pressure and acceleration (SI);
    the law uses their estimates and the load-force estimate d̂ (docs/control-design.md §2–3).
    """
    return backstepping_law(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, cs[EST:], 0.0, cs[:0], dt)


@njit(cache=True, error_model="numpy", inline="always")
def backstepping_law(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, es, vt, zb, dt):
    """The law of :func:`backstepping_step`, with the estimator state ``es`` and the velocity
    ``vt`` normal to the actuator's line (m/s; 0 on a single-axis table, where ψ is that of
    ``v``; on a planar bearing ψ is that of the speed, :func:`.lugre.planar_psi_and_prime`).

    ``zb`` is empty on a single-axis table; on a planar bearing it holds the model's own bristle
    ζ (m, no correction: ζ′ = v − ψ(s) ζ). While ``vt`` ≠ 0 the stiffness observer is then
    ẑ0 = ζ + η0 with its correction η0′ = ι0 − ψ(v) η0 relaxing at ψ of the actuator's own
    stroke rate, not at ψ of the speed (docs/multiaxis.md §5); with ``vt`` = 0 both rates are
    ψ(v) and the update is the single-axis one, bit for bit.
    """
    c1, c2, c3, c4, lam2, mu0, mu1 = cp[0], cp[1], cp[2], cp[3], cp[4], cp[5], cp[6]
    k2, k4, k5, k6 = cp[7], cp[8], cp[9], cp[10]
    b0, b1, b2 = cp[11], cp[12], cp[13]
    s0, fc, fs, vs, umax = cp[14], cp[15], cp[16], cp[17], cp[18]
    inv_lam2, inv_k2k6 = cp[19], cp[20]  # reciprocals: the law runs 10 000 times a second
    wf = cp[CP_FILTER:]
    y, v, p = robust.estimate(ym, vm, pm, am, wf, k4, k5, k6, es, dt)
    dh = es[robust.S_D]
    chi, zh0, zh1 = cs[0], cs[1], cs[2]

    e1 = y - r0
    e2 = v - (r1 - c1 * e1 - c2 * chi)
    ps, dps = planar_psi_and_prime(v, vt, s0, fc, fs, vs)
    phi1 = (-(1.0 + c2) * e1 - c3 * e2 - b0 * zh0 - b1 * v + b2 * ps * zh1 - dh
            - c1 * (v - r1) + r2)
    e3 = k2 * p - phi1
    dphi = -(b1 + c1 + c3) + b2 * zh1 * dps
    w = e2 - dphi * e3 * inv_lam2
    iota0 = -mu0 * w
    iota1 = mu1 * ps * w
    split = vt != 0.0 and zb.shape[0] > 0
    zeta = ps_own = 0.0
    if split:  # ẑ0 = ζ + η0: the bristle at ψ(s), the correction η0 = ẑ0 − ζ at ψ(v)
        zeta = zb[0]
        ps_own = psi(v, s0, fc, fs, vs)
        zh0_dot = (v - ps * zeta) + (iota0 - ps_own * (zh0 - zeta))
    else:
        zh0_dot = v - ps * zh0 + iota0
    zh1_dot = v - ps * zh1 + iota1
    a_model = k2 * p + b0 * zh0 + b1 * v - b2 * ps * zh1
    dh_dot = robust.load_rate(am, a_model, wf, es)
    phi2 = (-(1.0 + c2 + c1 * c3) * (v - r1) - c2 * c3 * e1 + (c1 + c3) * r2 + r3
            - b0 * zh0_dot + b2 * ps * zh1_dot - dh_dot)
    vhat_dot = a_model + dh
    u = (-c4 * e3 - lam2 * e2 - k2 * k4 * v - k2 * k5 * p + phi2 + dphi * vhat_dot) * inv_k2k6

    cs[0] = chi + e1 * dt
    a, e = relax_factor(ps, dt)
    if split:
        zeta_new = relax_with(zeta, v, dt, a, e)
        a_own, e_own = relax_factor(ps_own, dt)
        cs[1] = zeta_new + relax_with(zh0 - zeta, iota0, dt, a_own, e_own)
        zb[0] = zeta_new
    else:
        cs[1] = relax_with(zh0, v + iota0, dt, a, e)
        if zb.shape[0] > 0:
            zb[0] = relax_with(zb[0], v, dt, a, e)
    cs[2] = relax_with(zh1, v + iota1, dt, a, e)
    es[robust.S_D] = dh + dh_dot * dt
    u = min(max(u, -umax), umax)
    es[robust.S_U] = u
    return u
