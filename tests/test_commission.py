"""Commissioning's first contact, measurements and fits against tables of known truth.

The commissioner sees the table only through the Backend interface (an opaque wrapper here
hides the simulator's plant) and the data sheet; the fits are checked against the truth of
plants built for the test (docs/commissioning.md)."""

import numpy as np
import pytest

from shaketest.backends.sim import SimBackend
from shaketest.commission import fit as F
from shaketest.commission.probe import (
    PROBE_CONTROLLER,
    ProbeConfig,
    measure,
    measuring_drive,
    probe_settings,
)
from shaketest.errors import InputError
from shaketest.plant.presets import load_preset
from shaketest.plant.table import with_controller_of
from shaketest.safety.limits import TableLimits, require_within_limits
from shaketest.signals.trace import Trace


class Opaque:
    """A table seen only through the Backend interface: no ``plant`` to read the truth from."""

    def __init__(self, backend):
        self._b = backend
        self.info = backend.describe()

    def __getattr__(self, name):
        if name in ("open", "play", "ramp_down", "close", "describe", "__enter__", "__exit__"):
            return getattr(self._b, name)
        raise AttributeError(f"the commissioner may not read {name!r}")

    def __enter__(self):
        self._b.open()
        return self

    def __exit__(self, *exc):
        self._b.close()


def _measure(truth, datasheet="paper", config=ProbeConfig()):
    ds = load_preset(datasheet)
    table = Opaque(SimBackend(with_controller_of(truth, probe_settings(ds)), PROBE_CONTROLLER))
    with table:
        return measure(table, ds.payload.total_mass, config), ds


def test_the_drive_fits_a_small_stroke_instead_of_being_refused():
    small = TableLimits(stroke=0.025, velocity=0.3, acceleration=30.0, force=5e3)
    drive = measuring_drive(small, 50.0, 1000.0, ProbeConfig())
    rms = drive.meta["rms"]
    # the tightest limit sets the level: each RMS at most 4 % of its limit, one exactly
    shares = [rms[k] / getattr(small, k) for k in ("stroke", "velocity", "acceleration",
                                                   "force")]
    assert max(shares) == pytest.approx(0.04) and all(s <= 0.04 + 1e-12 for s in shares)
    assert np.std(drive.data) == pytest.approx(rms["stroke"], rel=0.1)  # less the ramps
    require_within_limits(Trace(drive.data, 1000.0, "m", "d"), small, moving_mass=50.0)


def test_a_table_without_the_needed_channels_is_refused_before_it_moves():
    class NoPressure(Opaque):
        def __init__(self, backend):
            super().__init__(backend)
            self.info = type(self.info)(**{**self.info.__dict__, "channels": {
                k: v for k, v in self.info.channels.items() if k != "pressure"}})

    table = NoPressure(SimBackend(load_preset("paper"), "pid"))
    with pytest.raises(InputError, match="pressure"):
        measure(table, 200.0, ProbeConfig())


def test_noise_at_rest_and_newtons_equation_on_a_friction_free_table():
    truth = load_preset("linear", {"valve.model": "first-order", "sensors.pressure_noise": 1e4,
                                   "sensors.acceleration_noise": 0.02})
    m, ds = _measure(truth)
    assert m.noise["pressure"] == pytest.approx(1e4, rel=0.1)
    assert m.noise["acceleration"] == pytest.approx(0.02, rel=0.1)
    mech = F.fit_mechanics(m.frequency, m.spectra, m.coherence, ds.hydraulics.piston_area,
                           low=20.0, high=150.0)
    assert mech.specimen_mass is None
    assert mech.total_mass == pytest.approx(200.0, rel=0.01)


def test_the_continuity_equation_holds_at_the_truth_with_the_half_sample_hold():
    truth = load_preset("linear", {"valve.model": "first-order"})
    m, ds = _measure(truth)
    h = truth.hydraulics
    sel = (m.frequency >= 2) & (m.frequency <= 100)
    s = 2j * np.pi * m.frequency[sel]
    sp = {k: v[sel] for k, v in m.spectra.items()}
    flow = (h.flow_gain * F.valve_response(s, 1, truth.valve.bandwidth)
            * np.exp(-s * F.HOLD_SAMPLES / truth.timing.control_rate) * sp["voltage"])
    motion = (h.piston_area * sp["velocity"] + (h.volume / (4 * h.bulk_modulus) * s
                                                + h.flow_pressure_coeff) * sp["pressure"])
    assert np.max(np.abs(flow / motion - 1)) < 0.01
    # without the hold's half sample the phase is a control sample off: the check can fail
    wrong = flow * np.exp(s * F.HOLD_SAMPLES / truth.timing.control_rate)
    assert np.max(np.abs(wrong / motion - 1)) > 0.03


