"""Spectrum-compatible synthesis: the done-criterion (TRS within 0.9-1.3 x RRS at >= 98 % of
1/12-octave points 1.3-33 Hz, fitting the table), the table-limited case, seed records, the
duration rules and the motion file that --record reads."""

import json

import numpy as np
import pytest
from cli_helpers import run_cli
from scipy.signal import lsim

from shaketest.plant.paper import paper_limits, paper_moving_mass
from shaketest.safety.limits import TableLimits, require_within_limits
from shaketest.signals.records import read_record
from shaketest.signals.units import G
from shaketest.synthesis.compliance import spectrum_compliance
from shaketest.synthesis.rrs import RRS, ac156, ieee693, write_rrs
from shaketest.synthesis.synthesize import (
    DurationCheck,
    Envelope,
    envelope_for,
    synthesize,
)

PAPER_LIMITS, PAPER_MOVING_MASS = paper_limits(), paper_moving_mass()

#: a qualification table with the stroke and velocity AC156 at S_DS 1.5 g, z/h 1 needs
BIG = TableLimits(stroke=0.25, velocity=2.0, acceleration=6 * G, force=1e6)


@pytest.fixture(scope="module")
def ac156_big():
    return synthesize(ac156(1.5, 1.0), limits=BIG)


def _psa_lsim(acc, f, zeta=0.05):
    """Independent PSA: scipy's LTI solver of u'' + 2ζωu' + ω²u = -a."""
    w = 2 * np.pi * f
    _, u, _ = lsim(([-1.0], [1.0, 2 * zeta * w, w * w]), acc.data,
                   np.arange(acc.npts) * acc.dt, interp=True)
    return w * w * np.max(np.abs(u))


def _at_rest_at_both_ends(syn):
    d = syn.conditioned.displacement.data
    v = syn.conditioned.velocity.data
    peak = np.max(np.abs(d))
    assert abs(d[0]) < 1e-9 * peak and abs(d[-1]) < 1e-9 * peak
    assert abs(v[-1]) < 1e-9 * np.max(np.abs(v))


def test_ac156_motion_meets_the_rrs_on_a_table_with_the_stroke(ac156_big):
    syn = ac156_big
    c = syn.compliance
    assert c.frequencies.size == 57 and c.damping == 0.05
    assert c.share_within >= 0.98 and c.passed
    assert 0.9 <= c.ratio.min() and c.ratio.max() <= 1.3
    # independent: the TRS at the corners by scipy's LTI solver, against hand values of the RRS
    for f, rrs_g in ((1.3, 2.4), (8.3, 2.4), (33.0, 1.8)):
        assert 0.9 <= _psa_lsim(syn.motion, f) / (rrs_g * G) <= 1.3
    require_within_limits(syn.conditioned.displacement, BIG, PAPER_MOVING_MASS)
    _at_rest_at_both_ends(syn)
    assert not syn.conditioned.corner_raised
    assert syn.duration.passed and syn.duration.total == 30 and syn.duration.strong >= 20
    assert syn.duration.strong_measure == "D5-95" and syn.duration.plateau > 20
    # it needs more than the paper's table has: 90 % of ±50 mm and 0.6 m/s
    assert syn.conditioned.pgd > 0.9 * PAPER_LIMITS.stroke
    assert syn.conditioned.pgv > 0.9 * PAPER_LIMITS.velocity


def test_ac156_motion_on_the_paper_table_is_limited_by_its_stroke_and_velocity(tmp_path, capsys):
    rrs = ac156(1.5, 1.0)
    # spectral displacement at 1.3 Hz: 2.4 g / (2π 1.3 Hz)² = 353 mm, seven times the stroke
    assert rrs.at([1.3])[0] / (2 * np.pi * 1.3) ** 2 == pytest.approx(0.3528, abs=1e-4)
    path = write_rrs(rrs, tmp_path / "rrs.csv")
    out = tmp_path / "reduced.csv"
    code, stdout, err = run_cli(["synthesize", "--rrs", path, "--output", out,
                                 "--allow-reduced", "--json"], capsys)
    assert code == 0 and "cannot hold this RRS" in err
    res = json.loads(stdout)
    c, cond = res["compliance"], res["conditioned"]
    assert not c["passed"] and c["share_within"] < 0.98
    assert cond["corner_raised"] and cond["highpass_corner_hz"] > 1.0
    assert 1.3 < c["compliant_from_hz"] < 2.5  # the table's reduced low-frequency point
    assert all(f < c["compliant_from_hz"] for f in c["failing_hz"])
    motion = read_record(out)
    require_within_limits(_drive(motion), PAPER_LIMITS, PAPER_MOVING_MASS)


def _drive(motion):
    """The displacement (m) the file's acceleration describes, as the table fit integrates it."""
    from shaketest.signals.trace import Trace

    v = np.cumsum(motion.data) * motion.dt
    d = np.concatenate([[0.0], np.cumsum(v[:-1]) * motion.dt])
    return Trace(d, motion.fs, "m", "drive")


