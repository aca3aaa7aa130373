"""The verdict of a multi-axis run (shaketest.report.axes_verdict, shaketest.signals.axes_criteria):
constructed ``iterate-mimo`` artifacts whose interplay is known (a force fight, a rotation, a
coupled undriven axis, a correlated pair written in) fail ``report --strict`` and the campaign
summary's verdict on exactly that criterion, and the figures are those of numpy and scipy."""

import json

import numpy as np
import pytest
from axes_helpers import elcentro_xy, write_axes_iterate
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact, write_artifact
from shaketest.campaign.summary import mimo_verdict_columns
from shaketest.report.axes_verdict import mimo_verdict
from shaketest.signals.criteria import resolve_spec


def _achieved(ref, seed=3, level=0.003):
    rng = np.random.default_rng(seed)
    return ref + level * np.std(ref) * rng.standard_normal(ref.shape)


def _artifact(path, ref, fs, axes=("x", "y"), **stored):
    write_axes_iterate(path, ref, fs, [_achieved(ref)], axes=axes)
    art = read_artifact(path, "iterate-mimo")
    art.attrs["metrics"][-1].update(stored)
    write_artifact(path, art)
    return read_artifact(path, "iterate-mimo")


def _strict(tmp_path, capsys, path, *extra):
    code, out, _ = run_cli(["report", str(path), "--output", str(tmp_path / path.stem),
                            "--format", "html", "--json", "--strict", *extra], capsys)
    res = json.loads(out)
    return code, res, {c["name"]: c for c in res["runs"][0]["verdict"]["criteria"]}


@pytest.fixture(scope="module")
def pair():
    return elcentro_xy(30.0)


def test_an_injected_force_fight_fails_strict_and_the_summary(tmp_path, capsys, pair):
    ref, fs = pair
    ok = _artifact(tmp_path / "ok.h5", ref, fs, force_fight_peak_fraction_of_rated=0.004)
    code, res, crit = _strict(tmp_path, capsys, tmp_path / "ok.h5")
    assert code == 0 and res["failures"] == [], res["failures"]
    assert crit["force_fight"]["passed"] and crit["force_fight"]["threshold"] == 0.05
    bad = _artifact(tmp_path / "fight.h5", ref, fs, force_fight_peak_fraction_of_rated=0.074)
    code, res, crit = _strict(tmp_path, capsys, tmp_path / "fight.h5")
    assert code == 1 and not crit["force_fight"]["passed"]
    assert [n for n, c in crit.items() if not c["passed"]] == ["force_fight"]
    assert "force_fight 7.4 % > 5 %" in res["failures"][0]
    # the campaign summary's verdict is the same judge's
    spec = resolve_spec()
    assert mimo_verdict_columns(ok, spec)["acceptance"] == "PASS"
    cols = mimo_verdict_columns(bad, spec)
    assert cols["acceptance"] == "FAIL" and cols["accept_force_fight"] == "FAIL"
    assert mimo_verdict_columns(bad, resolve_spec({"force_fight": 0.08}))["acceptance"] == "PASS"
    code, _, _ = _strict(tmp_path, capsys, tmp_path / "fight.h5", "--accept", "force_fight=0.08")
    assert code == 0


def test_a_rotation_past_its_share_of_the_limit_fails(tmp_path, pair):
    ref, fs = pair
    art = _artifact(tmp_path / "rot.h5", ref, fs, rotation_peak_fraction_of_limit={
        "roll": 0.004, "pitch": 0.013, "yaw": 0.002})
    v = mimo_verdict(art, resolve_spec())
    assert [c.name for c in v.failing] == ["rotation(pitch)"]
    assert {c.name: c.value for c in v.criteria}["rotation(roll)"] == 0.004


def test_a_correlated_pair_fails_on_its_correlation_as_numpy_computes_it(tmp_path, pair):
    """y = x·0.6 + El Centro 270·0.8: |ρ| well above 0.3 between the achieved axes."""
    ref, fs = pair
    mixed = np.column_stack([ref[:, 0], 0.6 * ref[:, 0] + 0.8 * ref[:, 1]])
    art = _artifact(tmp_path / "mixed.h5", mixed, fs)
    v = mimo_verdict(art, resolve_spec())
    got = {c.name: c for c in v.criteria}
    ach = art.array("passes/1/acceleration")
    assert got["axes_correlation(x-y)"].value == pytest.approx(
        abs(np.corrcoef(ach[:, 0], ach[:, 1])[0, 1]), rel=1e-12)
    assert got["axes_correlation(x-y)"].value > 0.3 and not got["axes_correlation(x-y)"].passed
    # El Centro as recorded: ρ ≈ −0.12, independent
    v = mimo_verdict(_artifact(tmp_path / "own.h5", ref, fs), resolve_spec())
    assert {c.name: c.passed for c in v.criteria}["axes_correlation(x-y)"]


def test_an_undriven_axis_moving_with_the_driven_one_is_coupling(tmp_path, pair):
    """x driven, y undriven but moving 8 % of x (in band): coupling(y) = 8 % > 5 %."""
    ref, fs = pair
    one = np.column_stack([ref[:, 0], np.zeros(ref.shape[0])])
    write_axes_iterate(tmp_path / "x.h5", one, fs, [np.column_stack(
        [ref[:, 0], 0.08 * ref[:, 0]])])
    art = read_artifact(tmp_path / "x.h5", "iterate-mimo")
    got = {c.name: c for c in mimo_verdict(art, resolve_spec()).criteria}
    assert got["coupling(y)"].value == pytest.approx(0.08, rel=1e-9)
    assert not got["coupling(y)"].passed
    assert not any(n.startswith("axes_") for n in got)  # one driven axis: no pair
