"""Plans that fit the table, and resonant specimens that stay safe (docs/safety.md).

Tables: ``SMALL`` (±25 mm, 60 kg platen, 40 kg specimen at 12 Hz, 1.5 %) is the table the
amplitude control was tuned on; ``HELD_A`` (9.3 Hz, 1 %, 80 kg on 100 kg) and ``HELD_B``
(25 Hz, 2 %, 100 kg on 50 kg, ±30 mm), the issue's two specimens, were held out from the first
version of it and looked at while the one-sided loops were tuned (docs/qualification-sweep.md
§3a): the held-out cases of those are `shaketest bench --only amplitude`'s family seeds.
"""

import numpy as np
import pytest

from shaketest.backends.sim import SimBackend
from shaketest.bench import amplitude as amplitude_bench
from shaketest.chain.amplitude import OvershootGuard, cycle_fundamentals, feedforward_gain
from shaketest.chain.pretest import PretestConfig, fitted_config, noise_drive, run_pretest
from shaketest.chain.sine import SineSpec, run_sine
from shaketest.defaults import STROKE_MARGIN
from shaketest.errors import BackendError, LimitError, PresetError
from shaketest.plant.presets import load_preset
from shaketest.safety.fit import fit_scale
from shaketest.safety.limits import Specimen, TableLimits, drive_exceedances
from shaketest.safety.specimen import predict_specimen
from shaketest.signals.trace import Trace
from shaketest.signals.units import G
from shaketest.sinetests.beat import BeatSpec, run_beat
from shaketest.sinetests.sweep import SweepSpec
from shaketest.sinetests.sweep_result import run_sweep

# the issue's tables, as the amplitude benchmark plays them (a 12 Hz specimen on a short
# stroke; 9.3 Hz / 1 %; 25 Hz / 2 %)
SMALL, HELD_A, HELD_B = amplitude_bench.SMALL, amplitude_bench.ISSUE_A, amplitude_bench.ISSUE_B


