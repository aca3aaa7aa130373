"""`shaketest friction identify`: drives, force measurement, fits, artifact, CLI, done-criteria.

The fits are checked on synthetic data with known answers (closed forms, scipy's own
least-squares covariance), the whole identification against the simulator's known LuGre values.
"""

import dataclasses
import json
import math
import tomllib

import numpy as np
import pytest
from cli_helpers import run_cli
from fake_backend import FakeBackend

from shaketest.artifacts import read_artifact
from shaketest.backends.interface import Response
from shaketest.backends.sim import SimBackend
from shaketest.chain.sine import SineSpec, run_sine
from shaketest.errors import InputError
from shaketest.friction.drives import FrictionTestConfig, friction_drive, smooth_move
from shaketest.friction.fit import fit_presliding, fit_stribeck, stribeck_model
from shaketest.friction.identify import check_table, identify_friction
from shaketest.friction.measure import Harmonic, StribeckWindows, presliding_harmonics
from shaketest.plant.presets import load_preset
from shaketest.safety.limits import drive_exceedances
from shaketest.signals.trace import Trace
from shaketest.signals.units import G

PAPER = load_preset("paper")
TRUE = {"coulomb": 300.0, "static": 500.0, "stribeck_velocity": 0.05, "sigma2": 10.0,
        "sigma0": 6e6, "sigma1": 6e3}


# --- drives -----------------------------------------------------------------------------------

def test_smooth_move_reaches_target_with_bounded_acceleration():
    fs, v, a = 1000.0, 0.2, 20.0
    x, c0, c1 = smooth_move(0.0, 0.03, v, a, fs)
    assert x[-1] == pytest.approx(0.03, abs=1e-12)
    vel = np.diff(np.concatenate([[0.0], x])) * fs
    acc = np.diff(vel) * fs
    assert np.max(np.abs(acc)) <= a * 1.01            # the sin² pulse's peak
    cruise = vel[int(np.ceil(c0 * fs)) + 1:int(c1 * fs)]
    assert np.allclose(cruise, v, rtol=1e-9)            # constant velocity between the pulses
    # T_a = 2v/a per pulse, cruise (D − v T_a)/v: closed form of the profile's timing
    assert c0 == pytest.approx(2 * v / a)
    assert c1 - c0 == pytest.approx((0.03 - v * 2 * v / a) / v)


def test_short_move_lowers_its_velocity():
    x, c0, c1 = smooth_move(0.0, 1e-3, 0.5, 20.0, 1000.0)
    assert c1 == pytest.approx(c0)                       # no cruise: √(D a/2) = 0.1 m/s
    assert np.max(np.diff(x)) * 1000.0 == pytest.approx(math.sqrt(1e-3 * 20.0 / 2), rel=0.01)


def test_identification_drive_passes_the_limit_check():
    drive, segments, levels = friction_drive(FrictionTestConfig(), PAPER.limits, 1000.0)
    assert drive_exceedances(Trace(drive, 1000.0, "m"), PAPER.limits, 200.0, 500.0) == []
    assert drive[0] == 0.0 and abs(drive[-1]) < 1e-15
    assert len(levels) == 14 and levels[0] < 0.05 / 10 and levels[-1] > 0.05 * 5
    kinds = [s.kind for s in segments]
    for level in range(14):   # every level measured in both directions
        v = {np.sign(s.velocity) for s in segments if s.level == level}
        assert v == {-1.0, 1.0}
    assert kinds.count("presliding") == 4


@pytest.mark.parametrize("config, message", [
    (FrictionTestConfig(levels=9), "choose 10 to 20"),
    (FrictionTestConfig(levels=21), "choose 10 to 20"),
    (FrictionTestConfig(v_max=0.59), "above 90 %"),
    (FrictionTestConfig(v_min=0.7, v_max=0.5), "below --v-max"),
    (FrictionTestConfig(presliding_amplitude=1e-3), "a few µm"),
])
def test_bad_settings_are_refused(config, message):
    with pytest.raises(InputError, match=message):
        friction_drive(config, PAPER.limits, 1000.0)


def test_low_data_rate_keeps_only_the_frequencies_it_carries():
    _, segments, _ = friction_drive(FrictionTestConfig(), PAPER.limits, 200.0)
    assert [s.freq for s in segments if s.kind == "presliding"] == [2.0, 5.0, 10.0]
    with pytest.raises(InputError, match="fewer than two of the pre-sliding"):
        friction_drive(FrictionTestConfig(), PAPER.limits, 60.0)


