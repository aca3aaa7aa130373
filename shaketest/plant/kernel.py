"""The fixed-step simulation kernel: plant + inner-loop controller, frame by frame (numba).

One control sample: measure (with optional noise), compute u with the selected controller, apply
it (optionally one sample late) over the control interval, advance the plant ``substeps`` times
and the command filter once. The plant step is Strang-split: the stiff LuGre bristle state z takes
exact exponential half-steps (stable for any |v|/g(v), docs/theory.md §2) around an RK4 step of the
hydraulic/mechanical states with z frozen. Every array argument is state carried across frames.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from ..control.lugre import psi, relax_factor, relax_with
from ..control.step import STEP_TYPE
from . import hysteresis as H

# valve models
VALVE_IDEAL, VALVE_FIRST, VALVE_SECOND = 0, 1, 2

# plant parameter vector layout
(P_AREA, P_KQ, P_STIFF, P_KCE, P_BP, P_UMAX, P_VALVE, P_WV, P_ZV, P_FRICTION, P_S0, P_S1,
 P_S2, P_FC, P_FS, P_VS, P_SDOF, P_MASS, P_MS, P_KS, P_CS, P_NY, P_NV, P_NP, P_NA,
 P_DELAY, P_LEAD_B0, P_LEAD_B1, P_LEAD_A1, P_INV_MASS, P_INV_MS, P_LEAD_B2,
 P_LEAD_A2) = range(33)
N_PLANT_PARAMS = 33
#: P_SDOF: rigid payload, linear SDOF specimen, hysteretic storeys (plant/hysteresis.py, whose
#: parameters, states, loop slots and channels follow the kernel's own)
PAYLOAD_RIGID, SPECIMEN_LINEAR, SPECIMEN_HYSTERETIC = 0.0, 1.0, 2.0

# plant state layout
X_Y, X_V, X_P, X_Z, X_XV1, X_XV2, X_XS, X_VS = range(8)
N_STATES = 8

# loop state: previous data-rate command, delayed u, last acceleration, valve-lead filter memory
L_DPREV, L_UPREV, L_ACC, L_LEAD_IN, L_LEAD_OUT, L_LEAD_IN2, L_LEAD_OUT2 = range(7)
N_LOOP = 7

# recorded channels (columns of ``out``)
(CH_ACC, CH_DISP, CH_VEL, CH_PRESSURE, CH_VOLTAGE, CH_FRICTION, CH_Z, CH_ZH0, CH_ZH1, CH_REF,
 CH_SPEC_ACC) = range(11)
N_CHANNELS = 11


@njit(cache=True, error_model="numpy")
def _psi(v, pp):
    """ψ(v) = σ0|v|/g(v), 1/s, of the plant's friction (0 with friction off)."""
    if pp[P_FRICTION] == 0.0:
        return 0.0
    return psi(v, pp[P_S0], pp[P_FC], pp[P_FS], pp[P_VS])


@njit(cache=True, error_model="numpy")
def _friction_force(v, z, psi_v, pp):
    """LuGre F_f = σ0 z + σ1 ż + σ2 v, N, with ż = v − ψ(v) z (docs/theory.md §2); ψ(v) given."""
    if pp[P_FRICTION] == 0.0:
        return 0.0
    zdot = v - psi_v * z
    return pp[P_S0] * z + pp[P_S1] * zdot + pp[P_S2] * v