def test_a_table_carrying_a_specimen_gives_its_valve_flow_gain_and_oil_compliance():
    truth = load_preset("lab-specimen-heavy")
    m, ds = _measure(truth)
    area = ds.hydraulics.piston_area
    hyd = F.fit_hydraulics(m.frequency, m.spectra, m.coherence, area,
                           1.0 / ds.timing.control_rate, high=150.0, orders=(1,))
    h = truth.hydraulics
    assert hyd.valve_bandwidth.value == pytest.approx(truth.valve.bandwidth, rel=0.10)
    assert hyd.flow_gain.value == pytest.approx(h.flow_gain, rel=0.03)
    assert hyd.compliance.value == pytest.approx(h.volume / (4 * h.bulk_modulus), rel=0.06)
    mech = F.fit_mechanics(m.frequency, m.spectra, m.coherence, area, low=20.0, high=150.0)
    # above the specimen's 4 Hz only the table's own 100 kg moves with the actuator
    assert mech.total_mass == pytest.approx(truth.payload.table_mass, rel=0.03)


def test_the_continuity_weight_is_the_residuals_random_error():
    """Spectra of a known continuity equation, each perturbed by complex Gaussian noise of the
    size its reliability states (|X|/√(γ²/(1 − γ²))): at the truth the weighted residual has
    unit variance, as 1/σ should give, bin by bin across realisations."""
    rng = np.random.default_rng(7)
    f = np.linspace(2.0, 100.0, 400)
    s = 2j * np.pi * f
    kq, c, kce, area, fv, zv = 2e-5, 2e-14, 7e-12, 1e-4, 76.0, 0.67
    hold = np.ones_like(s)
    p = 1e5 * np.exp(1j * f / 9.0)  # any pressure; velocity and command then follow
    g = F.valve_response(s, 2, fv, zv)
    v = (kq * g * 1.0 - (c * s + kce) * p) / area
    u = np.ones_like(s)
    coherence = {"voltage": np.full(f.size, 0.999), "velocity": 0.5 + 0.49 * np.cos(f / 30.0),
                 "pressure": np.full(f.size, 0.95)}
    rel = {k: F.reliability(coherence[k]) for k in coherence}
    clean = {"voltage": u, "velocity": v, "pressure": p}
    w = F.continuity_weight(s, clean, rel, hold, area * v, 2, (fv, zv), (kq, c, kce))
    z = []
    for _ in range(400):
        noisy = {k: x + np.abs(x) / rel[k] * (rng.standard_normal(f.size)
                                              + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
                 for k, x in clean.items()}
        e = kq * g * noisy["voltage"] - area * noisy["velocity"] - (c * s + kce) * noisy["pressure"]
        z.append(np.abs(e * w) ** 2)
    per_bin = np.mean(z, axis=0)
    assert np.all(np.abs(per_bin - 1.0) < 0.25)  # 400 draws: σ of a bin's mean is 0.05
    assert np.mean(per_bin) == pytest.approx(1.0, abs=0.02)


def test_a_small_table_with_a_leaky_oil_column_gives_its_valve_and_oil_column():
    """Tuning table 3023 of the benchmark's family (35 kg, second-order 76.5 Hz valve at
    ζ 0.67, 52.9 Hz oil column at ζ_h 0.52): at low frequency the valve's lag trades with the
    leakage, and the relative-error weighting chose a 55 Hz valve with stiff oil (−29 %,
    +49 %). Weighted by the residual's random error it finds both (docs/commissioning.md §3.2);
    the old weighting (no reweighting) fails here, so this test can."""
    from shaketest.bench.commissioning import draw_table

    truth, ds = draw_table(3023)
    table = Opaque(SimBackend(with_controller_of(truth, probe_settings(ds)), PROBE_CONTROLLER,
                              3023))
    with table:
        m = measure(table, ds.controller_mass, ProbeConfig())
    h = ds.controller_hydraulics
    area, dt = h.piston_area, 1.0 / ds.timing.control_rate

    def errors():
        hyd = F.fit_hydraulics(m.frequency, m.spectra, m.coherence, area, dt, high=100.0,
                               compliance=h.volume / (4 * h.bulk_modulus))
        oil = F.oil_column(hyd, area, truth.payload.total_mass)[0]
        return (hyd.valve_order, hyd.valve_bandwidth.value / truth.valve.bandwidth - 1,
                oil / truth.derived()["oil-column frequency"] - 1)

    order, valve, oil = errors()
    assert order == 2 and abs(valve) < 0.03 and abs(oil) < 0.02
    reweights = F.REWEIGHTS
    try:
        F.REWEIGHTS = 0
        _, valve_before, oil_before = errors()
    finally:
        F.REWEIGHTS = reweights
    assert abs(valve_before) > 0.1 and abs(oil_before) > 0.05
