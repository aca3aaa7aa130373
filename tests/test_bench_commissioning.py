"""The unseen-table family of `bench --only commissioning`: its ranges, and a data sheet that
carries none of the truth the commissioning is to find."""

import pytest

from shaketest.bench.commissioning import HELD_OUT_SEED, draw_table

#: a table of the first held-out set (2000–2019), looked at since: the files-and-campaign test
#: commissions it without spending a held-out seed
LOOKED_AT_SEED = 2000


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


def test_the_family_as_files_and_a_campaign_is_the_benchmark(tmp_path, capsys):
    """`bench --write-campaign`: the truth and data-sheet files commission to exactly what the
    benchmark's own tables do, and the plan runs every record × controller on them."""
    import json

    from cli_helpers import run_cli

    from shaketest.backends.sim import SimBackend
    from shaketest.bench.commissioning_cases import CONTROLLERS, PASSES, PGA_G, RECORDS
    from shaketest.campaign.inputs import iterate_test
    from shaketest.campaign.plan import load_campaign
    from shaketest.commission.run import commission
    from shaketest.plant.table import join_spec, with_controller_of

    seed = LOOKED_AT_SEED
    code, out, err = run_cli(["bench", "--only", "commissioning", "--tables", "1",
                              "--first-seed", seed, "--write-campaign", tmp_path], capsys)
    assert code == 0, err
    code, out, err = run_cli(["commission", "--plant", tmp_path / f"truth-{seed}.toml",
                              "--datasheet", tmp_path / f"datasheet-{seed}.toml", "--seed",
                              seed, "-o", tmp_path / f"TABLE-{seed}.toml", "--json"], capsys)
    assert code == 0, err
    from_files = json.loads(out)
    truth, sheet = draw_table(seed)
    direct = commission(lambda st, c: SimBackend(with_controller_of(truth, st), c, seed),
                        sheet).summary()
    for key in ("valve", "oil_column", "moving_mass_kg", "specimen", "margins"):
        assert from_files[key] == direct[key], key
    plan = load_campaign(tmp_path / "campaign.toml")
    assert len(plan.runs) == len(RECORDS) * len(CONTROLLERS)
    runs = {(r.parameters["record"], r.parameters["controller"]): r for r in plan.runs}
    assert set(runs) == {(r, c) for r in RECORDS for c in CONTROLLERS}
    spec = runs[(RECORDS[0], "backstepping")]
    assert spec.plant_base == join_spec(str(tmp_path / f"truth-{seed}.toml"),
                                        str(tmp_path / f"TABLE-{seed}.toml"))
    assert spec.plant_overrides == {}
    test = iterate_test(spec.parameters, plant=spec.plant_base, record=spec.record)
    assert (test.pga_g, test.seed, test.config.iterations) == (PGA_G, seed, PASSES)