@njit(cache=True, error_model="numpy")
def _rates(x, u, pp, dx, psi_v, storeys):
    """Time derivatives of the non-bristle states (z frozen); returns table acceleration.

    ``psi_v`` is ψ(x[X_V]) (:func:`_psi`), passed in because the caller often has it already.
    ``storeys`` is ``pp`` on a plant with hysteretic storeys, else None: it only selects the
    compiled variant (:func:`_play_frame`); the storeys read their parameters from ``pp``.
    """
    kind = pp[P_VALVE]
    if kind == VALVE_IDEAL:
        uv = u
        dx[X_XV1] = 0.0
        dx[X_XV2] = 0.0
    elif kind == VALVE_FIRST:
        uv = x[X_XV1]
        dx[X_XV1] = pp[P_WV] * (u - uv)
        dx[X_XV2] = 0.0
    else:
        uv = x[X_XV1]
        dx[X_XV1] = x[X_XV2]
        dx[X_XV2] = pp[P_WV] ** 2 * (u - uv) - 2.0 * pp[P_ZV] * pp[P_WV] * x[X_XV2]
    v = x[X_V]
    p = x[X_P]
    force = pp[P_AREA] * p - _friction_force(v, x[X_Z], psi_v, pp) - pp[P_BP] * v
    if pp[P_SDOF] == SPECIMEN_LINEAR:
        spring = pp[P_KS] * (x[X_XS] - x[X_Y]) + pp[P_CS] * (x[X_VS] - v)
        force += spring
        dx[X_XS] = x[X_VS]
        dx[X_VS] = -spring * pp[P_INV_MS]
    elif storeys is not None:
        force += H.storey_rates(x, x[X_Y], v, pp, dx)
        dx[X_XS] = 0.0
        dx[X_VS] = 0.0
    else:
        dx[X_XS] = 0.0
        dx[X_VS] = 0.0
    acc = force * pp[P_INV_MASS]  # reciprocals: a division costs several multiplications
    dx[X_Y] = v
    dx[X_V] = acc
    dx[X_P] = pp[P_STIFF] * (pp[P_KQ] * uv - pp[P_AREA] * v - pp[P_KCE] * p)
    dx[X_Z] = 0.0
    return acc


@njit(cache=True, error_model="numpy")
def _relax_bristles(x, pp, h, cache):
    """Exact bristle step over ``h`` at frozen v (always the same ``h``, half a plant step).

    ``cache`` = [v, ψ(v), a, e^{−a}] for the last v seen: the half-step that ends one plant step
    and the one that starts the next, and the first RK4 stage, share one ψ and one exponential.
    """
    v = x[X_V]
    if v != cache[0]:
        cache[0] = v
        cache[1] = _psi(v, pp)
        cache[2], cache[3] = relax_factor(cache[1], h)
    if pp[P_FRICTION] != 0.0:
        x[X_Z] = relax_with(x[X_Z], v, h, cache[2], cache[3])


@njit(cache=True, error_model="numpy")
def plant_step(x, u, pp, h, work, storeys):
    """Advance the plant state ``x`` by ``h`` s with valve command ``u`` V (Strang split).

    ``work`` is a (6, len(x)) scratch array whose last row caches [v, ψ(v), a, e^{−a}]
    between steps (see :func:`_relax_bristles`); on return ``work[5, 1]`` is ψ of the final
    velocity.
    """
    cache = work[5]
    _relax_bristles(x, pp, 0.5 * h, cache)
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    _rates(x, u, pp, k1, cache[1], storeys)
    nx = N_STATES if storeys is None else x.shape[0]  # more with hysteretic storeys
    for i in range(nx):
        xt[i] = x[i] + 0.5 * h * k1[i]
    _rates(xt, u, pp, k2, _psi(xt[X_V], pp), storeys)
    for i in range(nx):
        xt[i] = x[i] + 0.5 * h * k2[i]
    _rates(xt, u, pp, k3, _psi(xt[X_V], pp), storeys)
    for i in range(nx):
        xt[i] = x[i] + h * k3[i]
    _rates(xt, u, pp, k4, _psi(xt[X_V], pp), storeys)
    for i in range(nx):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    _relax_bristles(x, pp, 0.5 * h, cache)


@njit(cache=True, error_model="numpy")
def _valve_lead(u, pp, loop):
    """The controller's valve lead, a biquad (plant/valve_lead.py); identity when it has none.

    A first-order lead has b2 = a2 = 0: its terms add exact zeros, so it computes the same
    numbers as a first-order section.
    """
    y = pp[P_LEAD_B0] * u + pp[P_LEAD_B1] * loop[L_LEAD_IN] - pp[P_LEAD_A1] * loop[L_LEAD_OUT]
    y += pp[P_LEAD_B2] * loop[L_LEAD_IN2] - pp[P_LEAD_A2] * loop[L_LEAD_OUT2]
    loop[L_LEAD_IN2] = loop[L_LEAD_IN]
    loop[L_LEAD_OUT2] = loop[L_LEAD_OUT]
    loop[L_LEAD_IN] = u
    loop[L_LEAD_OUT] = y
    return min(max(y, -pp[P_UMAX]), pp[P_UMAX])


