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