def test_synthesize_refuses_a_table_limited_motion_without_allow_reduced(tmp_path, capsys):
    path = write_rrs(ac156(1.5, 1.0), tmp_path / "rrs.csv")
    out = tmp_path / "motion.csv"
    code, _, err = run_cli(["synthesize", "--rrs", path, "--duration", 12, "--strong", 6,
                            "--output", out], capsys)
    assert code == 2 and not out.exists()
    line = err.strip()
    assert len(line.splitlines()) == 1 and "--plant paper" in line
    assert "compliant only from" in line and "--allow-reduced" in line


def test_user_rrs_file_motion_meets_it_on_the_paper_table(tmp_path, capsys):
    user = tmp_path / "user.csv"
    user.write_text("# required response spectrum: a user's floor spectrum\n# damping: 0.05\n"
                    "frequency [Hz],psa [g]\n1.3,0.5\n3,1.5\n6,2.0\n12,2.0\n33,0.8\n")
    out = tmp_path / "motion.csv"
    code, stdout, _ = run_cli(["synthesize", "--rrs", user, "--output", out, "--json"], capsys)
    assert code == 0
    res = json.loads(stdout)
    assert res["compliance"]["passed"] and res["compliance"]["share_within"] >= 0.98
    motion = read_record(out)  # what --record reads
    assert motion.fs == 1000.0 and motion.meta["original_units"] == "g"
    rrs = RRS(np.array([1.3, 3, 6, 12, 33.0]), np.array([0.5, 1.5, 2.0, 2.0, 0.8]) * G, 0.05,
              "user")
    again = spectrum_compliance(motion, rrs)  # judged again from the file
    assert again.share_within >= 0.98
    assert again.ratio.min() >= 0.9 and again.ratio.max() <= 1.3
    require_within_limits(_drive(motion), PAPER_LIMITS, PAPER_MOVING_MASS)
    assert abs(np.sum(motion.data) * motion.dt) < 1e-4  # final velocity zero (m/s)


def test_seed_record_is_matched_keeping_its_own_strong_motion():
    syn = synthesize(ac156(1.5, 1.0), seed_record="elcentro", limits=BIG)
    assert syn.compliance.share_within >= 0.98
    assert syn.duration.strong_measure == "D5-95" and syn.duration.strong >= 20
    assert "elcentro" in syn.notes[0]
    _at_rest_at_both_ends(syn)


def test_envelope_and_duration_rules():
    env = Envelope(3.0, 20.0, 7.0)
    e = env(np.array([0.0, 1.5, 3.0, 13.0, 23.0, 30.0]))
    np.testing.assert_allclose(e, [0, 0.25, 1, 1, 1, np.exp(-4)])
    solved = envelope_for(30, 20)  # the plateau that gives the D5-95 asked for, plus margin
    assert solved.total == pytest.approx(30) and solved.strong > 20
    assert not DurationCheck(25, 21, 24).passed  # total short
    assert not DurationCheck(30, 19.2, 28, plateau=20.0).passed  # D5-95 short
    assert DurationCheck(30, 20.2, 28).passed


def test_ac156_scaled_to_what_the_paper_table_holds_meets_it():
    syn = synthesize(ac156(0.9, 1.0))  # the README's example: S_DS 0.9 g, z/h 1, seed 0
    assert syn.compliance.passed and syn.compliance.within.all()
    assert not syn.conditioned.corner_raised
    require_within_limits(syn.conditioned.displacement, PAPER_LIMITS, PAPER_MOVING_MASS)


def test_ieee693_high_level_motion_meets_it_at_two_percent_on_the_paper_table():
    syn = synthesize(ieee693("high", 0.02, low=1.0))
    c = syn.compliance
    assert c.damping == 0.02 and c.frequencies[0] == 1.3 and c.frequencies[-1] == 33.0
    assert c.passed
    require_within_limits(syn.conditioned.displacement, PAPER_LIMITS, PAPER_MOVING_MASS)


def test_synthesize_refuses_an_rrs_starting_below_the_matchable_band():
    from shaketest.errors import InputError

    with pytest.raises(InputError, match="--low 1"):
        synthesize(ieee693("high", 0.02))  # from 0.3 Hz


def test_a_motion_no_table_fit_holds_names_a_fix_synthesize_has(tmp_path, capsys):
    """synthesize has no --pga (its PGA is the RRS's): the refusal names the RRS and the table."""
    rrs = tmp_path / "huge.csv"
    rrs.write_text("# damping: 0.05\nfrequency [Hz],psa [g]\n1.3,30\n33,30\n")
    code, _, err = run_cli(["synthesize", "--rrs", rrs, "--output", tmp_path / "m.csv"], capsys)
    assert code == 2 and "exceeds the table's 6 g acceleration limit" in err
    assert "--pga" not in err and "lower the RRS" in err
    assert not (tmp_path / "m.csv").exists()
