"""The multi-axis simulation kernel: platen + planar LuGre bearing + N actuators (numba).

One control sample, as in the single-axis kernel (``plant/kernel.py``): measure every actuator
(stroke, velocity, pressure, acceleration, with optional noise), compute each actuator's valve
command with its own inner loop (a law with a friction model first receives the measured
platen velocity normal to its actuator's line, docs/multiaxis.md §5), advance the plant
``substeps`` times and each command filter once; force balance compensation updates its
correction from the measured pressures. The plant
step is the same Strang split: exact half-steps of the planar bristle vector z around an RK4 step
of the other states (docs/multiaxis.md §6). Every actuator is watched by the single-axis
interlocks (``kernel.interlock_step``). Every array argument is state carried across frames.

Equations: docs/multiaxis.md. The actuators' hydraulics, valve, sensor noise, delay and lead use
the single-axis parameter vector (``kernel.P_*``), its friction entries holding the planar
bearing's LuGre parameters.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ..control.lugre import psi, relax_factor, relax_with
from ..control.step import STEP_TYPE
from . import kernel as K  # the single-axis actuator: its parameter layout, valve lead, interlocks

# state: platen q = (x, y, θ) and q̇, bristle vector z, specimen position and velocity (absolute),
# then per actuator [p_L, valve state 1, valve state 2]
X_Q, X_QD, X_Z, X_S, X_SD, X_ACT = 0, 3, 6, 8, 10, 12
ACT_STRIDE = 3

# mechanical parameters
# (M_VT_SLOT: the controller-state slot that receives the measured normal velocity, -1 none)
(M_INV_MASS, M_INV_YAW, M_SPEC, M_INV_MS, M_KXX, M_KXY, M_KYY, M_CXX, M_CXY, M_CYY, M_RSX,
 M_RSY, M_INV_L, M_BALANCE, M_VT_SLOT) = range(15)
N_MECH = 15

# per-actuator geometry: line of action n, its normal t, attachment r, sensor gain, redundant n,
# the actuator's column of the readout matrix R for x and y (docs §2)
G_NX, G_NY, G_TX, G_TY, G_RX, G_RY, G_GAIN, G_NULL, G_RDX, G_RDY = range(10)
N_GEOM = 10

# recorded columns: platen (true), friction, bristles, specimen, force fight, then per actuator
(C_Q, C_QD, C_QDD, C_FRICTION, C_Z, C_SPEC, C_SPEC_V, C_SPEC_ACC, C_FIGHT, C_BALANCE,
 C_ACT) = (0, 3, 6, 9, 11, 13, 15, 17, 19, 20, 21)
(A_DISP, A_VEL, A_PRESSURE, A_VOLTAGE, A_ACC, A_REF, A_FORCE, A_ZH0, A_ZH1) = range(9)
A_STRIDE = 9


def n_states(n_act: int) -> int:
    return X_ACT + ACT_STRIDE * n_act


def n_columns(n_act: int) -> int:
    return C_ACT + A_STRIDE * n_act


@njit(cache=True, error_model="numpy")
def line(x, ga, i, inv_l):
    """Stroke l_i (m), its gradient ∂l/∂q (j0, j1, j2) and the normal offset s (docs §1)."""
    th = x[X_Q + 2]
    rx, ry = ga[i, G_RX], ga[i, G_RY]
    dx = x[X_Q] - th * ry
    dy = x[X_Q + 1] + th * rx
    s = ga[i, G_TX] * dx + ga[i, G_TY] * dy
    gx = ga[i, G_NX] + s * inv_l * ga[i, G_TX]
    gy = ga[i, G_NY] + s * inv_l * ga[i, G_TY]
    ell = ga[i, G_NX] * dx + ga[i, G_NY] * dy + 0.5 * inv_l * s * s
    return ell, gx, gy, -gx * ry + gy * rx, s


@njit(cache=True, error_model="numpy")
def specimen_force(x, mp):
    """Force of the specimen's spring and damper on the platen, N: K w + C w′ (docs §3)."""
    th, om = x[X_Q + 2], x[X_QD + 2]
    rx, ry = mp[M_RSX], mp[M_RSY]
    wx = x[X_S] - (x[X_Q] - th * ry)
    wy = x[X_S + 1] - (x[X_Q + 1] + th * rx)
    ux = x[X_SD] - (x[X_QD] - om * ry)
    uy = x[X_SD + 1] - (x[X_QD + 1] + om * rx)
    fx = mp[M_KXX] * wx + mp[M_KXY] * wy + mp[M_CXX] * ux + mp[M_CXY] * uy
    fy = mp[M_KXY] * wx + mp[M_KYY] * wy + mp[M_CXY] * ux + mp[M_CYY] * uy
    return fx, fy


