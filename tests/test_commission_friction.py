"""Friction inside the commissioning, the verification sines and what the simulator declares
(docs/commissioning.md §3.3, §6.2). Checked against independent integrations and the
simulator's own friction channel, which the commissioning never reads."""

import dataclasses
import math

import numpy as np
import pytest

from shaketest.backends.interface import play_drive
from shaketest.backends.sim import SimBackend
from shaketest.bench.commissioning import draw_table
from shaketest.commission.friction import lugre_force
from shaketest.commission.verify_sine import lock_in, sine_amplitude, sine_drive
from shaketest.friction.measure import ForceSource, friction_force
from shaketest.plant.model import Friction, Payload
from shaketest.plant.presets import load_preset
from shaketest.plant.table import with_controller_of
from shaketest.safety.limits import Specimen, TableLimits
from shaketest.signals.trace import Trace

FR = Friction(True, 6e6, 6e3, 10.0, 300.0, 500.0, 0.05)


def test_lugre_force_agrees_with_solve_ivp_on_a_sliding_and_presliding_motion():
    from scipy.integrate import solve_ivp

    fs = 20000.0
    t = np.arange(int(0.6 * fs)) / fs
    vel = lambda tt: 0.03 * np.sin(2 * np.pi * 2 * tt) + 2e-3 * np.sin(2 * np.pi * 37 * tt)  # noqa: E731

    def dz(tt, z):
        v = vel(tt)
        g = FR.coulomb + (FR.static - FR.coulomb) * math.exp(-(v / FR.stribeck_velocity) ** 2)
        return [v - FR.sigma0 * abs(v) * z[0] / g]

    sol = solve_ivp(dz, (0, t[-1]), [0.0], t_eval=t, method="LSODA", rtol=1e-9, atol=1e-13,
                    max_step=1e-4)
    z = sol.y[0]
    v = vel(t)
    zdot = np.array([dz(a, [b])[0] for a, b in zip(t, z, strict=True)])
    exact = FR.sigma0 * z + FR.sigma1 * zdot + FR.sigma2 * v
    # the step holds v over each interval: sample it mid-interval
    got = lugre_force(vel(t + 0.5 / fs), fs, FR)
    err = np.abs(got[1:] - exact[1:])
    assert np.sqrt(np.mean(err**2)) < 0.01 * np.sqrt(np.mean(exact**2))


def test_lugre_force_settles_on_the_stribeck_curve_at_constant_velocity():
    for v in (-0.2, -0.01, 0.004, 0.05):
        f = lugre_force(np.full(2000, v), 1000.0, FR)
        g = FR.coulomb + (FR.static - FR.coulomb) * math.exp(-(v / FR.stribeck_velocity) ** 2)
        assert f[-1] == pytest.approx(math.copysign(g, v) + FR.sigma2 * v, rel=1e-9)


def _specimen_table():
    truth = load_preset("lab-specimen-heavy")
    quiet = dataclasses.replace(truth.sensors, displacement_noise=0.0, velocity_noise=0.0,
                                pressure_noise=0.0, acceleration_noise=0.0)
    truth = dataclasses.replace(truth, sensors=quiet)  # the force's own error, not the noise
    return truth, SimBackend(truth, "pid", 0)


def test_the_force_with_a_specimen_matches_the_simulated_friction():
    """F_f = A p − (M − m_s) a − m_s a_s, with a_s filtered from a through the specimen's
    transmissibility, against the simulator's own friction channel (never used otherwise)."""
    truth, backend = _specimen_table()
    pl = truth.payload
    fs = backend.info.fs
    t = np.arange(int(6 * fs)) / fs
    x = 1e-3 * np.sin(2 * np.pi * 3.0 * t) * np.sin(np.pi * t / t[-1]) ** 2
    with backend:
        response = play_drive(backend, Trace(x, fs, "m", "d"))
    spec = Specimen(pl.specimen_mass, pl.specimen_frequency, pl.specimen_damping)
    area = truth.hydraulics.piston_area
    with_spec = friction_force(response, ForceSource("pressure", area, pl.total_mass, spec))
    rigid = friction_force(response, ForceSource("pressure", area, pl.total_mass))
    true = response.channels["friction"] + truth.hydraulics.viscous_damping * \
        response.channels["velocity"]
    rms = lambda e: float(np.sqrt(np.mean(e[500:] ** 2)))  # noqa: E731
    assert rms(with_spec - true) < 0.02 * rms(true)
    assert rms(with_spec - true) < 0.1 * rms(rigid - true)  # the specimen's inertia matters


