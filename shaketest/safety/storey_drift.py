"""Before a drive plays: the storey drifts a yielding specimen would see, bounded for yielding.

A yielding specimen (docs/theory.md §8) declares a ``storey_drift_limit``. Its storeys are
predicted with their small-amplitude (initial-stiffness) shear building from rest under the
table acceleration; a storey predicted past its yield drift is then bounded by the
equal-energy rule, which is never below the elastic prediction nor the equal-displacement
rule. A drive whose bound reaches the limit is refused, naming the stage, the storey and the
limit. The same drive is also predicted on softened buildings (the substitute structure, down
to the secant stiffness at the limit, with the damping of that ductility); where their
envelope reaches the limit, a warning says the run may trip the storey-drift interlock
(docs/safety.md, "Storey drift": neither rule is exact; the interlock in the simulator's kernel
is what keeps the drift within the limit).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..defaults import SUBSTITUTE_DAMPING_COEFFICIENT, SUBSTITUTE_STIFFNESS_STEPS
from ..errors import LimitError, ShaketestWarning


@dataclass(frozen=True)
class StoreyModel:
    """A yielding specimen as the drift check sees it: per storey (bottom first) mass kg,
    initial stiffness N/m and damper N·s/m; the yield drift and the declared storey drift
    limit, m; the post-yield stiffness ratio α of its backbone; the first mode's damping
    ratio while elastic (the dampers are stiffness-proportional)."""

    mass: tuple
    stiffness: tuple
    damping: tuple
    yield_drift: float
    drift_limit: float
    post_yield_ratio: float
    damping_ratio: float


@dataclass(frozen=True)
class StoreyDriftPrediction:
    """Per storey: the elastic peak drift (m), its time (s), the equal-energy bound (m) and the
    substitute structures' envelope (m)."""

    elastic: np.ndarray
    time: np.ndarray
    bound: np.ndarray
    envelope: np.ndarray


def _shear_matrix(k: np.ndarray) -> np.ndarray:
    """The shear building's matrix of storey coefficients ``k`` (stiffnesses or dampers), in
    coordinates relative to the table."""
    n = k.size
    out = np.zeros((n, n))
    for i in range(n):
        out[i, i] = k[i] + (k[i + 1] if i + 1 < n else 0.0)
        if i + 1 < n:
            out[i, i + 1] = out[i + 1, i] = -k[i + 1]
    return out


def elastic_storey_drifts(table_acceleration: np.ndarray, fs: float,
                          model: StoreyModel) -> np.ndarray:
    """Storey drifts u_i = r_i − r_{i−1}, m (rows: samples, columns: storeys), of the linear
    shear building from rest: M r̈ + C ṙ + K r = −M 1 a with r relative to the table and
    ``table_acceleration`` a (m/s², at ``fs``), first-order hold (docs/safety.md eq. SD.1)."""
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import cont2discrete, dlsim

    m = np.asarray(model.mass, dtype=float)
    n = m.size
    minv = np.diag(1.0 / m)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ _shear_matrix(np.asarray(model.stiffness, dtype=float))
    a[n:, n:] = -minv @ _shear_matrix(np.asarray(model.damping, dtype=float))
    b = np.zeros((2 * n, 1))
    b[n:, 0] = -1.0
    c = np.zeros((n, 2 * n))
    for i in range(n):  # drift of storey i: r_i − r_{i−1}
        c[i, i] = 1.0
        if i:
            c[i, i - 1] = -1.0
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.zeros((n, 1))), 1.0 / fs, "foh")
    acc = np.asarray(table_acceleration, dtype=float)
    _, y, _ = dlsim((ad, bd, cd, dd, 1.0 / fs), acc[:, None])
    return np.asarray(y).reshape(acc.size, n)


def yielding_bound(elastic: np.ndarray, yield_drift: float,
                   post_yield_ratio: float) -> np.ndarray:
    """The equal-energy bound on a storey's peak drift, m (docs/safety.md eq. SD.2).

    Up to the yield drift u_y the elastic peak u_e itself; past it the drift u_m at which the
    bilinear backbone (initial stiffness k, then α k) has stored the elastic strain energy
    ½ k u_e²: with R = u_e/u_y and x = u_m/u_y − 1, ½ + x + ½ α x² = ½ R², so
    x = (√(1 + α (R² − 1)) − 1)/α, and x = (R² − 1)/2 at α = 0. The backbone lies below the
    elastic line, so u_m ≥ u_e (the equal-displacement rule) for every R."""
    r = np.asarray(elastic, dtype=float) / yield_drift
    over = np.maximum(r * r - 1.0, 0.0)
    a = float(post_yield_ratio)
    x = 0.5 * over if a == 0.0 else (np.sqrt(1.0 + a * over) - 1.0) / a
    return np.where(r <= 1.0, r, 1.0 + x) * yield_drift


