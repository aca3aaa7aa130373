"""What the stroke fit changes in a record is printed, stored and judged: beyond the tolerance
(defaults.CONDITIONING_SPECTRUM_TOLERANCE) the run is refused before anything is played unless
the user accepts it, and the TRS is then also judged against the record as given."""

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.backends.interface import Response
from shaketest.backends.sim import SimBackend
from shaketest.chain.conditioning import condition_record
from shaketest.chain.iterate import IterateConfig, IterationRun, iteration_metrics
from shaketest.chain.record_checks import judge_conditioning
from shaketest.defaults import CONDITIONING_SPECTRUM_TOLERANCE, SPECTRUM_TOLERANCE
from shaketest.errors import InputError


def _conditioned(pga_g: float):
    info = SimBackend("paper", "backstepping").info
    return condition_record("elcentro", pga_g, (0.25, 20.0), info.fs, info.limits,
                            info.moving_mass, info.friction_force)


@pytest.fixture(scope="module")
def at_2g():
    return _conditioned(2.0)


def test_elcentro_at_2g_is_refused_before_anything_is_played(at_2g, tmp_path, capsys):
    assert at_2g.band[0] == pytest.approx(3.58, abs=0.01)
    assert at_2g.spectrum_change == pytest.approx(0.978, abs=0.001)
    with pytest.raises(InputError, match=r"from 0.25 Hz to 3.58 Hz .* by 97.8 %, more than the "
                                         r"10 % tolerance"):
        judge_conditioning(at_2g, accepted=False)
    code, _, err = run_cli(["iterate", "--record", "elcentro", "--pga", "2", "--iterations", "1",
                            "--output", tmp_path / "run.h5"], capsys)
    assert code == 2
    assert err.strip().splitlines()[-1].startswith("error: record 'elcentro' at 2 g: fitting")
    assert "--accept-conditioning" in err
    assert not (tmp_path / "run.h5").exists()


def test_a_change_of_18_percent_is_refused_and_one_of_5_percent_is_warned_of():
    moderate = _conditioned(0.5)  # the corner goes to 0.81 Hz
    assert moderate.spectrum_change == pytest.approx(0.186, abs=0.001)
    assert not moderate.within_tolerance
    with pytest.raises(InputError, match="by 18.6 %"):
        judge_conditioning(moderate, accepted=False)
    small = _conditioned(0.26)  # the paper's level: the corner goes to 0.40 Hz
    assert small.spectrum_change == pytest.approx(0.053, abs=0.001)
    line = judge_conditioning(small, accepted=False)
    assert line.endswith("by 5.3 % (within the 10 % tolerance)")
    judged = small.as_dict()["judgement"]
    assert judged["within_tolerance"] and not judged["accepted_by_user"]
    assert judged["spectrum_tolerance_fraction"] == CONDITIONING_SPECTRUM_TOLERANCE


def test_accepting_stores_it_and_nothing_changed_stores_nothing(at_2g):
    assert "accepted with --accept-conditioning" in judge_conditioning(at_2g, accepted=True)
    judged = at_2g.as_dict(accepted=True)["judgement"]
    assert judged["accepted_by_user"] and not judged["within_tolerance"]
    assert len(judged["given_psa_m_per_s2"]) == len(judged["given_psa_frequency_hz"]) == 40
    unchanged = _conditioned(0.05)
    assert not unchanged.corner_raised and "judgement" not in unchanged.as_dict()
    assert judge_conditioning(unchanged, accepted=False) is None


def test_the_trs_of_a_perfect_reproduction_of_the_changed_record_fails_against_the_record_as_given(
        at_2g):
    """Achieved = the conditioned reference: its TRS against the record as given is the
    conditioning's own spectrum ratio (the same oscillators), far outside −10/+30 %."""
    cond = at_2g.as_dict(accepted=True)
    reference = at_2g.acceleration.with_data(at_2g.acceleration.data, name="reference",
                                             meta={**at_2g.acceleration.meta,
                                                   "conditioning": cond})
    run = IterationRun(reference, at_2g.displacement, None, IterateConfig())
    achieved = Response({"acceleration": at_2g.acceleration.data.copy(),
                         "displacement": at_2g.displacement.data.copy()},
                        at_2g.acceleration.fs, {"acceleration": "m/s^2", "displacement": "m"})
    m = iteration_metrics(run, achieved)
    assert m.trs_given == pytest.approx((at_2g.spectrum_ratio_min, at_2g.spectrum_ratio_max),
                                        rel=1e-9)
    assert m.trs_rrs_min == pytest.approx(1.0) and m.trs_rrs_max == pytest.approx(1.0)
    assert not m.trs_given_passed and not m.passed
    assert m.as_dict()["trs_given"]["tolerance"] == list(SPECTRUM_TOLERANCE)
    plain = iteration_metrics(IterationRun(at_2g.acceleration, at_2g.displacement, None,
                                           IterateConfig()), achieved)
    assert plain.trs_given is None and "trs_given" not in plain.as_dict()
    assert np.isfinite(m.trs_given).all()


def test_a_multi_axis_run_judges_each_axis_and_takes_no_acceptance(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(["iterate", "--plant", "biaxial", "--record", "elcentro", "--pga", "2",
                            "--iterations", "1", "--output", out], capsys)
    assert code == 2
    assert "record 'elcentro on x' at 2 g" in err and "by 97.8 %" in err
    assert "a multi-axis run takes no --accept-conditioning" in err
    code, _, err = run_cli(["iterate", "--plant", "biaxial", "--record", "elcentro", "--pga", "2",
                            "--accept-conditioning", "--output", out], capsys)
    assert code == 2 and "--accept-conditioning is not available on a multi-axis plant" in err
    assert not out.exists()


def test_the_first_drive_is_judged_the_same_way(tmp_path, capsys):
    from shaketest.artifacts import read_artifact, write_artifact
    from shaketest.chain.impedance_artifact import identify_pretest
    from shaketest.chain.inverse_artifact import invert_impedance
    from shaketest.chain.pretest import PretestConfig, pretest_stage

    pretest_stage(PretestConfig(duration=20.0, band=(0.5, 20.0)), "sim", "paper", "pid", 0,
                  output=tmp_path / "pretest.h5")
    write_artifact(tmp_path / "impedance.h5", identify_pretest(tmp_path / "pretest.h5")[1])
    write_artifact(tmp_path / "inverse.h5", invert_impedance(tmp_path / "impedance.h5")[2])
    args = ["drive", "--record", "elcentro", "--pga", "2", "--inverse", tmp_path / "inverse.h5",
            "--output", tmp_path / "drive.h5"]
    code, _, err = run_cli(args, capsys)
    assert code == 2 and "more than the 10 % tolerance" in err
    assert not (tmp_path / "drive.h5").exists()
    code, _, err = run_cli([*args, "--accept-conditioning"], capsys)
    assert code == 0, err
    assert "warning: record 'elcentro' at 2 g" in err and "accepted" in err
    judged = read_artifact(tmp_path / "drive.h5", "drive").attrs["parameters"]["conditioning"]
    assert judged["judgement"]["accepted_by_user"]
