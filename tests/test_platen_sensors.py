"""Platen sensors and a controller's model that can be wrong (docs/multiaxis.md §10).

Checked against things known: a sensor's row against the displacement of its point under a
rigid-body motion computed independently (rotation matrices); the least-squares estimate
against the simulator's true platen motion (exact without noise, its RMS the closed form
sqrt(diag(S⁺ Σ S⁺ᵀ)) with noise); the strokes' readout on a mismatched mount against the closed
form of the turned line; the artifact's sensor datasets read back, and a resumed run with
platen sensors bit for bit the uninterrupted one.
"""

import math
import shutil

import numpy as np
import pytest
from mimo_failing import assert_same_file, patch_play, short_test

from shaketest.artifacts import read_artifact
from shaketest.backends.multiaxis_backend import dof_acceleration_noise
from shaketest.backends.multiaxis_sim import MultiAxisSim
from shaketest.chain.earthquake import run_earthquake_test
from shaketest.errors import BackendError, PresetError
from shaketest.plant.multiaxis_preset import load_multiaxis
from shaketest.plant.platen_sensors import PlatenSensor, readouts, sensor_row

TURN = math.degrees(math.atan(0.05))

BIAXIAL_SENSORS = """
[[platen_sensors]]
name = "ax"
direction = 0.0
position = [0.5, 0.2]

[[platen_sensors]]
name = "ay"
direction = 90.0
position = [0.1, 0.5]

[[platen_sensors]]
name = "dx"
quantity = "displacement"
direction = 0.0
position = [-0.5, 0.0]

[[platen_sensors]]
name = "dy"
quantity = "displacement"
direction = 90.0
position = [0.0, -0.5]
"""

MISMATCH = f"""
[[actuators]]
name = "x"
direction = {TURN!r}
position = [0.0, 0.0]

[[actuators]]
name = "y"
direction = 90.0
position = [0.0, 0.0]

[[controller_model.actuators]]
name = "x"
direction = 0.0
"""


def plant_file(tmp_path, base, *parts, name="plant.toml"):
    path = tmp_path / name
    path.write_text(f'base = "{base}"\n' + "\n".join(parts))
    return str(path)


def drive(fs, n=3000):
    t = np.arange(n) / fs
    ramp = np.minimum(t / 0.5, 1.0)
    return np.column_stack([0.004 * np.sin(2 * np.pi * 1.3 * t) * ramp,
                            0.008 * np.sin(2 * np.pi * 2.1 * t) * ramp])


def test_the_sensor_keys_are_read_with_their_documented_defaults(tmp_path):
    p = load_multiaxis(plant_file(tmp_path, "biaxial-lab", BIAXIAL_SENSORS))
    ax, dx = p.platen_sensors[0], p.platen_sensors[2]
    assert ax.quantity == "acceleration" and ax.position == (0.5, 0.2)
    assert ax.noise == p.actuator.sensors.acceleration_noise == 0.01  # the actuator preset's
    assert dx.noise == p.actuator.sensors.displacement_noise == 1e-6
    assert p.controller_platen_sensors == p.platen_sensors and p.model_mounts == ()
    assert load_multiaxis("biaxial-lab").platen_sensors == ()  # none unless declared


@pytest.mark.parametrize("text, match", [
    ('[[platen_sensors]]\nname = "ax"\nwhere = 1\n', "unknown key 'platen_sensors\\[0\\].where'"),
    ('[[platen_sensors]]\nname = "ax"\nquantity = "jerk"\n', "'platen_sensors\\[0\\].quantity'"),
    ('[[platen_sensors]]\nname = "ax"\n', "the acceleration sensors measure 1 independent"),
    ('[[platen_sensors]]\nname = "ax"\nnoise = -1.0\n', "'platen_sensors\\[0\\].noise' must be"),
    ('[[controller_model.actuators]]\nname = "z"\n', "'controller_model.actuators\\[0\\].name'"),
    ('[[controller_model.actuators]]\nname = "x"\nheight = 0.1\n',
     "unknown key 'controller_model.actuators\\[0\\].height'"),
    ('[[controller_model.actuators]]\nname = "x"\ndirection = 90.0\n',
     "'controller_model.actuators' cannot move every DOF"),
])
def test_a_wrong_sensor_or_model_key_is_refused_in_one_line(tmp_path, text, match):
    with pytest.raises(PresetError, match=match) as err:
        load_multiaxis(plant_file(tmp_path, "biaxial", text))
    assert "\n" not in str(err.value) and "plant.toml" in str(err.value)


def _rotation(phi, theta, psi):
    rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)],
                   [0, math.sin(phi), math.cos(phi)]])
    ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0],
                   [-math.sin(theta), 0, math.cos(theta)]])
    rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0],
                   [0, 0, 1]])
    return rz @ ry @ rx


