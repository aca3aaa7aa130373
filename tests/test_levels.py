"""Staged levels (docs/theory.md §9) and the yielding specimen carried between sessions (§8.6):
bad input, the settled specimen against closed forms, a staged run interrupted in its second
level and resumed, its artifact read by the report's and export's readers."""

import dataclasses

import numpy as np
import pytest
from failing_sim import Failing, FailingTest

from shaketest.artifacts import read_artifact
from shaketest.backends.sim import SimBackend
from shaketest.chain.earthquake import run_earthquake_test
from shaketest.chain.iterate import IterateConfig
from shaketest.chain.levels import level_ratio, parse_levels
from shaketest.chain.pretest import PretestConfig
from shaketest.errors import BackendError, InputError
from shaketest.plant import hysteresis as H
from shaketest.plant.presets import load_preset
from shaketest.plant.shear_building import pack, storey_at_rest
from shaketest.signals.trace import Trace


@pytest.mark.parametrize("text, final, match", [
    ("0%", False, r"outside \(0, 100\]"), ("150%", False, r"outside \(0, 100\]"),
    ("50%,25%", False, "must rise strictly"), ("25%,25%", False, "must rise strictly"),
    ("25%,50%", True, "end the levels with 100%"), ("100%", True, "end the levels with 100%"),
    ("half", False, "is not a level"), (None, True, "--final needs --levels")])
def test_bad_levels_are_refused_in_one_line(text, final, match):
    with pytest.raises(InputError, match=match) as err:
        parse_levels(text, final)
    assert "\n" not in str(err.value)


def test_levels_parse_as_rising_fractions():
    st = parse_levels("25%, 50 ,100%", final=True)
    assert st.fractions == (0.25, 0.5, 1.0) and st.final
    assert [st.passes_at(i, 4) for i in range(3)] == [4, 4, 1]
    assert parse_levels(None) is None


def _plain_storey(**over):
    """The SDOF preset's packed parameters, without degradation or pinching unless asked."""
    plant = load_preset("lab-specimen-yielding", {"specimen.pinching": 0.0,
                                                  "specimen.strength_degradation": 0.0,
                                                  "specimen.stiffness_degradation": 0.0, **over})
    from shaketest.backends.sim_pack import plant_vector

    return plant, pack(plant_vector(plant), plant)


def test_a_loaded_storey_unloads_elastically_to_zero_force():
    # beta = gamma and no degradation: unloading is at the initial stiffness (eq. 8.2 with
    # sgn(z w) = -1, while z keeps its sign), so the storey at rest is d - F/k with
    # z = z0 - F/(k u_y): a closed form (a state whose z stays positive as it unloads)
    plant, pp = _plain_storey()
    q = H.P_STOREY0
    uy, alpha = plant.hysteresis.yield_drift, plant.hysteresis.post_yield_ratio
    d0, z0 = 0.5 * uy, 0.93
    f0 = alpha * d0 / uy + (1 - alpha) * z0  # F / (k u_y)
    d, z, e = storey_at_rest(d0, z0, 5.0, q, pp)
    assert d == pytest.approx(d0 - f0 * uy, rel=1e-9)
    assert z == pytest.approx(z0 - f0, rel=1e-9)
    # the hysteretic energy of an elastic unloading is the elastic part given back
    assert e - 5.0 == pytest.approx((z ** 2 - z0 ** 2) / 2, rel=1e-6)


def test_a_degraded_pinched_storey_comes_to_rest_at_zero_force():
    plant, pp = _plain_storey(**{"specimen.pinching": 0.3, "specimen.stiffness_degradation":
                                 0.05, "specimen.strength_degradation": 0.05})
    uy, alpha = plant.hysteresis.yield_drift, plant.hysteresis.post_yield_ratio
    for d0, z0 in ((4 * uy, 0.8), (-2.5 * uy, -0.9), (0.3 * uy, -0.6)):
        d, z, _ = storey_at_rest(d0, z0, 12.0, H.P_STOREY0, pp)
        assert abs(alpha * d / uy + (1 - alpha) * z) < 1e-9


def test_a_carried_specimen_starts_at_rest_with_its_damage():
    plant = load_preset("lab-specimen-yielding", {"specimen.storey_drift_limit": 1.0,
                                                  "sensors.acceleration_noise": 0.0})
    fs = plant.timing.data_rate
    t = np.arange(int(8 * fs)) / fs
    drive = 0.02 * np.sin(2 * np.pi * 2.0 * t) * np.sin(np.pi * t / t[-1]) ** 2
    first = SimBackend(plant, "backstepping")
    with first:
        a = first.play(drive)
    state = first.specimen_state()
    second = SimBackend(plant, "backstepping")
    second.carry_specimen(state)
    with second:
        b = second.play(np.zeros(200))
    new = SimBackend(plant, "backstepping")
    with new:
        c = new.play(np.zeros(200))
    assert max(abs(np.asarray(a.channels["specimen_drift_1"]))) > 3 * plant.hysteresis.yield_drift
    # at rest: no storey force, the drift it kept, nothing moving
    from shaketest.plant.shear_building import storeys_of

    yield_force = storeys_of(plant).stiffness[0] * plant.hysteresis.yield_drift
    assert np.max(np.abs(b.channels["specimen_force_1"])) < 1e-4 * yield_force
    assert b.channels["specimen_drift_1"][0] == pytest.approx(state["drift_m"][0], abs=1e-9)
    # the damage is kept: energy dissipated so far, a softer secant; a new specimen has none
    e_end = a.channels["specimen_hysteretic_energy"][-1]
    assert b.channels["specimen_hysteretic_energy"][0] >= 0.99 * e_end > 0
    assert c.channels["specimen_hysteretic_energy"][0] < 1e-9 * e_end
    assert b.channels["specimen_frequency"][0] < 0.95 * c.channels["specimen_frequency"][0]


