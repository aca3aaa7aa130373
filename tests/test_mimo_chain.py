"""The MIMO chain on the simulated multi-axis table (docs/multiaxis-chain.md).

Short records (the 20 s Northridge-Sylmar pair), a 20 s pretest and two or three passes keep
these fast; the bounds are looser than the 5-pass El Centro figures of the docs and say so.
"""

import numpy as np
import pytest

from shaketest.chain.components import (
    condition_components,
    event_components,
    parse_components,
    select_components,
)
from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
from shaketest.chain.identify import identify_mimo, second_difference_response
from shaketest.chain.invert import filter_matrix
from shaketest.chain.iterate import IterateConfig
from shaketest.chain.mimo_iterate import displacement_matrix_inverse
from shaketest.chain.mimo_iterate_artifact import read_mimo_iterate
from shaketest.chain.mimo_pretest import dof_noise_drive
from shaketest.chain.pretest import PretestConfig
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

SHORT = "northridge-sylmar-090"
PRETEST = PretestConfig(duration=20.0, ramp=2.0)


def _test(plant="biaxial", axes=None, iterations=2, **kw):
    return EarthquakeTest(record=SHORT, pga_g=0.15, plant=plant, axes=axes,
                          plant_overrides={"specimen.enabled": True},
                          config=IterateConfig(iterations=iterations, online_update=False,
                                                   stop_on_stall=False),
                          pretest=PRETEST, **kw)


def test_event_components_put_the_horizontal_pair_on_x_and_y():
    assert event_components("elcentro") == {"x": "elcentro", "y": "elcentro-270",
                                            "z": "elcentro-up"}
    assert select_components("elcentro", ("x", "y")) == {"x": "elcentro", "y": "elcentro-270"}
    assert select_components("elcentro", ("x", "y", "yaw"), axes="x") == {"x": "elcentro"}
    assert parse_components("x=elcentro-270, y=elcentro", ("x", "y")) == {
        "x": "elcentro-270", "y": "elcentro"}


@pytest.mark.parametrize("text", ["x", "q=elcentro", "yaw=elcentro", ","])
def test_bad_components_are_refused_in_one_line(text):
    with pytest.raises(InputError) as exc:
        parse_components(text, ("x", "y", "yaw"))
    assert "\n" not in str(exc.value)


def test_components_share_one_time_base_and_fit_each_stroke():
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend

    info = MultiAxisSimBackend("3dof").describe()
    chosen = {"x": "elcentro", "y": "elcentro-270"}
    ref, ref_d, cond = condition_components(chosen, info, 400.0, 0.2, (0.25, 20.0))
    assert ref.channels == ("x", "y", "yaw") and ref.data.shape == ref_d.data.shape
    assert np.all(ref.data[:, 2] == 0) and np.all(ref_d.data[:, 2] == 0)
    for k, axis in enumerate(("x", "y")):
        assert np.max(np.abs(ref.data[:, k])) == pytest.approx(0.2 * 9.80665, rel=1e-9)
        assert np.max(np.abs(ref_d.data[:, k])) <= 0.9 * info.dof_limits[axis].stroke
    # each column is its component conditioned alone, shifted so that the records' first
    # samples coincide at record_start_s
    from shaketest.chain.components import axis_limits
    from shaketest.chain.conditioning import condition_record

    lead = int(round(ref.meta["record_start_s"] * ref.fs))
    for k, axis in enumerate(("x", "y")):
        alone = condition_record(chosen[axis], 0.2, (0.25, 20.0), info.fs,
                                 axis_limits(info, axis), 400.0, 0.0)
        s = lead - int(round(alone.acceleration.meta["record_start_s"] * ref.fs))
        assert s >= 0
        e = s + alone.displacement.npts
        assert np.array_equal(ref_d.data[s:e, k], alone.displacement.data)
        assert np.all(ref_d.data[:s, k] == 0) and np.all(ref_d.data[e:, k] == 0)


def test_pretest_drives_are_uncorrelated_noise_on_every_dof():
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend

    info = MultiAxisSimBackend("3dof").describe()
    d = dof_noise_drive(PretestConfig(duration=60.0), info)
    assert d.channels == ("x", "y", "yaw") and d.channel_units == ("m", "m", "rad")
    from scipy.signal import coherence

    # uncorrelated per frequency: the coherence of two drives is the estimator's bias
    # (about 1/averages = 1/28 here) in the band, where a shared component would show
    for i, j in ((0, 1), (0, 2), (1, 2)):
        f, c = coherence(d.data[:, i], d.data[:, j], fs=d.fs, nperseg=4096)
        band = (f >= 0.5) & (f <= 20.0)
        assert np.median(c[band]) < 0.06 and np.max(c[band]) < 0.4
    # yaw moves the actuators at most as much as a translation (stroke = yaw × lever arm
    # 0.6 m), and its peak is held to half the yaw limit
    assert np.std(d.data[:, 2]) * 0.6 <= 1.05 * np.std(d.data[:, 0])
    assert np.max(np.abs(d.data[:, 2])) == pytest.approx(0.5 * info.dof_limits["yaw"].stroke)


