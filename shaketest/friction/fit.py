"""Fits of the LuGre parameters to the measured windows (docs/friction-identification.md).

* :func:`fit_stribeck`: the steady-state curve F_ss(v) = sgn(v) G(v) + σ2 v + F_0,
  G(v) = F_c + (F_s − F_c) exp(−(v/v_s)²), over both directions at once, by
  ``scipy.optimize.least_squares``; F_0 takes up a zero offset of the force measurement.
* :func:`fit_presliding`: the dynamic stiffness K(ω) = F/X of the small sines. Deep in
  pre-sliding the bristle deflection follows the displacement, so Re K = σ0 and
  Im K = ω (σ1 + σ2) + h, h being the rate-independent loss of the bristles' own hysteresis
  (the σ0|v|z/g(v) term); two or more frequencies separate σ1 from h.

Standard errors are the usual least-squares ones, (JᵀJ)⁻¹ scaled by the reduced χ² of the
residuals; they assume independent samples and a correct model, so they are a floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

STRIBECK_NAMES = ("coulomb", "static", "stribeck_velocity", "sigma2", "offset")


def stribeck_model(v, coulomb, static, stribeck_velocity, sigma2, offset=0.0):
    """F_ss(v) + F_0, N, for velocities v (m/s): the steady LuGre curve plus an offset."""
    v = np.asarray(v, dtype=float)
    g = coulomb + (static - coulomb) * np.exp(-(v / stribeck_velocity) ** 2)
    return np.sign(v) * g + sigma2 * v + offset


@dataclass
class StribeckFit:
    """F_c, F_s (N), v_s (m/s), σ2 (N·s/m) and the offset F_0 (N), with standard errors."""

    values: dict
    errors: dict
    residuals: np.ndarray   # measured − fitted, N, one per window used
    used: np.ndarray        # bool mask over the windows
    rms: float              # N
    reduced_chi2: float


def _initial(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    av, af = np.abs(v), np.abs(f)
    order = np.argsort(av)
    f_s = float(np.mean(af[order[:2]]))
    f_c = float(np.min(af))
    mid = 0.5 * (f_s + f_c)
    v_s = float(av[order][np.argmin(np.abs(af[order] - mid))])
    return np.array([f_c, max(f_s - f_c, 1e-3 * f_s), v_s, 0.0, 0.0])


def fit_stribeck(windows, floor_fraction: float = 1e-3) -> StribeckFit:
    """Least-squares Stribeck curve through every constant-velocity window, both directions.

    Parameters
    ----------
    windows : StribeckWindows
        From :func:`shaketest.friction.measure.stribeck_windows`.
    floor_fraction : float
        Each window is weighted by 1/√(sem² + (floor_fraction·max|F|)²): the standard error of
        its mean, with a floor so that noise-free windows do not get infinite weight.

    Raises
    ------
    InputError
        With fewer than three windows in each direction (nothing to fit).
    """
    from scipy.optimize import least_squares

    v, f = windows.velocity, windows.force
    used = np.isfinite(f) & (np.abs(v) > 0)
    if min(np.sum(used & (v > 0)), np.sum(used & (v < 0))) < 3:
        raise InputError("friction identify: fewer than three constant-velocity windows in a "
                         "direction; widen --v-min/--v-max or use more of the stroke")
    v, f = v[used], f[used]
    weight = 1.0 / np.sqrt(windows.force_sem[used] ** 2
                           + (floor_fraction * np.max(np.abs(f))) ** 2)

    def model(p):  # p = F_c, F_s − F_c, v_s, σ2, F_0
        return stribeck_model(v, p[0], p[0] + p[1], p[2], p[3], p[4])

    p0 = _initial(v, f)
    vmax = float(np.max(np.abs(v)))
    lower = [0.0, 0.0, 1e-3 * vmax, 0.0, -np.inf]
    upper = [np.inf, np.inf, 10 * vmax, np.inf, np.inf]
    scale = np.array([p0[0] + p0[1], p0[0] + p0[1], p0[2], 10.0, 1.0])
    sol = least_squares(lambda p: (model(p) - f) * weight, p0, bounds=(lower, upper),
                        x_scale=scale, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    p = sol.x
    dof = max(f.size - p.size, 1)
    chi2 = float(np.sum(sol.fun**2) / dof)
    cov = _covariance(sol.jac) * chi2
    # F_s = F_c + ΔF: its variance adds the covariance of the two
    var_s = cov[0, 0] + cov[1, 1] + 2 * cov[0, 1]
    values = dict(zip(STRIBECK_NAMES, (p[0], p[0] + p[1], p[2], p[3], p[4]), strict=True))
    errs = np.sqrt(np.maximum([cov[0, 0], var_s, cov[2, 2], cov[3, 3], cov[4, 4]], 0.0))
    resid = f - model(p)
    return StribeckFit({k: float(x) for k, x in values.items()},
                       dict(zip(STRIBECK_NAMES, map(float, errs), strict=True)),
                       resid, used, float(np.sqrt(np.mean(resid**2))), chi2)


def _covariance(jac: np.ndarray) -> np.ndarray:
    """(JᵀJ)⁻¹ through the SVD, with singular directions left at zero information."""
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    keep = s > s[0] * 1e-12
    return (vt[keep].T / s[keep] ** 2) @ vt[keep]


@dataclass
class PreslidingFit:
    """σ0 (N/m), σ1 (N·s/m) and the hysteretic loss h (N/m), with standard errors.

    ``stiffness`` holds K(ω) per frequency (N/m, complex), ``resolved`` says whether σ1 is
    larger than twice its standard error.
    """

    values: dict
    errors: dict
    freqs: np.ndarray
    stiffness: np.ndarray
    stiffness_sem: np.ndarray
    real_residuals: np.ndarray
    imag_residuals: np.ndarray
    resolved: bool


def fit_presliding(harmonics, sigma2: float, sigma2_error: float = 0.0) -> PreslidingFit:
    """σ0 and σ1 from the lock-in dynamic stiffness of the pre-sliding sines.

    Re K(ω) = σ0 is averaged (weighted by 1/sem²); Im K(ω) = ω (σ1 + σ2) + h is a weighted
    straight line in ω. σ2 (N·s/m) comes from the Stribeck fit.

    Raises
    ------
    InputError
        Fewer than two frequencies, or a sine too small to measure.
    """
    if len(harmonics) < 2:
        raise InputError("friction identify: the pre-sliding test needs at least two "
                         "frequencies to separate the bristle damping from their hysteresis")
    freqs = np.array([h.freq for h in harmonics])
    k = np.array([h.stiffness for h in harmonics])
    xa = np.array([abs(h.displacement) for h in harmonics])
    if np.any(xa <= 3 * np.array([h.displacement_sem for h in harmonics])):
        raise InputError("friction identify: the pre-sliding motion is lost in the "
                         "displacement noise; raise --presliding-amplitude")
    sem = np.sqrt((np.array([h.force_sem for h in harmonics]) / xa) ** 2
                  + (np.abs(k) * np.array([h.displacement_sem for h in harmonics]) / xa) ** 2)
    sem = np.maximum(sem, 1e-6 * np.abs(k))
    w = 1.0 / sem**2
    sigma0 = float(np.sum(w * k.real) / np.sum(w))
    omega = 2 * np.pi * freqs
    design = np.column_stack([omega, np.ones_like(omega)]) / sem[:, None]
    coef, *_ = np.linalg.lstsq(design, k.imag / sem, rcond=None)
    resid_re, resid_im = k.real - sigma0, k.imag - (coef[0] * omega + coef[1])
    dof = max(freqs.size - 2, 1)
    chi2_im = max(float(np.sum((resid_im / sem) ** 2) / dof), 1.0)
    chi2_re = max(float(np.sum((resid_re / sem) ** 2) / max(freqs.size - 1, 1)), 1.0)
    cov = np.linalg.inv(design.T @ design) * chi2_im
    sigma0_err = float(np.sqrt(chi2_re / np.sum(w)))
    sigma1 = float(coef[0] - sigma2)
    sigma1_err = float(np.sqrt(cov[0, 0] + sigma2_error**2))
    values = {"sigma0": sigma0, "sigma1": sigma1, "hysteresis": float(coef[1])}
    errors = {"sigma0": sigma0_err, "sigma1": sigma1_err,
              "hysteresis": float(np.sqrt(cov[1, 1]))}
    return PreslidingFit(values, errors, freqs, k, sem, resid_re, resid_im,
                         bool(sigma1 > 2 * sigma1_err))
