"""Interlocks: the detectors in the kernel, the trip and the stop in the simulator (safety.md)."""

import numpy as np
import pytest
from scipy import signal

from shaketest.backends.interface import PlaybackInterrupted, play_drive
from shaketest.backends.sim import SimBackend
from shaketest.backends.sim_pack import interlock_vector
from shaketest.chain.sine import SineSpec, run_sine, sine_drive
from shaketest.chain.stopped import trip_of
from shaketest.errors import BackendError, PresetError
from shaketest.plant import kernel as K
from shaketest.plant.presets import load_preset
from shaketest.safety.interlocks import DETECTORS, NON_FINITE, Interlocks, check_measured
from shaketest.signals.units import G

DT = 1e-4
#: the documented reaction (docs/safety.md): the table is back within its limits this long
#: after a trip
REACTION_SECONDS = 0.010

#: the issue's unstable inner loop, and a loop that diverges (second-order valve, specimen)
UNSTABLE_PID = ("lab", "pid", {"controllers.pid.kp": 40000.0})
DIVERGING = ("paper", "backstepping", {"valve.model": "second-order", "valve.bandwidth": 60.0,
                                       "payload.type": "sdof"})
NO_DETECTORS = {f"interlocks.{name}": 1e9 for name in DETECTORS}


def _backend(case, extra=None):
    preset, controller, overrides = case
    return SimBackend(load_preset(preset, overrides={**overrides, **(extra or {})}), controller)


def _feed(states, accs, forces, refs, il):
    """Run interlock_step over a sequence; return (ist, index of the tripping sample or None)."""
    ist = np.zeros(K.N_IST)
    ist[K.S_TRIP] = -1
    for k, (x, a, f, r) in enumerate(zip(states, accs, forces, refs, strict=True)):
        if K.interlock_step(x, a, f, r, il, ist):
            return ist, k
    return ist, None


def _scenario(n=4000, seed=1):
    """States with every detector's quantity growing, each at its own pace."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, n + 1) * DT
    ramp = t / t[-1]
    x = np.zeros((n, K.N_STATES))
    x[:, K.X_Y] = 0.02 * ramp * np.sin(2 * np.pi * 3 * t)
    x[:, K.X_V] = 0.3 * ramp + 1e-3 * rng.standard_normal(n)
    ring = 10.0 * ramp * np.sin(2 * np.pi * 900 * t)  # ringing at 900 Hz, m/s²
    acc = 20.0 * np.sin(2 * np.pi * 3 * t) + ring + 0.01 * rng.standard_normal(n)
    force = 5e3 * ramp**2
    ref = 0.01 * np.sin(2 * np.pi * 7 * t)
    return x, acc, force, ref


def _expected_values(x, acc, force, ref, il):
    """Each detector's value at every sample, computed independently with scipy."""
    b, a = il[K.IL_B0:K.IL_B2 + 1], np.r_[1.0, il[K.IL_A1], il[K.IL_A2]]
    hp = signal.lfilter(b, a, acc)
    alpha = il[K.IL_ALPHA]
    ms = signal.lfilter([alpha], [1.0, alpha - 1.0], hp**2)
    return np.column_stack([np.abs(x[:, K.X_Y]), np.abs(x[:, K.X_V]), np.abs(acc),
                            np.abs(force), np.abs(ref - x[:, K.X_Y]), np.sqrt(ms)])


def test_detector_values_match_an_independent_computation():
    il = interlock_vector(Interlocks.for_limits(load_preset("paper").limits), DT)
    off = il.copy()
    off[:K.N_DETECTORS] = off[K.IL_HF_SQUARED] = np.inf
    x, acc, force, ref = _scenario()
    ist, k = _feed(x, acc, force, ref, off)
    assert k is None and ist[K.S_COUNT] == len(x)
    expected = _expected_values(x, acc, force, ref, il)
    peaks = ist[K.S_PEAK:K.S_PEAK + K.N_DETECTORS].copy()
    peaks[K.D_HF] = np.sqrt(peaks[K.D_HF])  # the ringing detector keeps its mean square
    np.testing.assert_allclose(peaks, expected.max(axis=0), rtol=1e-9)
    # the ringing detector sees the 900 Hz ringing, not the 3 Hz motion below its corner
    assert expected[-1, K.D_HF] == pytest.approx(10.0 / np.sqrt(2), rel=0.1)


@pytest.mark.parametrize("detector", DETECTORS)
def test_each_detector_trips_at_the_first_sample_over_its_threshold(detector):
    d = DETECTORS.index(detector)
    il = interlock_vector(Interlocks.for_limits(load_preset("paper").limits), DT)
    x, acc, force, ref = _scenario()
    expected = _expected_values(x, acc, force, ref, il)
    il[:K.N_DETECTORS] = np.inf
    il[d] = 0.5 * expected[:, d].max()  # crossed half way through
    il[K.IL_HF_SQUARED] = il[K.D_HF] ** 2
    first = int(np.argmax(expected[:, d] > il[d]))
    ist, k = _feed(x, acc, force, ref, il)
    assert k == first and int(ist[K.S_TRIP]) == d
    assert ist[K.S_VALUE] == pytest.approx(expected[first, d], rel=1e-9)
    assert ist[K.S_VALUE] > il[d] and expected[first - 1, d] <= il[d]
    assert ist[K.S_TIME] == pytest.approx((first + 1) * DT)


