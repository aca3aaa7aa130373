"""The controller's declared valve and its compensation (docs/control-design.md §6).

The Tustin biquad against its closed form, the kernel's lead against scipy's filter, the
declared valve through the preset loader (with one-line errors), the analytic margins it
restores, and a short run on the 60 Hz valve table where the out-of-band check passes with the
valve declared and fails without it.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import freqz, lfilter

from shaketest.backends.sim import SimBackend
from shaketest.backends.sim_pack import plant_vector
from shaketest.errors import PresetError
from shaketest.plant import kernel as K
from shaketest.plant.linear import loop_margins
from shaketest.plant.model import Valve
from shaketest.plant.presets import load_preset
from shaketest.plant.valve_lead import (
    LEAD_RATIO,
    POLE_DAMPING,
    lead_coefficients,
    lead_response,
    second_order_lead,
    valve_lead,
)
from shaketest.signals.units import G

DT = 1e-4
VALVE60 = str(Path(__file__).parents[1] / "examples" / "robustness" / "lab-valve60.toml")
#: ``lab`` with the 60 Hz valve its controllers are not told of (lab-valve60.toml before it declared
#: the valve), and the declaration the example file makes
UNDECLARED = {"valve.model": "second-order", "valve.bandwidth": 60.0, "valve.damping": 0.7}
DECLARED = {"controller_model.valve_lag": 0.0, "controller_model.valve.model": "second-order",
            "controller_model.valve.bandwidth": 60.0, "controller_model.valve.damping": 0.7}


def test_the_biquad_is_the_closed_form_lead_under_tustin():
    """Tustin maps s = (2/T)(1 − z⁻¹)/(1 + z⁻¹), so the discrete lead at ω equals the continuous
    one at Ω = (2/T) tan(ωT/2), exactly; and the closed form itself is the inverse valve times
    the band-limiting poles."""
    b0, b1, b2, a1, a2 = second_order_lead(60.0, 0.7, DT)
    f = np.array([1.0, 10.0, 30.0, 60.0, 120.0, 300.0, 1000.0, 3000.0])
    w = 2 * math.pi * f * DT
    _, hd = freqz([b0, b1, b2], [1.0, a1, a2], worN=w)
    valve = Valve("second-order", 60.0, 0.7)
    hc = lead_response(0.0, valve, 2j / DT * np.tan(w / 2))
    np.testing.assert_allclose(hd, hc, rtol=1e-9)
    s = 2j * math.pi * f
    wv, wp = 2 * math.pi * 60.0, LEAD_RATIO * 2 * math.pi * 60.0
    gv = wv**2 / (s**2 + 1.4 * wv * s + wv**2)
    poles = 1.0 / ((s / wp) ** 2 + 2 * POLE_DAMPING * s / wp + 1)
    np.testing.assert_allclose(gv * lead_response(0.0, valve, s), poles, rtol=1e-12)
    assert (b0 + b1 + b2) / (1.0 + a1 + a2) == pytest.approx(1.0, rel=1e-12)  # unity at DC


def test_a_first_order_declared_valve_is_the_existing_lead():
    """One mechanism: a first-order valve declared at f is the lag τ = 1/(2πf), bit for bit;
    no declared valve is the lag alone."""
    tau = 1.0 / (2 * math.pi * 100.0)
    b0, b1, a1 = valve_lead(tau, DT)
    assert lead_coefficients(0.0, Valve("first-order", 100.0, 1.0), DT) == (b0, b1, 0.0, a1, 0.0)
    b0, b1, a1 = valve_lead(2e-3, DT)
    assert lead_coefficients(2e-3, None, DT) == (b0, b1, 0.0, a1, 0.0)


def test_the_kernel_applies_the_lead_as_scipy_filters_it():
    pp = plant_vector(load_preset(VALVE60))
    loop = np.zeros(K.N_LOOP)
    u = np.random.default_rng(0).standard_normal(500) * 0.1
    y = np.array([K._valve_lead(x, pp, loop) for x in u])
    b = [pp[K.P_LEAD_B0], pp[K.P_LEAD_B1], pp[K.P_LEAD_B2]]
    a = [1.0, pp[K.P_LEAD_A1], pp[K.P_LEAD_A2]]
    np.testing.assert_allclose(y, lfilter(b, a, u), rtol=1e-12, atol=1e-15)


def test_the_declared_valve_round_trips_through_the_loader(tmp_path):
    plant = load_preset(VALVE60)
    assert plant.model_valve == Valve("second-order", 60.0, 0.7) == plant.valve
    assert plant.model_valve_lag == 0.0
    assert load_preset("lab").model_valve is None  # no shipped preset declares it
    p = tmp_path / "declared.toml"
    p.write_text('base = "lab"\n[controller_model]\nvalve_lag = 0.0\n'
                 '[controller_model.valve]\nmodel = "first-order"\nbandwidth = 100.0\n')
    assert load_preset(str(p)).model_valve == Valve("first-order", 100.0, 1.0)


@pytest.mark.parametrize("over, key", [
    ({"controller_model.valve.model": "third-order"}, "controller_model.valve.model"),
    ({"controller_model.valve.bandwidth": -60.0}, "controller_model.valve.bandwidth"),
    ({"controller_model.valve.frequency": 60.0}, "controller_model.valve.frequency"),
    ({"controller_model.valve.damping": None}, "controller_model.valve.damping"),
    ({"controller_model.valve_lag": 2e-3}, "controller_model.valve_lag"),
])
def test_a_bad_declared_valve_is_a_one_line_error(over, key):
    over = {**UNDECLARED, **DECLARED, **over}
    if over["controller_model.valve.damping"] is None:
        del over["controller_model.valve.damping"]
    with pytest.raises(PresetError) as exc:
        load_preset("lab", over)
    msg = str(exc.value)
    assert "\n" not in msg and "lab.toml" in msg and key in msg


def test_declaring_the_valve_restores_the_margins():
    """docs/control-design.md §6: backstepping's modulus margin 0.29 -> 0.92 on the 60 Hz valve,
    PID 0.32 -> 0.53; ``lab``'s own margins are untouched (no declared valve there)."""
    without, with_ = load_preset("lab", UNDECLARED), load_preset(VALVE60)
    same = load_preset("lab", {**UNDECLARED, **DECLARED})  # the example file is just that
    assert dataclasses.replace(same, name=with_.name, source=with_.source) == with_
    assert loop_margins(without, "backstepping")["modulus_margin"] < 0.3
    assert loop_margins(with_, "backstepping")["modulus_margin"] > 0.9
    assert loop_margins(with_, "pid")["modulus_margin"] > 0.5
    assert loop_margins(with_, "tvc")["modulus_margin"] > 0.8