# --- fits on synthetic data -------------------------------------------------------------------

def _windows(v, f, sem):
    n = v.size
    z = np.zeros(n)
    return StribeckWindows(np.arange(n), z.astype(int), z.astype(int), v, v, f, sem, sem, z, z)


def test_stribeck_fit_agrees_with_scipy_curve_fit():
    from scipy.optimize import curve_fit

    rng = np.random.default_rng(3)
    speeds = np.geomspace(1e-3, 0.48, 14)
    v = np.concatenate([speeds, -speeds])
    sem = np.full(v.size, 0.5)
    f = stribeck_model(v, 300.0, 500.0, 0.05, 10.0, 2.0) + sem * rng.standard_normal(v.size)
    fit = fit_stribeck(_windows(v, f, sem), floor_fraction=0.0)

    def model(v, fc, fs, vs, s2, off):
        return stribeck_model(v, fc, fs, vs, s2, off)

    popt, pcov = curve_fit(model, v, f, p0=[290, 490, 0.04, 5, 0], sigma=sem)
    perr = np.sqrt(np.diag(pcov))
    for i, key in enumerate(("coulomb", "static", "stribeck_velocity", "sigma2", "offset")):
        assert fit.values[key] == pytest.approx(popt[i], rel=1e-5, abs=1e-6)
        assert fit.errors[key] == pytest.approx(perr[i], rel=1e-3)
    assert fit.values["static"] == pytest.approx(500.0, abs=4 * fit.errors["static"])
    assert fit.values["offset"] == pytest.approx(2.0, abs=4 * fit.errors["offset"])


def test_stribeck_fit_needs_both_directions():
    v = np.geomspace(1e-3, 0.4, 12)
    with pytest.raises(InputError, match="fewer than three"):
        fit_stribeck(_windows(v, stribeck_model(v, 300, 500, 0.05, 10), np.ones(12)))


def test_lock_in_and_presliding_fit_recover_a_linear_bristle():
    """x = X cos ωt; F = Re(K X e^{jωt}) with K = σ0 + j(ω c + h): the fit's exact answer."""
    fs, sigma0, c, h, sigma2 = 1000.0, 6e6, 6010.0, 1.5e5, 10.0
    freqs = (2.0, 5.0, 10.0, 20.0)
    parts, segments = [], []
    from shaketest.friction.drives import Segment

    n0 = 0
    for f in freqs:
        t = (n0 + np.arange(3000)) / fs
        w = 2 * np.pi * f
        xp = 5e-6 * np.exp(0.3j)
        k = sigma0 + 1j * (w * c + h)
        parts.append((np.real(xp * np.exp(1j * w * t)), np.real(k * xp * np.exp(1j * w * t))))
        segments.append(Segment("presliding", n0, n0 + 3000, freq=f))
        n0 += 3000
    x = np.concatenate([p[0] for p in parts])
    force = np.concatenate([p[1] for p in parts]) + 7.0     # a constant offset is not stiffness
    resp = Response({"displacement": x, "acceleration": 0 * x}, fs,
                    {"displacement": "m", "acceleration": "m/s^2"})
    harmonics = presliding_harmonics(resp, segments, force)
    assert harmonics[0].force_mean == pytest.approx(7.0)
    fit = fit_presliding(harmonics, sigma2)
    assert fit.values["sigma0"] == pytest.approx(sigma0, rel=1e-9)
    assert fit.values["sigma1"] == pytest.approx(c - sigma2, rel=1e-6)
    assert fit.values["hysteresis"] == pytest.approx(h, rel=1e-6)
    assert fit.resolved


def test_presliding_needs_two_frequencies():
    one = [Harmonic(2.0, 5e-6 + 0j, 30 + 0j, 1e-8, 0.1, 0.0, 1000)]
    with pytest.raises(InputError, match="at least two frequencies"):
        fit_presliding(one, 10.0)


# --- the simulator ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def paper_result():
    table = SimBackend("paper", "pid")
    with table:
        return identify_friction(table)


def test_force_from_load_pressure_is_the_plants_friction(paper_result):
    """A_p p − M a equals the plant's own LuGre force sample by sample (paper: B_p = 0)."""
    truth = paper_result.response.channels["friction"]
    assert np.max(np.abs(paper_result.force - truth)) < 1e-6 * np.max(np.abs(truth))
    assert len(paper_result.windows) >= 28


