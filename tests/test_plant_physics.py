"""More closed forms: specimen transmissibility, energy balance, valve and delay in the FRF."""

import math

import numpy as np
import pytest

from shaketest.backends.sim import SimBackend
from shaketest.plant.linear import closed_loop_frf
from shaketest.plant.presets import load_preset


def _fit(x, t, f):
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t),
                             np.ones_like(t)])
    (s, c, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return s + 1j * c


@pytest.mark.parametrize("ratio", [0.5, 1.0, 1.6])
def test_sdof_specimen_transmissibility_matches_closed_form(ratio):
    fn, zeta = 6.0, 0.05
    plant = load_preset("linear", {"payload.type": "sdof", "payload.specimen_frequency": fn,
                                   "payload.specimen_damping": zeta})
    sim = SimBackend(plant, "backstepping")
    sim.open()
    f = ratio * fn
    t = np.arange(int(12 * 1000)) / 1000
    r = sim.play(2e-4 * np.sin(2 * np.pi * f * t))
    tail = slice(-6000, None)
    table = _fit(r.channels["acceleration"][tail], t[tail], f)
    spec = _fit(r.channels["specimen_acceleration"][tail], t[tail], f)
    two_zr = 2 * zeta * ratio
    expected = math.sqrt(1 + two_zr**2) / math.sqrt((1 - ratio**2) ** 2 + two_zr**2)
    assert abs(spec / table) == pytest.approx(expected, rel=2e-3)


def test_work_of_net_force_equals_kinetic_energy_change():
    """∫ (A_p p − F_f) v dt = ½ m v² |₀ᵗ on the rigid table (energy balance, paper Eq. 6)."""
    plant = load_preset("paper", {"timing.data_rate": 10000.0})
    sim = SimBackend(plant, "pid")
    sim.open()
    fs = 10000.0
    t = np.arange(int(1.5 * fs)) / fs
    r = sim.play(0.01 * np.sin(2 * np.pi * 2 * t) * np.clip(t / 0.25, 0, 1))
    ch = r.channels
    power = (plant.hydraulics.piston_area * ch["pressure"] - ch["friction"]) * ch["velocity"]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1])) / fs])
    kinetic = 0.5 * plant.payload.mass * ch["velocity"] ** 2
    scale = np.max(np.abs(kinetic))
    assert np.max(np.abs(work - (kinetic - kinetic[0]))) < 2e-3 * scale


@pytest.mark.parametrize("overrides", [
    {"valve.model": "first-order", "valve.bandwidth": 100.0},
    {"valve.model": "second-order", "valve.bandwidth": 150.0, "valve.damping": 0.7},
    {"sensors.computation_delay": True},
    {"valve.model": "first-order", "controller_model.valve_lag": 1.5915e-3},
])
def test_valve_dynamics_and_delay_match_the_analytic_frf(overrides):
    plant = load_preset("linear", overrides)
    sim = SimBackend(plant, "pid")
    sim.open()
    f = 12.0
    t = np.arange(6000) / 1000
    acc = sim.play(1e-4 * np.sin(2 * np.pi * f * t)).channels["acceleration"]
    measured = _fit(acc[-3000:], t[-3000:], f) / 1e-4
    expected = closed_loop_frf(plant, "pid", f)
    assert abs(measured) / abs(expected) == pytest.approx(1.0, abs=5e-3)
    assert abs(np.degrees(np.angle(measured / expected))) < 0.3