def test_displacement_matrix_inverse_undoes_a_known_mixing():
    """A 'table' y = D₂(M d) (acceleration of a constant 2×2 mixing M of the drive): T⁺ must
    be M⁻¹ in band, so T⁺ applied to a band-limited displacement gives M⁻¹ times it."""
    fs, n = 200.0, 2 ** 15
    rng = np.random.default_rng(1)
    M = np.array([[1.0, 0.3], [-0.2, 0.8]])
    d = rng.standard_normal((n, 2))
    x = d @ M.T

    def second_difference(z):
        out = np.zeros_like(z)
        out[1:-1] = (z[2:] - 2 * z[1:-1] + z[:-2]) * fs ** 2
        return out

    drive = Trace(d, fs, "m", "drive", channel_names=("x", "y"))
    resp = Trace(second_difference(x), fs, "m/s^2", "acceleration", channel_names=("x", "y"))
    mimp = identify_mimo(drive, resp, (1.0, 40.0))
    inv = displacement_matrix_inverse(mimp, 1024)
    t = np.arange(n) / fs
    r = np.column_stack([np.sin(2 * np.pi * 5 * t), np.cos(2 * np.pi * 11 * t)])
    got = filter_matrix(r, inv)[2000:-2000]
    want = (r @ np.linalg.inv(M).T)[2000:-2000]
    assert np.max(np.abs(got - want)) < 2e-3 * np.max(np.abs(want))
    assert np.allclose(second_difference_response(np.array([0.0]), fs), 0.0)


def test_biaxial_lab_passes_converge_per_axis(tmp_path):
    out = tmp_path / "run.h5"
    run = run_earthquake_test(_test("biaxial-lab", iterations=3), out)
    assert run.driven == ("x", "y") and run.baseline is None and len(run.passes) == 3
    first, last = run.passes[0].metrics, run.passes[-1].metrics
    for axis in ("x", "y"):
        a0, a = first.axes[axis], last.axes[axis]
        assert a.bands.inband_rms_error < 0.5 * a0.bands.inband_rms_error
        assert a.correlation > 0.99  # 3 short passes; docs: El Centro, 5 passes
    # the horizontal pair's RotD follows the reference once the axes track it
    assert 0.9 < run.rotd["rotd50_ratio_min"] <= run.rotd["rotd50_ratio_max"] < 1.1
    assert 0.9 < run.rotd["rotd100_ratio_min"] <= run.rotd["rotd100_ratio_max"] < 1.1
    art = read_mimo_iterate(out)
    assert art.attrs["rotd_last_pass"]["rotd50_ratio_min"] == run.rotd["rotd50_ratio_min"]
    assert art.attrs["dofs"] == ["x", "y"] and art.array("passes/3/drive").shape[1] == 2
    assert art.array("impedance/H").shape[1:] == (2, 2)
    assert art.trace("passes/3/acceleration").channels == ("x", "y")


def test_axes_x_matrix_compensation_reduces_y_below_the_diagonal_baseline():
    run = run_earthquake_test(_test("biaxial", axes="x", iterations=3))
    assert run.driven == ("x",) and run.baseline is not None
    before = run.baseline.metrics.coupling["y"]
    after = run.passes[-1].metrics.coupling["y"]
    assert before > 1e-3  # the rotated specimen shakes Y without compensation
    assert after < 0.3 * before
    # noise-free table: the platen's true Y is what the accelerometer measures
    true_before = run.baseline.metrics.coupling_true["y"]
    assert true_before == pytest.approx(before, rel=0.05)
    assert run.passes[-1].metrics.coupling_true["y"] < 0.3 * true_before


def test_3dof_keeps_yaw_and_force_fight_small():
    run = run_earthquake_test(_test("3dof-lab", iterations=2))
    m = run.passes[-1].metrics
    assert m.yaw_fraction is not None and m.yaw_fraction < 0.05
    assert m.force_fight_fraction is not None and m.force_fight_fraction < 0.05
    assert all(a.correlation > 0.98 for a in m.axes.values())


@pytest.mark.parametrize(("plant", "option", "named"), [
    ("biaxial", {"units": "g"}, "units"),
    ("biaxial", {"measure_floor": True}, "measure_floor"),
    ("biaxial", {"config": IterateConfig(online_update=True)}, "online_update"),
    ("paper", {"axes": "x"}, "axes"),
    ("paper", {"plant_overrides": {"specimen.enabled": True}}, "plant_overrides"),
])
def test_one_specification_refuses_an_option_the_table_has_not(tmp_path, plant, option, named):
    """One :class:`EarthquakeTest` for every table: an option of the other kind of table is
    refused by name before anything plays (it would be ignored), and no artifact is written."""
    out = tmp_path / "run.h5"
    test = EarthquakeTest(record=SHORT, plant=plant, **option)
    with pytest.raises(InputError, match=named):
        run_earthquake_test(test, out)
    assert not out.exists()


def test_the_multi_axis_case_stores_the_keys_its_artifacts_always_had():
    """The specification's multi-axis parameters are the keys earlier ``iterate-mimo`` runs
    stored (so they still resume), the backend only when it is not the simulator."""
    keys = ["record", "pga_g", "plant", "controller", "seed", "components", "axes",
            "fit_stroke", "plant_overrides", "config", "pretest", "baseline", "inverse"]
    assert list(_test().parameters()) == keys
    rig = EarthquakeTest(plant="biaxial", backend="rig://localhost:1")
    assert list(rig.parameters()) == [*keys, "backend"]
    assert "band" in EarthquakeTest().parameters()  # the one-axis case keeps its own keys