@pytest.mark.parametrize("state", range(K.N_STATES))
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_state_trips_although_nan_passes_every_threshold(state, bad):
    il = interlock_vector(Interlocks.for_limits(load_preset("paper").limits), DT)
    x = np.zeros(K.N_STATES)
    x[state] = bad
    ist, k = _feed([np.zeros(K.N_STATES), x], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], il)
    assert k == 1 and int(ist[K.S_TRIP]) == K.D_NONFINITE and ist[K.S_TIME] == 2 * DT


@pytest.mark.parametrize("case", [UNSTABLE_PID, DIVERGING], ids=["unstable-pid", "diverging"])
def test_a_loop_in_trouble_trips_and_the_table_is_back_within_its_limits_in_10_ms(case):
    table = _backend(case)
    info = table.open()
    il, lim = info.interlocks, info.limits
    drive, _ = sine_drive(SineSpec(2.0, 0.1 * G), info.fs)
    with pytest.raises(PlaybackInterrupted, match="interlock tripped") as caught:
        play_drive(table, drive)
    trip = trip_of(caught.value)
    assert trip.detector == "acceleration" and trip.value > trip.limit == il.acceleration
    partial, ramp = caught.value.partial, trip.ramp_down
    # the frame stopped at the trip: every complete data sample before it, nothing after
    control_sample = round(trip.time / table.dt) + table.n_ctrl  # the kernel's clock
    assert partial.npts == (control_sample - 1) // table.n_ctrl
    assert (partial.npts - 1) / info.fs < trip.time <= partial.npts / info.fs
    thresholds = {"displacement": il.displacement, "velocity": il.velocity,
                  "acceleration": il.acceleration}
    limits = {"displacement": lim.stroke, "velocity": lim.velocity,
              "acceleration": lim.acceleration}
    for name, threshold in thresholds.items():
        assert np.all(np.isfinite(partial.channels[name]))
        assert np.max(np.abs(partial.channels[name])) <= threshold  # up to the trip
        after = ramp.channels[name][int(REACTION_SECONDS * info.fs):]
        assert np.max(np.abs(after)) <= limits[name], name  # 10 ms after the trip
    assert np.max(np.abs(ramp.channels["displacement"])) <= il.displacement
    assert ramp.npts <= il.ramp_down_seconds * info.fs  # at rest within the declared time
    assert table.at_rest
    with pytest.raises(BackendError, match="open a new session"):
        table.play(np.zeros(10))  # latched until the session is reopened
    table.open()
    assert table.trip is None


def test_the_non_finite_backstop_catches_a_divergence_no_threshold_saw():
    table = _backend(DIVERGING, NO_DETECTORS)
    table.open()
    drive, _ = sine_drive(SineSpec(2.0, 0.1 * G), table.info.fs)
    with pytest.raises(PlaybackInterrupted, match="no longer finite") as caught:
        play_drive(table, drive)
    trip = trip_of(caught.value)
    assert trip.detector == NON_FINITE and trip.as_dict()["limit"] is None
    assert isinstance(trip.as_dict()["value"], str)  # never NaN in an attribute
    partial = caught.value.partial
    assert partial.npts > 0 and all(np.all(np.isfinite(v)) for v in partial.channels.values())
    assert trip.ramp_down is None and table.at_rest  # nothing to ramp from: reset to rest


@pytest.mark.parametrize("preset", ["paper", "lab"])
@pytest.mark.parametrize("controller", ["backstepping", "pid", "tvc"])
def test_healthy_sines_never_trip(preset, controller):
    """From the stroke-filling slow sine to 5.5 g at the top sine frequency (fs/10)."""
    table = SimBackend(preset, controller)
    peaks = {}
    for freq, amp_g in ((1.0, 0.2), (2.0, 0.2), (20.0, 5.5), (100.0, 5.5)):
        with table:
            run_sine(table, SineSpec(freq, amp_g * G))
        for name, value in table.interlock_peaks().items():
            peaks[name] = max(peaks.get(name, 0.0), value)
    thresholds = table.interlocks.thresholds()
    assert all(peaks[n] < thresholds[n] for n in DETECTORS), peaks
    assert peaks["acceleration"] > 0.6 * thresholds["acceleration"]  # the set reached 5.5 g


def test_presets_declare_interlocks_over_the_documented_defaults(tmp_path):
    lab = load_preset("lab")
    assert lab.interlocks == Interlocks.for_limits(lab.limits)
    table = SimBackend(lab, "backstepping")
    assert table.info.interlocks == lab.interlocks
    assert table.info.acceleration_noise == lab.sensors.acceleration_noise
    path = tmp_path / "tight.toml"
    path.write_text('base = "paper"\n[interlocks]\nacceleration = 20.0\n'
                    'ramp_down_seconds = 1.0\n')
    tight = load_preset(str(path))
    assert tight.interlocks.acceleration == 20.0 and tight.interlocks.ramp_down_seconds == 1.0
    assert tight.interlocks.velocity == Interlocks.for_limits(tight.limits).velocity


