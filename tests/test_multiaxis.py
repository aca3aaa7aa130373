"""The multi-axis plants (docs/multiaxis.md) against things that are known."""

import dataclasses
import math

import numpy as np
import pytest

from shaketest.backends.multiaxis_sim import MultiAxisSim
from shaketest.backends.sim import SimBackend
from shaketest.control.lugre import steady_state_friction
from shaketest.plant import multiaxis_kernel as MK
from shaketest.plant.multiaxis_preset import load_multiaxis
from shaketest.plant.presets import load_preset

SINGLE_CHANNELS = ("displacement", "velocity", "pressure", "voltage", "acceleration",
                   "reference")


def _sine_ramp(seconds, fs, amp, f, phase=0.0, rise=1.0):
    t = np.arange(int(seconds * fs)) / fs
    return amp * np.sin(2 * np.pi * f * t + phase) * np.clip(t / rise, 0.0, 1.0)


def _fit(x, t, f):
    """Complex amplitude of the ``f`` Hz component of ``x`` (least squares, with offset)."""
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t),
                             np.ones_like(t)])
    (s, c, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return s + 1j * c


# -- (1) biaxial, X alone, is the single-axis table ------------------------------------------------

@pytest.mark.parametrize("actuator", ["paper", "lab-noiseless"])
@pytest.mark.parametrize("controller", ["pid", "backstepping", "tvc"])
def test_biaxial_x_alone_equals_the_single_axis_kernel(controller, actuator):
    """v_y = 0 reduces the planar LuGre bearing to the scalar one: X is the single-axis table."""
    if actuator == "paper":
        single = load_preset("paper")
        params = load_multiaxis("biaxial")
    else:  # lab's valve lag, lead-lag, filters, observer and friction mismatch, no noise
        quiet = {f"sensors.{k}_noise": 0.0 for k in ("displacement", "velocity", "pressure",
                                                     "acceleration")}
        single = load_preset("lab", quiet)
        params = dataclasses.replace(load_multiaxis("biaxial-lab"), actuator=single)
    sim = SimBackend(single, controller)
    sim.open()
    dx = _sine_ramp(2.5, 1000, 0.01, 2.0)
    ref = sim.play(dx).channels
    res = MultiAxisSim(params, controller).run(np.column_stack([dx, np.zeros_like(dx)]))
    for ch in SINGLE_CHANNELS:
        scale = np.max(np.abs(ref[ch]))
        assert np.max(np.abs(res[f"act.x.{ch}"] - ref[ch])) <= 1e-9 * scale, ch
        assert np.all(res[f"act.y.{ch}"] == 0.0), ch
    assert np.max(np.abs(res["friction.x"] - ref["friction"])) <= 1e-9 * np.max(
        np.abs(ref["friction"]))
    assert np.all(res["friction.y"] == 0.0) and np.all(res["y.acceleration"] == 0.0)


# -- (2) planar friction ---------------------------------------------------------------------------

def test_planar_bristles_at_constant_velocity_give_the_steady_state_opposite_v():
    """The kernel's bristle step at frozen v along 30°: F = (G(|v|) + σ2 |v|) v/|v| (§1)."""
    sim = MultiAxisSim("biaxial", "pid")
    pp, f = sim._pp, sim.params.friction
    for speed in (0.004, 0.03, 0.2):
        x = np.zeros(MK.n_states(2))
        x[MK.X_QD], x[MK.X_QD + 1] = speed * math.cos(math.radians(30)), speed * math.sin(
            math.radians(30))
        cache = np.full(5, np.nan)
        h = 0.5e-4
        for _ in range(int(60 / (MK.planar_psi(x[MK.X_QD], x[MK.X_QD + 1], pp) * h))):
            MK._relax_bristles(x, pp, h, cache)  # 60 relaxation times: e^-60 is below 1e-9
        fx, fy = MK.planar_friction(x, cache[2], pp)
        magnitude = steady_state_friction(speed, f.sigma2, f.coulomb, f.static,
                                          f.stribeck_velocity)
        assert fx == pytest.approx(magnitude * math.cos(math.radians(30)), rel=1e-9)
        assert fy == pytest.approx(magnitude * math.sin(math.radians(30)), rel=1e-9)


@pytest.mark.parametrize("preset", ["biaxial", "biaxial-lab"])
def test_sliding_along_30_degrees_in_closed_loop_is_isotropic_friction(preset):
    """Closed loop at 0.02 m/s along 30°: the friction vector is opposite v, of magnitude
    F_ss(|v|), not the per-axis sum (F_ss(v_x), F_ss(v_y)) a scalar model would give."""
    sim = MultiAxisSim(preset, "backstepping")
    fs, v0, rise = sim.fs, 0.02, 0.1
    t = np.arange(int(0.8 * fs)) / fs
    path = np.cumsum(v0 * np.where(t < rise, 0.5 * (1 - np.cos(np.pi * t / rise)), 1.0)) / fs
    a = math.radians(30)
    r = sim.run(np.column_stack([path * math.cos(a), path * math.sin(a)]))
    tail = slice(-200, None)
    vx, vy = r["true.x.velocity"][tail], r["true.y.velocity"][tail]
    assert np.allclose(np.hypot(vx, vy), v0, rtol=2e-3)
    fx, fy = np.mean(r["friction.x"][tail]), np.mean(r["friction.y"][tail])
    f = sim.params.friction
    expected = steady_state_friction(v0, f.sigma2, f.coulomb, f.static, f.stribeck_velocity)
    assert math.hypot(fx, fy) == pytest.approx(expected, rel=1e-3)
    assert math.degrees(math.atan2(fy, fx)) == pytest.approx(30.0, abs=0.05)
    per_axis = steady_state_friction(v0 * np.array([math.cos(a), math.sin(a)]), f.sigma2,
                                     f.coulomb, f.static, f.stribeck_velocity)
    assert np.hypot(*per_axis) > 1.3 * expected  # what the isotropic model is not


def _x_friction_while_y_slides(preset, speed, f=10.0):
    """F_x/v_x at ``f`` Hz for a 50 µm X sine while Y slides at ``speed`` (m/s)."""
    sim = MultiAxisSim(preset, "backstepping")
    fs, rise = sim.fs, 0.1
    t = np.arange(int(0.8 * fs)) / fs
    y = np.cumsum(speed * np.where(t < rise, 0.5 * (1 - np.cos(np.pi * t / rise)), 1.0)) / fs
    r = sim.run(np.column_stack([50e-6 * np.sin(2 * np.pi * f * t), y]))
    tail = slice(-400, None)  # four periods while Y slides steadily
    return (_fit(r["friction.x"][tail], t[tail], f) / _fit(r["true.x.velocity"][tail],
                                                           t[tail], f)), sim.params.friction


@pytest.mark.parametrize("preset", ["biaxial", "biaxial-lab"])
def test_sliding_on_y_turns_x_pre_sliding_into_viscous_friction(preset):
    """The axes couple through the bearing: while Y slides at V, a small X motion meets the
    linear friction (σ0 + iωσ1)/(iω + ψ(V)) + σ2 (ψ(V) = σ0 V/G(V), §1) instead of the stiff
    pre-sliding bristles it meets with Y at rest."""
    from shaketest.control.lugre import stribeck

    sliding, f = _x_friction_while_y_slides(preset, 0.05)
    w, psi_v = 2 * np.pi * 10.0, f.sigma0 * 0.05 / stribeck(0.05, f.coulomb, f.static,
                                                               f.stribeck_velocity)
    expected = (f.sigma0 + 1j * w * f.sigma1) / (1j * w + psi_v) + f.sigma2
    assert abs(sliding / expected - 1) < 1e-2
    at_rest, _ = _x_friction_while_y_slides(preset, 0.0)
    assert abs(at_rest) > 5 * abs(sliding)


# -- swivel geometry -------------------------------------------------------------------------------

def test_swivel_makes_the_x_actuator_see_a_y_offset_as_y_squared_over_2l():
    """Holding its stroke at 0 while Y sits at 20 mm, the X actuator pulls the platen to
    x = −y²/(2L) (small-angle swivel model, §1); without swivel x stays 0."""
    y0 = 0.02
    t = np.arange(1500) / 1000
    y = y0 * np.clip(t / 0.5, 0, 1)
    drive = np.column_stack([np.zeros_like(y), y])
    for swivel in (True, False):
        params = load_multiaxis("biaxial-lab", {"geometry.swivel": swivel})
        r = MultiAxisSim(params, "backstepping").run(drive)
        x_end = np.mean(r["true.x.displacement"][-200:])
        expected = -y0**2 / (2 * 1.5) if swivel else 0.0
        assert x_end == pytest.approx(expected, abs=1e-6)
    assert abs(expected) < 1e-6 < y0**2 / 3.0


# -- (3) the rotated specimen ----------------------------------------------------------------------

@pytest.mark.parametrize("angle", [0.0, 30.0, 72.0])
def test_specimen_modes_from_the_eigenproblem_match_the_closed_form(angle):
    spec = load_multiaxis("biaxial", {"specimen.enabled": True,
                                      "specimen.angle": angle}).specimen
    freqs, shapes = spec.modes()
    assert freqs == pytest.approx([4.0, 6.5], rel=1e-12)
    a = math.radians(angle)
    for k, expected in enumerate(([math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)])):
        assert abs(shapes[:, k] @ expected) == pytest.approx(1.0, abs=1e-12)


