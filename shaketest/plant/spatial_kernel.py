"""The triaxial simulation kernel: a six-DOF platen under gravity, N actuators (numba).

The planar kernel (``plant/multiaxis_kernel.py``) generalised to the rigid platen of
docs/multiaxis.md §9: the DOF q = (x, y, z, φ, ϑ, θ), each actuator's stroke ``l_i = J_i q``
with the constant row ``J_i = (n_i, r_i × n_i)`` (straight lines, no swivel), gravity on the
platen and specimen, the horizontal LuGre bearing on (x′, y′) and the 2-DOF specimen standing at
a height above the centre of mass. One control sample is the planar kernel's: measure, run each
actuator's inner loop, advance the plant ``substeps`` times (Strang split: exact half-steps of
the bristle vector around an RK4 step of the rest), filter the commands, watch every actuator
with the single-axis interlocks.

The dead weight (§9.2): each actuator's controller sees its pressure tared at the static
pressure ``p0_i`` (``G_P0``) and its valve receives the static command ``u0_i`` (``G_U0``) on
top of the loop's output; the state starts at that equilibrium (the simulator's ``reset``).
The recorded pressure and force are the chamber's, dead weight included.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..control.lugre import psi, relax_factor, relax_with
from . import kernel as K
from .multiaxis_kernel import RUN_FRAME_SIGNATURE

N_Q = 6
# state: q, q′, bristle vector z (x, y), specimen position and velocity (absolute, x, y), then
# per actuator [p_L, valve state 1, valve state 2]
X_Q, X_QD, X_Z, X_S, X_SD, X_ACT = 0, 6, 12, 14, 16, 18
ACT_STRIDE = 3

# mechanics: inverse horizontal and vertical masses, inverse inertias (roll, pitch, yaw),
# specimen (flag, 1/m, K and C entries, height, weight), gravity force on the whole, VT slot
(M_INV_MH, M_INV_MZ, M_INV_IR, M_INV_IP, M_INV_IY, M_SPEC, M_INV_MS, M_KXX, M_KXY, M_KYY,
 M_CXX, M_CXY, M_CYY, M_HS, M_WS, M_WEIGHT, M_VT_SLOT) = range(17)
N_MECH = 17

# per actuator: J row (6), horizontal normal t (x, y), sensor gain, redundant n, readout rows of
# x and y, static pressure p0 and static valve command u0
G_J, G_TX, G_TY, G_GAIN, G_NULL, G_RDX, G_RDY, G_P0, G_U0 = 0, 6, 7, 8, 9, 10, 11, 12, 13
N_GEOM = 14

# recorded columns: platen (true) q, q′, q″, friction, bristles, specimen, fight, balance, then
# per actuator (the planar kernel's A_* layout)
(C_Q, C_QD, C_QDD, C_FRICTION, C_Z, C_SPEC, C_SPEC_V, C_SPEC_ACC, C_FIGHT, C_BALANCE,
 C_ACT) = (0, 6, 12, 18, 20, 22, 24, 26, 28, 29, 30)
(A_DISP, A_VEL, A_PRESSURE, A_VOLTAGE, A_ACC, A_REF, A_FORCE, A_ZH0, A_ZH1) = range(9)
A_STRIDE = 9


def n_states(n_act: int) -> int:
    return X_ACT + ACT_STRIDE * n_act


def n_columns(n_act: int) -> int:
    return C_ACT + A_STRIDE * n_act


@njit(cache=True, error_model="numpy")
def row_dot(ga, i, x, offset):
    """J_i · x[offset:offset+6]: an actuator's stroke (offset X_Q) or stroke rate (X_QD)."""
    return (ga[i, G_J] * x[offset] + ga[i, G_J + 1] * x[offset + 1]
            + ga[i, G_J + 2] * x[offset + 2] + ga[i, G_J + 3] * x[offset + 3]
            + ga[i, G_J + 4] * x[offset + 4] + ga[i, G_J + 5] * x[offset + 5])


@njit(cache=True, error_model="numpy")
def specimen_force(x, mp):
    """Force of the specimen's springs and dampers on the platen, N: K w + C w′ (§3, §9.3).

    ``w = s − d_s``, ``d_s = (x + ϑ h_s, y − φ h_s)`` the platen's point under the specimen.
    """
    hs = mp[M_HS]
    wx = x[X_S] - (x[X_Q] + x[X_Q + 4] * hs)
    wy = x[X_S + 1] - (x[X_Q + 1] - x[X_Q + 3] * hs)
    ux = x[X_SD] - (x[X_QD] + x[X_QD + 4] * hs)
    uy = x[X_SD + 1] - (x[X_QD + 1] - x[X_QD + 3] * hs)
    fx = mp[M_KXX] * wx + mp[M_KXY] * wy + mp[M_CXX] * ux + mp[M_CXY] * uy
    fy = mp[M_KXY] * wx + mp[M_KYY] * wy + mp[M_CXY] * ux + mp[M_CYY] * uy
    return fx, fy