@njit(cache=True, error_model="numpy")
def planar_psi(vx, vy, pp):
    """ψ(|v|) = σ0 |v|/G(|v|), 1/s, of the planar bearing (0 with friction off)."""
    if pp[K.P_FRICTION] == 0.0:
        return 0.0
    return psi(math.sqrt(vx * vx + vy * vy), pp[K.P_S0], pp[K.P_FC], pp[K.P_FS], pp[K.P_VS])


@njit(cache=True, error_model="numpy")
def planar_friction(x, psi_v, pp):
    """F = σ0 z + σ1 z′ + σ2 v, N (vector), z′ = v − ψ(|v|) z (docs §1); ψ given."""
    if pp[K.P_FRICTION] == 0.0:
        return 0.0, 0.0
    vx, vy = x[X_QD], x[X_QD + 1]
    zx, zy = x[X_Z], x[X_Z + 1]
    fx = pp[K.P_S0] * zx + pp[K.P_S1] * (vx - psi_v * zx) + pp[K.P_S2] * vx
    fy = pp[K.P_S0] * zy + pp[K.P_S1] * (vy - psi_v * zy) + pp[K.P_S2] * vy
    return fx, fy


@njit(cache=True, error_model="numpy")
def rates(x, u, pp, mp, ga, dx, psi_v):
    """Time derivatives of every state but z (frozen); platen acceleration in dx[X_QD:]."""
    qx = qy = qt = 0.0
    inv_l = mp[M_INV_L]
    kind = pp[K.P_VALVE]
    for i in range(ga.shape[0]):
        b = X_ACT + ACT_STRIDE * i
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
        _, j0, j1, j2, _ = line(x, ga, i, inv_l)
        vi = j0 * x[X_QD] + j1 * x[X_QD + 1] + j2 * x[X_QD + 2]
        f = pp[K.P_AREA] * x[b] - pp[K.P_BP] * vi
        qx += j0 * f
        qy += j1 * f
        qt += j2 * f
        dx[b] = pp[K.P_STIFF] * (pp[K.P_KQ] * uv - pp[K.P_AREA] * vi - pp[K.P_KCE] * x[b])
    fx, fy = planar_friction(x, psi_v, pp)
    qx -= fx
    qy -= fy
    if mp[M_SPEC] != 0.0:
        sx, sy = specimen_force(x, mp)
        qx += sx
        qy += sy
        qt += -mp[M_RSY] * sx + mp[M_RSX] * sy
        dx[X_S], dx[X_S + 1] = x[X_SD], x[X_SD + 1]
        dx[X_SD], dx[X_SD + 1] = -sx * mp[M_INV_MS], -sy * mp[M_INV_MS]
    else:
        dx[X_S] = dx[X_S + 1] = dx[X_SD] = dx[X_SD + 1] = 0.0
    for k in range(3):
        dx[X_Q + k] = x[X_QD + k]
    dx[X_QD] = qx * mp[M_INV_MASS]
    dx[X_QD + 1] = qy * mp[M_INV_MASS]
    dx[X_QD + 2] = qt * mp[M_INV_YAW]  # 0 on a biaxial table: θ and θ′ stay 0
    dx[X_Z] = dx[X_Z + 1] = 0.0