def _transmissibility(spec, f):
    """Fixed-base closed form: specimen motion = (K + iωC − ω² m)⁻¹ (K + iωC) base motion."""
    w = 2 * np.pi * f
    kc = spec.stiffness() + 1j * w * spec.damping()
    return np.linalg.solve(kc - w**2 * spec.mass * np.eye(2), kc)


def _x_drive_response(angle, f=5.0):
    params = load_multiaxis("biaxial-lab", {"specimen.enabled": True, "specimen.angle": angle})
    sim = MultiAxisSim(params, "backstepping")
    d = _sine_ramp(8.0, sim.fs, 0.004, f)
    r = sim.run(np.column_stack([d, np.zeros_like(d)]))
    t = np.arange(d.size) / sim.fs
    tail = slice(-4000, None)  # 4 s: whole periods of 5 Hz and of both modes' beats
    amp = {k: _fit(r[k][tail], t[tail], f) for k in ("true.x.displacement",
                                                      "true.y.displacement",
                                                      "specimen.x.displacement",
                                                      "specimen.y.displacement")}
    return params.specimen, amp


def test_an_x_drive_excites_y_through_the_rotated_specimen_as_sin_2_alpha():
    results = {a: _x_drive_response(a) for a in (15.0, 30.0)}
    coupling = {}
    for a, (spec, amp) in results.items():
        dx, dy = amp["true.x.displacement"], amp["true.y.displacement"]
        tr = _transmissibility(spec, 5.0)
        measured = np.array([amp["specimen.x.displacement"], amp["specimen.y.displacement"]])
        assert np.abs(measured - tr @ [dx, dy]).max() < 3e-3 * abs(measured[0])
        assert abs(dy) > 1e-3 * abs(dx)  # the table's Y moves, though only X is driven
        coupling[a] = (measured[1] - tr[1, 1] * dy) / dx  # T_yx = sin 2α (h1 − h2)/2
    ratio = coupling[30.0] / coupling[15.0]
    assert abs(ratio) == pytest.approx(math.sin(math.radians(60)) / math.sin(math.radians(30)),
                                       rel=1e-3)


