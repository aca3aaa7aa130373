"""Statistical independence of components (shaketest.signals.independence): the correlation and
coherence of constructed pairs against their closed forms and numpy's / scipy's own estimators,
and the warning a dependent record pair gets before a multi-axis run."""

import warnings

import numpy as np
import pytest
from scipy import signal, stats

from shaketest.signals.independence import (
    coherence,
    correlation,
    dependence_warnings,
    pair_independence,
    segment_length,
)

FS = 200.0


def _pair(alpha: float, seed: int, n: int = 2 ** 16):
    """b = α a + n, a and n independent unit white noises: ρ = α/√(α² + 1), γ² = ρ²."""
    rng = np.random.default_rng(seed)
    a, noise = rng.standard_normal(n), rng.standard_normal(n)
    return a, alpha * a + noise, alpha / np.sqrt(alpha ** 2 + 1)


@pytest.mark.parametrize("alpha, seed", [(0.0, 1), (0.3, 2), (-0.5, 3), (1.0, 4), (3.0, 5)])
def test_correlation_and_coherence_of_a_mixed_pair_meet_their_closed_forms(alpha, seed):
    a, b, rho = _pair(alpha, seed)
    assert correlation(a, b) == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-12)
    assert correlation(a, b) == pytest.approx(stats.pearsonr(a, b)[0], abs=1e-12)
    assert correlation(a, b) == pytest.approx(rho, abs=4 / np.sqrt(a.size))
    mean, top = coherence(a, b, FS, (1.0, 50.0))
    # Welch with K ≈ 2n/nperseg segments: γ² is biased up by about (1 − γ²)²/K
    k = 2 * a.size / segment_length(a.size, FS)
    assert mean == pytest.approx(rho ** 2 + (1 - rho ** 2) ** 2 / k, abs=0.02)
    assert top >= mean


def test_the_coherence_is_scipys_averaged_over_the_band():
    a, b, _ = _pair(0.7, 11, 12000)
    n = segment_length(a.size, FS)
    f, c = signal.coherence(a, b, fs=FS, window="hann", nperseg=n, noverlap=n // 2)
    sel = (f >= 2.0) & (f <= 30.0)
    assert coherence(a, b, FS, (2.0, 30.0)) == pytest.approx((c[sel].mean(), c[sel].max()),
                                                             rel=1e-12)


def test_a_short_record_still_gets_its_segments():
    n = segment_length(1000, 50.0)  # 20 s at 50 Hz: 4 s segments would give only 9
    assert 2 * 1000 // n - 1 >= 8


def test_a_dependent_pair_is_named_with_its_figures():
    a, b, _ = _pair(1.0, 21, 20000)
    p = pair_independence(a, b, FS, ("x=rec-a", "y=rec-b"))
    (line,) = dependence_warnings([p], "record pair")
    assert "x=rec-a/y=rec-b" in line and f"{p.correlation:+.3f}" in line
    a, b, _ = _pair(0.1, 22, 20000)
    assert dependence_warnings([pair_independence(a, b, FS, ("x", "y"))]) == []


def _component_warnings(record, plant):
    from shaketest.chain.dof_run import new_run
    from shaketest.chain.earthquake import EarthquakeTest

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        new_run(EarthquakeTest(record=record, plant=plant, pga_g=0.15))
    return [str(w.message) for w in caught if "independent" in str(w.message)]


def test_the_librarys_dependent_pairs_are_warned_of_before_the_run():
    """Northridge-Sylmar 090/360 (ρ ≈ −0.41) is warned of, naming the pair and ρ; El Centro
    180/270 (ρ ≈ −0.12) is not."""
    (line,) = _component_warnings("northridge-sylmar-090", "biaxial")
    assert "x=northridge-sylmar-090/y=northridge-sylmar-360: correlation -0.4" in line
    assert _component_warnings("elcentro", "biaxial") == []