@njit(cache=True, error_model="numpy")
def _relax_bristles(x, pp, h, cache):
    """Exact step of z′ = v − ψ(|v|) z over ``h`` at frozen v; ψ cached per velocity vector.

    ``cache`` = [vx, vy, ψ, a, e^{−a}]: both components relax at the one rate ψ(|v|).
    """
    vx, vy = x[X_QD], x[X_QD + 1]
    if vx != cache[0] or vy != cache[1]:
        cache[0], cache[1] = vx, vy
        cache[2] = planar_psi(vx, vy, pp)
        cache[3], cache[4] = relax_factor(cache[2], h)
    if pp[K.P_FRICTION] != 0.0:
        x[X_Z] = relax_with(x[X_Z], vx, h, cache[3], cache[4])
        x[X_Z + 1] = relax_with(x[X_Z + 1], vy, h, cache[3], cache[4])


@njit(cache=True, error_model="numpy")
def plant_step(x, u, pp, mp, ga, h, work, cache):
    """Advance the plant by ``h`` s with valve commands ``u`` (V), Strang split (docs §6)."""
    _relax_bristles(x, pp, 0.5 * h, cache)
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    n = x.shape[0]
    rates(x, u, pp, mp, ga, k1, cache[2])
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k1[i]
    rates(xt, u, pp, mp, ga, k2, planar_psi(xt[X_QD], xt[X_QD + 1], pp))
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k2[i]
    rates(xt, u, pp, mp, ga, k3, planar_psi(xt[X_QD], xt[X_QD + 1], pp))
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    rates(xt, u, pp, mp, ga, k4, planar_psi(xt[X_QD], xt[X_QD + 1], pp))
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    _relax_bristles(x, pp, 0.5 * h, cache)


@njit(cache=True, error_model="numpy")
def _control(i, x, pp, mp, ga, step, cp, cs, rf, loop, nz, dt):
    """Measure actuator ``i`` (noise ``nz`` = [n_y, n_v, n_p, n_a]) and run its inner loop."""
    ell, j0, j1, j2, _ = line(x, ga, i, mp[M_INV_L])
    vi = j0 * x[X_QD] + j1 * x[X_QD + 1] + j2 * x[X_QD + 2]
    ym = ga[i, G_GAIN] * ell + nz[0]
    vm, pm, am = vi + nz[1], x[X_ACT + ACT_STRIDE * i] + nz[2], loop[i, K.L_ACC] + nz[3]
    r = rf[i]
    u = step(ym, vm, pm, am, r[0], r[1], r[2], r[3], cp[i], cs[i], dt)
    return K._valve_lead(u, pp, loop[i]), pm


@njit(cache=True, error_model="numpy")
def _normal_velocities(x, ga, mp, nl, cs, slot):
    """Write each actuator's measured platen velocity normal to its line into ``cs[i, slot]``.

    The platen velocity is the readout ``R`` of the measured stroke rates (docs §2), so each
    controller sees what its sensors and the others' show, noise included; the planar
    backstepping law (``control.planar_backstepping``, docs §5) takes ψ of the speed from it.
    """
    vx = vy = 0.0
    for i in range(ga.shape[0]):
        _, j0, j1, j2, _ = line(x, ga, i, mp[M_INV_L])
        vm = j0 * x[X_QD] + j1 * x[X_QD + 1] + j2 * x[X_QD + 2] + nl[i, 1]
        vx += ga[i, G_RDX] * vm
        vy += ga[i, G_RDY] * vm
    for i in range(ga.shape[0]):
        cs[i, slot] = ga[i, G_TX] * vx + ga[i, G_TY] * vy