# -- (4) energy balance ----------------------------------------------------------------------------

@pytest.mark.parametrize("preset,overrides", [
    ("biaxial", {"specimen.enabled": True, "geometry.swivel": True}),
    ("3dof", {"specimen.enabled": True, "specimen.position": [0.2, -0.1],
              "geometry.swivel": True}),
])
def test_work_of_actuators_and_friction_equals_mechanical_energy(preset, overrides):
    """∫ (Σ F_i l_i′ − F_f·v) dt = Δ(kinetic + spring energy) + ∫ w′ᵀ C w′ dt (§3)."""
    params = load_multiaxis(preset, overrides)
    sim = MultiAxisSim(params, "pid")
    fs = 10000.0
    dofs = params.dofs
    drive = np.column_stack([_sine_ramp(1.5, fs, 0.012, 2.0, rise=0.25),
                             _sine_ramp(1.5, fs, 0.010, 3.1, 0.7, rise=0.25),
                             _sine_ramp(1.5, fs, 0.004, 1.7, rise=0.25)][:len(dofs)])
    r = sim.run(drive, fs)
    power = sum(r[f"act.{m.name}.force"] * r[f"act.{m.name}.velocity"] for m in params.mounts)
    power = power - r["friction.x"] * r["true.x.velocity"] - r["friction.y"] * r[
        "true.y.velocity"]
    q = {d: r[f"true.{d}.displacement"] for d in dofs}
    v = {d: r[f"true.{d}.velocity"] for d in dofs}
    th, om = q.get("yaw", 0.0), v.get("yaw", 0.0)
    spec = params.specimen
    rx, ry = spec.position
    w = np.stack([r["specimen.x.displacement"] - (q["x"] - th * ry),
                  r["specimen.y.displacement"] - (q["y"] + th * rx)])
    wd = np.stack([r["specimen.x.velocity"] - (v["x"] - om * ry),
                   r["specimen.y.velocity"] - (v["y"] + om * rx)])
    dissipated = np.einsum("it,ij,jt->t", wd, spec.damping(), wd)
    energy = (0.5 * params.platen_mass * (v["x"] ** 2 + v["y"] ** 2)
              + 0.5 * params.yaw_inertia * om**2
              + 0.5 * spec.mass * (r["specimen.x.velocity"] ** 2 + r["specimen.y.velocity"] ** 2)
              + 0.5 * np.einsum("it,ij,jt->t", w, spec.stiffness(), w))

    def integral(p):
        return np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1])) / fs])

    balance = integral(power) - integral(dissipated) - (energy - energy[0])
    assert np.max(np.abs(balance)) < 5e-4 * np.max(energy)


