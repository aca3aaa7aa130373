"""The drive update's convergence: --until, the stall stop, the noise-aware correction."""

from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact
from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
from shaketest.chain.iterate import IterateConfig, double_integral
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

FS = 1000.0


def test_until_stops_once_the_in_band_error_is_reached(tmp_path):
    """Paper table, 20 s record: the passes stop at the first one within 2 % in band."""
    cfg = IterateConfig(iterations=5, until=0.02)
    run = run_earthquake_test(EarthquakeTest(record="northridge-sylmar-090", pga_g=0.1,
                                             config=cfg), tmp_path / "r.h5")
    errors = [it.metrics.bands.inband_rms_error for it in run.completed]
    assert errors[-1] <= 0.02 and all(e > 0.02 for e in errors[:-1])
    assert len(errors) < 5 and run.stop_reason.startswith("converged")
    art = read_artifact(tmp_path / "r.h5", "iterate")
    assert art.status == "complete" and art.attrs["stop_reason"] == run.stop_reason
    assert art.attrs["final_metrics"]["inband_rms_error_fraction"] == pytest.approx(errors[-1])


def test_stall_stop_can_be_switched_off():
    """The same errors stop a run that stops on stall, not one that does not (two passes in
    a row without improvement: one is not a trend)."""
    from shaketest.chain.update import stop_reason

    errors = [0.05, 0.0499, 0.0498]
    assert stop_reason(errors[:2], None, 5) is None
    assert stop_reason(errors, None, 5).startswith("stalled")
    assert stop_reason(errors, None, 5, stall=False) is None
    assert stop_reason(errors, None, 3, stall=False).startswith("done")
    assert IterateConfig().stop_on_stall is True


def test_until_must_be_a_percentage(capsys):
    with pytest.raises(InputError, match="--until"):
        IterateConfig(until=1.5).check(Trace(np.zeros(100_000), FS, "m/s^2"))
    code, _, err = run_cli(["iterate", "--until", "150", "--output", "x.h5"], capsys)
    assert code == 2 and "--until" in err


def test_noise_aware_update_does_not_feed_noise_back():
    """A measured error that is pure declared noise barely moves the drive; one far above the
    noise is corrected as before (to within 1 %)."""
    n, sigma = int(40 * FS), 0.01
    rng = np.random.default_rng(5)
    noise = Trace(sigma * rng.standard_normal(n), FS, "m/s^2")
    blind = double_integral(noise, (0.25, 20.0)).data
    aware = double_integral(noise, (0.25, 20.0), sigma).data
    assert np.std(aware) < 0.3 * np.std(blind)
    t = np.arange(n) / FS
    big = Trace(noise.data + 50 * sigma * np.sin(2 * np.pi * 2.0 * t), FS, "m/s^2")
    a = double_integral(big, (0.25, 20.0), sigma).data
    b = double_integral(big, (0.25, 20.0)).data
    assert np.std(a - b) < 0.01 * np.std(b)


def test_noisy_table_resumes_identically_with_new_noise_every_pass(tmp_path):
    """On lab (sensor noise), pass k sees noise seeded seed + k: a run cut in pass 2 and
    resumed ends bit for bit like the uninterrupted run, and the two passes' noise differ."""
    from dataclasses import replace

    from test_iterate import Failing, FailingTest

    from shaketest.errors import BackendError

    cfg = IterateConfig(iterations=2, stop_on_stall=False)
    test = FailingTest(record="northridge-sylmar-090", pga_g=0.1, plant="lab", config=cfg,
                       fail_session=-1)
    Failing.sessions = 0
    whole = run_earthquake_test(test, tmp_path / "whole.h5")
    Failing.sessions = 0
    with pytest.raises(BackendError):
        run_earthquake_test(replace(test, fail_session=3, fail_frame=1), tmp_path / "cut.h5")
    Failing.sessions = 0
    resumed = run_earthquake_test(test, tmp_path / "cut.h5", resume=True)
    for a, b in zip(whole.completed, resumed.completed, strict=True):
        assert np.array_equal(a.response.channels["acceleration"],
                              b.response.channels["acceleration"])
    # at rest the measured acceleration is the noise: new in every pass, repeated per pass
    from types import SimpleNamespace

    from shaketest.chain.earthquake import pass_backend

    plain = EarthquakeTest(plant="lab")

    def rest(n_done):
        with pass_backend(plain, SimpleNamespace(completed=[None] * n_done)) as b:
            return b.play(np.zeros(500)).channels["acceleration"]

    assert np.array_equal(rest(1), rest(1)) and not np.array_equal(rest(0), rest(1))