@njit(cache=True, error_model="numpy")
def _record(row, x, pp, mp, ga, zh0, zh1, cs, rf, loop, ul, nl, qdd, psi_v, balance):
    """Fill one data-rate row of ``out`` (layout ``C_*``, ``A_*``)."""
    for k in range(3):
        row[C_Q + k] = x[X_Q + k]
        row[C_QD + k] = x[X_QD + k]
        row[C_QDD + k] = qdd[k]
    row[C_FRICTION], row[C_FRICTION + 1] = planar_friction(x, psi_v, pp)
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
        ell, j0, j1, j2, _ = line(x, ga, i, mp[M_INV_L])
        p = x[X_ACT + ACT_STRIDE * i]
        fight += ga[i, G_NULL] * pp[K.P_AREA] * p
        row[c + A_DISP] = ga[i, G_GAIN] * ell + nl[i, 0]
        row[c + A_VEL] = j0 * x[X_QD] + j1 * x[X_QD + 1] + j2 * x[X_QD + 2] + nl[i, 1]
        row[c + A_PRESSURE] = p + nl[i, 2]
        row[c + A_VOLTAGE] = ul[i]
        row[c + A_ACC] = loop[i, K.L_ACC] + nl[i, 3]
        row[c + A_REF] = rf[i, 0]
        row[c + A_FORCE] = pp[K.P_AREA] * p
        row[c + A_ZH0] = cs[i, zh0] if zh0 >= 0 else 0.0
        row[c + A_ZH1] = cs[i, zh1] if zh1 >= 0 else 0.0
    row[C_FIGHT] = fight
    row[C_BALANCE] = balance


_V, _M, _I = types.float64[::1], types.float64[:, ::1], types.int64
#: compiled once for every controller: it arrives as a function pointer (as ``kernel.run_frame``)
RUN_FRAME_SIGNATURE = _I(_M, _I, _I, types.float64, _V, _V, _M, STEP_TYPE, _M, _V, _M, _M, _M,
                         _V, types.float64[:, :, ::1], _M, _V, _M, _V, _M, _I, _I)