# -- (5) 3dof: transformation, yaw, force fight ----------------------------------------------------

def test_transformation_matrix_is_the_pseudo_inverse_of_the_readout():
    params = load_multiaxis("3dof")
    t, readout = params.transformation_matrix(), params.readout_matrix()
    assert t @ [1.0, 0.0, 0.0] == pytest.approx([1.0, 1.0, 0.0, 0.0], abs=1e-12)
    assert t @ [0.0, 0.0, 0.01] == pytest.approx([-0.006, 0.006, 0.006, -0.006], abs=1e-12)
    assert readout @ t == pytest.approx(np.eye(3), abs=1e-12)
    assert np.linalg.pinv(t) == pytest.approx(readout, abs=1e-12)
    n = params.redundant_direction()
    assert params.geometry_matrix().T @ n == pytest.approx(np.zeros(3), abs=1e-12)
    assert n == pytest.approx(np.array([1, -1, 1, -1]) / 2.0, abs=1e-12)  # square layout


def _xy_record(sim, seconds=4.0):
    fs = sim.fs
    return np.column_stack([_sine_ramp(seconds, fs, 0.015, 1.5),
                            _sine_ramp(seconds, fs, 0.010, 2.3, 0.5),
                            np.zeros(int(seconds * fs))])


@pytest.mark.parametrize("controller", ["pid", "backstepping", "tvc"])
def test_3dof_lab_yaw_stays_small_and_force_balance_stops_the_fight(controller):
    """With ±0.3 % stroke-transducer errors the pairs disagree; force balance keeps the
    redundant force ≤ 5 % of rated, without it the fight is many times larger (§4)."""
    fight, rated = {}, None
    for on in (True, False):
        params = load_multiaxis("3dof-lab", {"force_balance.enabled": on,
                                             "specimen.enabled": True,
                                             "specimen.position": [0.15, -0.1]})
        sim = MultiAxisSim(params, controller)
        r = sim.run(_xy_record(sim))
        rated = params.actuator.limits.force
        fight[on] = np.max(np.abs(r["force_fight"]))
        assert np.max(np.abs(r["true.yaw.displacement"])) <= 0.05 * params.yaw_limit
        assert np.max(np.abs(r["yaw.displacement"])) <= 0.05 * params.yaw_limit
    assert fight[True] <= 0.05 * rated
    assert fight[False] > 5 * fight[True] and fight[False] > 0.02 * rated


