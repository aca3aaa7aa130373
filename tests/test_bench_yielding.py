"""`shaketest bench --only yielding`'s cases and counts (the benchmark itself runs in bench)."""

import numpy as np
import pytest

from shaketest.bench import yielding as Y
from shaketest.bench import yielding_design as D
from shaketest.chain.iterate import IterateConfig
from shaketest.plant.presets import load_preset


def test_the_report_cases_cover_every_record_on_both_specimens_within_the_issue_ranges():
    cases = Y.report_cases()
    assert len(cases) == 24 and len({c.record for c in cases}) == 12
    assert sorted({c.storeys for c in cases}) == [1, 3]
    assert all(1 <= c.mass_ratio <= 3 and 2 <= c.ductility <= 6 for c in cases)
    assert Y.report_cases() == cases  # drawn from fixed seeds


def test_a_design_yields_at_its_target_ductility_on_a_rigid_base(tmp_path):
    from shaketest.backends.sim import SimBackend
    from shaketest.chain.conditioning import condition_record
    from shaketest.defaults import BENCH_YIELDING_PGA_G, SPECTRUM_BAND_HZ

    case = Y.report_cases()[1]  # a 3-storey case
    plant = load_preset(Y.design(case, tmp_path))
    assert plant.hysteresis.storeys == 3
    assert plant.payload.specimen_mass == pytest.approx(100 * case.mass_ratio)
    info = SimBackend(plant).describe()
    cond = condition_record(case.record, BENCH_YIELDING_PGA_G, SPECTRUM_BAND_HZ, info.fs,
                            info.limits, info.moving_mass, info.friction_force,
                            specimen=info.specimen)
    uy = plant.hysteresis.yield_drift
    peak = D.peak_drift(D.packed(plant), cond.displacement.data, cond.velocity.data,
                        1 / info.fs, D.SUBSTEPS)
    assert peak / uy == pytest.approx(case.ductility, rel=1e-3)
    assert plant.hysteresis.storey_drift_limit >= Y.LIMIT_MARGIN * peak * (1 - 1e-9)


def test_the_rigid_base_integration_is_the_kernel_on_a_stiff_table():
    # a small elastic specimen (|z| << 1) under a slowly ramped base sine: its peak drift is
    # the SDOF's closed-form steady state |X| = r^2 / |1 - r^2 + 2 i zeta r| Y
    plant = load_preset("lab-specimen-yielding", {"specimen.pinching": 0.0,
                                                  "specimen.yield_drift": 10.0})
    fs, f, amp, ramp = 1000.0, 2.0, 1e-3, 20.0
    t = np.arange(int(40 * fs)) / fs
    w = np.where(t < ramp, 0.5 * (1 - np.cos(np.pi * t / ramp)), 1.0)
    dw = np.where(t < ramp, 0.5 * np.pi / ramp * np.sin(np.pi * t / ramp), 0.0)
    om = 2 * np.pi * f
    y = amp * w * np.sin(om * t)
    v = amp * (dw * np.sin(om * t) + w * om * np.cos(om * t))
    r = f / plant.payload.specimen_frequency
    zeta = plant.payload.specimen_damping
    want = amp * r * r / abs(1 - r * r + 2j * zeta * r)
    got = D.peak_drift(D.packed(plant), y, v, 1 / fs, D.SUBSTEPS)
    assert got == pytest.approx(want, rel=0.01)


def test_online_correction_is_asked_for_only_where_it_exists():
    cfg = IterateConfig()
    has = "online_correction" in {f.name for f in __import__("dataclasses").fields(cfg)}
    off = Y.online_config(cfg, False)
    on = Y.online_config(cfg, True)
    if has:
        assert off.online_correction == "off" and on.online_correction == "on"
    else:
        assert off is cfg and on is None


def test_the_counts_follow_the_bounds():
    def row(corr, inband, trs, drift=0.01, limit=0.04):
        g = {"correlation": corr, "inband": inband, "trs_share": trs, "peak_drift_m": drift,
             "ductility": 3.0}
        return {"drift_limit_m": limit, "trips": [], "predicted": g,
                "scaled": dict(g, inband=2 * inband), "online": {"not_built": True}}

    rows = [row(0.99, 0.04, 0.96), row(0.97, 0.04, 0.96), row(0.99, 0.06, 1.0, drift=0.03)]
    s = Y.summary(rows)
    p = s["predicted"]
    assert (p["correlation"], p["inband"], p["trs"], p["all_three"]) == (2, 2, 3, 1)
    assert p["largest_drift_over_limit"] == pytest.approx(0.75)
    assert s["predicted_better_than_scaled"] == 3
    assert s["predicted_over_scaled_median"] == pytest.approx(0.5)
    assert "online" not in s