def test_a_linear_table_predicts_no_change_between_levels():
    # identical FRFs at two levels: the extrapolated ratio is 1 everywhere (eq. 9.1)
    @dataclasses.dataclass
    class F:
        H: np.ndarray
        coherence: np.ndarray

    h = np.exp(1j * np.linspace(0, 3, 50)) * np.linspace(1, 2, 50)
    one = F(h, np.ones(50))
    assert np.allclose(level_ratio([one, one], (0.25, 0.5), 1.0), 1.0)
    # H falling 10 % from 25 % to 50 %: at 100 % H = 0.9 + 0.5 (0.9 - 1)/0.25 = 0.7, rho = 0.7/0.9
    soft = F(0.9 * h, np.ones(50))
    assert np.allclose(level_ratio([one, soft], (0.25, 0.5), 1.0), 0.7 / 0.9)
    # halving: the straight line gives rho = -1, capped at |rho - 1| = 0.5 in its direction
    half = F(0.5 * h, np.ones(50))
    assert np.allclose(level_ratio([one, half], (0.25, 0.5), 1.0), 0.5)
    # where either level's coherence is low nothing is predicted
    noisy = F(0.9 * h, np.where(np.arange(50) < 25, 1.0, 0.5))
    assert np.allclose(level_ratio([one, noisy], (0.25, 0.5), 1.0)[30:], 1.0)


def _staged(**kw):
    return FailingTest(record="northridge-sylmar-090", pga_g=0.3,
                       plant="lab-specimen-yielding", config=IterateConfig(iterations=2),
                       pretest=PretestConfig(duration=30.0),
                       levels=parse_levels("50%,100%", final=True), **kw)


@pytest.fixture(scope="module")
def staged_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("levels") / "run.h5"
    Failing.sessions = 0
    return path, run_earthquake_test(_staged(), path)


def test_a_staged_run_plays_each_level_and_stores_them_apart(staged_run):
    path, run = staged_run
    assert [(it.index, it.level) for it in run.completed] == [(1, 0.5), (2, 0.5), (3, 1.0)]
    art = read_artifact(path, "iterate")
    assert art.schema_version == 2
    assert [e["level"] for e in art.attrs["iterations"]] == [0.5, 0.5, 1.0]
    levels = art.attrs["levels"]
    assert [lv["passes"] for lv in levels] == [[1, 2], [3]] and levels[1]["final"]
    assert art.attrs["best_pass"] == 3  # judged at the highest level only
    assert art.attrs["parameters"]["levels"] == {"fractions": [0.5, 1.0], "final": True}
    # each pass judged against its level: the 50 % passes reproduce half the record
    half = run.completed[1].response.channels["acceleration"]
    assert np.max(np.abs(half)) == pytest.approx(0.5 * np.max(np.abs(run.reference.data)),
                                                 rel=0.05)
    assert "specimen_state" in art.attrs


def test_a_staged_run_killed_in_its_final_level_resumes_there_identically(tmp_path,
                                                                          staged_run):
    _, whole = staged_run
    path = tmp_path / "run.h5"
    Failing.sessions = 0  # sessions: 1 pretest, 2-3 the 50 % passes, 4 the final
    with pytest.raises(BackendError, match="continue with --resume"):
        run_earthquake_test(_staged(fail_session=4, fail_frame=1), path)
    art = read_artifact(path, "iterate", allow_incomplete=True)
    assert [(e["level"], e["complete"]) for e in art.attrs["iterations"]] == [
        (0.5, True), (0.5, True), (1.0, False)]
    Failing.sessions = 0
    resumed = run_earthquake_test(_staged(), path, resume=True)
    a = resumed.completed[-1].response.channels["acceleration"]
    assert np.array_equal(a, whole.completed[-1].response.channels["acceleration"])
    with pytest.raises(InputError, match="levels"):
        other = dataclasses.replace(_staged(), levels=parse_levels("25%,100%", final=True))
        run_earthquake_test(other, path, resume=True)


def test_the_report_and_export_read_a_staged_artifact(staged_run, tmp_path):
    from shaketest.chain.iterate_artifact import achieved, stored_metrics

    path, run = staged_run
    art = read_artifact(path, "iterate")
    acc, _ = achieved(art)
    assert isinstance(acc, Trace) and acc.npts == run.reference.npts
    assert [m["iteration"] for m in stored_metrics(art)] == [1, 2, 3]


@pytest.mark.parametrize("levels", [["--levels", "150%"], ["--levels", "50%,25%"],
                                    ["--levels", "25%,50%", "--final"], ["--final"]])
def test_the_cli_refuses_bad_levels_in_one_line_before_anything_is_written(tmp_path, levels):
    import subprocess
    import sys

    out = tmp_path / "run.h5"
    done = subprocess.run([sys.executable, "-c", "import sys; from shaketest.cli.entry import "
                           "main; sys.argv[0] = 'shaketest'; sys.exit(main())", "iterate",
                           *levels, "--output", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 2, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:")
    assert "--levels" in lines[0] or "--final" in lines[0]
    assert not out.exists()