@njit(RUN_FRAME_SIGNATURE, cache=True, error_model="numpy")
def run_frame(cmd, n_ctrl, n_sub, dt, pp, mp, ga, step, cp, x, cs, rf, ad, bd, noise, loop,
              balance, out, il, ist, zh0, zh1):
    """Play one frame of actuator displacement commands ``cmd`` (N × actuators, m).

    Parameters
    ----------
    cmd : (N, n_act) float64
        Actuator stroke commands at the data rate, m (the DOF drive through the transformation
        matrix, docs/multiaxis.md §2), linearly interpolated to the control rate.
    n_ctrl, n_sub : int
        Control samples per data sample; plant steps per control sample.
    dt : float
        Control interval, s.
    pp, mp, ga : float64 arrays
        Actuator/friction parameters (``kernel.P_*``), mechanics (``M_*``), geometry
        (n_act × ``G_*``).
    step : function of type ``control.step.STEP_TYPE``
        The inner loop's step (``control.registry``), the same law on every actuator.
    cp, cs, rf, loop : 2-D float64 arrays, one row per actuator
        Controller parameters and state, command-filter state, loop state (``kernel.L_*``).
    x : float64 array
        Plant state (``X_*``), updated in place.
    ad, bd : float64 arrays
        The 4th-order command filter at the control rate.
    noise : (N * n_ctrl, n_act, 4) float64
        Standard-normal samples for each actuator's y, v, p, a sensors (zero rows: no noise).
    balance : (1,) float64
        Force balance correction along the redundant direction, m (state).
    out : (N, n_columns) float64
        Response at the data rate, filled in place.
    il, ist : float64 arrays
        Interlock thresholds (``kernel.IL_*``) and one detector state per actuator
        (n_act × ``kernel.N_IST``): every actuator is watched as the single-axis table is
        (:func:`kernel.interlock_step` on its stroke, stroke rate, acceleration, force, tracking).
    zh0, zh1 : int
        Slots of each actuator's ``cs`` recorded as its observer channels (-1: none).

    Returns
    -------
    int
        Rows filled: N, or fewer if an actuator's interlock tripped (``ist[i, K.S_TRIP]``) or a
        state stopped being finite (``ist[0, K.S_TRIP] = K.D_NONFINITE``).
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
    qdd = np.zeros(3)
    watch = np.empty(2)  # one actuator's [stroke, stroke rate] for K.interlock_step
    area = pp[K.P_AREA]
    j = 0
    slot = int(mp[M_VT_SLOT])
    for k in range(cmd.shape[0]):
        for s in range(n_ctrl):
            fight = 0.0
            if noisy:
                for i in range(n_act):
                    nl[i, 0] = pp[K.P_NY] * noise[j, i, 0]
                    nl[i, 1] = pp[K.P_NV] * noise[j, i, 1]
                    nl[i, 2] = pp[K.P_NP] * noise[j, i, 2]
                    nl[i, 3] = pp[K.P_NA] * noise[j, i, 3]
            if slot >= 0:
                _normal_velocities(x, ga, mp, nl, cs, slot)
            for i in range(n_act):
                u, pm = _control(i, x, pp, mp, ga, step, cp, cs, rf, loop, nl[i], dt)
                fight += ga[i, G_NULL] * area * pm
                ul[i] = loop[i, K.L_UPREV] if pp[K.P_DELAY] != 0.0 else u
                loop[i, K.L_UPREV] = u
            for _ in range(n_sub):
                plant_step(x, ul, pp, mp, ga, h, work, cache)
            rates(x, ul, pp, mp, ga, work[0], cache[2])
            for q in range(3):
                qdd[q] = work[0, X_QD + q]
            # force balance: integrate the measured fight into a correction along n (docs §4)
            balance[0] -= mp[M_BALANCE] * fight * dt
            for i in range(n_act):
                ell, j0, j1, j2, _ = line(x, ga, i, mp[M_INV_L])
                sdot = (ga[i, G_TX] * (x[X_QD] - x[X_QD + 2] * ga[i, G_RY])
                        + ga[i, G_TY] * (x[X_QD + 1] + x[X_QD + 2] * ga[i, G_RX]))
                acc_i = j0 * qdd[0] + j1 * qdd[1] + j2 * qdd[2] + mp[M_INV_L] * sdot * sdot
                watch[0] = ell
                watch[1] = j0 * x[X_QD] + j1 * x[X_QD + 1] + j2 * x[X_QD + 2]
                if K.interlock_step(watch, acc_i, area * x[X_ACT + ACT_STRIDE * i], rf[i, 0], il,
                                  ist[i]):
                    return k  # the frame stops here: rows 0..k-1 are complete
                loop[i, K.L_ACC] = acc_i
                d0 = loop[i, K.L_DPREV]
                d = d0 + (cmd[k, i] - d0) * (s + 1) / n_ctrl + balance[0] * ga[i, G_NULL]
                for r in range(4):
                    acc_r = bd[r] * d
                    for c in range(4):
                        acc_r += ad[r, c] * rf[i, c]
                    rnew[r] = acc_r
                for r in range(4):
                    rf[i, r] = rnew[r]
            j += 1
        for i in range(n_act):
            loop[i, K.L_DPREV] = cmd[k, i]
        _record(out[k], x, pp, mp, ga, zh0, zh1, cs, rf, loop, ul, nl, qdd, cache[2],
                balance[0])
        total = 0.0
        for i in range(x.shape[0]):
            total += x[i]
        if not np.isfinite(total):
            ist[0, K.S_TRIP], ist[0, K.S_VALUE] = K.D_NONFINITE, total
            ist[0, K.S_TIME] = ist[0, K.S_COUNT] * il[K.IL_DT]
            return k
    return cmd.shape[0]
