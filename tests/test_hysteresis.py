"""Hysteretic specimens (docs/theory.md §8) against things known: an independent integration of
the same equations (solve_ivp), the linear SDOF's closed form at small amplitude, and the energy
balance of the specimen."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from shaketest.backends.sim import SimBackend
from shaketest.plant import hysteresis as H
from shaketest.plant.presets import load_preset
from shaketest.plant.shear_building import storeys_of

QUIET = {"sensors.displacement_noise": 0.0, "sensors.velocity_noise": 0.0,
         "sensors.pressure_noise": 0.0, "sensors.acceleration_noise": 0.0}
PRESETS = ("lab-specimen-yielding", "lab-specimen-3storey")


def _drive(fs, seconds, amplitude, freqs=(1.7, 2.6)):
    """A ramped two-tone displacement drive, m, then rest (the specimen rings down)."""
    t = np.arange(int(seconds * fs)) / fs
    ramp = np.clip(t / 1.5, 0, 1) * np.clip((0.75 * seconds - t) / 1.5, 0, 1)
    return amplitude * ramp * sum(np.sin(2 * np.pi * f * t + i) for i, f in enumerate(freqs))


#: the model's tests take the storeys well past the presets' declared storey_drift_limit, which
#: the storey-drift interlock would stop (tests/test_storey_drift.py): here it is out of the way
UNLIMITED = {"specimen.storey_drift_limit": 1.0}


def _play(name, drive, overrides=None):
    sim = SimBackend(load_preset(name, {**QUIET, **UNLIMITED, **(overrides or {})}),
                     "backstepping")
    sim.open()
    return sim, sim.play(drive)


def _bouc_wen_ode(plant, table_y, table_v):
    """dx/dt of the storeys written out from docs/theory.md §8 (eqs. 8.1–8.5), on its own."""
    h, st = plant.hysteresis, storeys_of(plant)
    n, uy, alpha = st.count, h.yield_drift, h.post_yield_ratio
    beta, gamma = h.beta_fraction, 1.0 - h.beta_fraction

    def rhs(t, s):
        x, v, z, e = s[0:n], s[n:2 * n], s[2 * n:3 * n], s[3 * n:4 * n]
        below_x = np.concatenate([[table_y(t)], x[:-1]])
        below_v = np.concatenate([[table_v(t)], v[:-1]])
        u, du = x - below_x, v - below_v
        force = st.stiffness * (alpha * u + (1 - alpha) * uy * z) + st.damping * du
        above = np.concatenate([force[1:], [0.0]])
        w = du / uy
        nu, eta = 1 + h.strength_degradation * e, 1 + h.stiffness_degradation * e
        pinch = 1.0  # h = 1 without pinching (eq. 8.4 with zeta_s = 0)
        if h.pinching > 0:
            zeta1 = h.pinching * (1 - np.exp(-h.pinching_rate * e))
            zeta2 = (h.pinching_width + h.pinching_width_growth * e) * (h.pinching_lambda
                                                                         + zeta1)
            zu = (1 / (nu * (beta + gamma))) ** (1 / h.sharpness)
            pinch = 1 - zeta1 * np.exp(-((z * np.sign(w) - h.pinching_level * zu) / zeta2)
                                       ** 2)
        zdot = pinch * (w - nu * np.abs(z) ** h.sharpness
                        * (beta * np.abs(w) * np.sign(z) + gamma * w)) / eta
        return np.concatenate([v, (above - force) / st.mass, zdot, z * w])

    return rhs


@pytest.mark.parametrize("name, overrides", [
    ("lab-specimen-yielding", {}), ("lab-specimen-3storey", {}),
    ("lab-specimen-3storey", {"specimen.storeys": 2}),
    # n = 1.5 takes the general power; no degradation or pinching: the plain Bouc-Wen loop
    ("lab-specimen-yielding", {"specimen.sharpness": 1.5, "specimen.pinching": 0.0,
                               "specimen.strength_degradation": 0.0,
                               "specimen.stiffness_degradation": 0.0})])
def test_the_kernel_matches_solve_ivp_in_peak_force_and_dissipated_energy(name, overrides):
    """The table's motion the kernel computed (noise-free, at the data rate) drives the same
    equations integrated by solve_ivp (LSODA, rtol 1e-9: stiff steps only where needed, about
    half Radau's calls): peak storey force and dissipated energy agree within 0.5 % (the
    issue's bound) and, as measured, within 1e-5."""
    plant = load_preset(name, {**QUIET, **overrides})
    fs = plant.timing.data_rate
    drive = _drive(fs, 10.0, 0.012)
    _, r = _play(name, drive, overrides)
    ch = r.channels
    t = np.arange(drive.size) / fs
    # the kernel's clock: sample k is the state at the end of data interval k
    base = CubicHermiteSpline(t, ch["displacement"], ch["velocity"])
    rhs = _bouc_wen_ode(plant, base, base.derivative())
    n = plant.hysteresis.storeys
    sol = solve_ivp(rhs, (0.0, t[-1]), np.zeros(4 * n), method="LSODA", t_eval=t,
                    rtol=1e-9, atol=1e-12, max_step=2e-3)
    assert sol.success
    st, h = storeys_of(plant), plant.hysteresis
    x, z, e = sol.y[0:n], sol.y[2 * n:3 * n], sol.y[3 * n:4 * n]
    u = x - np.vstack([ch["displacement"], x[:-1]])
    force = st.stiffness[:, None] * (h.post_yield_ratio * u
                                     + (1 - h.post_yield_ratio) * h.yield_drift * z)
    energy = np.sum((1 - h.post_yield_ratio) * st.stiffness[:, None] * h.yield_drift**2
                    * (e - 0.5 * z**2), axis=0)
    ductility = np.max(np.abs(u[0])) / h.yield_drift
    assert ductility > 2.0  # the case does yield
    for i in range(n):
        kernel_peak = np.max(np.abs(ch[f"specimen_force_{i + 1}"]))
        assert kernel_peak == pytest.approx(np.max(np.abs(force[i])), rel=5e-3)
        assert kernel_peak == pytest.approx(np.max(np.abs(force[i])), rel=1e-5)
    assert ch["specimen_hysteretic_energy"][-1] == pytest.approx(energy[-1], rel=5e-3)
    assert ch["specimen_hysteretic_energy"][-1] == pytest.approx(energy[-1], rel=1e-5)
    assert energy[-1] > 0.1 * np.max(np.abs(force[0])) * h.yield_drift  # it dissipated


@pytest.mark.parametrize("ratio", [0.6, 1.0, 1.5])
def test_tiny_amplitude_gives_the_linear_sdof_transmissibility(ratio):
    """At 0.3 % of the yield drift the Bouc–Wen storey is its initial stiffness: the specimen
    follows the linear SDOF's closed form |1 + 2iζr| / |1 − r² + 2iζr| (as the linear kernel
    does in test_plant_physics.py)."""
    fn, zeta = 3.0, 0.05
    over = {"payload.specimen_damping": zeta, "friction.enabled": False}
    f = ratio * fn
    fs = 1000.0
    t = np.arange(int(16 * fs)) / fs
    sim, r = _play("lab-specimen-yielding", 2e-6 * np.sin(2 * np.pi * f * t), over)
    assert np.max(np.abs(r.channels["specimen_drift_1"])) < 0.005 * sim.plant.hysteresis.yield_drift
    tail = slice(-6000, None)
    basis = np.column_stack([np.sin(2 * np.pi * f * t[tail]), np.cos(2 * np.pi * f * t[tail]),
                             np.ones(6000)])

    def phasor(x):
        (s, c, _), *_ = np.linalg.lstsq(basis, x[tail], rcond=None)
        return s + 1j * c

    got = phasor(r.channels["specimen_acceleration"]) / phasor(r.channels["acceleration"])
    two_zr = 2 * zeta * ratio
    assert got == pytest.approx((1 + 1j * two_zr) / (1 - ratio**2 + 1j * two_zr), rel=2e-3)
    assert r.channels["specimen_frequency"][-1] == pytest.approx(fn)  # still elastic


@pytest.mark.parametrize("name", PRESETS)
def test_input_work_is_kinetic_elastic_damping_and_hysteretic_energy(name):
    """The work the table did on the specimen, −∫ S₁ v dt, equals its kinetic and elastic
    energy plus what its dampers and its hysteresis dissipated (docs/theory.md eq. 8.7); the
    dissipated part equals the loops' area ∮ F du less the energy still stored."""
    plant = load_preset(name)  # with the lab's sensor noise: it does not enter the balance
    fs = plant.timing.data_rate
    sim, r = _play(name, _drive(fs, 8.0, 0.012))
    x, pp, st, h = sim._x, sim._pp, storeys_of(plant), plant.hysteresis
    n = st.count
    b = H.X_STOREY0 + H.X_STRIDE * np.arange(n)
    pos, vel, zb = x[b + H.S_X], x[b + H.S_V], x[b + H.S_Z]
    u = pos - np.concatenate([[x[0]], pos[:-1]])
    kinetic = 0.5 * np.sum(st.mass * vel**2)
    elastic = 0.5 * np.sum(st.stiffness * (h.post_yield_ratio * u**2 + (1 - h.post_yield_ratio)
                                           * h.yield_drift**2 * zb**2))
    energies = H.X_STOREY0 + H.X_STRIDE * n
    damping, work = x[energies + H.E_DAMPING], x[energies + H.E_INPUT]
    hysteretic = H.dissipated_energy(x, pp)
    assert work > 0 and hysteretic > 0.2 * work  # the specimen yielded
    assert kinetic + elastic + damping + hysteretic == pytest.approx(work, rel=1e-6)
    # the same from the recorded loops, trapezoids at the data rate (so 1 %, not 1e-6)
    ch = r.channels
    area = 0.0
    for i in range(n):
        drift, force = ch[f"specimen_drift_{i + 1}"], ch[f"specimen_force_{i + 1}"]
        area += np.sum(0.5 * (force[1:] + force[:-1]) * np.diff(drift))
        k, alpha = st.stiffness[i], h.post_yield_ratio
        area -= 0.5 * alpha * k * drift[-1] ** 2
        area -= (force[-1] - alpha * k * drift[-1]) ** 2 / (2 * (1 - alpha) * k)
    assert ch["specimen_hysteretic_energy"][-1] == pytest.approx(area, rel=1e-2)
    assert ch["specimen_hysteretic_energy"][-1] == pytest.approx(hysteretic, rel=1e-3)


def test_the_running_frequency_falls_when_the_specimen_yields():
    """The secant over each cycle (docs/theory.md §8.4): elastic at the start, below it once
    the storey has yielded and degraded, and never the tangent's zero."""
    plant = load_preset("lab-specimen-yielding")
    _, r = _play("lab-specimen-yielding", _drive(plant.timing.data_rate, 8.0, 0.012))
    f = r.channels["specimen_frequency"]
    assert f[0] == pytest.approx(plant.payload.specimen_frequency)
    assert 0.3 * f[0] < f[-1] < 0.9 * f[0]
    assert r.units["specimen_frequency"] == "Hz" and r.units["specimen_force_1"] == "N"


def test_the_linear_model_of_a_yielding_sdof_is_its_elastic_twin(tmp_path):
    """The pretest's and the limit checks' model (docs/theory.md §8.5): at small amplitude the
    one-storey Bouc–Wen specimen is the linear SDOF of the same mass, frequency and damping."""
    twin = tmp_path / "twin.toml"
    twin.write_text('base = "lab"\n[payload]\ntype = "sdof"\ntable_mass = 100.0\n'
                    'specimen_mass = 250.0\nspecimen_frequency = 3.0\n'
                    'specimen_damping = 0.02\n', encoding="utf-8")
    f = np.linspace(0.5, 40.0, 200)
    got = SimBackend("lab-specimen-yielding").response_model(f)
    want = SimBackend(load_preset(str(twin))).response_model(f)
    assert np.max(np.abs(got / want - 1)) < 1e-9


def test_the_first_mode_of_the_secant_stiffnesses_is_the_generalised_eigenvalue():
    from scipy.linalg import eigh

    from shaketest.plant.shear_building import first_mode_frequency

    rng = np.random.default_rng(3)
    k, m = rng.uniform(2e4, 2e5, (5, 3)), np.array([60.0, 80.0, 100.0])
    got = first_mode_frequency(k, m)
    for row, f in zip(k, got, strict=True):
        full = np.array([[row[0] + row[1], -row[1], 0], [-row[1], row[1] + row[2], -row[2]],
                         [0, -row[2], row[2]]])
        lam = eigh(full, np.diag(m), eigvals_only=True)[0]
        assert f == pytest.approx(np.sqrt(lam) / (2 * np.pi), rel=1e-12)


def test_the_secant_is_the_peak_to_peak_stiffness_of_the_last_cycle():
    """Under a steady sine (degradation and pinching off, so that every cycle is alike) the
    tracker's secant equals (F_max − F_min)/(u_max − u_min) of the recorded last cycle (to
    the data rate's sampling of the peaks)."""
    steady = {"specimen.strength_degradation": 0.0, "specimen.stiffness_degradation": 0.0,
              "specimen.pinching": 0.0}  # every cycle the same once the motion is steady
    plant = load_preset("lab-specimen-yielding", {**QUIET, **steady})
    fs = plant.timing.data_rate
    t = np.arange(int(12 * fs)) / fs
    sim, r = _play("lab-specimen-yielding",
                   0.015 * np.sin(2 * np.pi * 2.0 * t) * np.clip(t / 2, 0, 1), steady)
    u, f = r.channels["specimen_drift_1"], r.channels["specimen_force_1"]
    last = slice(-int(1.25 * fs), -int(0.25 * fs))  # one whole 2 Hz cycle, peaks inside
    peaks = (np.argmax(u[last]), np.argmin(u[last]))
    secant = (f[last][peaks[0]] - f[last][peaks[1]]) / (u[last][peaks[0]] - u[last][peaks[1]])
    assert r.channels["specimen_secant_stiffness_1"][-1] == pytest.approx(secant, rel=2e-3)
    k0 = storeys_of(sim.plant).stiffness[0]
    assert secant < 0.7 * k0  # it yielded: the secant is well below the initial stiffness


def test_a_trip_ramps_a_yielding_specimen_down_with_its_channels():
    """An interlock trip stops the table with the storeys in the kernel's state: the partial
    frame and the ramp-down carry the specimen's channels, finite and with units."""
    from shaketest.safety.interlocks import InterlockTrip

    plant = load_preset("lab-specimen-3storey", {"interlocks.displacement": 0.005})
    sim = SimBackend(plant)
    sim.open()
    with pytest.raises(InterlockTrip) as info:
        sim.play(_drive(plant.timing.data_rate, 6.0, 0.012))
    trip = info.value
    assert trip.detector == "displacement"
    for part in (trip.partial, trip.ramp_down):
        for name in ("specimen_drift_3", "specimen_force_1", "specimen_frequency",
                     "specimen_hysteretic_energy"):
            assert np.all(np.isfinite(part.channels[name])) and part.units[name]
