"""The limit check joins a drive to what the table was last commanded, so a jump at its start
(a step from rest) is refused the same way in the simulator and on a rig, before anything moves."""

import numpy as np
import pytest
from fake_backend import FakeBackend

from shaketest.backends.interface import play_drive
from shaketest.errors import LimitError
from shaketest.safety.limits import (
    AT_REST,
    HELD_SAMPLES,
    Specimen,
    TableLimits,
    actuator_force,
    drive_exceedances,
    held_samples,
    require_within_limits,
    specimen_acceleration,
)
from shaketest.signals.bandlimited import HALF_WIDTH
from shaketest.signals.trace import Trace

FS = 1000.0
LIMITS = TableLimits(stroke=0.05, velocity=0.6, acceleration=60.0, force=22.2e3)
MASS = 200.0
OFFSET = 0.002  # m: a drive held 2 mm off centre


def held_offset(n: int = 100) -> Trace:
    return Trace(np.full(n, OFFSET), FS, "m", "drive")


def test_a_constant_offset_alone_is_within_limits():
    assert drive_exceedances(held_offset(), LIMITS, MASS) == []


def ideal_step_velocity_peak() -> float:
    """Peak slope of the ideal (Whittaker-Shannon) reconstruction of a unit step from rest,
    per sample interval: at half a sample before the step, sum over n >= 0 of sinc'(-1/2 - n)
    = sum of -sin(pi s) / (pi s^2) at s = -(n + 1/2)."""
    s = -(np.arange(2_000_000) + 0.5)
    return float(abs(np.sum(-np.sin(np.pi * s) / (np.pi * s**2))))


def test_joined_to_rest_the_step_is_the_band_limited_step():
    found = {e.quantity: e for e in drive_exceedances(held_offset(), LIMITS, MASS,
                                                       held=AT_REST)}
    # 1.1662 x OFFSET x fs = 2.33 m/s, half a sample before the first drive sample
    assert found["velocity"].peak == pytest.approx(ideal_step_velocity_peak() * OFFSET * FS,
                                                   rel=2e-3)
    assert found["velocity"].time == pytest.approx(-0.5 / FS, abs=1e-12)
    assert set(found) == {"velocity", "acceleration", "force"}


def test_continuing_from_where_the_table_is_passes():
    assert drive_exceedances(held_offset(), LIMITS, MASS, held=np.full(2, OFFSET)) == []


def test_times_are_from_the_drive_start_when_joined():
    x = np.zeros(1000)
    x[600:] = OFFSET  # a step 0.6 s into the drive
    drive = Trace(x, FS, "m", "drive")
    joined = drive_exceedances(drive, LIMITS, MASS, held=AT_REST)
    assert joined == drive_exceedances(drive, LIMITS, MASS)  # far from the start: no change
    assert joined and all(0.598 <= e.time <= 0.600 for e in joined)  # next to the step


def test_play_drive_refuses_a_drive_that_starts_off_rest_before_moving():
    table = FakeBackend()
    with table:
        with pytest.raises(LimitError, match=r"velocity 2.33\d* m/s exceeds 0.6 m/s .* "
                           r"t = -0.001 s"):
            play_drive(table, held_offset())
        assert table.frames == 0 and np.all(table.x == 0)


def test_require_within_limits_assumes_rest_unless_told():
    require_within_limits(held_offset(), LIMITS, MASS, held=np.full(2, OFFSET))
    with pytest.raises(LimitError, match="frame 3 refused"):
        require_within_limits(held_offset(), LIMITS, MASS, what="frame 3")


# -- a resonant specimen: the force estimate follows it ------------------------------------------

SPECIMEN = Specimen(mass=100.0, frequency=5.0, damping=0.05)


def transmissibility(f, sp=SPECIMEN):
    """Absolute-acceleration transmissibility of a base-excited SDOF, closed form."""
    w, wn, z = 2 * np.pi * f, 2 * np.pi * sp.frequency, sp.damping
    return (wn**2 + 2j * z * wn * w) / (wn**2 - w**2 + 2j * z * wn * w)


@pytest.mark.parametrize("f", [1.0, 5.0, 7.0, 15.0])
def test_specimen_acceleration_matches_the_closed_form_in_steady_state(f):
    t = np.arange(int(30 * FS)) / FS
    a = np.sin(2 * np.pi * f * t)
    steady = slice(-int(5 * FS), None)  # 25 s in: the transient (τ = 0.64 s) has died out
    a_s = specimen_acceleration(a, FS, SPECIMEN)
    T = transmissibility(f)
    expected = np.abs(T) * np.sin(2 * np.pi * f * t + np.angle(T))
    np.testing.assert_allclose(a_s[steady], expected[steady], atol=2e-3 * np.abs(T))
    F = actuator_force(a, FS, MASS, 0.0, SPECIMEN)
    assert F[steady].max() == pytest.approx(abs(MASS - 100.0 + 100.0 * T), rel=2e-3)