# -- interlocks (docs/safety.md): thresholds ``il``, detector state ``ist`` ----------------------
# detectors, in the order of shaketest.safety.interlocks.DETECTORS; D_NONFINITE: a state is NaN/inf;
# D_STOREY_DRIFT: a hysteretic specimen's storey drift (checked in run_frame, not interlock_step)
D_DISP, D_VEL, D_ACC, D_FORCE, D_TRACK, D_HF, D_NONFINITE, D_STOREY_DRIFT = range(8)
N_DETECTORS = 6
# il: the six thresholds, then the control interval, the high-pass biquad, the RMS smoothing,
# the ringing threshold squared (compared with the mean square: no root per sample) and the
# storey-drift threshold, m (inf: none, every specimen that is not hysteretic)
IL_DT, IL_B0, IL_B1, IL_B2, IL_A1, IL_A2, IL_ALPHA, IL_HF_SQUARED, IL_DRIFT = range(6, 15)
N_IL = 15
# ist: biquad memory, mean square, control samples since the session opened, the trip
# (detector or -1, value, time s), then the running peak of each detector's value (of the
# ringing detector: its peak mean square), then the storey that tripped (1-based) and the
# running peak of |storey drift| over the storeys, m
S_W1, S_W2, S_MS, S_COUNT, S_TRIP, S_VALUE, S_TIME = range(7)
S_PEAK = 7
S_STOREY, S_DRIFT_PEAK = S_PEAK + N_DETECTORS, S_PEAK + N_DETECTORS + 1
N_IST = S_PEAK + N_DETECTORS + 2


@njit(cache=True, error_model="numpy")
def interlock_step(x, acc, force, ref, il, ist):
    """Check the detectors on the plant state after one control sample; True if one tripped.

    ``acc`` is the table's acceleration in that state, m/s²; its high-passed part (biquad
    ``il[IL_B0:IL_A2]``) is squared and smoothed (``il[IL_ALPHA]`` = dt/τ) into a running
    mean square. NaN compares false with every threshold, so finiteness is checked first. On
    a trip ``ist`` holds the detector, its value and the time.
    """
    ist[S_COUNT] += 1.0
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i]
    if not np.isfinite(total):  # a NaN or inf anywhere makes the sum NaN or inf
        ist[S_TRIP], ist[S_VALUE], ist[S_TIME] = D_NONFINITE, total, ist[S_COUNT] * il[IL_DT]
        return True
    hp = il[IL_B0] * acc + ist[S_W1]
    ist[S_W1] = il[IL_B1] * acc - il[IL_A1] * hp + ist[S_W2]
    ist[S_W2] = il[IL_B2] * acc - il[IL_A2] * hp
    ist[S_MS] += il[IL_ALPHA] * (hp * hp - ist[S_MS])
    ay, av, aa = abs(x[X_Y]), abs(x[X_V]), abs(acc)
    af, ae, hf = abs(force), abs(ref - x[X_Y]), ist[S_MS]  # hf: mean square, m²/s⁴
    ist[S_PEAK + D_DISP] = max(ist[S_PEAK + D_DISP], ay)
    ist[S_PEAK + D_VEL] = max(ist[S_PEAK + D_VEL], av)
    ist[S_PEAK + D_ACC] = max(ist[S_PEAK + D_ACC], aa)
    ist[S_PEAK + D_FORCE] = max(ist[S_PEAK + D_FORCE], af)
    ist[S_PEAK + D_TRACK] = max(ist[S_PEAK + D_TRACK], ae)
    ist[S_PEAK + D_HF] = max(ist[S_PEAK + D_HF], hf)
    if (ay > il[D_DISP] or av > il[D_VEL] or aa > il[D_ACC] or af > il[D_FORCE]
            or ae > il[D_TRACK] or hf > il[IL_HF_SQUARED]):
        _record_trip(ay, av, aa, af, ae, hf, il, ist)
        return True
    return False