def test_a_sensor_row_is_the_motion_of_its_point_along_its_axis():
    dofs = ("x", "y", "z", "roll", "pitch", "yaw")
    s = PlatenSensor("a", "displacement", 0.7, (0.4, -0.3), 0.0, 0.3, 0.2)
    q = np.array([1e-3, -2e-3, 0.5e-3, 2e-5, -3e-5, 4e-5])
    r = s.position3
    moved = q[:3] + _rotation(*q[3:]) @ r - r  # the point's exact displacement
    assert sensor_row(s, dofs) @ q == pytest.approx(moved @ s.unit3, rel=1e-4)
    planar = PlatenSensor("b", "acceleration", 0.7, (0.4, -0.3), 0.0)
    n = planar.unit3
    assert np.allclose(sensor_row(planar, ("x", "y", "yaw")),
                       [n[0], n[1], 0.4 * n[1] + 0.3 * n[0]])  # the actuator row of §2


def test_without_noise_the_sensors_give_the_true_platen_motion(tmp_path):
    sim = MultiAxisSim(load_multiaxis(plant_file(tmp_path, "biaxial", BIAXIAL_SENSORS)), "pid")
    r = sim.run(drive(sim.fs))
    for d in ("x", "y"):
        for quantity in ("acceleration", "displacement"):
            true = r[f"true.{d}.{quantity}"]
            assert np.max(np.abs(r[f"{d}.{quantity}"] - true)) <= 1e-12 * np.max(np.abs(true))
    # the raw readings: a point off the centre sees the platen's rigid-body motion there
    assert np.allclose(r["sensor.ax"], r["true.x.acceleration"], atol=1e-12)
    assert r.unit("sensor.ax") == "m/s^2" and r.unit("sensor.dx") == "m"


def test_the_estimates_noise_is_the_closed_form(tmp_path):
    text = (BIAXIAL_SENSORS.replace('name = "ay"', 'name = "ay"\nnoise = 0.03')
            .replace('name = "ax"', 'name = "ax"\nnoise = 0.01')) + """
[[platen_sensors]]
name = "ax2"
direction = 30.0
position = [0.0, -0.4]
noise = 0.02
"""
    p = load_multiaxis(plant_file(tmp_path, "biaxial", text))
    sim = MultiAxisSim(p, "pid")
    r = sim.run(np.zeros((20000, 2)))
    want = dof_acceleration_noise(p)
    s = np.array([[1, 0], [0, 1], [math.cos(math.pi / 6), math.sin(math.pi / 6)]])
    closed = np.sqrt(np.diag(np.linalg.pinv(s) @ np.diag([0.01, 0.03, 0.02]) ** 2
                             @ np.linalg.pinv(s).T))
    assert want == pytest.approx(closed, rel=1e-12)
    for k, d in enumerate(p.dofs):  # 20000 samples: the RMS within 3 % (≈ 6 standard errors)
        got = np.std(r[f"{d}.acceleration"] - r[f"true.{d}.acceleration"])
        assert got == pytest.approx(want[k], rel=0.03)


def test_a_mount_off_the_model_misleads_the_strokes_and_not_the_sensors(tmp_path):
    strokes = MultiAxisSim(load_multiaxis(plant_file(tmp_path, "biaxial", MISMATCH)), "pid")
    sensed = MultiAxisSim(load_multiaxis(plant_file(tmp_path, "biaxial", MISMATCH,
                                                    BIAXIAL_SENSORS, name="s.toml")), "pid")
    a, b = strokes.run(drive(strokes.fs)), sensed.run(drive(sensed.fs))
    # the X stroke of a line turned by δ reads cos δ x + sin δ y (the model believes x)
    delta = math.atan(0.05)
    want = math.cos(delta) * a["true.x.acceleration"] + math.sin(delta) * a["true.y.acceleration"]
    err = a["x.acceleration"] - a["true.x.acceleration"]
    assert np.max(np.abs(a["x.acceleration"] - want)) < 1e-6 * np.max(np.abs(want))
    assert np.std(err) > 0.03 * np.std(a["true.y.acceleration"])
    assert np.max(np.abs(b["x.acceleration"] - b["true.x.acceleration"])) < 1e-12


def test_a_model_of_the_sensors_that_is_wrong_is_what_the_estimate_uses():
    dofs = ("x", "y", "yaw")
    true = [PlatenSensor("a", "acceleration", 0.0, (0.0, 0.5), 0.0),
            PlatenSensor("b", "acceleration", 0.0, (0.0, -0.5), 0.0),
            PlatenSensor("c", "acceleration", math.pi / 2, (0.5, 0.0), 0.0)]
    model = [true[0], PlatenSensor("b", "acceleration", 0.0, (0.0, -0.55), 0.0), true[2]]
    ro = readouts(true, model, dofs)["acceleration"]
    qdd = np.array([0.0, 0.0, 1.0])  # a pure yaw acceleration, rad/s²
    est = ro.estimate @ (ro.truth @ qdd)
    assert est[2] == pytest.approx(1.0 / 1.05) and est[0] == pytest.approx(-0.05 / 2.1)


