"""A yielding specimen's storey drift (docs/safety.md, "Storey drift"): the interlock that stops
a run whose storey reaches its trip threshold, what the trip keeps, and the check that refuses a
drive before it plays."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
from test_hysteresis import QUIET, _drive

import shaketest
from shaketest.backends.interface import PlaybackInterrupted, play_drive
from shaketest.backends.sim import SimBackend
from shaketest.chain.stopped import trip_of
from shaketest.defaults import STOREY_DRIFT_TRIP_FRACTION
from shaketest.errors import LimitError, ShaketestWarning
from shaketest.plant import kernel as K
from shaketest.plant.presets import load_preset
from shaketest.safety.interlocks import STOREY_DRIFT, InterlockTrip
from shaketest.safety.specimen import specimen_drift
from shaketest.safety.storey_drift import (
    elastic_storey_drifts,
    require_storey_drift_within,
    yielding_bound,
)
from shaketest.signals.trace import Trace

PRESETS = ("lab-specimen-yielding", "lab-specimen-3storey")
AMPLITUDE = 0.016  # m: the two-tone drive takes either preset's bottom storey 1.5x past its limit


def _sim(name, drift_interlock=True):
    sim = SimBackend(load_preset(name, QUIET), "backstepping")
    if not drift_interlock:  # as before the interlock existed: nothing stops on the drift
        sim._il[K.IL_DRIFT] = np.inf
    sim.open()
    return sim


def _drifts(response, n):
    return np.column_stack([response.channels[f"specimen_drift_{i + 1}"] for i in range(n)])


@pytest.mark.parametrize("name", PRESETS)
def test_a_drive_past_the_drift_limit_trips_and_stays_within_the_limit(name):
    fs = load_preset(name).timing.data_rate
    drive = _drive(fs, 12.0, AMPLITUDE)
    free = _sim(name, drift_interlock=False)
    n = free.plant.hysteresis.storeys
    limit = free.plant.hysteresis.storey_drift_limit
    # without the interlock the same drive plays to the end, far past the declared limit
    assert np.max(np.abs(_drifts(free.play(drive), n))) > 1.5 * limit
    sim = _sim(name)
    with pytest.raises(InterlockTrip) as info:
        sim.play(drive)
    trip = info.value
    threshold = STOREY_DRIFT_TRIP_FRACTION * limit
    assert trip.detector == STOREY_DRIFT and trip.storey == 1 and trip.units == "m"
    assert trip.limit == pytest.approx(threshold) and trip.declared == limit
    assert threshold <= abs(trip.value) < 1.01 * threshold
    assert f"storey 1 drift {1e3 * trip.value:.2f} mm" in str(trip)
    assert f"of its {1e3 * limit:.4g} mm storey_drift_limit" in str(trip)
    assert trip.as_dict()["storey"] == 1 and trip.as_dict()["storey_drift_limit"] == limit
    # every stored sample is under the threshold; the storeys go on while the table stops,
    # and stay within the declared limit (docs/safety.md: at most 0.98 of it measured)
    assert np.max(np.abs(_drifts(trip.partial, n))) < threshold
    assert np.max(np.abs(_drifts(trip.ramp_down, n))) < limit
    assert sim.interlock_peaks()[STOREY_DRIFT] >= threshold
    with pytest.raises(Exception, match="open a new session"):
        sim.play(drive)


def test_the_trip_keeps_the_frames_measured_before_it():
    name = PRESETS[0]
    fs = load_preset(name).timing.data_rate
    drive = _drive(fs, 12.0, AMPLITUDE)
    reference = _sim(name, drift_interlock=False).play(drive)
    frame = int(0.25 * fs)
    with pytest.raises(PlaybackInterrupted) as info:
        play_drive(_sim(name), Trace(drive, fs, "m", "drive"), frame_samples=frame,
                   what="drift test")
    exc = info.value
    partial = exc.partial
    assert exc.frames_done >= 2 and partial.npts > exc.frames_done * frame - 1
    # the frames before the trip and the tripped frame up to it: the very samples the same
    # drive gives without the interlock (the detector only reads the state)
    for channel in ("acceleration", "displacement", "specimen_drift_1", "specimen_force_1"):
        np.testing.assert_array_equal(partial.channels[channel],
                                      reference.channels[channel][:partial.npts])
    trip = trip_of(exc)
    assert trip is not None and trip.detector == STOREY_DRIFT
    assert partial.npts == exc.frames_done * frame + trip.partial.npts


def test_the_elastic_prediction_is_the_sdof_and_the_bound_the_equal_energy_rule():
    sim = _sim(PRESETS[0])
    model = sim.info.storeys
    a = np.random.default_rng(3).standard_normal(4000)
    np.testing.assert_allclose(elastic_storey_drifts(a, 1000.0, model)[:, 0],
                               specimen_drift(a, 1000.0, sim.info.specimen), rtol=0,
                               atol=1e-9 * np.max(np.abs(specimen_drift(a, 1000.0,
                                                                        sim.info.specimen))))
    uy = model.yield_drift
    # elastic below yield; elastoplastic (alpha = 0): mu = (R^2 + 1)/2; bilinear: the energy
    # under the backbone up to the bound equals (1/2) k u_e^2
    assert yielding_bound(np.array([0.5 * uy]), uy, 0.1)[0] == pytest.approx(0.5 * uy)
    assert yielding_bound(np.array([3 * uy]), uy, 0.0)[0] == pytest.approx(5 * uy)
    um = yielding_bound(np.array([3 * uy]), uy, 0.1)[0] / uy
    assert 0.5 + (um - 1) + 0.05 * (um - 1) ** 2 == pytest.approx(4.5)
    assert 3 < um < 5


def test_the_three_storey_prediction_matches_an_independent_integration():
    from scipy.integrate import solve_ivp

    model = _sim(PRESETS[1]).info.storeys
    fs, n = 1000.0, 3
    t = np.arange(3000) / fs
    a = 2.0 * np.sin(2 * np.pi * 2.2 * t) * np.clip(t / 0.5, 0, 1)
    m, k, c = (np.array(v) for v in (model.mass, model.stiffness, model.damping))

    def rhs(tt, s):
        x, v = s[:n], s[n:]
        acc = np.interp(tt, t, a)
        u = x - np.concatenate([[0.0], x[:-1]])
        du = v - np.concatenate([[0.0], v[:-1]])
        f = k * u + c * du
        above = np.concatenate([f[1:], [0.0]])
        return np.concatenate([v, (above - f) / m - acc])

    sol = solve_ivp(rhs, (0, t[-1]), np.zeros(2 * n), t_eval=t, rtol=1e-10, atol=1e-13,
                    max_step=1 / fs)
    x = sol.y[:n].T
    want = x - np.column_stack([np.zeros(t.size), x[:, :-1]])
    got = elastic_storey_drifts(a, fs, model)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4 * np.max(np.abs(want)))


def test_a_drive_whose_bound_reaches_the_limit_is_refused_before_it_plays():
    model = _sim(PRESETS[0]).info.storeys
    fs = 1000.0
    t = np.arange(int(6 * fs)) / fs
    unit = np.sin(2 * np.pi * 2.0 * t) * np.clip(t / 1.0, 0, 1)
    with pytest.raises(LimitError, match=r"^pass 2 of elcentro refused: storey 1 of the "
                                         r"yielding specimen would reach its "
                                         r"storey_drift_limit of 40 mm: elastic drift .* by "
                                         r"the equal-energy rule; lower the level$"):
        require_storey_drift_within(12.0 * unit, fs, model, "pass 2 of elcentro")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert require_storey_drift_within(0.5 * unit, fs, model, "small") is not None
    with pytest.warns(ShaketestWarning, match="may reach its storey_drift_limit"):
        require_storey_drift_within(3.0 * unit, fs, model, "middle")
    assert require_storey_drift_within(12.0 * unit, fs, None, "no yielding specimen") is None


def _cli(tmp_path, *args):
    root = Path(shaketest.__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([sys.executable, "-c", "from shaketest.cli.entry import main; main()",
                           *args], capture_output=True, text=True, cwd=tmp_path, env=env,
                          stdin=subprocess.DEVNULL, timeout=600)


def test_the_sine_stage_refuses_or_trips_naming_the_storey(tmp_path):
    # a 15 mm limit: the sine at 0.3 g is refused before it moves; at 0.2 g the bound lets it
    # play, the specimen softens towards 2.2 Hz and the interlock stops it
    (tmp_path / "tight.toml").write_text('base = "lab-specimen-yielding"\n\n[specimen]\n'
                                         'storey_drift_limit = 0.015\n')
    refused = _cli(tmp_path, "sine", "--freq", "2.2", "--amplitude", "0.3", "--plant",
                   "tight.toml", "-o", "r.h5")
    assert refused.returncode == 2 and not (tmp_path / "r.h5").exists()
    line = refused.stderr.strip()
    assert "\n" not in line and line.startswith("error: sine 2.2 Hz at 0.3 g refused: storey 1")
    assert "storey_drift_limit of 15 mm" in line
    tripped = _cli(tmp_path, "sine", "--freq", "2.2", "--amplitude", "0.2", "--plant",
                   "tight.toml", "-o", "t.h5")
    assert tripped.returncode == 3
    errors = [x for x in tripped.stderr.splitlines() if x.startswith("error:")]
    assert len(errors) == 1 and "interlock tripped: storey 1 drift" in errors[0]
    assert "(0.9 of its 15 mm storey_drift_limit)" in errors[0]
    with h5py.File(tmp_path / "t.h5") as f:
        assert f.attrs["status"] == "incomplete"
        trip = json.loads(f.attrs["interlock_trip"])
        assert trip["detector"] == STOREY_DRIFT and trip["storey"] == 1
        assert trip["limit"] == pytest.approx(0.0135)
        drift = f["response/specimen_drift_1"][()]
        assert drift.size > 1000 and np.max(np.abs(drift)) < 0.0135
        assert "specimen_drift_1" in f["interlock_trip/ramp_down"]