@njit(cache=True, error_model="numpy")
def _record_trip(ay, av, aa, af, ae, hf, il, ist):
    """Record the first detector (in ``D_*`` order) over its threshold, its value, the time."""
    values = (ay, av, aa, af, ae, np.sqrt(hf))
    for d in range(N_DETECTORS):
        if values[d] > il[d]:
            ist[S_TRIP], ist[S_VALUE], ist[S_TIME] = d, values[d], ist[S_COUNT] * il[IL_DT]
            return


@njit(cache=True, error_model="numpy")
def storey_drift_step(x, il, ist):
    """Check every hysteretic storey's drift |x_i − x_{i−1}| (x_0 the table) against
    ``il[IL_DRIFT]`` after a control sample; True if one reached it (docs/safety.md, "Storey
    drift"). On a trip ``ist`` holds the detector, the drift (signed, m), the time and the
    storey (1-based). Reads the storeys' count from the plant state's length."""
    n = (x.shape[0] - H.X_STOREY0 - H.X_ENERGIES) // H.X_STRIDE
    below = x[X_Y]
    for i in range(n):
        xi = x[H.X_STOREY0 + H.X_STRIDE * i + H.S_X]
        u = xi - below
        au = abs(u)
        ist[S_DRIFT_PEAK] = max(ist[S_DRIFT_PEAK], au)
        if au >= il[IL_DRIFT]:
            ist[S_TRIP], ist[S_VALUE] = D_STOREY_DRIFT, u
            ist[S_TIME], ist[S_STOREY] = ist[S_COUNT] * il[IL_DT], i + 1.0
            return True
        below = xi
    return False


_V, _M, _I = types.float64[::1], types.float64[:, ::1], types.int64
#: compiled once for every controller: the controller arrives as a function pointer
RUN_FRAME_SIGNATURE = _I(_V, _I, _I, types.float64, _V, STEP_TYPE, _V, _V, _V, _V, _M, _V, _M,
                         _V, _M, _V, _V, _I, _I)


@njit(cache=True, error_model="numpy")
def _play_frame(cmd, n_ctrl, n_sub, dt, pp, step, cp, x, cs, rf, ad, bd, noise, loop, out, il,
                ist, zh0, zh1, storeys):
    """The loop of :func:`run_frame`, whose arguments it takes, and ``storeys``: ``pp`` on a
    plant with hysteretic storeys, else None.

    numba compiles this function, :func:`plant_step` and :func:`_rates` once for each type of
    ``storeys`` and prunes every ``storeys is not None`` branch from the None variant, so a
    table without storeys runs a loop without the storey code. A branch never taken is not
    free here: with the storey code merely present the loop took 1.6x the CPU time per
    control sample (LLVM optimises the smaller loop better), docs/architecture.md, "The
    kernel's two variants".
    """
    h = dt / n_sub
    work = np.empty((6, x.shape[0]))
    work[5, 0] = np.nan  # no cached velocity yet (NaN never equals a velocity)
    work[5, 1] = 0.0
    noisy = noise.shape[0] > 0
    rnew = np.empty(4)
    ny = nv = npr = na = 0.0
    u_applied = 0.0
    j = 0
    for k in range(cmd.shape[0]):
        d0 = loop[L_DPREV]
        for i in range(n_ctrl):
            if noisy:
                ny = pp[P_NY] * noise[j, 0]
                nv = pp[P_NV] * noise[j, 1]
                npr = pp[P_NP] * noise[j, 2]
                na = pp[P_NA] * noise[j, 3]
            ym, vm, pm, am = x[X_Y] + ny, x[X_V] + nv, x[X_P] + npr, loop[L_ACC] + na
            u = step(ym, vm, pm, am, rf[0], rf[1], rf[2], rf[3], cp, cs, dt)
            u = _valve_lead(u, pp, loop)
            u_applied = u
            if pp[P_DELAY] != 0.0:
                u_applied = loop[L_UPREV]
            loop[L_UPREV] = u
            for _ in range(n_sub):
                plant_step(x, u_applied, pp, h, work, storeys)
            acc_now = _rates(x, u_applied, pp, work[0], work[5, 1], storeys)
            if interlock_step(x, acc_now, pp[P_AREA] * x[X_P], rf[0], il, ist):
                return k  # the frame stops here: rows 0..k-1 are complete
            if storeys is not None:
                if storey_drift_step(x, il, ist):
                    return k
            loop[L_ACC] = acc_now  # the accelerometer, read every control sample
            d = d0 + (cmd[k] - d0) * (i + 1) / n_ctrl
            for r in range(4):
                acc_r = bd[r] * d
                for c in range(4):
                    acc_r += ad[r, c] * rf[c]
                rnew[r] = acc_r
            for r in range(4):
                rf[r] = rnew[r]
            j += 1
        loop[L_DPREV] = cmd[k]
        out[k, CH_ACC] = loop[L_ACC] + na
        out[k, CH_DISP] = x[X_Y] + ny
        out[k, CH_VEL] = x[X_V] + nv
        out[k, CH_PRESSURE] = x[X_P] + npr
        out[k, CH_VOLTAGE] = u_applied
        out[k, CH_FRICTION] = _friction_force(x[X_V], x[X_Z], work[5, 1], pp)
        out[k, CH_Z] = x[X_Z]
        out[k, CH_ZH0] = cs[zh0] if zh0 >= 0 else 0.0
        out[k, CH_ZH1] = cs[zh1] if zh1 >= 0 else 0.0
        out[k, CH_REF] = rf[0]
        if pp[P_SDOF] == SPECIMEN_LINEAR:
            spring = pp[P_KS] * (x[X_XS] - x[X_Y]) + pp[P_CS] * (x[X_VS] - x[X_V])
            out[k, CH_SPEC_ACC] = -spring / pp[P_MS]
        elif storeys is not None:
            out[k, CH_SPEC_ACC] = H.record_storeys(x, x[X_Y], x[X_V], pp, loop, N_LOOP, out[k],
                                                   N_CHANNELS)
        else:
            out[k, CH_SPEC_ACC] = loop[L_ACC]
    return cmd.shape[0]