def test_the_artifact_stores_the_sensors_and_the_truth_and_resumes_bit_for_bit(
        tmp_path, monkeypatch):
    plant = plant_file(tmp_path, "biaxial-lab", MISMATCH, BIAXIAL_SENSORS)
    whole = tmp_path / "whole.h5"
    run_earthquake_test(short_test(plant=plant), whole)
    art = read_artifact(whole, "iterate-mimo")
    ds = art.datasets["passes/2/platen_sensors"]
    assert ds.attrs["channels"] == ["ax", "ay", "dx", "dy"]
    assert ds.attrs["channel_units"] == ["m/s^2", "m/s^2", "m", "m"]
    truth = art.datasets["passes/2/true_acceleration"]
    assert "truth" in truth.attrs and truth.attrs["channels"] == ["x", "y"]
    # the stored DOF acceleration is the least-squares estimate from the stored readings
    acc, raw = art.array("passes/2/acceleration"), ds.data
    assert np.allclose(acc[:, 0], raw[:, 0]) and np.allclose(acc[:, 1], raw[:, 1])
    stopped = tmp_path / "stopped.h5"
    with monkeypatch.context() as mp:
        patch_play(mp, fail=(3, 2), exc=RuntimeError("link lost"))
        with pytest.raises(BackendError):
            run_earthquake_test(short_test(plant=plant), stopped)
    resumed = tmp_path / "resumed.h5"
    shutil.copy(stopped, resumed)
    run_earthquake_test(short_test(plant=plant), resumed, resume=True)
    assert_same_file(resumed, whole)


TRIAXIAL_SENSORS = "".join(
    f'[[platen_sensors]]\nname = "{n}"\ndirection = {d}\nelevation = {e}\n'
    f'position = [{x}, {y}]\nheight = {h}\n\n'
    for n, d, e, x, y, h in (("ax1", 0, 0, 0.0, 0.5, 0.1), ("ax2", 0, 0, 0.0, -0.5, -0.1),
                             ("ay1", 90, 0, 0.5, 0.0, 0.0), ("ay2", 90, 0, -0.5, 0.0, 0.2),
                             ("az1", 0, 90, 0.5, 0.5, 0.0), ("az2", 0, 90, -0.5, 0.5, 0.0),
                             ("az3", 0, 90, 0.0, -0.5, 0.0)))


def test_on_a_triaxial_table_without_gravity_the_sensors_give_all_six_dof(tmp_path):
    plant = plant_file(tmp_path, "triaxial", "[gravity]\nenabled = false\n", TRIAXIAL_SENSORS)
    sim = MultiAxisSim(load_multiaxis(plant), "pid")
    d = np.zeros((2000, 6))
    d[:, :2] = drive(sim.fs, 2000)
    d[:, 2] = 0.5 * d[:, 0]
    r = sim.run(d)
    for dof in ("x", "y", "z", "roll", "pitch", "yaw"):
        true = r[f"true.{dof}.acceleration"]  # yaw and roll barely move: an absolute floor
        assert np.max(np.abs(r[f"{dof}.acceleration"] - true)) <= 1e-9 * max(
            np.max(np.abs(true)), 1e-3), dof


def test_a_tilted_accelerometer_reads_gravity_along_its_tilted_axis(tmp_path):
    from shaketest.backends.platen_readout import PlatenReadout

    p = load_multiaxis(plant_file(tmp_path, "triaxial", TRIAXIAL_SENSORS))
    ro = PlatenReadout(p, 0)
    q = np.array([[0.0, 0.0, 0.0, 3e-4, -2e-4, 1e-4]])  # a tilted platen at rest
    readings, _ = ro.measure(q, np.zeros_like(q))
    up = np.array([0.0, 0.0, p.gravity])  # the specific force at rest, m/s²
    rot = _rotation(*q[0, 3:])
    second_order = p.gravity * float(np.sum(q[0, 3:] ** 2))  # what Eq. 10.4 leaves out
    for k, s in enumerate(p.platen_sensors):  # exactly: (R n)·f − n·f, zeroed at rest
        want = (rot @ s.unit3) @ up - s.unit3 @ up
        assert abs(readings[0, k] - want) <= second_order, s.name
    assert readings[0, 0] == pytest.approx(-p.gravity * -2e-4, rel=1e-3)  # X: −g ϑ
