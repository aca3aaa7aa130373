"""The white-noise pretest drive: level, spectrum, ramps, determinism, refusals, artifact."""

import numpy as np
import pytest
from lti_backend import LTIBackend
from scipy import signal

from shaketest.chain.identify import second_difference
from shaketest.chain.pretest import (
    PretestConfig,
    check_config,
    noise_drive,
    parse_level,
    pretest_artifact,
    run_pretest,
)
from shaketest.errors import InputError, LimitError
from shaketest.signals.units import MM, G

FS = 1000.0


def test_level_in_g_is_the_rms_of_the_second_derivative():
    cfg = PretestConfig(band=(0.5, 20.0), level=0.03, duration=30.0, seed=2)
    d = noise_drive(cfg, FS)
    nr = int(cfg.ramp_seconds() * FS)
    a = np.gradient(np.gradient(d.data, 1 / FS), 1 / FS)[nr:-nr]
    assert np.sqrt(np.mean(a ** 2)) == pytest.approx(0.03 * G, rel=1e-12)
    assert d.units == "m" and d.fs == FS and d.npts == 30000


def test_level_in_mm_is_the_drive_rms():
    cfg = PretestConfig(band=(0.5, 20.0), level=0.4, level_units="mm", duration=30.0)
    d = noise_drive(cfg, FS)
    nr = int(cfg.ramp_seconds() * FS)
    assert np.sqrt(np.mean(d.data[nr:-nr] ** 2)) == pytest.approx(0.4 * MM, rel=1e-12)


def test_ramps_start_and_end_at_rest():
    cfg = PretestConfig(band=(0.5, 20.0), duration=30.0)
    d = noise_drive(cfg, FS).data
    assert d[0] == 0.0 and abs(d[-1]) < 1e-12 * np.abs(d).max()
    v = np.diff(d) * FS
    assert abs(v[0]) < 1e-4 * np.abs(v).max() and abs(v[-1]) < 1e-4 * np.abs(v).max()


@pytest.mark.parametrize("white, quantity", [("acceleration", 2), ("displacement", 0)])
def test_spectrum_is_flat_in_band_for_the_chosen_quantity(white, quantity):
    cfg = PretestConfig(band=(1.0, 20.0), duration=120.0, white=white, seed=3)
    d = noise_drive(cfg, FS)
    x = second_difference(d).data if quantity == 2 else d.data
    f, p = signal.welch(x, fs=FS, nperseg=4096)
    band = p[(f >= 2) & (f <= 18)]
    assert band.max() / band.min() < 2.0            # flat within the Welch scatter
    stop = p[f >= 35].max()
    assert stop < 1e-6 * band.mean()                  # nothing above 1.5·hi


def test_same_seed_same_drive_other_seed_other_drive():
    cfg = PretestConfig(band=(0.5, 20.0), duration=20.0, seed=7)
    a, b = noise_drive(cfg, FS), noise_drive(cfg, FS)
    np.testing.assert_array_equal(a.data, b.data)
    c = noise_drive(PretestConfig(band=(0.5, 20.0), duration=20.0, seed=8), FS)
    assert not np.allclose(a.data, c.data)


@pytest.mark.parametrize("cfg, message", [
    (PretestConfig(band=(0.5, 400.0)), "upper edge 400 Hz needs a data rate above 1200"),
    (PretestConfig(band=(20.0, 5.0)), "0 < LO < HI"),
    (PretestConfig(band=(0.0, 5.0)), "0 < LO < HI"),
    (PretestConfig(band=(0.25, 20.0), duration=10.0), "too short"),
    (PretestConfig(white="pink"), "white="),
    (PretestConfig(level=-1.0), "positive level"),
])
def test_bad_configs_are_refused(cfg, message):
    with pytest.raises(InputError, match=message):
        check_config(cfg, FS)


def test_parse_level():
    assert parse_level("0.02") == (0.02, "g")
    assert parse_level("0.02g") == (0.02, "g")
    assert parse_level(" 0.5 mm") == (0.5, "mm")
    for bad in ("abc", "-1", "0", "1 m/s"):
        with pytest.raises(InputError, match="--level"):
            parse_level(bad)


def test_run_pretest_records_every_channel_and_builds_the_artifact():
    b = LTIBackend()
    with b:
        pt = run_pretest(b, PretestConfig(band=(0.5, 20.0), duration=12.0))
    assert set(pt.response.channels) == {"acceleration", "displacement", "velocity"}
    assert pt.response.npts == pt.drive.npts
    assert pt.levels["acceleration_rms_g"] == pytest.approx(0.02)
    art = pretest_artifact(pt, "lti")
    assert set(art.datasets) == {"drive", "response/acceleration", "response/displacement",
                                 "response/velocity"}
    assert art.datasets["response/acceleration"].units == "m/s^2"
    assert art.datasets["drive"].units == "m"
    assert art.attrs["fs"] == FS and art.attrs["parameters"]["band"] == [0.5, 20.0]
    assert art.attrs["table"]["limits"]["stroke"] == 0.05
    assert art.attrs["source"]["provenance"]["model"] == "fourth-order"


def test_a_drive_over_the_limits_is_refused_before_moving():
    b = LTIBackend()
    with b:
        with pytest.raises(LimitError, match="^pretest noise at 0.5 g RMS refused.*displacement"):
            run_pretest(b, PretestConfig(band=(0.5, 20.0), duration=12.0, level=0.5,
                                         fit_to_table=False))
        assert np.all(b.x == 0)
