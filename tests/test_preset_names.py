"""A preset name is a preset: files or folders named like one never shadow it."""

import pytest

from shaketest.errors import PresetError
from shaketest.plant.presets import is_plant_file, load_preset


def test_a_folder_named_like_a_preset_does_not_shadow_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()  # as `shaketest reproduce --output paper/` leaves behind
    (tmp_path / "lab").write_text("not a plant file")
    assert load_preset("paper").name == "paper"
    assert load_preset("lab").name == "lab"


def test_plant_files_are_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.toml").write_text('base = "paper"\n[payload]\nmass = 250.0\n')
    assert load_preset("mine.toml").payload.mass == 250.0
    assert is_plant_file("plants/mine") and is_plant_file("x.toml") and not is_plant_file("lab")
    with pytest.raises(PresetError, match=r"missing\.toml: no such plant file"):
        load_preset("missing.toml")
    with pytest.raises(PresetError, match="unknown plant preset 'papper'"):
        load_preset("papper")
