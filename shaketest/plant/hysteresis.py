"""Bouc–Wen–Baber–Noori storeys with Foliente pinching, inside the kernel (numba).

The equations are docs/theory.md §8. A specimen of 1–3 storeys sits on the table; each storey
has an absolute displacement and velocity, a normalised hysteretic displacement z̄ = z/u_y and
a normalised hysteretic energy ε̄ = ∫ z̄ du/u_y; after the storeys come the energy the dampers
dissipated and the work the table put in (kept as states so that RK4 integrates the energy
balance with the motion). The kernel (``kernel._rates``) calls :func:`storey_rates` only for a
hysteretic specimen; every other plant runs a compiled loop without it (``kernel._play_frame``).

Layouts (offsets after the kernel's own): parameters ``P_*`` from ``P_BASE``, states ``X_*``
from ``X_STOREY0``, loop slots ``T_*`` per storey from the kernel's ``N_LOOP``, channels
``C_*`` after the kernel's ``N_CHANNELS``.
"""

from __future__ import annotations

import math

from numba import njit

#: where the specimen's parameters start in the plant vector (= kernel.N_PLANT_PARAMS)
P_BASE = 33
(P_STOREYS, P_N, P_BETA, P_GAMMA, P_DNU, P_DETA, P_ZS, P_P, P_Q, P_PSI, P_DPSI, P_LAMBDA,
 P_REVERSAL, P_SPAN) = range(P_BASE, P_BASE + 14)
P_STOREY0 = P_BASE + 14
#: per storey: mass, 1/mass, initial stiffness, damper, post-yield ratio, yield drift, 1/u_y
Q_M, Q_INV_M, Q_K, Q_C, Q_ALPHA, Q_UY, Q_INV_UY = range(7)
P_STRIDE = 7

#: the specimen's states start after the table's (= kernel.N_STATES)
X_STOREY0 = 8
#: per storey: absolute displacement m, absolute velocity m/s, z̄, ε̄
S_X, S_V, S_Z, S_E = range(4)
X_STRIDE = 4
#: after the storeys: damper energy J, work done by the table on the specimen J
E_DAMPING, E_INPUT = range(2)
X_ENERGIES = 2

#: per storey secant tracker in the loop state: direction of the excursion (+1, −1; 0 at rest
#: counts as rising), its extreme drift and force, the last positive and negative peaks, which
#: peaks are known (1 positive, 2 negative, 3 both), the secant stiffness N/m
T_DIR, T_EXT_U, T_EXT_F, T_POS_U, T_POS_F, T_NEG_U, T_NEG_F, T_HAVE, T_KSEC = range(9)
L_STRIDE = 9

#: per storey channels: drift m, restoring force N, secant stiffness N/m; then the total
#: dissipated hysteretic energy J
C_DRIFT, C_FORCE, C_KSEC = range(3)
C_STRIDE = 3


@njit(cache=True, error_model="numpy")
def pinching_factor(zb, w, eb, nu, pp):
    """Foliente's h(z̄) = 1 − ζ₁ exp(−(z̄ sgn(w) − q z̄_u)²/ζ₂²) (docs/theory.md eq. 8.4); 1
    without pinching. ``w`` is u̇/u_y, 1/s; ``eb`` ε̄; ``nu`` ν(ε̄)."""
    zs = pp[P_ZS]
    if zs == 0.0:
        return 1.0
    zeta1 = zs * (1.0 - math.exp(-pp[P_P] * eb))
    zeta2 = (pp[P_PSI] + pp[P_DPSI] * eb) * (pp[P_LAMBDA] + zeta1)
    base = 1.0 / (nu * (pp[P_BETA] + pp[P_GAMMA]))
    n = pp[P_N]  # the usual exponents without a general power (several times faster)
    zu = base if n == 1.0 else (math.sqrt(base) if n == 2.0 else base ** (1.0 / n))
    sign = 1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0)
    arg = (zb * sign - pp[P_Q] * zu) / zeta2
    return 1.0 - zeta1 * math.exp(-arg * arg)


@njit(cache=True, error_model="numpy")
def zbar_rate(w, zb, eb, pp):
    """dz̄/dt, 1/s, of one storey (docs/theory.md eq. 8.2) at drift rate ``w`` = u̇/u_y (1/s),
    z̄ ``zb`` and ε̄ ``eb``."""
    nu = 1.0 + pp[P_DNU] * eb
    eta = 1.0 + pp[P_DETA] * eb
    az = abs(zb)
    n = pp[P_N]
    azn = az if n == 1.0 else (az * az if n == 2.0 else az ** n)
    sz = 1.0 if zb > 0.0 else (-1.0 if zb < 0.0 else 0.0)
    core = w - nu * azn * (pp[P_BETA] * abs(w) * sz + pp[P_GAMMA] * w)
    return pinching_factor(zb, w, eb, nu, pp) * core / eta


@njit(cache=True, error_model="numpy")
def restoring_force(u, zb, pp, q):
    """F = k (α u + (1 − α) u_y z̄), N, of the storey whose parameters start at ``q``."""
    return pp[q + Q_K] * (pp[q + Q_ALPHA] * u + (1.0 - pp[q + Q_ALPHA]) * pp[q + Q_UY] * zb)


