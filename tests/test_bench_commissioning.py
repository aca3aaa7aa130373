"""The unseen-table family of `bench --only commissioning`: its ranges, and a data sheet that
carries none of the truth the commissioning is to find."""

import pytest

from shaketest.bench.commissioning import HELD_OUT_SEED, draw_table


@pytest.mark.parametrize("seed", range(HELD_OUT_SEED + 100, HELD_OUT_SEED + 120))
def test_the_tables_lie_in_the_documented_ranges(seed):
    truth, sheet = draw_table(seed)
    d = truth.derived()
    assert 30.0 <= truth.payload.total_mass <= 3500.0
    assert 30.0 <= d["oil-column frequency"] <= 150.0 + 1e-9
    assert 60.0 <= truth.valve.bandwidth <= 150.0 and 0.4 <= truth.valve.damping <= 0.8
    assert 0.025 <= truth.limits.stroke <= 0.15
    if truth.payload.type == "sdof":
        pl = truth.payload
        assert 2.0 <= pl.specimen_frequency <= 15.0 and 0.01 <= pl.specimen_damping <= 0.05
        assert pl.specimen_mass <= 3.0 * pl.table_mass + 1e-9
    # the data sheet: the geometry and envelope exact, the rest nominal
    assert sheet.hydraulics.piston_area == truth.hydraulics.piston_area
    assert sheet.limits == truth.limits
    assert sheet.valve.model == "first-order" and sheet.valve.bandwidth == 100.0
    assert sheet.hydraulics.bulk_modulus == 7e8 and sheet.payload.type == "rigid"
    assert sheet.hydraulics.flow_gain != truth.hydraulics.flow_gain