def _plant(tmp_path, text, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return str(path)


# --- item 4: levels that fit the table ---------------------------------------------------------

def test_fit_scale_is_the_closed_form_of_a_sine():
    fs, d, f = 1000.0, 0.04, 1.0
    t = np.arange(int(4 * fs)) / fs
    drive = Trace(d * np.sin(2 * np.pi * f * t) * np.sin(np.pi * t / t[-1]) ** 2, fs, "m")
    peak = np.max(np.abs(drive.data))
    limits = TableLimits(0.025, 10.0, 1e3, 1e9)
    fit = fit_scale(drive, limits, 100.0, 0.0, STROKE_MARGIN, "test")
    assert fit.limiting == "displacement"
    assert fit.scale == pytest.approx(STROKE_MARGIN * 0.025 / peak, rel=2e-3)
    # force: friction does not scale, so scale = (m F_lim - F_fr)/(F_peak - F_fr)
    acc_peak = np.max(np.abs(np.gradient(np.gradient(drive.data, 1 / fs), 1 / fs)))
    fit = fit_scale(drive, TableLimits(1.0, 10.0, 1e3, 200.0), 100.0, 100.0, 0.9, "test")
    assert fit.limiting == "force"
    assert fit.scale == pytest.approx((0.9 * 200 - 100) / (100 * acc_peak), rel=5e-3)
    assert not drive_exceedances(drive.with_data(drive.data * fit.scale),
                                 TableLimits(1.0, 10.0, 1e3, 0.9 * 200.0 * 1.002), 100.0, 100.0)
    with pytest.raises(LimitError, match="test refused: the friction"):
        fit_scale(drive, TableLimits(1.0, 10.0, 1e3, 50.0), 100.0, 100.0, 0.9, "test")


def test_pretest_level_is_lowered_on_a_small_table_and_kept_where_it_fits(tmp_path):
    small = SimBackend(_plant(tmp_path, SMALL, "small"))
    config, fitted = fitted_config(PretestConfig(), small.info)
    assert fitted["level_fitted_by"] == "displacement" and fitted["level_fitted_from"] == 0.02
    assert 0.015 < config.level < 0.02
    peak = np.max(np.abs(noise_drive(config, small.info.fs).data))
    assert peak == pytest.approx(STROKE_MARGIN * 0.025, rel=3e-3)
    # on the paper's table the default fits: the very same config, nothing recorded
    paper = SimBackend("paper")
    same, none = fitted_config(PretestConfig(), paper.info)
    assert same == PretestConfig() and none == {}
    assert "fit_to_table" not in PretestConfig().as_dict()  # artifacts unchanged


def test_a_pretest_that_may_not_be_fitted_is_refused_naming_the_pretest(tmp_path):
    with SimBackend(_plant(tmp_path, SMALL, "small")) as table, \
            pytest.raises(LimitError, match=r"^pretest noise at 0.02 g RMS refused.*"
                                            r"displacement 25.01 mm exceeds 25 mm"):
        run_pretest(table, PretestConfig(fit_to_table=False))


# --- item 5: specimen limits and predictions ------------------------------------------------------

def test_specimen_prediction_is_the_steady_state_closed_form():
    fs, f, a = 1000.0, 7.0, 1.0
    sp = Specimen(50.0, 6.0, 0.03)
    t = np.arange(int(60 * fs)) / fs
    env = 0.5 * (1 - np.cos(np.pi * np.minimum(t / 30.0, 1.0)))  # slow: no ringing transient
    p = predict_specimen(a * env * np.sin(2 * np.pi * f * t), fs, sp)
    r, z = f / sp.frequency, sp.damping
    wn = 2 * np.pi * sp.frequency
    assert p.acceleration == pytest.approx(a * abs((1 + 2j * z * r) / (1 - r**2 + 2j * z * r)),
                                           rel=0.01)
    assert p.drift == pytest.approx(a / abs(wn**2 * (1 - r**2 + 2j * z * r)), rel=0.01)


def test_specimen_limits_are_read_from_the_plant_file(tmp_path):
    text = SMALL + "[specimen.limits]\nacceleration = 20.0\n"
    plant = load_preset(_plant(tmp_path, text, "lim"))
    assert plant.specimen_limits.acceleration == 20.0
    assert plant.specimen_limits.relative_displacement == 0.05  # the default
    assert load_preset("paper").specimen_limits is None
    bad = _plant(tmp_path, SMALL + "[specimen.limits]\nspeed = 1.0\n", "bad")
    with pytest.raises(PresetError, match=r"bad.toml: unknown key 'specimen.limits.speed'"):
        load_preset(bad)


def test_a_sine_at_the_specimen_resonance_is_refused_before_it_moves(tmp_path):
    with SimBackend(_plant(tmp_path, SMALL, "small")) as table:
        # the sine's ramps last 3 τ there, so the prediction reaches the steady state: the
        # closed form 1.1 × 0.2 g × |T(fₙ)| = 0.22 g √(1 + 4ζ²)/(2ζ) = 7.34 g
        z = 0.015
        steady = 1.1 * 0.2 * np.sqrt(1 + 4 * z**2) / (2 * z)
        with pytest.raises(LimitError, match=r"sine 12.0 Hz at 0.2 g refused: the specimen .*"
                                             r"acceleration 7.3\d g .* exceeds its 5 g limit; "
                                             r"lower the amplitude to at most 0.13\d g") as e:
            run_sine(table, SineSpec(12.0, 0.2 * G))
        found = float(str(e.value).split("acceleration ")[1].split(" g")[0])
        assert found == pytest.approx(steady, rel=0.01)
        assert table.info.limits.stroke == 0.025  # nothing moved: no session state to check


# --- item 5: the amplitude stays within 10 % of the command ------------------------------------

def test_feedforward_takes_out_a_predicted_amplification_and_refuses_a_large_one():
    g = feedforward_gain(np.array([1.27 * np.exp(-0.3j), 0.1]), "t")
    assert g[0] == pytest.approx(np.exp(0.3j) / 1.27)
    assert abs(g[1]) == pytest.approx(4.0)  # a boost is clipped: the safe side
    with pytest.raises(LimitError, match="t refused: .* 5× its drive"):
        feedforward_gain(np.array([5.0]), "t")


class _Resp:
    def __init__(self, acc):
        self.channels = {"acceleration": acc}


def test_the_guard_stops_a_table_more_than_ten_percent_over_and_lets_ten_percent_less_pass():
    fs, f, a = 1000.0, 5.0, 2.0
    t = np.arange(3000) / fs
    command = a * np.sin(2 * np.pi * f * t)
    phase = 2 * np.pi * f * t
    amps, _ = cycle_fundamentals(1.3 * command, phase)
    assert np.allclose(amps, 1.3 * a)
    ok = OvershootGuard(command, phase, a, "sine", fs=fs)
    for k in range(3):  # frames that do not hold whole cycles: the tail is carried on
        ok(k, 3, _Resp(1.09 * command[k * 1000 + 0:(k + 1) * 1000]))
    assert ok.worst == pytest.approx(0.09, abs=1e-9)
    bad = OvershootGuard(command, phase, a, "sine 5 Hz", fs=fs)
    bad(0, 3, _Resp(command[:1000]))
    with pytest.raises(BackendError, match=r"sine 5 Hz: the table's acceleration reached "
                                           r"0.2\d+ g .* more than 10% over"):
        bad(1, 3, _Resp(1.2 * command[1000:2000]))


@pytest.mark.parametrize("name, text, freq, amplitude_g", [
    ("small", SMALL, 12.0, 0.1),      # tuning table: 1.22x before the feedforward
    ("held_a", HELD_A, 9.3, 0.03),    # held out once, looked at since
    ("held_b", HELD_B, 22.0, 0.05),   # held out once, looked at since
])
def test_a_sine_near_a_resonance_holds_its_fundamental_within_ten_percent(tmp_path, name, text,
                                                                           freq, amplitude_g):
    with SimBackend(_plant(tmp_path, text, name)) as table:
        result = run_sine(table, SineSpec(freq, amplitude_g * G))
    assert result.feedforward is not None  # the prediction was off by more than the deadband
    ratio = result.acceleration.fundamental / (amplitude_g * G)
    # never over the bound, and the amplitude loop brings it close: open loop from the
    # friction-free prediction, held_a fell 10 % and held_b 32 % short
    assert 0.9 < ratio < 1.10


@pytest.mark.parametrize("name, text, band", [
    ("small", SMALL, (8.0, 16.0)),     # tuning: 1.31x with the previous loop
    ("held_a", HELD_A, (6.0, 14.0)),   # the issue's 9.3 Hz / 1 % (looked at while tuning)
    ("held_b", HELD_B, (18.0, 32.0)),  # the issue's 25 Hz / 2 % (looked at while tuning)
])
def test_a_sweep_past_a_lightly_damped_specimen_stays_within_ten_percent(tmp_path, name, text,
                                                                         band):
    """The previous loop went more than 10 % over on all three and was stopped by the guard
    (docs/qualification-sweep.md §3a); the guard is lifted here so the ratio is measured."""
    import math

    from shaketest.sinetests.sweep import SweepControl

    a = 0.05 * G
    with SimBackend(_plant(tmp_path, text, name)) as table:
        result = run_sweep(table, SweepSpec(band[0], band[1], 4.0, a),
                           SweepControl(overshoot=math.inf))
    sweep = ~result.cycles.ramp
    ratio = result.cycles.amplitude[sweep] / result.cycles.command[sweep]
    assert ratio.max() < 1.10
    # it does not stall: within 5 % of the command over the first fifth of the band (before
    # the resonance) and within 10 % over the last tenth (after it, the hold has let go)
    f = result.cycles.frequency[sweep]
    assert np.all(np.abs(ratio[f < band[0] * (band[1] / band[0]) ** 0.2] - 1) < 0.05)
    assert np.all(np.abs(ratio[f > band[1] / (band[1] / band[0]) ** 0.1] - 1) < 0.10)


def test_the_previous_loop_overshoots_where_the_new_one_holds(tmp_path):
    """The same sweep with the hold and the falling lead switched off (the previous rule's
    shape) goes past the bound: the test above would fail on it."""
    import math

    from shaketest.sinetests.sweep import SweepControl

    with SimBackend(_plant(tmp_path, SMALL, "small")) as table:
        result = run_sweep(table, SweepSpec(8.0, 16.0, 4.0, 0.05 * G),
                           SweepControl(overshoot=math.inf, hold=0.0, lead=1.0, gain=0.8))
    sweep = ~result.cycles.ramp
    assert np.max(result.cycles.amplitude[sweep] / result.cycles.command[sweep]) > 1.10


def test_a_sweep_keeps_the_specimen_within_its_limit_where_the_prediction_missed(
        tmp_path, monkeypatch):
    """The prediction before the sweep is taken away (as if the model had missed the
    specimen): the loop alone keeps the measured specimen peak under its declared limit, which
    it would exceed by some 30 % otherwise (about 12 m/s² here at 0.05 g)."""
    import math

    from shaketest.safety import specimen
    from shaketest.sinetests.sweep import SweepControl

    monkeypatch.setattr(specimen, "require_specimen_within", lambda *a, **k: None)
    spec = SweepSpec(8.0, 16.0, 4.0, 0.05 * G)
    with SimBackend(_plant(tmp_path, SMALL, "free")) as table:
        free = run_sweep(table, spec, SweepControl(overshoot=math.inf))
    unlimited = np.max(np.abs(free.response.channels["specimen_acceleration"]))
    assert unlimited > 11.0
    plant = _plant(tmp_path, SMALL + "[specimen.limits]\nacceleration = 9.0\n", "lim")
    with SimBackend(plant) as table:
        result = run_sweep(table, spec, SweepControl(overshoot=math.inf))
    peak = np.max(np.abs(result.response.channels["specimen_acceleration"]))
    assert 0.8 * 9.0 < peak < 9.0


@pytest.mark.parametrize("name, text, freq, amplitude_g", [
    ("small", SMALL, 12.0, 0.1),      # tuning: refused before (prediction 1.27x)
    ("held_a", HELD_A, 9.3, 0.03),    # the issue's 9.3 Hz: refused before (1.39x)
])
def test_a_beat_at_a_resonance_converges_on_its_command_from_below(tmp_path, name, text, freq,
                                                                   amplitude_g):
    with SimBackend(_plant(tmp_path, text, name)) as table:
        result = run_beat(table, BeatSpec(freq, amplitude_g * G, cycles=10, beats=4,
                                          pause=1.5))
    ratio = np.array([b.amplitude for b in result.beats]) / (amplitude_g * G)
    assert ratio.max() < 1.10
    assert ratio[0] < 1.0  # the first beat at the predicted cut: the safe side
    # then the gain measured on the beat before, aimed below the command by the ringing the
    # specimen still has when the next beat starts (the pause is shorter than 2 τ on held_a)
    assert 0.85 < ratio[-1] < 1.0
    assert result.gains[0] < 1.0 and np.all(np.isfinite(result.gains))


def test_a_default_sine_amplitude_is_lowered_to_fit_and_a_given_one_is_refused(tmp_path,
                                                                              capsys):
    from cli_helpers import run_cli

    plant = _plant(tmp_path, SMALL, "small")
    code, out, err = run_cli(["sine", "--freq", 0.5, "--plant", plant, "--output",
                              tmp_path / "a.h5", "--json"], capsys)
    assert code == 0 and "default amplitude lowered to 0.0226 g" in err
    m = __import__("json").loads(out)
    assert m["amplitude_g"] == pytest.approx(0.0226, rel=2e-3)
    # 90 % of the 25 mm stroke: a/ω² = 0.9 × 25 mm (a hair under, the check's resolution)
    assert m["disp_fundamental_mm"] == pytest.approx(22.5, rel=0.01)
    code, _, err = run_cli(["sine", "--freq", 0.5, "--amplitude", 0.2, "--plant", plant,
                            "--output", tmp_path / "b.h5"], capsys)
    assert code == 2 and "sine 0.5 Hz at 0.2 g refused" in err and "displacement" in err


def test_a_default_sweep_amplitude_is_lowered_on_a_small_table(tmp_path):
    from shaketest.sinetests.sweep import fitted_spec, nominal_drive, sweep_timeline

    info = SimBackend(_plant(tmp_path, SMALL, "small")).info
    spec = SweepSpec(1.0, 33.0, 2.0, 0.1 * G)
    fitted = fitted_spec(spec, info)
    assert fitted.amplitude < spec.amplitude
    drive = nominal_drive(sweep_timeline(fitted, info.fs), fitted)
    assert np.max(np.abs(drive.data)) <= 0.9 * 0.025 * 1.002
    assert fitted_spec(spec, SimBackend("paper").info) is spec  # fits: unchanged


def test_a_record_the_table_cannot_take_is_refused_naming_the_conditioning():
    from shaketest.chain.conditioning import condition

    record = Trace(np.sin(np.linspace(0, 20, 2000)), 100.0, "m/s^2", "r")
    with pytest.raises(LimitError, match=r"^conditioning: pga 7 g exceeds the table's 6 g"):
        condition(record, 7.0)


def test_a_sine_the_model_puts_beyond_the_largest_cut_is_refused_before_it_moves(tmp_path):
    """held_b at 23 Hz: the controllers' model (lab's 2 ms valve-lag budget, not the truth's
    valve) predicts 4.2x there, more than a feedforward may take out."""
    with SimBackend(_plant(tmp_path, HELD_B, "held_b")) as table, \
            pytest.raises(LimitError, match=r"sine 23 Hz at 0.05 g refused: the table's "
                                            r"predicted response is 4.2× its drive"):
        run_sine(table, SineSpec(23.0, 0.05 * G))


def test_the_prediction_is_made_from_what_the_controllers_know(tmp_path):
    """A rigid table whose controller model declares the SMALL table's specimen: the
    prediction shows that specimen (the model's), not the truth's rigid table; and the SMALL
    table itself predicts the same as its own model states it (no controller model: itself)."""
    import numpy as np

    model = ('[controller_model.payload]\ntype = "sdof"\ntable_mass = 60.0\n'
             'specimen_mass = 40.0\nspecimen_frequency = 12.0\nspecimen_damping = 0.015\n')
    rigid = SimBackend(_plant(tmp_path, 'base = "lab"\n' + model, "told"))
    small = SimBackend(_plant(tmp_path, SMALL, "small"))
    truth = SimBackend(_plant(tmp_path, 'base = "lab"\n', "lab-only"))
    f = np.array([11.5, 12.0, 12.5])
    assert np.max(np.abs(np.abs(truth.response_model(f)) - 1)) < 0.03  # the rigid truth
    told, own = np.abs(rigid.response_model(f)), np.abs(small.response_model(f))
    assert np.max(np.abs(told - 1)) > 0.2  # the specimen the model states
    assert told == pytest.approx(own, rel=0.05)  # as the table that carries it predicts