@njit(RUN_FRAME_SIGNATURE, cache=True, error_model="numpy")
def run_frame(cmd, n_ctrl, n_sub, dt, pp, step, cp, x, cs, rf, ad, bd, noise, loop, out, il,
              ist, zh0, zh1):
    """Play one frame of data-rate displacement command ``cmd`` (m) through the closed loop.

    Parameters
    ----------
    cmd : (N,) float64
        Displacement command at the data rate, m; linearly interpolated to the control rate.
    n_ctrl, n_sub : int
        Control samples per data sample; plant steps per control sample.
    dt : float
        Control interval, s.
    pp, cp : float64 arrays
        Plant parameters (layout ``P_*``) and controller parameters (see ``control``).
    step : function of type ``control.step.STEP_TYPE``
        The controller's step (``control.registry``): valve command from the measurements.
    x, cs, rf, loop : float64 arrays
        Plant, controller, command-filter and loop state, updated in place (``x`` and
        ``loop`` longer with hysteretic storeys: plant/shear_building.py sizes them).
    ad, bd : float64 arrays
        Exact discretisation of the 4th-order command filter at the control rate.
    noise : (N * n_ctrl, 4) float64
        Standard-normal samples for the y, v, p, a sensors (may have zero rows: no noise).
    out : (N, N_CHANNELS) float64
        Response at the data rate, filled in place (with hysteretic storeys, their channels
        ``hysteresis.C_*`` follow).
    il, ist : float64 arrays
        Interlock thresholds (layout ``IL_*``) and detector state (``S_*``), see
        :func:`interlock_step`.
    zh0, zh1 : int
        Slots of ``cs`` recorded as the observer channels ``CH_ZH0``, ``CH_ZH1`` (-1: none).

    Returns
    -------
    int
        Rows of ``out`` filled: N, or fewer if an interlock tripped (``ist[S_TRIP]``).
    """
    if pp[P_SDOF] == SPECIMEN_HYSTERETIC:  # one type of `storeys` per compiled loop
        return _play_frame(cmd, n_ctrl, n_sub, dt, pp, step, cp, x, cs, rf, ad, bd, noise, loop,
                           out, il, ist, zh0, zh1, pp)
    return _play_frame(cmd, n_ctrl, n_sub, dt, pp, step, cp, x, cs, rf, ad, bd, noise, loop,
                       out, il, ist, zh0, zh1, None)


# the specimen's layouts continue the kernel's
assert H.P_BASE == N_PLANT_PARAMS and H.X_STOREY0 == N_STATES
