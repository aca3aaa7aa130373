"""The noise-floor split of the first full-level run (shaketest/bench/yielding_floor.py): the
noiseless plant, the in-band error and the best per-frequency factor, against closed forms and
the metrics' own estimator."""

from __future__ import annotations

import numpy as np

from shaketest.backends.sim_pack import plant_vector
from shaketest.bench import yielding_floor as F
from shaketest.plant import kernel as K
from shaketest.plant.presets import load_preset
from shaketest.signals.band_metrics import band_limited, band_metrics, noise_in_band

FS = 1000.0
BAND = (0.5, 20.0)
NOISE_SLOTS = [K.P_NY, K.P_NV, K.P_NP, K.P_NA]


def _reference(seconds=60.0, seed=3):
    """Band-limited white noise, a bin of the factor's 1 s grid inside each edge of BAND (the
    factor is interpolated towards 1 over the edge bins, as the correction's is)."""
    rng = np.random.default_rng(seed)
    return band_limited(rng.standard_normal(int(seconds * FS)), FS, 1.5, 18.5)


def test_quiet_plant_only_silences_the_sensors(tmp_path):
    original = load_preset("lab-specimen-yielding")
    quiet = load_preset(F.quiet_plant("lab-specimen-yielding", tmp_path))
    a, b = plant_vector(original), plant_vector(quiet)
    assert np.all(a[NOISE_SLOTS] > 0)  # lab declares noise on every sensor
    assert np.all(b[NOISE_SLOTS] == 0)
    rest = np.ones(a.size, dtype=bool)
    rest[NOISE_SLOTS] = False
    np.testing.assert_array_equal(a[rest], b[rest])
    assert quiet.hysteresis == original.hysteresis


def test_quiet_plant_of_a_plant_file(tmp_path):
    src = tmp_path / "spec.toml"
    src.write_text('base = "lab-specimen-yielding"\ndescription = "x"\n[payload]\n'
                   'specimen_mass = 180.0\n')
    (tmp_path / "out").mkdir()
    quiet = load_preset(F.quiet_plant(str(src), tmp_path / "out"))
    assert quiet.payload.specimen_mass == 180.0
    assert quiet.sensors.acceleration_noise == 0.0


def test_inband_error_is_the_metrics_own():
    r = _reference()
    y = r + 0.05 * np.random.default_rng(4).standard_normal(r.size)
    e, r_rms = F.inband_error(y, r, FS, BAND)
    expected = band_metrics(r, y, FS, BAND).inband_rms_error
    assert abs(np.sqrt(np.mean(e * e)) / r_rms - expected) < 1e-12 * expected


def test_best_factor_undoes_a_linear_table():
    """A table that plays 0.8 × the reference 5 ms late: the fitted factor gives it back."""
    r = _reference()
    f = np.fft.rfftfreq(r.size, 1 / FS)
    y = np.fft.irfft(np.fft.rfft(r) * 0.8 * np.exp(-2j * np.pi * f * 0.005), r.size)
    e0, r_rms = F.inband_error(y, r, FS, BAND)
    e1, _ = F.inband_error(F.best_factor_fit(y, r, FS, BAND), r, FS, BAND)
    assert np.sqrt(np.mean(e0 * e0)) / r_rms > 0.2
    assert np.sqrt(np.mean(e1 * e1)) / r_rms < 0.01


def test_best_factor_leaves_the_noise():
    """White noise on the response is not a function of the drive: the fit leaves it, at the
    closed-form share of the band (signals/noise_floor.py)."""
    r = _reference()
    sigma = 0.2 * np.std(r)
    y = r + sigma * np.random.default_rng(5).standard_normal(r.size)
    e, r_rms = F.inband_error(F.best_factor_fit(y, r, FS, BAND), r, FS, BAND)
    floor = noise_in_band(sigma, FS, *BAND) / r_rms
    assert abs(np.sqrt(np.mean(e * e)) / r_rms / floor - 1.0) < 0.1


def test_the_bench_section_passes_its_cases_and_prints_the_table(monkeypatch):
    """`shaketest bench --only yielding-floor --cases 2` asks for two report cases and prints
    the rows' table (the plays themselves are the benchmark's, minutes a case)."""
    from typer.testing import CliRunner

    from shaketest.cli.main import app

    asked = {}
    row = {"case": "elcentro SDOF", "sensor_floor": 0.0048, "noisy": 0.0134,
           "other_seed": 0.0136, "noise_part": 0.0049, "noise_part_two_seeds": 0.0048,
           "quiet": 0.0126, "staged_quiet": 0.0086, "drive_noise_part": 0.0097,
           "oracle_quiet": 0.0039, "oracle_noisy": 0.0062, "best_factor_noisy": 0.0118,
           "online": 0.0134, "online_ratio_bound": 1.24}

    def fake_run(which="report", cases=None, controller="backstepping", staged_quiet=True,
                 on_case=None):
        asked.update(which=which, cases=cases)
        return {"set": which, "controller": controller, "rows": [row]}

    monkeypatch.setattr(F, "run", fake_run)
    out = CliRunner().invoke(app, ["bench", "--only", "yielding-floor", "--cases", "2"])
    assert out.exit_code == 0, out.output
    assert asked == {"which": "report", "cases": 2}
    assert "| elcentro SDOF | 0.48 % | 1.34 % | 1.36 % | 0.49 % / 0.48 % | 1.26 % | 0.86 % | " \
           "0.97 % | 0.39 % / 0.62 % | 1.18 % | 1.34 % | 1.24 |" in out.output