def test_3dof_without_calibration_errors_has_no_fight_to_balance():
    sim = MultiAxisSim("3dof", "tvc")
    r = sim.run(_xy_record(sim, 2.0))
    assert np.max(np.abs(r["force_fight"])) < 1e-6 * sim.params.actuator.limits.force
    assert np.max(np.abs(r["true.yaw.displacement"])) < 1e-12


@pytest.mark.parametrize("preset,actuator", [("biaxial-lab", "y"), ("3dof-lab", "y1")])
def test_an_actuator_past_its_stroke_trips_and_the_table_is_brought_to_rest(preset, actuator):
    """Every actuator has the single-axis interlocks; a trip stops the run, ramps every
    actuator to rest and refuses to play again until reset."""
    from shaketest.backends.multiaxis_sim import MultiAxisTrip
    from shaketest.errors import BackendError

    sim = MultiAxisSim(preset, "backstepping")
    t = np.arange(1500) / sim.fs
    drive = np.zeros((t.size, len(sim.params.dofs)))
    drive[:, 1] = 0.06 * 0.5 * (1 - np.cos(np.pi * np.clip(t, 0, 1)))  # Y to 60 mm: past 50
    with pytest.raises(MultiAxisTrip, match=f"actuator {actuator}: .*displacement") as err:
        sim.run(drive)
    trip, threshold = err.value, sim.interlocks.displacement
    assert trip.actuator == actuator and trip.detector == "displacement"
    assert threshold < trip.value < 1.01 * threshold
    assert trip.partial.data.shape[0] < t.size
    assert np.max(np.abs(trip.partial[f"act.{actuator}.displacement"])) <= threshold
    rest = trip.ramp_down
    assert abs(rest["true.y.displacement"][-1]) < 1e-3 and abs(rest["true.y.velocity"][-1]) < 1e-3
    assert np.max(np.abs(rest["true.x.displacement"])) < 1e-3
    with pytest.raises(BackendError, match="reset"):
        sim.run(drive[:10])
    sim.reset()
    assert sim.run(drive[:200] * 0.1).data.shape[0] == 200


# -- presets: validation ---------------------------------------------------------------------------

