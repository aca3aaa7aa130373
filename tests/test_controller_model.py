"""The controllers' knowledge apart from the truth: ``[controller_model.hydraulics]``,
``.payload`` and ``.sensors`` reach the controllers only, default to the plant's own, and a
table's controller settings carry over to another plant (``PLANT@TABLE.toml``)."""

import numpy as np
import pytest

from shaketest.backends.sim import SimBackend
from shaketest.backends.sim_pack import plant_vector
from shaketest.control import backstepping, tvc
from shaketest.errors import PresetError
from shaketest.plant.presets import load_preset
from shaketest.plant.table import join_spec, split_spec, with_controller_of


def _write(tmp_path, text, name="p.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_without_a_model_section_the_controllers_use_the_plants_own(tmp_path):
    lab = load_preset("lab")
    same = load_preset(_write(tmp_path, 'base = "lab"\n'))
    assert lab.controller_hydraulics is lab.hydraulics
    for code in (backstepping, tvc):
        g = lab.gains[code.__name__.rsplit(".", 1)[1]]
        np.testing.assert_array_equal(code.parameter_vector(g, lab),
                                      code.parameter_vector(g, same))


def test_a_deviated_bulk_modulus_reaches_only_the_controllers(tmp_path):
    lab = load_preset("lab")
    off = load_preset(_write(tmp_path, 'base = "lab"\n[controller_model.hydraulics]\n'
                                       'bulk_modulus = 3.5e8\nvalve_flow_gain = 0.03\n'))
    # the truth the simulator plays is unchanged, to the bit
    np.testing.assert_array_equal(plant_vector(lab), plant_vector(off))
    assert off.hydraulics == lab.hydraulics
    # the controllers' k4, k5, k6 (Eq. 8) follow their model: k ∝ 4β/V, k6 also ∝ K_q
    g = lab.gains["backstepping"]
    a, b = backstepping.parameter_vector(g, lab), backstepping.parameter_vector(g, off)
    assert b[8] == pytest.approx(a[8] / 2) and b[9] == pytest.approx(a[9] / 2)
    assert b[10] == pytest.approx(a[10] / 2 * 0.03 / 26.2e-3)
    ta, tb = tvc.parameter_vector(lab.gains["tvc"], lab), tvc.parameter_vector(lab.gains["tvc"],
                                                                                off)
    assert tb[3] == pytest.approx(ta[3] * 26.2e-3 / 0.03)        # A/K_q
    assert tb[5] == pytest.approx(ta[5] * 2 * 26.2e-3 / 0.03)    # V m/(4 β A K_q)


def test_a_deviated_model_changes_the_run_but_not_the_plant(tmp_path):
    drive = 1e-3 * np.sin(2 * np.pi * 5 * np.arange(500) / 1000.0) * np.hanning(500)
    runs = []
    for text in ('base = "paper"\n', 'base = "paper"\n[controller_model.hydraulics]\n'
                                     'bulk_modulus = 3.5e8\n'):
        b = SimBackend(load_preset(_write(tmp_path, text)), "backstepping")
        with b:
            runs.append(b.play(drive).channels["acceleration"])
    assert not np.array_equal(runs[0], runs[1])


def test_model_payload_and_sensors(tmp_path):
    p = load_preset(_write(tmp_path, 'base = "lab"\n[controller_model.payload]\ntype = "sdof"\n'
                                     'table_mass = 120.0\nspecimen_mass = 150.0\n'
                                     '[controller_model.sensors]\nvelocity_noise = 3e-4\n'))
    assert p.controller_mass == 270.0 and p.payload.total_mass == 200.0
    assert p.controller_sensors.velocity_noise == 3e-4 and p.sensors.velocity_noise == 1e-4
    with pytest.raises(PresetError, match="controller_model.hydraulics.volume"):
        load_preset(_write(tmp_path, 'base = "lab"\n[controller_model.hydraulics]\n'
                                     'volume = -1\n', "bad.toml"))
    with pytest.raises(PresetError, match="controller_model.oil"):
        load_preset(_write(tmp_path, 'base = "lab"\n[controller_model.oil]\nx = 1\n', "b2.toml"))


def test_a_tables_controllers_carry_over_to_another_plant(tmp_path):
    table = _write(tmp_path, 'base = "lab"\n[hydraulics]\nbulk_modulus = 5e8\n'
                             '[controllers.pid]\nkp = 900.0\n', "TABLE.toml")
    spec = join_spec("paper", table)
    assert split_spec(spec) == ("paper", table) and split_spec("a@b") == ("a@b", None)
    p = load_preset(spec)
    paper, knower = load_preset("paper"), load_preset(table)
    assert p.hydraulics == paper.hydraulics and p.valve == paper.valve       # the truth
    assert p.controller_hydraulics.bulk_modulus == 5e8 and p.gains["pid"].kp == 900.0
    assert p.model_valve_lag == knower.model_valve_lag
    assert with_controller_of(paper, knower).controller_friction == knower.controller_friction