def test_paper_meets_the_done_criteria(paper_result):
    m, errors = paper_result.model(), paper_result.errors()
    tolerance = {"coulomb": 0.05, "static": 0.05, "stribeck_velocity": 0.10, "sigma2": 0.20,
                 "sigma0": 0.30}
    for key, tol in tolerance.items():
        assert abs(m[key] / TRUE[key] - 1) < tol, (key, m[key])
    for key in TRUE:  # the reported 1σ errors do not hide a worse fit
        assert abs(m[key] - TRUE[key]) < 5 * errors[key] + 0.02 * TRUE[key], key


def test_presliding_hysteresis_matches_its_closed_form(paper_result):
    """To first order in σ0X/F_s the bristles' own loss is rate-independent and encloses
    ΔE = (4/3) σ0² X³ / F_s per cycle, i.e. a quadrature stiffness h = 4 σ0² X / (3π F_s)
    (docs/friction-identification.md); the ω-independent part of Im K measures it."""
    amplitude = np.mean([abs(h.displacement) for h in paper_result.harmonics])
    expected = 4 * TRUE["sigma0"] ** 2 * amplitude / (3 * np.pi * TRUE["static"])
    assert paper_result.presliding.values["hysteresis"] == pytest.approx(expected, rel=0.05)
    assert 3e-6 < amplitude < 8e-6       # a few µm: well inside F_s/σ0 = 83 µm


def test_cli_artifact_and_block_give_backstepping_the_exact_thd(tmp_path, capsys):
    """--json, the artifact, and the printed block pasted into a plant with base = "paper":
    backstepping with the identified model within 1.5× the exact model's THD."""
    out = tmp_path / "friction.h5"
    code, stdout, _ = run_cli(["friction", "identify", "--plant", "paper", "--output", out,
                               "--json"], capsys)
    assert code == 0
    summary = json.loads(stdout)
    art = read_artifact(out, "friction")
    assert art.attrs["fs"] == 1000.0 and art.attrs["schema_version"] == 1
    assert art.attrs["source"]["provenance"]["plant"] == "paper"
    assert art.attrs["model"] == pytest.approx(summary["model"])
    assert all(ds.units for ds in art.datasets.values())
    resid = art.array("stribeck/force") - art.array("stribeck/fitted_force")
    assert np.allclose(resid, art.array("stribeck/residual"))
    assert np.sqrt(np.mean(resid**2)) == pytest.approx(summary["stribeck_rms_n"], rel=1e-6)
    assert art.trace("response/pressure").npts == art.trace("drive").npts

    code, stdout, _ = run_cli(["friction", "identify", "--plant", "paper", "--output", out,
                               "--overwrite"], capsys)
    block = stdout[stdout.index("[controller_model.friction]"):stdout.index("artifact:")]
    assert block.strip() == art.attrs["toml"]
    plant_file = tmp_path / "identified.toml"
    plant_file.write_text('base = "paper"\n\n' + block)
    parsed = tomllib.loads(plant_file.read_text())
    assert set(parsed["controller_model"]["friction"]) == {"enabled", *TRUE}
    identified = load_preset(str(plant_file))
    assert identified.model_friction is not None and identified.friction == PAPER.friction
    assert identified.model_friction.coulomb == pytest.approx(summary["model"]["coulomb"],
                                                             rel=1e-5)

    def thd(plant):
        table = SimBackend(plant, "backstepping")
        with table:
            return run_sine(table, SineSpec(2.0, 0.2 * G)).acceleration.thd_fundamental

    assert PAPER.model_friction is None        # paper's controllers use the plant's friction
    assert thd(identified) < 1.5 * thd(PAPER)


def test_lab_values_lie_within_their_stated_errors(paper_result):
    """Sensor noise on `lab`: the values scatter, but within 3σ of their own stated errors,
    and the errors are far larger than on the noise-free table."""
    table = SimBackend("lab", "pid", seed=0)
    with table:
        result = identify_friction(table)
    model, errors = result.model(), result.errors()
    for key, true in TRUE.items():
        assert abs(model[key] - true) < 3 * errors[key] + 0.02 * true, key
    assert errors["sigma1"] > 10 * paper_result.errors()["sigma1"]


