"""The table's model fitted to the commissioning's spectra (docs/commissioning.md §3–4).

Two equations hold frequency by frequency between the measured responses to the drive, with
only the data sheet's piston area A known (cross-spectra with the drive written U, V, P, Acc):

    Newton:      A P = [m_t + m_s T_s(s)] Acc + c V + k V/s                        (§3.1)
    continuity:  K_q G_v(s) e^{−sT/2} U = A V + (C s + K_ce) P,   C = V_t/(4 β_e)  (§3.2)

T_s(s) = (2ζ_s ω_s s + ω_s²)/(s² + 2ζ_s ω_s s + ω_s²) is the specimen's transmissibility, c
and k the friction's equivalent damping and pre-sliding stiffness at the drive's level (the
statistical linearisation a least-squares fit to a random drive gives), G_v the valve (first
order ω_v/(s + ω_v) or second order ω_v²/(s² + 2ζ_v ω_v s + ω_v²)) and T the control interval
(the half-sample hold). Both are linear in every unknown but the specimen's (ω_s, ζ_s) and the
valve's (ω_v, ζ_v): those are searched and refined by nonlinear least squares with the linear
ones solved exactly inside (variable projection). Standard errors come from the Jacobian of the
whole problem at the optimum and the residual's variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..defaults import (
    COMMISSION_CONTINUITY_REWEIGHTS,
    COMMISSION_FIT_COHERENCE_MIN,
    COMMISSION_FIT_TOP_HZ,
    COMMISSION_HYDRAULICS_LOW_HZ,
    COMMISSION_LOW_TOP_HZ,
    COMMISSION_RIGID_BAND_HZ,
)

#: a specimen is reported when its mass is at least this share of the table's and its model
#: lowers the residual by at least a third (otherwise the rigid model explains the data)
SPECIMEN_MASS_SHARE = 0.03
SPECIMEN_GAIN = 2.0 / 3.0
#: a second-order valve is reported when it lowers the residual by a quarter over first order
SECOND_ORDER_GAIN = 0.75
#: control samples by which the flow lags the recorded valve command: −0.5, because the value
#: recorded at a sample instant was held over the control interval before it (centred half an
#: interval earlier); checked on the friction-free simulated table (tests/test_commission.py)
HOLD_SAMPLES = -0.5
#: the oil compliance is sought within this factor of the data sheet's (oil column frequency
#: within a factor 2): a second-order valve with rigid oil otherwise mimics a rigid table
COMPLIANCE_SPAN = 4.0
#: continuity refits weighted by the residual's random error at the fit before (§3.2)
REWEIGHTS = COMMISSION_CONTINUITY_REWEIGHTS


@dataclass
class Estimate:
    """A fitted value and its standard error, SI."""

    value: float
    error: float

    def as_dict(self) -> dict:
        return {"value": self.value, "error": self.error}


@dataclass
class MechanicsFit:
    """Newton's equation fitted: moving mass, the specimen if any, friction's linear part."""

    table_mass: Estimate
    specimen_mass: Estimate | None
    specimen_frequency: Estimate | None
    specimen_damping: Estimate | None
    damping: float      # N·s/m, c
    stiffness: float    # N/m, k
    residual: float     # relative RMS residual of the equation

    @property
    def total_mass(self) -> float:
        return self.table_mass.value + (self.specimen_mass.value if self.specimen_mass else 0.0)

    @property
    def total_mass_error(self) -> float:
        e2 = self.table_mass.error**2 + (self.specimen_mass.error**2 if self.specimen_mass else 0)
        return math.sqrt(e2)


@dataclass
class HydraulicsFit:
    """The continuity equation fitted: flow gain, oil compliance, leakage, valve."""

    flow_gain: Estimate         # K_q, m³/(s·V)
    compliance: Estimate        # C = V_t/(4β_e), m³/Pa
    leakage: float              # K_ce, m³/(Pa·s)
    valve_order: int            # 1 or 2
    valve_bandwidth: Estimate   # Hz (−3 dB of a first order, natural frequency of a second)
    valve_damping: Estimate | None
    residual: float


def _extra(spectra, sel) -> list:
    """The friction's bristle-rate column Ż when the friction was identified (§3.3): its
    damping σ1 ż is fitted with the masses, z following from the identified σ0, F_c, F_s,
    v_s."""
    rate = spectra.get("bristle_rate")
    return [] if rate is None else [rate[sel]]


def _band(freq, coherence, low, high, floor=COMMISSION_FIT_COHERENCE_MIN):
    return (freq >= low) & (freq <= high) & (coherence >= floor)


def reliability(coherence: np.ndarray) -> np.ndarray:
    """1/(relative standard deviation) of a frequency-response estimate, up to a constant:
    √(γ²/(1 − γ²)) (Bendat & Piersol's random error of a frequency response), capped at
    γ² = 0.999 so that no bin outweighs the others a thousandfold."""
    g = np.minimum(coherence, 0.999)
    return np.sqrt(g / (1.0 - g))


def transmissibility(s, fn, zeta):
    """T_s(s): absolute specimen acceleration per table acceleration."""
    w = 2 * np.pi * fn
    return (2 * zeta * w * s + w * w) / (s * s + 2 * zeta * w * s + w * w)


def _solve(columns: list, rhs: np.ndarray, weight: np.ndarray, bounds=None):
    """Weighted complex linear least squares: real unknowns x with Σ x_i col_i ≈ rhs, within
    ``bounds`` ((lows, highs), SI) when given."""
    from scipy.optimize import lsq_linear

    a = np.stack([c * weight for c in columns], axis=1)
    b = rhs * weight
    ar = np.concatenate([a.real, a.imag])
    br = np.concatenate([b.real, b.imag])
    norm = np.linalg.norm(ar, axis=0)  # the unknowns differ by 20 decades: scale the columns
    if bounds is None:
        x, *_ = np.linalg.lstsq(ar / norm, br, rcond=None)
    else:
        lo, hi = (np.asarray(v, dtype=float) * norm for v in bounds)
        x = lsq_linear(ar / norm, br, bounds=(lo, hi), method="bvls").x
    x = x / norm
    res = br - ar @ x
    return x, res


def _errors(jac: np.ndarray, res: np.ndarray) -> np.ndarray:
    dof = max(res.size - jac.shape[1], 1)
    norm = np.linalg.norm(jac, axis=0)
    norm[norm == 0] = 1.0
    js = jac / norm
    cov = np.linalg.pinv(js.T @ js) * float(res @ res) / dof
    return np.sqrt(np.abs(np.diag(cov))) / norm


def fit_specimen_masses(freq, spectra, coherence, area: float, fn: float, zeta: float,
                        low=COMMISSION_RIGID_BAND_HZ,
                        high=COMMISSION_FIT_TOP_HZ) -> MechanicsFit:
    """Newton's equation (§3.1) with the specimen's (ω_s, ζ_s) given, for (m_t, m_s, c, k)."""
    sel = _band(freq, np.minimum(coherence["pressure"], coherence["acceleration"]), low, high)
    s = 2j * np.pi * freq[sel]
    p, v, acc = spectra["pressure"][sel], spectra["velocity"][sel], spectra["acceleration"][sel]
    lhs = area * p
    weight = reliability(coherence["pressure"][sel]) / np.abs(lhs)
    cols = [acc, acc * transmissibility(s, fn, zeta), v, v / s] + _extra(spectra, sel)
    x, r = _solve(cols, lhs, weight)
    err = _errors(_real_jac(cols, weight), r)
    return MechanicsFit(Estimate(x[0], err[0]), Estimate(x[1], err[1]), Estimate(fn, 0.0),
                        Estimate(zeta, 0.0), x[2], x[3], math.sqrt(float(r @ r) / r.size))


def fit_specimen(freq, spectra, coherence, area: float, table_mass: float, low=1.0,
                 high=COMMISSION_LOW_TOP_HZ) -> MechanicsFit:
    """The specimen (m_s, ω_s, ζ_s) with the table's own mass m_t given (from
    :func:`fit_specimen_masses` above the specimens' band): A P − m_t Acc = m_s T_s Acc + c V
    + k V/s, (ω_s, ζ_s) searched from the fit of :func:`fit_mechanics`' grid."""
    from scipy.optimize import least_squares

    sel = _band(freq, np.minimum(coherence["pressure"], coherence["acceleration"]), low, high)
    s = 2j * np.pi * freq[sel]
    p, v, acc = spectra["pressure"][sel], spectra["velocity"][sel], spectra["acceleration"][sel]
    lhs = area * p - table_mass * acc
    weight = reliability(coherence["pressure"][sel]) / np.abs(area * p)

    extra = _extra(spectra, sel)

    def residual(theta):
        return _solve([acc * transmissibility(s, theta[0], theta[1]), v, v / s] + extra, lhs,
                      weight)[1]

    grid = [(fn, z) for fn in np.geomspace(max(low, 1.0), 25.0, 120)
            for z in (0.005, 0.01, 0.02, 0.035, 0.05, 0.08, 0.12)]
    start = min(grid, key=lambda th: float(np.sum(residual(th) ** 2)))
    opt = least_squares(residual, start, bounds=([0.5, 1e-4], [60.0, 0.5]),
                        x_scale=[start[0], 0.01])
    fn, zeta = opt.x
    cols = [acc * transmissibility(s, fn, zeta), v, v / s] + extra
    x, r = _solve(cols, lhs, weight)

    def full(th):
        model = th[0] * acc * transmissibility(s, th[1], th[2]) + th[3] * v + th[4] * v / s
        model = model + sum(c * col for c, col in zip(th[5:], extra, strict=True))
        e = (lhs - model) * weight
        return np.concatenate([e.real, e.imag])

    err = _errors(_full_jacobian(full, np.array([x[0], fn, zeta, *x[1:]])), r)
    return MechanicsFit(Estimate(table_mass, 0.0), Estimate(x[0], err[0]), Estimate(fn, err[1]),
                        Estimate(zeta, err[2]), x[1], x[2], math.sqrt(float(r @ r) / r.size))


def fit_mechanics(freq, spectra, coherence, area: float, low=1.0, high=None) -> MechanicsFit:
    """Fit Newton's equation (§3.1), rigid and with an SDOF specimen; keep what the data need."""
    from scipy.optimize import least_squares

    high = high if high is not None else freq[-1]
    sel = _band(freq, np.minimum(coherence["pressure"], coherence["acceleration"]), low, high)
    f = freq[sel]
    s = 2j * np.pi * f
    p, v, acc = spectra["pressure"][sel], spectra["velocity"][sel], spectra["acceleration"][sel]
    lhs = area * p
    weight = reliability(coherence["pressure"][sel]) / np.abs(lhs)
    extra = _extra(spectra, sel)
    rigid_cols = [acc, v, v / s] + extra
    x0, r0 = _solve(rigid_cols, lhs, weight)

    def residual(theta):
        cols = [acc, acc * transmissibility(s, theta[0], theta[1]), v, v / s] + extra
        return _solve(cols, lhs, weight)[1]

    best = None
    for fn in np.geomspace(max(low, 1.0), 25.0, 120):
        for zeta in (0.005, 0.01, 0.02, 0.035, 0.05, 0.08, 0.12):
            cost = float(np.sum(residual((fn, zeta)) ** 2))
            if best is None or cost < best[0]:
                best = (cost, fn, zeta)
    opt = least_squares(residual, [best[1], best[2]], bounds=([0.5, 1e-4], [60.0, 0.5]),
                        x_scale=[best[1], 0.01])
    fn, zeta = opt.x
    cols = [acc, acc * transmissibility(s, fn, zeta), v, v / s] + extra
    x, r = _solve(cols, lhs, weight)
    rigid_cost, sdof_cost = float(r0 @ r0), float(r @ r)
    n = r.size
    if x[1] > SPECIMEN_MASS_SHARE * abs(x[0]) and sdof_cost < SPECIMEN_GAIN * rigid_cost:
        err = _errors(_full_jacobian(lambda th: _full_mech(th, s, acc, v, lhs, weight, extra),
                                     np.array([x[0], x[1], fn, zeta, *x[2:]])), r)
        return MechanicsFit(Estimate(x[0], err[0]), Estimate(x[1], err[1]), Estimate(fn, err[2]),
                            Estimate(zeta, err[3]), x[2], x[3], math.sqrt(sdof_cost / n))
    err = _errors(_real_jac(rigid_cols, weight), r0)
    return MechanicsFit(Estimate(x0[0], err[0]), None, None, None, x0[1], x0[2],
                        math.sqrt(rigid_cost / n))


def _real_jac(columns, weight):
    a = np.stack([c * weight for c in columns], axis=1)
    return np.concatenate([a.real, a.imag])


def _full_mech(th, s, acc, v, lhs, weight, extra=()):
    mt, ms, fn, zeta, c, k = th[:6]
    model = (mt + ms * transmissibility(s, fn, zeta)) * acc + c * v + k * v / s
    model = model + sum(b * col for b, col in zip(th[6:], extra, strict=True))
    e = (lhs - model) * weight
    return np.concatenate([e.real, e.imag])


def _full_jacobian(fun, x, rel=1e-6):
    f0 = fun(x)
    jac = np.empty((f0.size, x.size))
    for i in range(x.size):
        h = rel * max(abs(x[i]), 1e-12)
        xp = x.copy()
        xp[i] += h
        jac[:, i] = -(fun(xp) - f0) / h  # fun is the residual (data − model)
    return jac


def valve_response(s, order: int, fv: float, zeta: float = 1.0):
    """G_v(s) of a first- or second-order valve of bandwidth ``fv`` Hz."""
    w = 2 * np.pi * fv
    if order == 1:
        return w / (s + w)
    return w * w / (s * s + 2 * zeta * w * s + w * w)


def fit_hydraulics(freq, spectra, coherence, area: float, control_dt: float,
                   low=COMMISSION_HYDRAULICS_LOW_HZ,
                   high=None, orders=(1, 2), compliance=None) -> HydraulicsFit:
    """Fit the continuity equation (§3.2) with a first- and a second-order valve.

    ``orders`` are the valve orders tried (a data sheet that states the order gives one);
    ``compliance`` (m³/Pa), the data sheet's V_t/(4β_e), bounds C within a factor
    COMPLIANCE_SPAN of it: the oil is neither rigid nor a gas (§3.2, why a bound is needed).
    The first fit weights every bin by its relative error; the fit is then repeated
    REWEIGHTS times with each bin weighted by the random error its three spectra give the
    equation's residual at the previous fit (:func:`continuity_weight`, §3.2).
    """
    high = high if high is not None else freq[-1]
    coh = np.minimum.reduce([coherence[k] for k in ("voltage", "velocity", "pressure")])
    sel = _band(freq, coh, low, high)
    s = 2j * np.pi * freq[sel]
    data = {k: spectra[k][sel] for k in ("voltage", "velocity", "pressure")}
    rel = {k: reliability(coherence[k][sel]) for k in data}
    hold = np.exp(-s * HOLD_SAMPLES * control_dt)
    rhs = area * data["velocity"]
    weight = reliability(coh[sel]) / np.abs(rhs)
    bounds = None
    if compliance is not None:
        bounds = ([0.0, compliance / COMPLIANCE_SPAN, 0.0],
                  [np.inf, compliance * COMPLIANCE_SPAN, np.inf])
    for _ in range(REWEIGHTS):
        order, theta, x = _fit_continuity(s, data, hold, rhs, weight, orders, bounds)
        weight = continuity_weight(s, data, rel, hold, rhs, order, theta, x)
    order, theta, x = _fit_continuity(s, data, hold, rhs, weight, orders, bounds)
    r = _solve(_continuity_columns(s, data, hold, order, theta), rhs, weight, bounds)[1]

    def full(th):
        kq, c, kce = th[-3:]
        g = valve_response(s, order, th[0], th[1] if order == 2 else 1.0)
        e = (rhs - (kq * g * hold * data["voltage"] - (c * s + kce) * data["pressure"])) * weight
        return np.concatenate([e.real, e.imag])

    err = _errors(_full_jacobian(full, np.array([*theta, *x])), r)
    damping = Estimate(float(theta[1]), float(err[1])) if order == 2 else None
    return HydraulicsFit(Estimate(x[0], err[order]), Estimate(x[1], err[order + 1]),
                         float(max(x[2], 0.0)), order, Estimate(float(theta[0]), float(err[0])),
                         damping, math.sqrt(float(r @ r) / r.size))


def _continuity_columns(s, data, hold, order, theta) -> list:
    g = valve_response(s, order, theta[0], theta[1] if order == 2 else 1.0)
    return [g * hold * data["voltage"], -s * data["pressure"], -data["pressure"]]


def _fit_continuity(s, data, hold, rhs, weight, orders, bounds):
    """(order, valve θ, (K_q, C, K_ce)) of the weighted continuity fit: each order's θ from
    the best of a grid, refined by nonlinear least squares with the linear unknowns solved
    inside; the second order kept when it lowers the cost by SECOND_ORDER_GAIN."""
    from scipy.optimize import least_squares

    def residual(order):
        return lambda theta: _solve(_continuity_columns(s, data, hold, order, theta), rhs,
                                    weight, bounds)[1]

    fits = {}
    candidates = {1: [(fv,) for fv in np.geomspace(20, 600, 40)],
                  2: [(fv, z) for fv in np.geomspace(20, 600, 30) for z in (0.3, 0.5, 0.7, 1.0)]}
    for order in orders:
        fun = residual(order)
        best = min(candidates[order], key=lambda th: float(np.sum(fun(th) ** 2)))
        lo, hi = ([5.0], [5000.0]) if order == 1 else ([5.0, 0.1], [5000.0, 2.0])
        opt = least_squares(fun, best, bounds=(lo, hi), x_scale=[best[0]] + [0.1] * (order - 1))
        fits[order] = (float(np.sum(opt.fun ** 2)), opt.x)
    order = orders[0]
    if len(fits) == 2:
        order = 2 if (fits[2][0] < SECOND_ORDER_GAIN * fits[1][0] and fits[2][1][1] < 1.2) else 1
    theta = fits[order][1]
    x = _solve(_continuity_columns(s, data, hold, order, theta), rhs, weight, bounds)[0]
    return order, theta, x


def continuity_weight(s, data, rel, hold, rhs, order, theta, x) -> np.ndarray:
    """1/σ of the continuity residual K_q G_v U − A V − (C s + K_ce) P at each bin (§3.2).

    Each cross-spectrum's random error is its magnitude over its reliability (√(γ²/(1 − γ²)),
    :func:`reliability`); the three are independent estimates, so their variances add, each
    scaled by the term's coefficient at the given fit. Where the flow nearly all goes into
    the oil (above the oil column, A V a small difference of two large terms) a bin's relative
    error of A V says little about how well it is known; this weight says how much.
    """
    g = valve_response(s, order, theta[0], theta[1] if order == 2 else 1.0)
    var = (np.abs(x[0] * g * hold * data["voltage"]) ** 2 / rel["voltage"] ** 2
           + np.abs(rhs) ** 2 / rel["velocity"] ** 2
           + np.abs((x[1] * s + x[2]) * data["pressure"]) ** 2 / rel["pressure"] ** 2)
    return 1.0 / np.sqrt(var)


def oil_column(hyd: HydraulicsFit, area: float, mass: float) -> tuple[float, float]:
    """(frequency Hz, damping ratio) of the oil column on ``mass``: ω_h² = A²/(C m),
    ζ_h = K_ce/(2A) √(m/C) (the plant's own definitions, plant/model.py)."""
    c = hyd.compliance.value
    return (math.sqrt(area**2 / (c * mass)) / (2 * math.pi),
            hyd.leakage / (2 * area) * math.sqrt(mass / c))

