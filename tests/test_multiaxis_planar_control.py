"""Backstepping on a planar bearing compensates the planar friction (docs/multiaxis.md §5)."""

import math

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from shaketest.backends.multiaxis_sim import MultiAxisSim
from shaketest.control.backstepping import backstepping_step
from shaketest.control.lugre import psi, psi_and_prime
from shaketest.control.planar_backstepping import planar_psi_and_prime
from shaketest.plant import multiaxis_kernel as MK
from shaketest.plant.multiaxis_preset import load_multiaxis

LUGRE = (1e5, 300.0, 400.0, 0.01)  # σ0 (N/m), F_c, F_s (N), v_s (m/s)


@pytest.mark.parametrize("v", [-0.03, -1e-4, 0.0, 2e-3, 0.05])
def test_planar_psi_reduces_to_the_scalar_one_without_normal_velocity(v):
    assert planar_psi_and_prime(v, 0.0, *LUGRE) == psi_and_prime(v, *LUGRE)


@pytest.mark.parametrize("v, vt", [(0.004, 0.06), (-0.02, 0.01), (0.0, 0.03), (0.05, -1e-3)])
def test_planar_psi_is_psi_of_the_speed_and_its_derivative_along_the_line(v, vt):
    ps, dps = planar_psi_and_prime(v, vt, *LUGRE)
    assert ps == pytest.approx(psi(math.hypot(v, vt), *LUGRE), rel=1e-12)
    h = 1e-7  # central difference of ψ(sqrt(v² + v_t²)) in v
    num = (psi(math.hypot(v + h, vt), *LUGRE) - psi(math.hypot(v - h, vt), *LUGRE)) / (2 * h)
    assert dps == pytest.approx(num, rel=1e-6, abs=1e-6)


def _reversal_spike(preset, scalar_friction):
    """Peak >20 Hz of Y's true acceleration while Y reverses and X slides at up to 0.063 m/s,
    over the peak of Y's commanded acceleration (0.355 m/s²)."""
    fs = 1000
    t = np.arange(3 * fs) / fs
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.clip(t, 0.0, 1.0))
    dx = 0.02 * np.sin(2 * np.pi * 0.5 * t) * ramp
    dy = 0.004 * np.sin(2 * np.pi * 1.5 * t) * ramp
    sim = MultiAxisSim(load_multiaxis(preset, {"specimen.enabled": True}), "backstepping")
    if scalar_friction:  # each controller's LuGre on its own stroke rate (the previous model)
        sim._step = backstepping_step
        sim._mp[MK.M_VT_SLOT] = -1.0
    ay = sim.run(np.column_stack([dx, dy]))["true.y.acceleration"]
    hf = sosfiltfilt(butter(4, 20.0, "high", fs=fs, output="sos"), ay)[int(1.2 * fs):]
    return np.max(np.abs(hf)) / (0.004 * (2 * np.pi * 1.5) ** 2)


@pytest.mark.parametrize("preset", ["biaxial", "biaxial-lab"])
def test_y_reversing_while_x_slides_has_no_friction_compensation_spike(preset):
    """The scalar model expects a full Coulomb flip at each Y reversal; the bearing gives a
    smooth F(|v|) v_y/|v|. Measured: 18 % / 21 % with the scalar model, 1.1 % / 7 % planar."""
    assert _reversal_spike(preset, scalar_friction=False) <= 0.10
    assert _reversal_spike(preset, scalar_friction=True) > 0.15


def _y_response_to_x_alone(preset, scalar_friction=False):
    """Y's RMS acceleration over X's, total and above 20 Hz (after the 1 s ramp), with Y
    commanded at rest and X driven 20 mm at 0.5 Hz plus 2 mm at 4 Hz (specimen on)."""
    fs = 1000
    t = np.arange(4 * fs) / fs
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.clip(t, 0.0, 1.0))
    dx = ramp * (0.02 * np.sin(2 * np.pi * 0.5 * t) + 0.002 * np.sin(2 * np.pi * 4 * t))
    sim = MultiAxisSim(load_multiaxis(preset, {"specimen.enabled": True}), "backstepping")
    if scalar_friction:
        sim._step = backstepping_step
        sim._mp[MK.M_VT_SLOT] = -1.0
    r = sim.run(np.column_stack([dx, np.zeros_like(dx)]))
    ax, ay = r["true.x.acceleration"][fs:], r["true.y.acceleration"][fs:]
    hf = sosfiltfilt(butter(4, 20.0, "high", fs=fs, output="sos"), r["true.y.acceleration"])[fs:]
    rms = lambda a: float(np.sqrt(np.mean(a ** 2)))  # noqa: E731
    return rms(ay) / rms(ax), rms(hf) / rms(ax)


def test_x_reversals_make_no_burst_on_y_at_rest():
    """While X slides, the stiffness observer's correction ι0 (the loop's error, here the
    rotated specimen's Y force) must not be forgotten at ψ of X's speed: its part ι0/ψ(s) in
    the friction estimate would jump at each of X's reversals. Measured on ``biaxial``: with
    the correction at ψ(s) 1.02 % (0.71 % above 20 Hz), at ψ(v) 0.36 % (0.018 %); the scalar
    model 0.39 % (0.097 %)."""
    total, high = _y_response_to_x_alone("biaxial")
    total_scalar, high_scalar = _y_response_to_x_alone("biaxial", scalar_friction=True)
    assert high <= 0.05e-2
    assert high <= 0.5 * high_scalar
    assert total <= total_scalar