@njit(cache=True, error_model="numpy")
def bearing_psi(vx, vy, pp):
    """ψ(|v|) of the horizontal bearing, 1/s (0 with friction off)."""
    if pp[K.P_FRICTION] == 0.0:
        return 0.0
    return psi(math.sqrt(vx * vx + vy * vy), pp[K.P_S0], pp[K.P_FC], pp[K.P_FS], pp[K.P_VS])


@njit(cache=True, error_model="numpy")
def bearing_friction(x, psi_v, pp):
    """F = σ0 z + σ1 z′ + σ2 v, N, on the platen's horizontal velocity (§1)."""
    if pp[K.P_FRICTION] == 0.0:
        return 0.0, 0.0
    vx, vy = x[X_QD], x[X_QD + 1]
    zx, zy = x[X_Z], x[X_Z + 1]
    fx = pp[K.P_S0] * zx + pp[K.P_S1] * (vx - psi_v * zx) + pp[K.P_S2] * vx
    fy = pp[K.P_S0] * zy + pp[K.P_S1] * (vy - psi_v * zy) + pp[K.P_S2] * vy
    return fx, fy


@njit(cache=True, error_model="numpy")
def rates(x, u, pp, mp, ga, dx, psi_v):
    """Time derivatives of every state but z (frozen), Eq. 9.2; q″ in dx[X_QD:X_QD+6]."""
    # generalised forces on (x, y, z, φ, ϑ, θ): scalars, this runs 40 000 times a second
    g0 = g1 = g2 = g3 = g4 = g5 = 0.0
    kind = pp[K.P_VALVE]
    for i in range(ga.shape[0]):
        b = X_ACT + ACT_STRIDE * i
        # the valve (theory §1) written out: as a called helper it made this ten times slower
        if kind == K.VALVE_IDEAL:
            uv = u[i]
            dx[b + 1] = 0.0
            dx[b + 2] = 0.0
        elif kind == K.VALVE_FIRST:
            uv = x[b + 1]
            dx[b + 1] = pp[K.P_WV] * (u[i] - uv)
            dx[b + 2] = 0.0
        else:
            uv = x[b + 1]
            dx[b + 1] = x[b + 2]
            dx[b + 2] = pp[K.P_WV] ** 2 * (u[i] - uv) - 2.0 * pp[K.P_ZV] * pp[K.P_WV] * x[b + 2]
        vi = row_dot(ga, i, x, X_QD)
        f = pp[K.P_AREA] * x[b] - pp[K.P_BP] * vi
        g0 += ga[i, G_J] * f
        g1 += ga[i, G_J + 1] * f
        g2 += ga[i, G_J + 2] * f
        g3 += ga[i, G_J + 3] * f
        g4 += ga[i, G_J + 4] * f
        g5 += ga[i, G_J + 5] * f
        dx[b] = pp[K.P_STIFF] * (pp[K.P_KQ] * uv - pp[K.P_AREA] * vi - pp[K.P_KCE] * x[b])
    fx, fy = bearing_friction(x, psi_v, pp)
    g0 -= fx
    g1 -= fy
    g2 -= mp[M_WEIGHT]
    if mp[M_SPEC] != 0.0:
        sx, sy = specimen_force(x, mp)
        hs, ws = mp[M_HS], mp[M_WS]
        g0 += sx
        g1 += sy
        # the springs hold it at h_s; its weight acts where it is (tilt and sway, Eq. 9.5)
        g3 += -hs * sy - ws * (x[X_S + 1] - x[X_Q + 1])
        g4 += hs * sx + ws * (x[X_S] - x[X_Q])
        dx[X_S], dx[X_S + 1] = x[X_SD], x[X_SD + 1]
        dx[X_SD], dx[X_SD + 1] = -sx * mp[M_INV_MS], -sy * mp[M_INV_MS]
    else:
        dx[X_S] = dx[X_S + 1] = dx[X_SD] = dx[X_SD + 1] = 0.0
    for k in range(N_Q):
        dx[X_Q + k] = x[X_QD + k]
    dx[X_QD] = g0 * mp[M_INV_MH]
    dx[X_QD + 1] = g1 * mp[M_INV_MH]
    dx[X_QD + 2] = g2 * mp[M_INV_MZ]
    dx[X_QD + 3] = g3 * mp[M_INV_IR]
    dx[X_QD + 4] = g4 * mp[M_INV_IP]
    dx[X_QD + 5] = g5 * mp[M_INV_IY]
    dx[X_Z] = dx[X_Z + 1] = 0.0