def test_block_pasted_on_lab_replaces_only_the_controllers_friction(paper_result, tmp_path):
    """The workflow's plant file (base = "lab" + the block): the plant, its valve, sensors and
    the controllers' valve lag stay those of `lab`; only the friction model changes."""
    from shaketest.friction.artifact import toml_block

    plant_file = tmp_path / "lab-identified.toml"
    plant_file.write_text('base = "lab"\n' + toml_block(paper_result) + "\n")
    lab, pasted = load_preset("lab"), load_preset(str(plant_file))
    assert lab.model_friction.coulomb == pytest.approx(360.0)     # the deliberate mismatch
    assert pasted.model_friction.coulomb == pytest.approx(paper_result.model()["coulomb"],
                                                          rel=1e-5)
    assert pasted.model_friction.sigma1 == pytest.approx(paper_result.model()["sigma1"],
                                                         rel=1e-5)
    assert (pasted.friction, pasted.valve, pasted.sensors) == (lab.friction, lab.valve,
                                                               lab.sensors)
    assert pasted.model_valve_lag == lab.model_valve_lag > 0


# --- bad input --------------------------------------------------------------------------------

def test_table_without_pressure_is_refused_before_moving():
    table = FakeBackend()
    with table, pytest.raises(InputError, match="needs the load pressure"):
        identify_friction(table)
    assert table.frames == 0


def test_pressure_without_piston_area_is_refused():
    table = FakeBackend()
    table.info = dataclasses.replace(table.info,
                                     channels={**table.info.channels, "pressure": "Pa"})
    with table, pytest.raises(InputError, match="--piston-area"):
        identify_friction(table)
    assert table.frames == 0


def test_the_simulator_gives_the_area_its_controller_model_declares_not_its_truth():
    """A data sheet 10 % off the simulated piston: identification uses the data sheet's."""
    truth = PAPER.hydraulics.piston_area
    declared = 1.1 * truth
    table = SimBackend(load_preset("paper", overrides={
        "controller_model.hydraulics.piston_area": declared}), "pid")
    assert table.plant.hydraulics.piston_area == truth  # the simulator still plays the truth
    assert table.info.piston_area == declared
    assert check_table(table).piston_area == declared
    assert check_table(table, 2e-3).piston_area == 2e-3  # --piston-area wins
    assert SimBackend("paper", "pid").info.piston_area == truth  # no model: it is the data sheet


def test_a_table_that_declares_no_area_needs_it_passed_even_with_a_plant_attribute():
    table = FakeBackend()
    table.info = dataclasses.replace(table.info,
                                     channels={**table.info.channels, "pressure": "Pa"})
    table.plant = PAPER  # what a backend knows of itself is not a declaration
    with pytest.raises(InputError, match="pass --piston-area M2") as caught:
        check_table(table)
    assert "\n" not in str(caught.value)
    table.info = dataclasses.replace(table.info, piston_area=PAPER.hydraulics.piston_area)
    assert check_table(table).piston_area == PAPER.hydraulics.piston_area


@pytest.mark.parametrize("args, message", [
    (["--levels", "25"], "choose 10 to 20"),
    (["--plant", "{tmp}/sdof.toml"], "needs a rigid payload"),
    (["--presliding-amplitude", "200"], "a few µm"),
])
def test_cli_bad_input_exits_2_without_artifact(tmp_path, capsys, args, message):
    (tmp_path / "sdof.toml").write_text('base = "paper"\n[payload]\ntype = "sdof"\n')
    out = tmp_path / "friction.h5"
    args = [a.format(tmp=tmp_path) for a in args]
    code, _, err = run_cli(["friction", "identify", *args, "--output", out], capsys)
    assert code == 2
    assert message in err and err.count("\n") == 1
    assert not out.exists() and not list(tmp_path.glob(".friction.h5*"))


def test_cli_files_backend_without_pressure(tmp_path, capsys):
    (tmp_path / "rig.toml").write_text(
        'fs = 1000.0\nmoving_mass = 200.0\n[limits]\nstroke = 0.05\nvelocity = 0.6\n'
        'acceleration = 58.8\nforce = 22200.0\n')
    out = tmp_path / "friction.h5"
    code, _, err = run_cli(["friction", "identify", "--backend", f"files:{tmp_path}",
                            "--output", out], capsys)
    assert code == 2 and "needs the load pressure ('pressure', Pa)" in err
    assert not out.exists()
