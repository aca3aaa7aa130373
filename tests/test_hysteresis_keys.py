"""The ``[specimen]`` keys of a yielding specimen (docs/theory.md §8): presets, checks, campaign
key."""

import pytest
from cli_helpers import run_cli

from shaketest.campaign.plan import load_campaign
from shaketest.errors import PresetError
from shaketest.plant.presets import load_preset
from shaketest.plant.shear_building import storeys_of, uniform_storey_stiffness


@pytest.mark.parametrize("name, storeys", [("lab-specimen-yielding", 1),
                                           ("lab-specimen-3storey", 3)])
def test_yielding_presets_carry_two_and_a_half_times_the_tables_mass(name, storeys):
    plant, lab = load_preset(name), load_preset("lab")
    assert plant.hysteresis.storeys == storeys
    assert plant.payload.specimen_mass == 2.5 * plant.payload.table_mass
    assert plant.gains == lab.gains  # one controller setting for every specimen
    st = storeys_of(plant)
    assert st.mass.sum() == pytest.approx(plant.payload.specimen_mass)


def test_a_linear_preset_has_no_hysteresis():
    assert load_preset("lab-specimen-heavy").hysteresis is None


def test_yield_force_is_the_yield_drift_times_the_storey_stiffness(tmp_path):
    plant = load_preset("lab-specimen-3storey")
    k = uniform_storey_stiffness(plant.payload, 3)
    path = tmp_path / "force.toml"
    path.write_text('base = "lab-specimen-3storey"\n[specimen]\nmodel = "bouc-wen"\n'
                    'storeys = 3\npost_yield_ratio = 0.1\n'
                    f'yield_force = {k * 0.006!r}\n', encoding="utf-8")
    # the base's yield_drift is merged in too: both given is refused ...
    with pytest.raises(PresetError, match="exactly one of 'specimen.yield_drift'"):
        load_preset(str(path))
    path.write_text('base = "lab"\n[payload]\ntype = "sdof"\nspecimen_mass = 250.0\n'
                    'specimen_frequency = 2.5\n[specimen]\nmodel = "bouc-wen"\nstoreys = 3\n'
                    f'post_yield_ratio = 0.1\nyield_force = {k * 0.006!r}\n', encoding="utf-8")
    # ... and alone it gives the drift, the other keys their documented defaults
    h = load_preset(str(path)).hysteresis
    assert h.yield_drift == pytest.approx(0.006, rel=1e-12)
    assert (h.sharpness, h.pinching, h.strength_degradation) == (2.0, 0.0, 0.0)


BAD = [
    ("post_yield_ratio = 1.5", "'specimen.post_yield_ratio' = 1.5 is out of range: give a "
                               "ratio of stiffnesses, 0 <= alpha < 1"),
    ("storeys = 4", "'specimen.storeys' must be a whole number from 1 to 3, got 4"),
    ("storeys = 2.0", "'specimen.storeys' must be a whole number from 1 to 3, got 2.0"),
    ("sharpness = 0.5", "'specimen.sharpness' = 0.5 is out of range: give the Bouc-Wen "
                        "exponent n, 1 <= n <= 20"),
    ("pinching = 1.0", "'specimen.pinching' = 1.0 is out of range"),
    ("yield_drift = -0.01", "'specimen.yield_drift' = -0.01 is out of range: give a storey "
                            "drift in m"),
    ("yield_drift = \"8 mm\"", "'specimen.yield_drift' must be a finite number (a storey "
                               "drift in m), got '8 mm'"),
    ("model = \"bouc\"", "'specimen.model' must be one of ('linear', 'bouc-wen'), got 'bouc'"),
    ("yeild_drift = 0.01", "unknown key 'specimen.yeild_drift' (known: model, storeys"),
    ("model = \"linear\"", "'specimen.beta_fraction' describes a yielding specimen: set "
                           "specimen.model = \"bouc-wen\" or remove the key"),
]


@pytest.mark.parametrize("line, message", BAD)
def test_a_bad_specimen_key_is_refused_naming_the_file_the_key_and_the_fix(tmp_path, line,
                                                                           message):
    path = tmp_path / "bad.toml"
    path.write_text(f'base = "lab-specimen-yielding"\n[specimen]\n{line}\n', encoding="utf-8")
    with pytest.raises(PresetError) as info:
        load_preset(str(path))
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)


def test_a_yielding_specimen_needs_a_specimen_payload(tmp_path):
    path = tmp_path / "rigid.toml"
    path.write_text('base = "lab"\n[specimen]\nmodel = "bouc-wen"\nstoreys = 1\n'
                    'yield_drift = 0.01\npost_yield_ratio = 0.1\n', encoding="utf-8")
    with pytest.raises(PresetError, match="set payload.type = \"sdof\""):
        load_preset(str(path))


def test_the_cli_refuses_a_bad_key_in_one_line_before_anything_is_written(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('base = "lab-specimen-yielding"\n[specimen]\npost_yield_ratio = -1\n',
                    encoding="utf-8")
    out = tmp_path / "sine.h5"
    code, _, err = run_cli(["sine", "--plant", path, "-o", out], capsys)
    assert code == 2 and not out.exists()
    assert err.strip().count("\n") == 0 and "'specimen.post_yield_ratio'" in err


def test_the_campaign_key_sets_the_yield_drift(tmp_path):
    plan = tmp_path / "yield.toml"
    plan.write_text('[defaults]\nkind = "sine"\nfreq_hz = 2.0\namplitude_g = 0.1\n'
                    'plant = "lab-specimen-yielding"\n[matrix]\n'
                    'specimen_yield_drift_m = [0.004, 0.012]\n', encoding="utf-8")
    runs = load_campaign(plan).runs
    assert [r.plant_overrides for r in runs] == [{"specimen.yield_drift": 0.004},
                                                 {"specimen.yield_drift": 0.012}]
    assert any("specuy4mm" in r.name for r in runs)
    for r, drift in zip(runs, (0.004, 0.012), strict=True):
        plant = load_preset("lab-specimen-yielding", r.plant_overrides)
        assert plant.hysteresis.yield_drift == drift
    with pytest.raises(PresetError, match="describes a yielding specimen"):
        load_preset("lab-specimen-heavy", runs[0].plant_overrides)