def test_the_simulator_declares_the_controllers_mass_and_specimen_not_the_truth():
    truth, sheet = draw_table(3)  # tuning seed: a specimen the data sheet does not know of
    info = SimBackend(with_controller_of(truth, sheet), "pid", 0).info
    assert truth.payload.type == "sdof" and info.specimen is None
    assert info.moving_mass == sheet.controller_mass != truth.payload.total_mass
    twin_payload = Payload("sdof", 40.0, 10.0, 30.0, 8.0, 0.03)
    told = dataclasses.replace(sheet, model_payload=twin_payload, model_mass=None)
    info = SimBackend(with_controller_of(truth, told), "pid", 0).info
    assert info.moving_mass == 40.0 and info.specimen == Specimen(30.0, 8.0, 0.03)


def test_the_sine_amplitude_keeps_every_peak_within_its_share_of_the_limits():
    lim = TableLimits(stroke=0.05, velocity=0.5, acceleration=50.0, force=4e4)
    pl = Payload("sdof", 400.0, 100.0, 300.0, 10.0, 0.02)
    for f in (2.0, 5.0, 10.0, 20.0, 40.0):
        x = sine_amplitude(f, lim, pl, fraction=0.1)
        w = 2 * np.pi * f
        wn, sj = 2 * np.pi * 10, 1j * w
        tr = (2 * 0.02 * wn * sj + wn**2) / (sj**2 + 2 * 0.02 * wn * sj + wn**2)
        peaks = [x / 0.05, w * x / 0.5, w**2 * x / 50.0, abs(100 + 300 * tr) * w**2 * x / 4e4,
                 abs(tr) * w**2 * x / (5 * 9.80665)]
        assert max(peaks) == pytest.approx(0.1)  # one binds, none exceeds
    # at the specimen's resonance its acceleration limit binds: 1/(2ζ) ≈ 25× the table's
    at = sine_amplitude(10.0, lim, pl, fraction=0.1)
    assert at < 0.1 * 5 * 9.80665 / (2 * np.pi * 10) ** 2 / 20


def test_lock_in_recovers_a_known_phasor_from_a_ramped_sine():
    fs, f = 1000.0, 7.0
    d = sine_drive(f, 1e-3, fs)
    n = d.data.size
    t = np.arange(n) / fs
    y = 0.3 * np.cos(2 * np.pi * f * t + 0.4) + 0.01 * np.random.default_rng(0).standard_normal(n)
    z = lock_in(y, fs, f)
    assert abs(z) == pytest.approx(0.3, rel=2e-3) and np.angle(z) == pytest.approx(0.4, abs=3e-3)
    assert abs(lock_in(d.data, fs, f) / -1j) == pytest.approx(1e-3, rel=1e-6)  # a sine: −j


def test_newtons_fit_takes_the_bristle_rate_as_one_more_column():
    """A P − σ0 Z = m Acc + σ1 Ż + c V + k V/s with a bristle rate partly independent of V:
    the fit with the column returns m exactly; without it the equation does not hold."""
    from shaketest.commission import fit as F

    rng = np.random.default_rng(5)
    f = np.linspace(0.125, 100.0, 800)
    s = 2j * np.pi * f
    acc = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    vel = acc / s
    rate = 0.6 * vel + 0.4 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / s
    area, m, sigma1, c, k = 2e-3, 150.0, 4e3, 300.0, 2e4
    force = m * acc + sigma1 * rate + c * vel + k * vel / s
    spectra = {"pressure": force / area, "velocity": vel, "acceleration": acc}
    coh = {key: np.full(f.size, 0.99) for key in spectra}
    with_rate = F.fit_mechanics(f, {**spectra, "bristle_rate": rate}, coh, area, low=20.0)
    without = F.fit_mechanics(f, spectra, coh, area, low=20.0)
    assert with_rate.specimen_mass is None
    assert with_rate.table_mass.value == pytest.approx(m, rel=1e-9)
    assert with_rate.residual < 1e-9 and without.residual > 0.1