def test_campaign_acceptance_needs_out_of_band_and_spectrum():
    from shaketest.campaign.summary import acceptance

    good = {"out_of_band_passed": True, "trs_rrs_ratio_min": 0.95, "trs_rrs_ratio_max": 1.1}
    assert acceptance(good) == "PASS"
    assert acceptance(dict(good, out_of_band_passed=False)) == "FAIL"
    assert acceptance(dict(good, trs_rrs_ratio_min=0.85)) == "FAIL"
    assert acceptance(dict(good, trs_rrs_ratio_max=1.35)) == "FAIL"
    assert acceptance({"trs_rrs_ratio_min": 1.0, "trs_rrs_ratio_max": 1.0}) == ""


def test_robustness_table_aggregates_rows():
    from shaketest.bench.robustness import table

    def row(plant, ctrl, rec, err, ok, scale=1.0):
        return {"kind": "iterate", "status": "done", "plant": plant, "controller": ctrl,
                "record": rec, "friction_scale": scale, "inband_rms_error_fraction": err,
                "correlation": 0.99, "out_of_band_error_g": 1e-3,
                "high_band_noise_ratio": 1.5, "wall_s": 10.0,
                "acceptance": "PASS" if ok else "FAIL"}

    rows = [row("lab", "pid", "a", 0.02, True), row("lab", "pid", "b", 0.04, False),
            row("lab", "backstepping", "a", 0.01, True),
            row("lab", "backstepping", "b", 0.05, True),
            row("lab", "pid", "a", 0.03, True, scale=2.0),
            {"kind": "iterate", "status": "failed", "plant": "lab", "controller": "tvc",
             "record": "a", "friction_scale": 1.0}]
    out, totals = table(rows)
    by = {(r[0], r[1]): r for r in out}
    assert by[("lab", "pid")][2:7] == ["2", "0", "50 %", "3.00 %", "4.00 %"]
    assert by[("lab friction ×2", "pid")][2] == "1"
    assert by[("lab", "tvc")][2:6] == ["1", "1", "0 %", "—"]
    assert totals["runs"] == 6 and totals["failed"] == 1 and totals["passing"] == 4
    assert totals["wall_s"] == 50.0
    assert totals["bs_vs_pid_cases"] == 2 and totals["bs_at_least_pid"] == 1


def test_artifact_from_before_the_stop_options_still_resumes(tmp_path):
    """A stored config without ``until``/``stop_on_stall`` is read with their defaults."""
    from shaketest.artifacts import write_artifact

    test = EarthquakeTest(record="northridge-sylmar-090", pga_g=0.1,
                          config=IterateConfig(iterations=1))
    path = tmp_path / "r.h5"
    run_earthquake_test(test, path)
    art = read_artifact(path, "iterate")
    for key in ("until", "stop_on_stall"):
        del art.attrs["parameters"]["config"][key]
    write_artifact(path, art)
    resumed = run_earthquake_test(test, path, resume=True)
    assert [it.index for it in resumed.completed] == [1]
    with pytest.raises(InputError, match="config"):
        run_earthquake_test(EarthquakeTest(record="northridge-sylmar-090", pga_g=0.1,
                                           config=IterateConfig(iterations=1, until=0.01)),
                            path, resume=True)
