"""The drive update's convergence: --until, the stall stop, the noise-aware correction."""

from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact
from shaketest.earthquake import EarthquakeTest, run_earthquake_test
from shaketest.errors import InputError
from shaketest.iterate import IterateConfig, double_integral
from shaketest.trace import Trace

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
    """The same errors stop a run that stops on stall, not one that does not."""
    from shaketest.update import stop_reason

    errors = [0.05, 0.0499]
    assert stop_reason(errors, None, 5).startswith("stalled")
    cfg = IterateConfig(stop_on_stall=False)
    assert cfg.stop_on_stall is False and IterateConfig().stop_on_stall is True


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
