"""The shipped specimen presets and the campaign keys that vary a specimen."""

import pytest

from shaketest.campaign.plan import load_campaign
from shaketest.errors import InputError
from shaketest.plant.presets import load_preset


@pytest.mark.parametrize("name, mass, freq, damping", [
    ("lab-specimen-light", 50.0, 6.0, 0.03), ("lab-specimen-heavy", 300.0, 4.0, 0.02)])
def test_specimen_presets_are_lab_with_an_sdof_payload(name, mass, freq, damping):
    plant, lab = load_preset(name), load_preset("lab")
    pl = plant.payload
    assert (pl.type, pl.table_mass, pl.specimen_mass) == ("sdof", 100.0, mass)
    assert (pl.specimen_frequency, pl.specimen_damping) == (freq, damping)
    # everything but the payload is the lab's: one controller setting for every specimen
    assert plant.gains == lab.gains
    assert (plant.valve, plant.sensors, plant.model_friction) == (lab.valve, lab.sensors,
                                                                 lab.model_friction)
    assert plant.model_valve_lag == lab.model_valve_lag


SPECIMENS = """\
[defaults]
kind = "sine"
freq_hz = 2.0
amplitude_g = 0.1
plant = "lab"

[matrix]
specimen_mass_kg = [100.0, 300.0]
specimen_damping = [0.02, 0.05]

[[run]]
kind = "sine"
specimen_frequency_hz = 8.0
"""


def test_campaign_keys_vary_specimen_mass_frequency_and_damping(tmp_path):
    plan = tmp_path / "specimens.toml"
    plan.write_text(SPECIMENS, encoding="utf-8")
    runs = load_campaign(plan).runs
    assert len(runs) == 5
    got = {(r.parameters["specimen_mass_kg"], r.parameters["specimen_damping"]):
           r.plant_overrides for r in runs[:4]}
    assert got[(300.0, 0.02)] == {"payload.type": "sdof", "payload.specimen_mass": 300.0,
                                  "payload.specimen_damping": 0.02}
    names = {r.name for r in runs}
    assert len(names) == 5 and any("-spec300kg-specz0.02-" in n for n in names)
    for (mass, damping), overrides in got.items():
        payload = load_preset("lab", overrides).payload
        assert (payload.type, payload.specimen_mass, payload.specimen_damping) == (
            "sdof", mass, damping)
    # the frequency alone: the other two keep the preset's values
    alone = runs[4].plant_overrides
    assert alone == {"payload.type": "sdof", "payload.specimen_frequency": 8.0}


@pytest.mark.parametrize("key, value, message", [
    ("specimen_mass_kg", -5.0, "must be a mass in kg > 0"),
    ("specimen_damping", 1.5, "must be a damping ratio >= 0 at most 1"),
])
def test_bad_specimen_key_names_line_and_key(tmp_path, key, value, message):
    plan = tmp_path / "bad.toml"
    plan.write_text(f'[[run]]\nkind = "sine"\nfreq_hz = 2.0\namplitude_g = 0.1\n'
                    f'{key} = {value}\n', encoding="utf-8")
    with pytest.raises(InputError, match=message) as exc:
        load_campaign(plan)
    assert str(exc.value).startswith(f"{plan}, line 5: ") and f"key '{key}'" in str(exc.value)


def test_filter_corners_may_be_zero_but_not_negative(tmp_path):
    """0 Hz switches a measurement filter off (the ``paper`` setting); a negative corner is
    refused naming the key."""
    from shaketest.errors import PresetError

    off = load_preset("lab", {"controllers.backstepping.load_observer": 0.0,
                              "controllers.pid.position_filter": 0})
    assert off.gains["backstepping"].load_observer == 0.0
    assert off.gains["pid"].position_filter == 0.0
    assert load_preset("paper").gains["backstepping"].corners().vector().tolist() == [0.0] * 4
    with pytest.raises(PresetError, match="'controllers.tvc.velocity_filter' must be positive"):
        load_preset("lab", {"controllers.tvc.velocity_filter": -1.0})