@pytest.mark.parametrize("body,key", [
    ('kind = "biaxal"', "'kind'"),
    ('colour = 1', "'colour'"),
    ('[platen]\nmass = -3.0', "'platen.mass'"),
    ('[platen]\nmass = "heavy"', "'platen.mass'"),
    ('[specimen]\nenabled = true\nmass = 10.0\nfrequencies = [3.0]\ndampings = [0.1, 0.1]',
     "'specimen.frequencies'"),
    ('[specimen]\nenabled = true\nposition = [0.1, 0.0]', "'specimen.position'"),
    ('[force_balance]\nenabled = true\ngain = 1e-5', "'force_balance.enabled'"),
    ('[[actuators]]\nname = "x"\ndirection = 0.0\nposition = [0.0, 0.0]\n'
     '[[actuators]]\nname = "x2"\ndirection = 180.0\nposition = [0.0, 0.0]', "'actuators'"),
    ('[[actuators]]\nname = "x"\ndirection = 0.0\nposition = [0.0, 0.0]\ncolour = 2',
     "'actuators[0].colour'"),
    ('[geometry]\nswivel = "yes"', "'geometry.swivel'"),
])
def test_a_bad_multiaxis_preset_is_refused_in_one_line_naming_file_and_key(tmp_path, body, key):
    from shaketest.errors import PresetError

    path = tmp_path / "mine.toml"
    path.write_text('base = "biaxial"\n' + body + "\n")
    with pytest.raises(PresetError) as err:
        load_multiaxis(str(path))
    message = str(err.value)
    assert str(path) in message and key in message and "\n" not in message


def test_the_single_axis_loader_points_a_multiaxis_preset_to_its_loader():
    from shaketest.errors import PresetError

    with pytest.raises(PresetError, match="multi-axis preset.*load_multiaxis"):
        load_preset("biaxial")


# -- the multi-channel backend ---------------------------------------------------------------------

def test_backend_declares_per_channel_limits_and_names():
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend

    info = MultiAxisSimBackend("3dof", "tvc").describe()
    rated = load_preset("paper").limits
    assert info.dofs == ("x", "y", "yaw") and info.drive_units == ("m", "m", "rad")
    assert info.actuators == ("x1", "x2", "y1", "y2")
    assert info.dof_limits["x"].force == pytest.approx(2 * rated.force)
    assert info.dof_limits["yaw"].stroke == 0.02
    assert info.dof_limits["yaw"].force == pytest.approx(4 * 0.6 * rated.force)  # N·m
    assert info.dof_limits["yaw"].velocity == pytest.approx(rated.velocity / 0.6)
    assert info.actuator_limits["y2"].stroke == rated.stroke
    assert info.channels["yaw.acceleration"] == "rad/s^2"
    assert info.channels["act.x1.force"] == "N"


def test_backend_frames_splice_into_one_run_and_ramp_to_rest():
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend

    drive = np.column_stack([_sine_ramp(2.0, 1000, 0.01, 1.5), _sine_ramp(2.0, 1000, 0.008,
                                                                          2.5)])
    whole = MultiAxisSim("biaxial-lab", "backstepping", seed=3).run(drive)
    with MultiAxisSimBackend("biaxial-lab", "backstepping", seed=3) as table:
        parts = [table.play(drive[:700]), table.play(drive[700:])]
        end = table.ramp_down()
    assert parts[0].names == whole.names
    assert np.array_equal(np.concatenate([p.data for p in parts]), whole.data)
    assert abs(end["true.x.displacement"][-1]) < 1e-4 and abs(end["x.velocity"][-1]) < 2e-3


def test_backend_refuses_a_drive_over_an_actuators_or_the_yaw_limit():
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
    from shaketest.errors import LimitError

    table = MultiAxisSimBackend("3dof", "pid")
    table.open()
    bump = 0.5 * (1 - np.cos(np.linspace(0, 2 * np.pi, 2000)))  # smooth, 2 s
    over = np.zeros((2000, 3))
    over[:, 0] = 0.03 * bump
    over[:, 2] = 0.04 * bump  # x2 strokes 0.03 + 0.6·0.04 m
    with pytest.raises(LimitError, match=r"actuator x2: displacement .*; .*yaw 0\.04 rad"):
        table.play(over)
    ok = table.play(over * 0.25)
    assert np.max(np.abs(ok["yaw.displacement"])) == pytest.approx(0.01, rel=0.02)