def test_force_estimate_agrees_with_the_simulated_piston_force():
    """On the friction-free simulator with an SDOF specimen, the estimate from the drive alone
    matches the hydraulic force A_p·p the plant actually develops (minus its own damping)."""
    from shaketest.backends.sim import SimBackend
    from shaketest.plant.presets import load_preset

    plant = load_preset("linear", {"payload.type": "sdof", "payload.specimen_frequency": 5.0,
                                   "payload.specimen_damping": 0.05})
    table = SimBackend(plant, "backstepping")
    t = np.arange(int(12 * FS)) / FS
    amp = 0.1 * 9.80665 / (2 * np.pi * 5.0) ** 2
    drive = Trace(amp * np.sin(2 * np.pi * 5.0 * t) * np.clip(t / 2.0, 0, 1), FS, "m", "drive")
    with table:
        r = table.play(drive.data)
    h = plant.hydraulics
    piston = h.piston_area * r.channels["pressure"] - h.viscous_damping * r.channels["velocity"]
    acc = np.gradient(np.gradient(drive.data, drive.dt), drive.dt)
    estimate = actuator_force(acc, FS, table.info.moving_mass, 0.0, table.info.specimen)
    steady = slice(int(8 * FS), None)
    assert np.max(np.abs(piston[steady])) == pytest.approx(np.max(estimate[steady]), rel=0.01)
    rigid = actuator_force(acc, FS, table.info.moving_mass)
    assert np.max(estimate[steady]) > 4 * np.max(rigid[steady])  # the resonance matters


def test_a_drive_safe_for_a_rigid_payload_is_refused_with_a_resonant_specimen():
    t = np.arange(int(20 * FS)) / FS
    amp = 1.8 * 9.80665 / (2 * np.pi * 5.0) ** 2  # 1.8 g (0.56 m/s) at the specimen's 5 Hz
    x = amp * np.sin(2 * np.pi * 5.0 * t) * np.clip(t / 2.0, 0, 1)
    drive = Trace(x, FS, "m", "drive")
    require_within_limits(drive, LIMITS, MASS)  # rigid: 200 kg x 1.8 g = 3.5 kN < 22.2 kN
    lightly_damped = Specimen(100.0, 5.0, 0.02)  # |100 + 100 T(fn)| = 2510 kg: 44 kN
    with pytest.raises(LimitError, match="force") as info:
        require_within_limits(drive, LIMITS, MASS, specimen=lightly_damped)
    assert [e.quantity for e in info.value.exceedances] == ["force"]


def test_held_samples_cover_the_specimen_memory():
    assert held_samples(FS) == HELD_SAMPLES == 2 * HALF_WIDTH  # the seam and its kernel reach
    n = held_samples(FS, SPECIMEN)  # 5 / (ζ ωn) = 3.18 s
    assert n == HELD_SAMPLES + int(np.ceil(5 / (0.05 * 2 * np.pi * 5.0) * FS))


def test_a_drive_found_within_its_limits_is_not_judged_again_and_a_refusal_always_is(
        monkeypatch):
    import shaketest.safety.limits as limits_module

    judged = []
    real = limits_module.drive_exceedances

    def counted(*args, **kwargs):
        judged.append(args[0].data.copy())
        return real(*args, **kwargs)

    monkeypatch.setattr(limits_module, "_PASSED", [])
    monkeypatch.setattr(limits_module, "drive_exceedances", counted)
    t = np.arange(2000) / FS
    drive = Trace(0.004 * np.sin(2 * np.pi * 2 * t) * np.sin(np.pi * t / t[-1]) ** 2, FS, "m",
                  "drive")
    require_within_limits(drive, LIMITS, MASS)
    require_within_limits(Trace(drive.data.copy(), FS, "m", "drive"), LIMITS, MASS)
    assert len(judged) == 1  # the same samples against the same limits: judged once
    moved = drive.data.copy()
    moved[1000] += 1e-12  # one sample one picometre off: judged again
    require_within_limits(Trace(moved, FS, "m", "drive"), LIMITS, MASS)
    require_within_limits(drive, LIMITS, MASS, held=np.zeros(3))  # another held state
    require_within_limits(drive, LIMITS, MASS * 1.01)  # another mass
    require_within_limits(drive, LIMITS, MASS, specimen=SPECIMEN)  # another specimen
    assert len(judged) == 5
    stroke = Trace(np.full(100, 0.2), FS, "m", "drive")  # 0.2 m on a 0.05 m stroke
    for _ in range(2):
        with pytest.raises(LimitError, match="displacement 200 mm exceeds 50 mm"):
            require_within_limits(stroke, LIMITS, MASS, held=np.full(2, 0.2))
    assert len(judged) == 7
    assert len(limits_module._PASSED) == 5
