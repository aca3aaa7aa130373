"""``make_backend`` serves every plant: single- and multi-axis simulators and rig URLs, behind
the one Backend interface (docs/multiaxis.md §7); ``is_multiaxis`` is the package's one test."""

from __future__ import annotations

import os

import numpy as np
import pytest
from rig_helpers import TOKEN, running_emulator

from shaketest.backends import Backend, make_backend
from shaketest.backends.interface import play_drive
from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
from shaketest.backends.sim import SimBackend
from shaketest.errors import PresetError
from shaketest.plant.multiaxis_preset import is_multiaxis, load_multiaxis
from shaketest.plant.presets import load_preset
from shaketest.signals.trace import Trace

FS = 1000.0


def two_axis_drive(n: int = 300) -> np.ndarray:
    """(n × 2) smooth drive from rest: 2 mm on X at 3 Hz, 1 mm on Y at 5 Hz, cosine-tapered."""
    t = np.arange(n) / FS
    taper = np.sin(np.pi * t / t[-1]) ** 2
    return np.column_stack([2e-3 * taper * np.sin(2 * np.pi * 3 * t),
                            1e-3 * taper * np.sin(2 * np.pi * 5 * t)])


@pytest.mark.parametrize("plant, drives", [("biaxial", ("x", "y")),
                                           ("3dof", ("x", "y", "yaw")),
                                           ("triaxial", ("x", "y", "z", "roll", "pitch", "yaw"))])
def test_a_multi_axis_plant_is_a_backend_with_one_drive_channel_per_dof(plant, drives):
    table = make_backend("sim", plant=plant)
    assert isinstance(table, Backend)
    assert table.describe().drive_channels == drives


def test_a_single_axis_plant_is_the_single_axis_simulator():
    table = make_backend("sim", plant="paper")
    assert isinstance(table, SimBackend)
    assert len(table.describe().drive_channels) == 1


def test_a_multi_axis_simulator_plays_what_the_multi_axis_session_plays_bit_for_bit():
    drive = two_axis_drive()
    with MultiAxisSimBackend("biaxial", "backstepping", 0) as session:
        expected = session.play(drive)
    with make_backend("sim", plant=load_multiaxis("biaxial"), controller="backstepping",
                      seed=0) as table:
        got = table.play(drive)
    for name in ("x.acceleration", "y.acceleration", "x.displacement"):
        assert np.array_equal(got.channels[name], expected[name])


def test_a_rig_url_serves_the_multi_axis_table_it_drives(monkeypatch):
    drive = two_axis_drive()
    with make_backend("sim", plant="biaxial", controller="backstepping", seed=0) as table:
        local = table.play(drive)
    served = make_backend("sim", plant="biaxial", controller="backstepping", seed=0)
    with running_emulator(served) as emu:
        monkeypatch.setenv("SHAKETEST_RIG_TOKEN", TOKEN.decode())
        rig = make_backend(f"rig://{emu.address[0]}:{emu.address[1]}", timeout=0.5)
        with rig:
            got = play_drive(rig, Trace(drive, FS, ("m", "m"), "drive",
                                        channel_names=("x", "y")), frame_samples=128)
    assert rig.info.drive_channels == ("x", "y")
    assert np.array_equal(got.channels["x.acceleration"], local.channels["x.acceleration"])
    assert np.array_equal(got.channels["y.acceleration"], local.channels["y.acceleration"])


def test_a_single_axis_stage_refuses_a_multi_axis_plant_before_it_plays():
    with pytest.raises(PresetError, match="biaxial.toml: a multi-axis preset"):
        make_backend("sim", plant="biaxial", single_axis=True)


@pytest.mark.parametrize("plant, expected", [("biaxial", True), ("3dof", True),
                                             ("triaxial-lab", True), ("paper", False),
                                             ("lab", False), ("no-such-preset", False)])
def test_is_multiaxis_of_names(plant, expected):
    assert is_multiaxis(plant) is expected


def test_is_multiaxis_of_loaded_parameters_and_paths(tmp_path):
    assert is_multiaxis(load_multiaxis("biaxial")) is True
    assert is_multiaxis(load_preset("paper")) is False
    assert is_multiaxis(os.devnull) is False
    assert is_multiaxis(load_multiaxis("biaxial").source) is True