@njit(cache=True, error_model="numpy")
def _relax_bristles(x, pp, h, cache):
    """Exact step of z′ = v − ψ(|v|) z over ``h`` at frozen v (as the planar kernel)."""
    vx, vy = x[X_QD], x[X_QD + 1]
    if vx != cache[0] or vy != cache[1]:
        cache[0], cache[1] = vx, vy
        cache[2] = bearing_psi(vx, vy, pp)
        cache[3], cache[4] = relax_factor(cache[2], h)
    if pp[K.P_FRICTION] != 0.0:
        x[X_Z] = relax_with(x[X_Z], vx, h, cache[3], cache[4])
        x[X_Z + 1] = relax_with(x[X_Z + 1], vy, h, cache[3], cache[4])


@njit(cache=True, error_model="numpy")
def plant_step(x, u, pp, mp, ga, h, work, cache):
    """Advance the plant by ``h`` s with valve commands ``u`` (V), Strang split (§6)."""
    _relax_bristles(x, pp, 0.5 * h, cache)
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    n = x.shape[0]
    rates(x, u, pp, mp, ga, k1, cache[2])
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k1[i]
    rates(xt, u, pp, mp, ga, k2, bearing_psi(xt[X_QD], xt[X_QD + 1], pp))
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k2[i]
    rates(xt, u, pp, mp, ga, k3, bearing_psi(xt[X_QD], xt[X_QD + 1], pp))
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    rates(xt, u, pp, mp, ga, k4, bearing_psi(xt[X_QD], xt[X_QD + 1], pp))
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    _relax_bristles(x, pp, 0.5 * h, cache)


@njit(cache=True, error_model="numpy")
def _normal_velocities(x, ga, nl, cs, slot):
    """Each actuator's measured horizontal platen velocity normal to its line, into
    ``cs[i, slot]`` (the planar backstepping law's v_t, §5); 0 for a vertical actuator."""
    vx = vy = 0.0
    for i in range(ga.shape[0]):
        vm = row_dot(ga, i, x, X_QD) + nl[i, 1]
        vx += ga[i, G_RDX] * vm
        vy += ga[i, G_RDY] * vm
    for i in range(ga.shape[0]):
        cs[i, slot] = ga[i, G_TX] * vx + ga[i, G_TY] * vy


@njit(cache=True, error_model="numpy")
def _record(row, x, pp, mp, ga, zh0, zh1, cs, rf, loop, ul, nl, qdd, psi_v):
    """Fill one data-rate row of ``out`` (layout ``C_*``, ``A_*``)."""
    for k in range(N_Q):
        row[C_Q + k] = x[X_Q + k]
        row[C_QD + k] = x[X_QD + k]
        row[C_QDD + k] = qdd[k]
    row[C_FRICTION], row[C_FRICTION + 1] = bearing_friction(x, psi_v, pp)
    row[C_Z], row[C_Z + 1] = x[X_Z], x[X_Z + 1]
    sx, sy = specimen_force(x, mp)
    for k in range(2):
        row[C_SPEC + k] = x[X_S + k]
        row[C_SPEC_V + k] = x[X_SD + k]
    row[C_SPEC_ACC] = -sx * mp[M_INV_MS] if mp[M_SPEC] != 0.0 else qdd[0]
    row[C_SPEC_ACC + 1] = -sy * mp[M_INV_MS] if mp[M_SPEC] != 0.0 else qdd[1]
    fight = 0.0
    for i in range(ga.shape[0]):
        c = C_ACT + A_STRIDE * i
        p = x[X_ACT + ACT_STRIDE * i]
        fight += ga[i, G_NULL] * pp[K.P_AREA] * (p - ga[i, G_P0])
        row[c + A_DISP] = ga[i, G_GAIN] * row_dot(ga, i, x, X_Q) + nl[i, 0]
        row[c + A_VEL] = row_dot(ga, i, x, X_QD) + nl[i, 1]
        row[c + A_PRESSURE] = p + nl[i, 2]
        row[c + A_VOLTAGE] = ul[i]
        row[c + A_ACC] = loop[i, K.L_ACC] + nl[i, 3]
        row[c + A_REF] = rf[i, 0]
        row[c + A_FORCE] = pp[K.P_AREA] * p
        row[c + A_ZH0] = cs[i, zh0] if zh0 >= 0 else 0.0
        row[c + A_ZH1] = cs[i, zh1] if zh1 >= 0 else 0.0
    row[C_FIGHT] = fight
    row[C_BALANCE] = 0.0