def test_the_out_of_band_check_passes_the_declared_valve_and_fails_without():
    """A 20 s segment of Northridge Sylmar 090 at 0.2 g played once through backstepping on the
    60 Hz valve table: undeclared it FAILs the out-of-band check (§6), declared it passes
    (measured 4.99 mg and 1.55 mg against the 3.06 mg threshold)."""
    from shaketest.chain.conditioning import condition_record
    from shaketest.safety.limits import TableLimits
    from shaketest.signals.band_metrics import band_metrics

    cond = condition_record("northridge-sylmar-090", 0.2, (0.25, 20.0), 1000.0,
                            TableLimits(0.05, 0.6, 6 * G, 22.2e3), 400.0, 600.0)
    drive, ref = cond.displacement.data[:20000], cond.acceleration.data[:20000]
    results = {}
    for name, plant in (("undeclared", load_preset("lab", UNDECLARED)),
                        ("declared", load_preset(VALVE60))):
        acc = SimBackend(plant, "backstepping", seed=1).play(drive).channels["acceleration"]
        results[name] = band_metrics(ref, acc, 1000.0, (0.25, 20.0),
                                     plant.sensors.acceleration_noise)
    assert not results["undeclared"].out_of_band_passed
    assert results["declared"].out_of_band_passed
    assert results["declared"].out_of_band_error < 0.5 * results["undeclared"].out_of_band_error