@njit(cache=True, error_model="numpy")
def storey_rates(x, y, v, pp, dx):
    """Fill ``dx`` for the specimen's states; return S₁, the first storey's force on the table, N.

    ``y``, ``v``: the table's displacement m and velocity m/s. The storey forces
    S_i = F_i + c_i u̇_i are first kept in the velocity slots of ``dx``, then replaced by the
    accelerations m_i a_i = S_{i+1} − S_i (docs/theory.md eq. 8.1).
    """
    n = int(pp[P_STOREYS])
    below_x, below_v = y, v
    damping_power = 0.0
    for i in range(n):
        b, q = X_STOREY0 + X_STRIDE * i, P_STOREY0 + P_STRIDE * i
        u, du = x[b + S_X] - below_x, x[b + S_V] - below_v
        zb, eb = x[b + S_Z], x[b + S_E]
        w = du * pp[q + Q_INV_UY]
        dx[b + S_X] = x[b + S_V]
        dx[b + S_V] = restoring_force(u, zb, pp, q) + pp[q + Q_C] * du
        dx[b + S_Z] = zbar_rate(w, zb, eb, pp)
        dx[b + S_E] = zb * w
        damping_power += pp[q + Q_C] * du * du
        below_x, below_v = x[b + S_X], x[b + S_V]
    s1 = dx[X_STOREY0 + S_V]
    for i in range(n):
        b, q = X_STOREY0 + X_STRIDE * i, P_STOREY0 + P_STRIDE * i
        above = dx[b + X_STRIDE + S_V] if i + 1 < n else 0.0
        dx[b + S_V] = (above - dx[b + S_V]) * pp[q + Q_INV_M]
    e = X_STOREY0 + X_STRIDE * n
    dx[e + E_DAMPING] = damping_power
    dx[e + E_INPUT] = -s1 * v  # the table pushes the first storey with −S₁
    return s1


@njit(cache=True, error_model="numpy")
def dissipated_energy(x, pp):
    """Hysteretic energy dissipated so far, J: Σ (1 − α) k u_y² (ε̄ − z̄²/2) (docs/theory.md
    eq. 8.6), the work of the hysteretic springs less what they would give back."""
    total = 0.0
    for i in range(int(pp[P_STOREYS])):
        b, q = X_STOREY0 + X_STRIDE * i, P_STOREY0 + P_STRIDE * i
        zb = x[b + S_Z]
        total += ((1.0 - pp[q + Q_ALPHA]) * pp[q + Q_K] * pp[q + Q_UY] ** 2
                  * (x[b + S_E] - 0.5 * zb * zb))
    return total


@njit(cache=True, error_model="numpy")
def _track_secant(u, f, uy, pp, loop, t):
    """Update one storey's peak-to-peak secant stiffness at a data sample (docs/theory.md §8.4).

    An excursion ends when the drift has come back ``P_REVERSAL`` u_y from its extreme; the
    extreme becomes the last positive or negative peak, and once both are known and at least
    ``P_SPAN`` u_y apart the secant (F⁺ − F⁻)/(u⁺ − u⁻) replaces the estimate.
    """
    tol = pp[P_REVERSAL] * uy
    rising = loop[t + T_DIR] >= 0.0
    if rising and u >= loop[t + T_EXT_U] or not rising and u <= loop[t + T_EXT_U]:
        loop[t + T_EXT_U], loop[t + T_EXT_F] = u, f
        return
    if abs(u - loop[t + T_EXT_U]) < tol:
        return
    slot, bit = (T_POS_U, 1.0) if rising else (T_NEG_U, 2.0)
    loop[t + slot], loop[t + slot + 1] = loop[t + T_EXT_U], loop[t + T_EXT_F]
    if loop[t + T_HAVE] != bit and loop[t + T_HAVE] != 3.0:
        loop[t + T_HAVE] += bit
    loop[t + T_DIR] = -1.0 if rising else 1.0
    loop[t + T_EXT_U], loop[t + T_EXT_F] = u, f
    span = loop[t + T_POS_U] - loop[t + T_NEG_U]
    if loop[t + T_HAVE] == 3.0 and span > pp[P_SPAN] * uy:
        loop[t + T_KSEC] = (loop[t + T_POS_F] - loop[t + T_NEG_F]) / span


@njit(cache=True, error_model="numpy")
def record_storeys(x, y, v, pp, loop, l0, row, c0):
    """Write drift, restoring force and secant stiffness of every storey, then the dissipated
    energy, into ``row`` from column ``c0``; track the secants in ``loop`` from slot ``l0``.

    ``y``, ``v``: the table's displacement m and velocity m/s. Returns the top storey's
    absolute acceleration, m/s² (m_n a_n = −S_n, docs/theory.md eq. 8.1).
    """
    n = int(pp[P_STOREYS])
    below_x, below_v = y, v
    top = 0.0
    for i in range(n):
        b, q = X_STOREY0 + X_STRIDE * i, P_STOREY0 + P_STRIDE * i
        u, du = x[b + S_X] - below_x, x[b + S_V] - below_v
        f = restoring_force(u, x[b + S_Z], pp, q)
        t = l0 + L_STRIDE * i
        _track_secant(u, f, pp[q + Q_UY], pp, loop, t)
        c = c0 + C_STRIDE * i
        row[c + C_DRIFT], row[c + C_FORCE], row[c + C_KSEC] = u, f, loop[t + T_KSEC]
        top = -(f + pp[q + Q_C] * du) * pp[q + Q_INV_M]
        below_x, below_v = x[b + S_X], x[b + S_V]
    row[c0 + C_STRIDE * n] = dissipated_energy(x, pp)
    return top