@njit(cache=True, error_model="numpy")
def _filter_command(rf_i, d, ad, bd, rnew):
    """One control-rate step of the 4th-order command filter of one actuator."""
    for r in range(4):
        acc_r = bd[r] * d
        for c in range(4):
            acc_r += ad[r, c] * rf_i[c]
        rnew[r] = acc_r
    for r in range(4):
        rf_i[r] = rnew[r]


@njit(RUN_FRAME_SIGNATURE, cache=True, error_model="numpy")
def run_frame(cmd, n_ctrl, n_sub, dt, pp, mp, ga, step, cp, x, cs, rf, ad, bd, noise, loop,
              balance, out, il, ist, zh0, zh1):
    """Play one frame of actuator stroke commands ``cmd`` (N × actuators, m).

    The arguments and the return value are those of :func:`multiaxis_kernel.run_frame`, with
    this module's layouts (``X_*``, ``M_*``, ``G_*``, ``C_*``); ``balance`` is unused (no force
    balance on a triaxial table). Every actuator's force interlock watches its chamber's
    force, dead weight included.
    """
    n_act = ga.shape[0]
    h = dt / n_sub
    work = np.empty((5, x.shape[0]))
    cache = np.empty(5)
    cache[0] = cache[1] = np.nan  # no cached velocity yet
    cache[2] = 0.0
    noisy = noise.shape[0] > 0
    nl = np.zeros((n_act, 4))
    ul = np.zeros(n_act)
    rnew = np.empty(4)
    qdd = np.zeros(N_Q)
    watch = np.empty(2)  # one actuator's [stroke, stroke rate] for K.interlock_step
    area = pp[K.P_AREA]
    j = 0
    slot = int(mp[M_VT_SLOT])
    for k in range(cmd.shape[0]):
        for s in range(n_ctrl):
            if noisy:
                for i in range(n_act):
                    nl[i, 0] = pp[K.P_NY] * noise[j, i, 0]
                    nl[i, 1] = pp[K.P_NV] * noise[j, i, 1]
                    nl[i, 2] = pp[K.P_NP] * noise[j, i, 2]
                    nl[i, 3] = pp[K.P_NA] * noise[j, i, 3]
            if slot >= 0:
                _normal_velocities(x, ga, nl, cs, slot)
            for i in range(n_act):
                # the controller's pressure is tared at the static load (§9.2)
                ym = ga[i, G_GAIN] * row_dot(ga, i, x, X_Q) + nl[i, 0]
                vm = row_dot(ga, i, x, X_QD) + nl[i, 1]
                pm = x[X_ACT + ACT_STRIDE * i] - ga[i, G_P0] + nl[i, 2]
                r = rf[i]
                u = step(ym, vm, pm, loop[i, K.L_ACC] + nl[i, 3], r[0], r[1], r[2], r[3],
                         cp[i], cs[i], dt)
                u = K._valve_lead(u, pp, loop[i])
                ul[i] = (loop[i, K.L_UPREV] if pp[K.P_DELAY] != 0.0 else u) + ga[i, G_U0]
                loop[i, K.L_UPREV] = u
            for _ in range(n_sub):
                plant_step(x, ul, pp, mp, ga, h, work, cache)
            rates(x, ul, pp, mp, ga, work[0], cache[2])
            for q in range(N_Q):
                qdd[q] = work[0, X_QD + q]
            for i in range(n_act):
                acc_i = 0.0
                for q in range(N_Q):
                    acc_i += ga[i, G_J + q] * qdd[q]
                watch[0] = row_dot(ga, i, x, X_Q)
                watch[1] = row_dot(ga, i, x, X_QD)
                if K.interlock_step(watch, acc_i, area * x[X_ACT + ACT_STRIDE * i], rf[i, 0], il,
                                    ist[i]):
                    return k  # the frame stops here: rows 0..k-1 are complete
                loop[i, K.L_ACC] = acc_i
                d0 = loop[i, K.L_DPREV]
                _filter_command(rf[i], d0 + (cmd[k, i] - d0) * (s + 1) / n_ctrl, ad, bd, rnew)
            j += 1
        for i in range(n_act):
            loop[i, K.L_DPREV] = cmd[k, i]
        _record(out[k], x, pp, mp, ga, zh0, zh1, cs, rf, loop, ul, nl, qdd, cache[2])
        total = 0.0
        for i in range(x.shape[0]):
            total += x[i]
        if not np.isfinite(total):
            ist[0, K.S_TRIP], ist[0, K.S_VALUE] = K.D_NONFINITE, total
            ist[0, K.S_TIME] = ist[0, K.S_COUNT] * il[K.IL_DT]
            return k
    return cmd.shape[0]