@pytest.mark.parametrize("body, match", [
    ("[interlocks]\nacceleraton = 20.0\n", "unknown key 'interlocks.acceleraton'"),
    ("[interlocks]\nvelocity = -1.0\n", "'interlocks.velocity' must be positive"),
    ("[interlocks]\nforce = \"big\"\n", "'interlocks.force' must be a number"),
    ("[interlocks]\nhigh_frequency_corner = 6000.0\n",
     "'interlocks.high_frequency_corner' .* below half the control rate"),
    ("interlocks = 3\n", "'interlocks' must be a table"),
])
def test_bad_interlock_tables_are_refused_naming_file_and_key(tmp_path, body, match):
    path = tmp_path / "bad.toml"
    path.write_text('base = "paper"\n' + body)
    with pytest.raises(PresetError, match=match) as caught:
        load_preset(str(path))
    assert str(caught.value).startswith(str(path)) and "\n" not in str(caught.value)


def test_declared_acceleration_noise_is_what_the_data_rate_channel_carries():
    plant = load_preset("linear", overrides={"sensors.acceleration_noise": 0.05})
    table = SimBackend(plant, "backstepping", seed=4)  # acceleration is not fed back here
    table.open()
    acc = table.play(np.zeros(20_000)).channels["acceleration"]
    rms = float(np.sqrt(np.mean(acc**2)))
    assert rms == pytest.approx(table.info.acceleration_noise, rel=0.03)  # 20 000 samples


def test_the_after_the_fact_check_judges_each_detector_sample_by_sample():
    fs, il = 1000.0, Interlocks.for_limits(load_preset("paper").limits)
    t = np.arange(2000) / fs
    disp = 0.02 * np.sin(2 * np.pi * 1.0 * t)
    acc = 60.0 * t / t[-1] * np.sin(2 * np.pi * 2.0 * t)  # below 73.55 m/s² ...
    acc[1500:] *= 1.5  # ... until here
    channels = {"displacement": disp, "acceleration": acc}
    trip = check_measured(channels, fs, il, t0=3.0)
    k = int(np.argmax(np.abs(acc) > il.acceleration))
    assert k >= 1500 and trip.detector == "acceleration"
    assert trip.value == abs(acc[k]) and trip.time == pytest.approx(3.0 + k / fs)
    acc_nan = acc.copy()
    acc_nan[1200] = np.nan  # NaN first: the backstop, never a NaN compared and passed
    assert check_measured({**channels, "acceleration": acc_nan}, fs, il).detector == NON_FINITE
    late = disp.copy()
    assert check_measured(channels, fs, il, reference=late + 0.011).detector == \
        "tracking_error"


def test_the_after_the_fact_ringing_detector_matches_scipy_and_ignores_the_control_band():
    fs, il = 1000.0, Interlocks.for_limits(load_preset("paper").limits)
    t = np.arange(3000) / fs
    slow = 50.0 * np.sin(2 * np.pi * 20.0 * t)  # 5 g at 20 Hz: in band, below the corner
    channels = {"displacement": np.zeros_like(t), "acceleration": slow}
    assert check_measured(channels, fs, il) is None
    ring = 0.4 * slow + 20.0 * (t / t[-1]) * np.sin(2 * np.pi * 400.0 * t)  # peak < 73.55
    trip = check_measured({**channels, "acceleration": ring}, fs, il)
    b, a = signal.butter(2, il.high_frequency_corner, "highpass", fs=fs)
    alpha = 1.0 / (fs * il.high_frequency_window)
    rms = np.sqrt(signal.lfilter([alpha], [1.0, alpha - 1.0], signal.lfilter(b, a, ring) ** 2))
    k = int(np.argmax(rms > il.high_frequency_acceleration))
    assert trip.detector == "high_frequency_acceleration" and trip.time == pytest.approx(k / fs)


def test_the_after_the_fact_check_sees_what_the_kernel_tripped_on():
    kernel = _backend(UNSTABLE_PID)
    kernel.open()
    drive, _ = sine_drive(SineSpec(2.0, 0.1 * G), kernel.info.fs)
    with pytest.raises(PlaybackInterrupted) as caught:
        play_drive(kernel, drive)
    tripped = trip_of(caught.value)
    blind = _backend(UNSTABLE_PID, NO_DETECTORS)  # the same loop with nothing watching it
    blind.open()
    measured = blind.play(drive.data[:1000])
    late = check_measured(measured.channels, measured.fs, kernel.interlocks,
                          reference=drive.data[:1000])
    assert late.detector == tripped.detector == "acceleration"
    # the kernel sees every control sample; the data rate sees the same crossing or the next
    # swing of the 55 Hz oscillation
    assert tripped.time <= late.time <= tripped.time + 0.02