def substitute_structures(model: StoreyModel) -> list:
    """The softened shear buildings of docs/safety.md eq. SD.3: storey stiffnesses s k_i for
    ``SUBSTITUTE_STIFFNESS_STEPS`` factors s geometric from 1 to the secant stiffness at the
    drift limit, s_min = (1 + α (μ_L − 1))/μ_L with μ_L = limit/u_y, each at the ductility
    μ = (1 − α)/(s − α) whose secant it is, with first-mode damping
    ζ = ζ0 + ``SUBSTITUTE_DAMPING_COEFFICIENT`` (1 − 1/√μ)."""
    a, mu_l = model.post_yield_ratio, model.drift_limit / model.yield_drift
    if mu_l <= 1.0:
        return []
    s_min = (1.0 + a * (mu_l - 1.0)) / mu_l
    out = []
    for s in np.geomspace(1.0, s_min, SUBSTITUTE_STIFFNESS_STEPS)[1:]:
        mu = (1.0 - a) / (s - a)
        zeta = model.damping_ratio + SUBSTITUTE_DAMPING_COEFFICIENT * (1.0 - 1.0 / math.sqrt(mu))
        scale = math.sqrt(s) * zeta / model.damping_ratio  # c = (2ζ/ω1) k, ω1 ∝ √s
        out.append(replace(model, stiffness=tuple(s * k for k in model.stiffness),
                           damping=tuple(scale * c for c in model.damping)))
    return out


def predict_storey_drifts(table_acceleration: np.ndarray, fs: float,
                          model: StoreyModel) -> StoreyDriftPrediction:
    """Each storey's elastic peak drift, its time, its equal-energy bound and the envelope of
    the bound and the substitute structures' peaks."""
    u = np.abs(elastic_storey_drifts(table_acceleration, fs, model))
    j = np.argmax(u, axis=0)
    elastic = u[j, np.arange(u.shape[1])]
    bound = yielding_bound(elastic, model.yield_drift, model.post_yield_ratio)
    envelope = bound.copy()
    for soft in substitute_structures(model):
        peak = np.max(np.abs(elastic_storey_drifts(table_acceleration, fs, soft)), axis=0)
        envelope = np.maximum(envelope, peak)
    return StoreyDriftPrediction(elastic, j / fs, bound, envelope)


def require_storey_drift_within(table_acceleration: np.ndarray, fs: float,
                                model: StoreyModel | None,
                                what: str) -> StoreyDriftPrediction | None:
    """Refuse, before anything moves, a drive whose storey drift bound reaches the limit.

    ``table_acceleration`` is the table acceleration the drive asks for, m/s² at ``fs``;
    ``what`` names the stage. Nothing is checked without a yielding specimen (``model``
    None).

    Raises
    ------
    LimitError
        Naming ``what``, the storey, its elastic and bounded drift, and the limit.
    """
    if model is None:
        return None
    p = predict_storey_drifts(table_acceleration, fs, model)
    i = int(np.argmax(p.bound))
    if p.bound[i] >= model.drift_limit:
        past = ("" if p.elastic[i] <= model.yield_drift else
                f", past its {1e3 * model.yield_drift:.3g} mm yield drift: "
                f"{1e3 * p.bound[i]:.3g} mm by the equal-energy rule")
        raise LimitError(
            f"{what} refused: storey {i + 1} of the yielding specimen would reach its "
            f"storey_drift_limit of {1e3 * model.drift_limit:.3g} mm: elastic drift "
            f"{1e3 * p.elastic[i]:.3g} mm at t = {p.time[i]:.2f} s{past}; lower the level")
    k = int(np.argmax(p.envelope))
    if p.envelope[k] >= model.drift_limit:
        warnings.warn(ShaketestWarning(
            f"{what}: storey {k + 1} of the yielding specimen may reach its storey_drift_limit "
            f"of {1e3 * model.drift_limit:.3g} mm once it softens ({1e3 * p.envelope[k]:.3g} mm "
            f"on the substitute structure, docs/safety.md); the storey-drift interlock stops "
            f"the run if it does"), stacklevel=2)
    return p
