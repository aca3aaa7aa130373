"""The triaxial table (docs/multiaxis.md §9): statics under gravity, the vertical axis against
the single-axis closed loop, Newton's balance on the recorded forces, the vertical force budget
and the three-component records."""

import math

import numpy as np
import pytest

from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
from shaketest.backends.multiaxis_sim import MultiAxisSim
from shaketest.chain.components import parse_components, select_components
from shaketest.errors import InputError, LimitError, PresetError
from shaketest.plant import kernel as K
from shaketest.plant import spatial_kernel as SK
from shaketest.plant.linear import closed_loop_frf
from shaketest.plant.multiaxis_preset import load_multiaxis
from shaketest.plant.spatial import SPATIAL_DOFS, static_equilibrium
from shaketest.signals.units import G

VERTICAL = ("z1", "z2", "z3")


def _fit(x, t, f):
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t),
                             np.ones_like(t)])
    (s, c, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return s + 1j * c


def _preset(tmp_path, body: str):
    path = tmp_path / "table.toml"
    path.write_text(f'base = "triaxial"\n{body}')
    return str(path)


def test_the_dead_weight_is_shared_by_the_lever_rule(tmp_path):
    # symmetric triangle: W/3 each; the specimen's weight counts too
    p = load_multiaxis("triaxial", {"specimen.enabled": True})
    load = static_equilibrium(p)
    w = (300.0 + 100.0) * G
    assert load.weight == pytest.approx(w)
    np.testing.assert_allclose(load.force, [0, 0, 0, w / 3, w / 3, w / 3], rtol=1e-12, atol=1e-9)
    h = p.actuator.hydraulics
    np.testing.assert_allclose(load.valve_command[3:], (h.flow_pressure_coeff + h.leakage)
                               * (w / 3 / h.piston_area) / h.flow_gain, rtol=1e-12)
    # Z1 at (0.6, 0), Z2 and Z3 at (-0.2, +-0.4): by hand, F1 = W/4, F2 = F3 = 3W/8
    mounts = "\n".join(f'[[actuators]]\nname = "{n}"\ndirection = {d}\nposition = {pos}\n'
                       f'{extra}\n' for n, d, pos, extra in (
                           ("x1", 0.0, [0.0, 0.6], ""), ("x2", 0.0, [0.0, -0.6], ""),
                           ("y", 90.0, [0.0, 0.0], ""), ("z1", 0.0, [0.6, 0.0], "elevation = 90"),
                           ("z2", 0.0, [-0.2, 0.4], "elevation = 90"),
                           ("z3", 0.0, [-0.2, -0.4], "elevation = 90")))
    q = load_multiaxis(_preset(tmp_path, mounts))
    w = 300.0 * G
    np.testing.assert_allclose(static_equilibrium(q).force[3:], [w / 4, 3 * w / 8, 3 * w / 8],
                               rtol=1e-12)


def test_the_equilibrium_is_a_rest_point_of_the_kernel():
    sim = MultiAxisSim(load_multiaxis("triaxial-lab", {"specimen.enabled": True}), "pid")
    u = sim._ga[:, SK.G_U0].copy()
    dx = np.empty_like(sim._x)
    SK.rates(sim._x, u, sim._pp, sim._mp, sim._ga, dx, 0.0)
    # the pressure equation's terms are of the size 4β/V · K_ce p0
    scale = sim._pp[K.P_STIFF] * sim._pp[K.P_KCE] * sim._ga[3, SK.G_P0]
    assert np.max(np.abs(dx[SK.X_QD:SK.X_QD + 6])) < 1e-12
    assert np.max(np.abs(dx[SK.X_ACT::SK.ACT_STRIDE])) < 1e-9 * scale
    assert np.max(np.abs(dx[SK.X_ACT + 1::SK.ACT_STRIDE])) < 1e-9


@pytest.mark.parametrize("controller", ["pid", "backstepping", "tvc"])
def test_the_table_does_not_drop_at_the_start(controller):
    sim = MultiAxisSim("triaxial", controller)
    r = sim.run(np.zeros((500, 6)))
    for dof in SPATIAL_DOFS:
        assert np.max(np.abs(r[f"true.{dof}.displacement"])) < 1e-15
    p0 = static_equilibrium(sim.params).pressure[3]
    for name in VERTICAL:
        np.testing.assert_allclose(r[f"act.{name}.pressure"], p0, rtol=1e-12)
    # without the static valve command the same loop lets the platen sink first
    sim = MultiAxisSim("triaxial", controller)
    sim._ga[:, SK.G_U0] = 0.0
    sim.reset()
    assert np.min(sim.run(np.zeros((500, 6)))["true.z.displacement"]) < -1e-6


@pytest.mark.parametrize("f", [3.0, 12.0, 30.0])
def test_the_vertical_axis_is_the_single_axis_closed_loop(f):
    # three equal actuators on a symmetric triangle: Z is one actuator carrying a third of the
    # mass (friction-free), whatever gravity and the static load do
    sim = MultiAxisSim("triaxial", "pid")
    t = np.arange(6000) / 1000
    drive = np.zeros((t.size, 6))
    drive[:, 2] = 1e-4 * np.sin(2 * np.pi * f * t)
    acc = sim.run(drive)["true.z.acceleration"]
    measured = _fit(acc[-3000:], t[-3000:], f) / 1e-4
    expected = closed_loop_frf(sim.params.actuator_plant(3), "pid", f)
    assert abs(measured) / abs(expected) == pytest.approx(1.0, abs=5e-3)
    assert abs(np.degrees(np.angle(measured / expected))) < 0.3


def test_newton_on_the_recorded_actuator_forces():
    p = load_multiaxis("triaxial")
    sim = MultiAxisSim(p, "backstepping")
    t = np.arange(3000) / 1000
    ramp = np.clip(t, 0, 1)
    drive = np.zeros((t.size, 6))
    drive[:, 0] = 0.01 * np.sin(2 * np.pi * 1.3 * t) * ramp
    drive[:, 1] = 0.008 * np.sin(2 * np.pi * 2.1 * t) * ramp
    drive[:, 2] = 0.004 * np.sin(2 * np.pi * 3.0 * t) * ramp
    r = sim.run(drive)
    force = np.column_stack([r[f"act.{m.name}.force"] for m in p.mounts])
    generalised = force @ p.geometry_matrix()  # Jᵀ F per sample
    z_acc = (generalised[:, 2] - p.total_mass * G) / p.total_mass
    pitch_acc = generalised[:, 4] / p.pitch_inertia  # the X actuators push 0.1 m low
    scale_z = np.max(np.abs(r["true.z.acceleration"]))
    np.testing.assert_allclose(z_acc, r["true.z.acceleration"], atol=1e-9 * scale_z)
    scale_p = np.max(np.abs(r["true.pitch.acceleration"]))
    assert scale_p > 1e-3  # the overturning moment is there, and is what the actuators give
    np.testing.assert_allclose(pitch_acc, r["true.pitch.acceleration"], atol=1e-9 * scale_p)
    # pitch and roll are held: far below their limits
    assert np.max(np.abs(r["true.pitch.displacement"])) < 1e-3 * p.pitch_limit


def test_the_vertical_force_budget_leaves_out_the_dead_weight():
    heavy = {"platen.mass": 2000.0}  # W/3 = 6.5 kN of each actuator's 22.2 kN
    t = np.arange(2000) / 1000
    drive = np.zeros((t.size, 6))
    ramp = np.sin(0.5 * np.pi * np.clip(t, 0, 1)) ** 2
    # 28 m/s² on 667 kg each: 18.7 kN, within the rated force but not beside the dead weight
    drive[:, 2] = 28.0 / (2 * np.pi * 20) ** 2 * np.sin(2 * np.pi * 20 * t) * ramp
    def backend(plant):
        b = MultiAxisSimBackend(plant, "pid")
        b.open()
        return b

    with pytest.raises(LimitError, match=r"actuator z1: .*force"):
        backend(load_multiaxis("triaxial", heavy)).check(drive)
    backend(load_multiaxis("triaxial", {**heavy, "gravity.enabled": False})).check(drive)
    roll = np.zeros((2000, 6))
    roll[:, 3] = 0.015 * (1 - np.cos(np.pi * np.arange(2000) / 2000))  # a slow tilt to 0.03 rad
    with pytest.raises(LimitError, match="roll 0.03 rad exceeds its limit 0.02 rad"):
        backend("triaxial").check(roll)


def test_three_component_records():
    assert select_components("elcentro", SPATIAL_DOFS) == {
        "x": "elcentro", "y": "elcentro-270", "z": "elcentro-up"}
    assert parse_components("x=elcentro,z=elcentro-up", SPATIAL_DOFS) == {
        "x": "elcentro", "z": "elcentro-up"}
    with pytest.raises(InputError, match="'pitch' is not a translation .*x, y, z"):
        parse_components("pitch=elcentro", SPATIAL_DOFS)


@pytest.mark.parametrize("override, fix", [
    ({"specimen.enabled": True, "specimen.position": [0.1, 0.0]}, "specimen.position"),
    ({"geometry.swivel": True}, "geometry.swivel"),
])
def test_what_the_triaxial_model_leaves_out_is_refused(override, fix):
    with pytest.raises(PresetError, match=fix.replace(".", r"\.")):
        load_multiaxis("triaxial", override)


def test_elevation_is_a_triaxial_key(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text('base = "biaxial"\n[[actuators]]\nname = "x"\ndirection = 0.0\n'
                    'position = [0.0, 0.0]\nelevation = 90.0\n')
    with pytest.raises(PresetError, match=r"actuators\[0\]\.elevation"):
        load_multiaxis(str(path))
    assert math.isclose(load_multiaxis("triaxial").mounts[3].unit3[2], 1.0)


def test_the_chain_drives_three_components_and_holds_the_rotations(tmp_path):
    # the 20 s Northridge-Sylmar triple, a 40 s pretest and two passes keep this fast; the
    # bounds are looser than the 5-pass El Centro figures of docs/multiaxis.md §9.6
    from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
    from shaketest.chain.iterate import IterateConfig
    from shaketest.chain.mimo_iterate_artifact import read_mimo_iterate
    from shaketest.chain.pretest import PretestConfig

    test = EarthquakeTest(record="northridge-sylmar-090", pga_g=0.2, plant="triaxial-lab",
                          plant_overrides={"specimen.enabled": True},
                          config=IterateConfig(iterations=2, online_update=False,
                                                   stop_on_stall=False),
                          pretest=PretestConfig(duration=40.0, ramp=2.0))
    out = tmp_path / "tri.h5"
    run = run_earthquake_test(test, out)
    assert run.driven == ("x", "y", "z")
    m = run.passes[-1].metrics
    assert all(a.correlation > 0.995 for a in m.axes.values())
    assert set(m.rotation_fractions) == {"roll", "pitch", "yaw"}
    assert max(m.rotation_fractions.values()) < 0.02
    stored = read_mimo_iterate(out).attrs["metrics"][-1]
    assert stored["rotation_peak_fraction_of_limit"] == pytest.approx(m.rotation_fractions)


def test_a_pretest_too_short_for_six_dof_is_refused_before_it_plays(tmp_path):
    # 20 s holds 3 Welch segments of 8.2 s (the 0.25 Hz band edge): G_xx of 6 inputs would have
    # rank 3. A 3-DOF table can still be identified from it.
    from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
    from shaketest.chain.identify import require_enough_segments
    from shaketest.chain.iterate import IterateConfig
    from shaketest.chain.pretest import PretestConfig

    test = EarthquakeTest(record="northridge-sylmar-090", plant="triaxial",
                          config=IterateConfig(iterations=1, online_update=False),
                          pretest=PretestConfig(duration=20.0, ramp=2.0))
    out = tmp_path / "tri.h5"
    with pytest.raises(InputError, match=r"pretest: 20 s gives 3 spectral segments .* 6 DOF "
                                         r".* at least 28.7 s"):
        run_earthquake_test(test, out)
    assert not out.exists()
    require_enough_segments(20000, 1000.0, (0.25, 20.0), 3)


@pytest.mark.parametrize("specimen, expected", [(False, 30), (True, 32)])
def test_a_rig_serves_the_triaxial_table_within_32_channels(specimen, expected):
    from shaketest.backends.multiaxis_table import MultiAxisTable

    info = MultiAxisTable(load_multiaxis("triaxial", {"specimen.enabled": specimen}),
                          "pid").describe()
    names = list(info.channels)
    assert len(names) == expected
    assert {"z.acceleration", "pitch.displacement", "act.z1.force", "act.x1.displacement"} \
        <= set(names)
    assert not any(n.endswith((".voltage", ".reference")) for n in names)
    # the planar tables keep every actuator channel (4 actuators x 4), and fill the rest of
    # the 32 with the true platen motion a simulator serves for checking
    planar = list(MultiAxisTable("3dof", "pid").describe().channels)
    assert len(planar) <= 32
    assert sum(n.startswith("act.") for n in planar) == 16
    assert {f"act.{a}.{q}" for a in ("x1", "x2", "y1", "y2")
            for q in ("displacement", "force", "voltage", "reference")} <= set(planar)


def test_a_component_recorded_positive_down_is_played_up():
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend as Table
    from shaketest.chain.components import axis_limits, condition_components
    from shaketest.chain.conditioning import condition_record
    from shaketest.defaults import BAND_HZ

    info = Table("triaxial", "pid").describe()
    chosen = select_components("sanfernando-pacoima-164", SPATIAL_DOFS)
    assert chosen["z"] == "sanfernando-pacoima-dwn"
    _, _, summaries = condition_components(chosen, info, 300.0, 0.2, BAND_HZ)
    assert summaries["z"]["sign"] == -1.0 and "sign" not in summaries["x"]
    ref, _, _ = condition_components({"z": chosen["z"]}, info, 300.0, 0.2, BAND_HZ)
    as_recorded = condition_record(chosen["z"], 0.2, BAND_HZ, info.fs, axis_limits(info, "z"),
                                   300.0, 0.0, True)
    np.testing.assert_array_equal(ref.channel("z").data, -as_recorded.acceleration.data)
    up, _, _ = condition_components({"z": "elcentro-up"}, info, 300.0, 0.2, BAND_HZ)
    assert "sign" not in up.meta["conditioning"]["z"]


def test_a_trip_brings_the_table_to_rest_on_its_static_load():
    from shaketest.backends.multiaxis_sim import MultiAxisTrip

    sim = MultiAxisSim("triaxial", "backstepping")
    t = np.arange(3000) / 1000
    drive = np.zeros((t.size, 6))
    drive[:, 2] = 0.03 * np.sin(2 * np.pi * 8 * t)  # 76 m/s²: the acceleration interlock trips
    with pytest.raises(MultiAxisTrip, match="actuator z1: .*acceleration") as trip:
        sim.run(drive)
    ramp = trip.value.ramp_down
    assert abs(ramp["true.z.displacement"][-1]) < 1e-6  # at rest, not sunk under its weight
    p0 = static_equilibrium(sim.params).pressure[3]
    np.testing.assert_allclose(ramp["act.z1.pressure"][-1], p0, rtol=1e-3)
