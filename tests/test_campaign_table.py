"""The campaign key ``table``: the plant runs with a table file's controllers (as --table)."""

import pytest

from shaketest.campaign.keys import run_keys


def test_the_table_key_takes_a_toml_file_only():
    check = run_keys()["table"].check
    assert check(" T.toml ") == "T.toml"
    with pytest.raises(ValueError, match="TABLE.toml"):
        check("T.txt")


def test_a_campaign_resolves_its_plant_with_the_table(tmp_path):
    from shaketest.campaign.inputs import InputCache
    from shaketest.plant.presets import load_preset

    (tmp_path / "T.toml").write_text('base = "lab"\n[controllers.pid]\nkp = 900.0\n')
    cache = InputCache(tmp_path)
    params = {key: k.default for key, k in run_keys().items()}
    params.update(kind="sine", freq_hz=2.0, amplitude_g=0.1, plant="lab", table="T.toml",
                  controller="pid")

    class Loc:
        def error(self, message):
            return ValueError(message)

    resolved = cache.resolve(params, lambda key: Loc())
    plant = load_preset(resolved.plant_base)
    assert plant.gains["pid"].kp == 900.0 and plant.hydraulics == load_preset("lab").hydraulics
    with pytest.raises(ValueError, match="names no file"):
        cache.resolve({**params, "table": "missing.toml"}, lambda key: Loc())
