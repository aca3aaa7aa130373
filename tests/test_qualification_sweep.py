"""Sweep, resonance search and sine-beat (shaketest.sinetests): the tracking filter and the
modal fit against closed forms, the compression loop against an exact LTI table, and the
resonance search on the simulated lab and paper tables with an SDOF specimen."""

import json
import math

import numpy as np
import pytest
from cli_helpers import run_cli
from fake_backend import FakeBackend
from lti_backend import LTIBackend

from shaketest.artifacts import read_artifact
from shaketest.chain.sine import distortion
from shaketest.errors import BackendError, InputError
from shaketest.safety.limits import Specimen, TableLimits, specimen_acceleration
from shaketest.signals.units import G
from shaketest.sinetests.beat import (
    BeatSpec,
    beat_acceleration,
    beat_displacement,
    beat_drive,
)
from shaketest.sinetests.resonance import (
    find_resonances,
    modal_transmissibility,
    sdof_transmissibility,
    spectral_transmissibility,
)
from shaketest.sinetests.sweep import SweepControl, SweepSpec, sweep_timeline
from shaketest.sinetests.sweep_result import read_resonances, run_sweep, sweep_stage
from shaketest.sinetests.tracking import fit_window

FN, ZETA = 6.0, 0.03  # the lab-specimen-light preset's specimen


def test_tracking_fit_recovers_known_harmonics_and_matches_the_sine_test():
    fs, f = 1000.0, 4.0
    t = np.arange(int(5 * fs / f)) / fs  # five whole cycles
    phase = 2 * np.pi * f * t
    x = 0.3 + 2.0 * np.sin(phase + 0.4) + 0.1 * np.sin(3 * phase) + 0.05 * np.cos(5 * phase)
    fit = fit_window(x, phase)
    assert abs(fit.phasor) == pytest.approx(2.0, rel=1e-9)
    assert np.angle(fit.phasor) == pytest.approx(0.4, abs=1e-9)
    assert fit.thd == pytest.approx(math.hypot(0.1, 0.05) / 2.0, rel=1e-9)
    d = distortion(x, fs, f, 2.0)  # the sine test's own convention
    assert fit.residual == pytest.approx(d.thd_fundamental, rel=1e-9)


@pytest.mark.parametrize("f0, f1", [(2.0, 16.0), (16.0, 2.0)])
def test_timeline_phase_is_the_integral_of_the_log_sweep_frequency(f0, f1):
    spec = SweepSpec(f0, f1, 6.0, 0.1 * G, ramp_cycles=3)
    tl = sweep_timeline(spec, 1000.0)
    assert spec.sweep_seconds == pytest.approx(30.0)  # 3 octaves at 6 oct/min
    n_sweep = 10 * abs(f1 - f0) / math.log(2)  # T₈ |f₁ − f₀| / ln 2 cycles in the sweep
    n_out = 3 + math.ceil(n_sweep) - n_sweep
    assert tl.npts / tl.fs == pytest.approx(3 / f0 + 30.0 + n_out / f1, abs=2e-3)
    integral = np.concatenate([[0], np.cumsum(np.pi * (tl.frequency[1:] + tl.frequency[:-1])
                                              / tl.fs)])
    assert np.max(np.abs(integral - tl.phase)[:-1]) < 1e-3  # rad, trapezoid error only
    assert tl.phase[-1] == pytest.approx(2 * np.pi * (6 + math.ceil(n_sweep)))
    assert len(tl.cycles) == 6 + math.ceil(n_sweep)
    assert tl.envelope[0] == tl.envelope[-1] == 0.0 and tl.ramp.sum() == 6


def test_modal_fit_recovers_a_synthetic_specimen_from_its_spectral_transmissibility():
    fs = 1000.0
    spec = SweepSpec(3.0, 12.0, 8.0, 1.0, ramp_cycles=2)
    tl = sweep_timeline(spec, fs)
    table = tl.envelope * np.sin(tl.phase)
    table = np.concatenate([table, np.zeros(int(10 * fs))])  # room for the decay
    specimen = specimen_acceleration(table, fs, Specimen(50.0, FN, ZETA))  # scipy FOH filter
    f, h = spectral_transmissibility(table, specimen, fs, (3.0, 12.0))
    exact = sdof_transmissibility(f, FN, ZETA)
    assert np.max(np.abs(h / exact - 1)) < 0.01
    assert modal_transmissibility(f, FN, ZETA, 1.0) == pytest.approx(exact, rel=1e-12)
    found = find_resonances(f, h, f, h)
    assert len(found) == 1
    r = found[0]
    assert r.frequency_hz == pytest.approx(FN, rel=1e-3)
    assert r.damping_ratio == pytest.approx(ZETA, rel=0.02)
    assert r.amplification == pytest.approx(np.abs(sdof_transmissibility(
        np.linspace(5, 7, 20001), FN, ZETA)).max(), rel=0.01)


def test_two_modes_of_a_base_excited_chain_are_found_with_their_modal_values():
    """A 2-DOF chain with Rayleigh damping: its modes are classical, so each resonance's
    frequency and damping are known from the eigenproblem K φ = ω² M φ."""
    from scipy.linalg import eigh

    m = np.diag([40.0, 20.0])
    k1, k2 = 40.0 * (2 * np.pi * 6) ** 2, 20.0 * (2 * np.pi * 9) ** 2
    k = np.array([[k1 + k2, -k2], [-k2, k2]])
    w2, _ = eigh(k, m)
    wn = np.sqrt(w2)
    alpha, beta = 0.3, 4e-4  # C = αM + βK: ζᵢ = α/(2ωᵢ) + βωᵢ/2
    c = alpha * m + beta * k
    zeta = alpha / (2 * wn) + beta * wn / 2
    f = np.arange(2.0, 30.0, 0.005)
    w = 2 * np.pi * f
    h = np.array([1 + wi**2 * np.linalg.solve(k - wi**2 * m + 1j * wi * c, m @ np.ones(2))[1]
                  for wi in w])  # absolute acceleration of the top mass over the base's
    found = find_resonances(f, h, f, h)
    assert len(found) == 2
    for r, fn, z in zip(found, wn / (2 * np.pi), zeta, strict=True):
        assert r.frequency_hz == pytest.approx(fn, rel=0.01)
        assert r.damping_ratio == pytest.approx(z, rel=0.1)
    # the participations Γᵢφᵢ of the top mass sum to 1 (the modes expand the unit vector)
    assert sum(r.participation for r in found) == pytest.approx(1.0, abs=0.01)


def test_compression_loop_holds_the_amplitude_where_the_open_loop_table_rolls_off():
    spec = SweepSpec(4.0, 16.0, 6.0, 0.1 * G)
    table = LTIBackend(fn=10.0, zeta=0.25)
    with table:
        # the open loop overshoots by 11 %: the guard's bound is lifted for this reference run
        open_loop = run_sweep(table, spec, SweepControl(gain=0.0, predict=False,
                                                        overshoot=math.inf))
    with table:
        closed = run_sweep(table, spec)
    sweep = ~open_loop.cycles.ramp
    f = open_loop.cycles.frequency[sweep]
    expected = np.abs(table.frf(f)) / (2 * np.pi * f) ** 2  # rigid drive through the table
    ratio = open_loop.cycles.amplitude[sweep] / spec.amplitude
    assert np.max(np.abs(ratio / expected - 1)) < 0.03
    assert np.max(np.abs(expected - 1)) > 0.5  # the table alone is far off
    assert np.max(np.abs(closed.cycles.amplitude_error[sweep])) < 0.03
    assert closed.specimen_channel is None and closed.resonances == []


def test_sweep_on_lab_with_light_specimen_finds_its_resonance(tmp_path, capsys):
    """The issue's done-criterion, on a narrow fast sweep (3–12 Hz at 4 oct/min)."""
    out = tmp_path / "sweep.h5"
    code, stdout, _ = run_cli(["sweep", "--from", 3, "--to", 12, "--rate", 4, "--amplitude",
                               0.1, "--plant", "lab-specimen-light", "--output", out,
                               "--json"], capsys)
    assert code == 0
    result = json.loads(stdout)
    assert len(result["resonances"]) == 1
    r = result["resonances"][0]
    assert abs(r["frequency_hz"] / FN - 1) < 0.02
    assert abs(r["damping_ratio"] / ZETA - 1) < 0.25
    peak = np.abs(sdof_transmissibility(np.linspace(5, 7, 20001), FN, ZETA)).max()
    assert r["amplification"] == pytest.approx(peak, rel=0.05)
    assert result["amplitude_error_max_pct"] < 5.0
    art = read_artifact(out, "sweep")
    assert art.attrs["rate_oct_per_min"] == 4 and art.attrs["fs"] == 1000.0
    assert art.attrs["source"]["plant"] == "lab-specimen-light"
    assert all(ds.units for ds in art.datasets.values())
    f = art.array("transmissibility/frequency")
    mag = art.array("transmissibility/magnitude")
    exact = np.abs(sdof_transmissibility(f, FN, ZETA))  # closed-form base excitation
    assert np.max(np.abs(mag / exact - 1)) < 0.03
    assert {"response/specimen_acceleration", "cycles/thd", "cycles/amplitude",
            "cycles/transmissibility_magnitude", "drive"} <= set(art.datasets)
    (stored,) = read_resonances(out)
    assert stored.frequency_hz == r["frequency_hz"] and stored.method == "fit"
    assert stored.damping_half_power == pytest.approx(ZETA, rel=0.1)
    ramp = art.array("cycles/ramp").astype(bool)
    assert np.all(art.array("cycles/thd")[~ramp] < 0.2)  # lab's friction: a few %


def test_sweep_on_paper_with_a_specimen(tmp_path):
    plant = tmp_path / "paper-specimen.toml"
    plant.write_text('base = "paper"\n[payload]\ntype = "sdof"\ntable_mass = 150.0\n'
                     'specimen_mass = 50.0\nspecimen_frequency = 8.0\nspecimen_damping = 0.04\n')
    from shaketest.backends.sim import SimBackend

    with SimBackend(str(plant), "backstepping") as table:
        result = run_sweep(table, SweepSpec(5.0, 13.0, 6.0, 0.1 * G))
    (r,) = result.resonances
    assert r.frequency_hz == pytest.approx(8.0, rel=0.02)
    assert r.damping_ratio == pytest.approx(0.04, rel=0.25)
    assert result.metrics()["amplitude_error_max_pct"] < 5.0
    assert r.peak_frequency_hz > r.frequency_hz  # the tracked peak lags the sweep


def test_rigid_lab_sweep_has_no_specimen_channel_and_named_channels_are_checked(tmp_path,
                                                                                capsys):
    out = tmp_path / "rigid.h5"
    code, stdout, _ = run_cli(["sweep", "--from", 8, "--to", 12, "--rate", 10, "--plant",
                               "lab", "--output", out, "--json"], capsys)
    assert code == 0
    assert json.loads(stdout)["resonances"] == []
    art = read_artifact(out, "sweep")
    assert "response/specimen_acceleration" not in art.datasets
    assert not any(k.startswith("transmissibility") for k in art.datasets)
    for channel, message in (("strain", "has no such channel"),
                             ("displacement", "needs an acceleration")):
        code, _, err = run_cli(["sweep", "--plant", "lab", "--specimen-channel", channel,
                                "--output", tmp_path / "x.h5"], capsys)
        assert code == InputError.exit_code and message in err
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("args, message", [
    # a given amplitude is refused (the default would be lowered to fit, test_fit_safe.py)
    (["--from", 0.2, "--to", 2, "--amplitude", 0.1], "displacement .* exceeds 50 mm"),
    (["--rate", 0], "--rate 0"),
    (["--from", 5, "--to", 5], "same frequency"),
    (["--to", 200], "above a tenth"),
])
def test_sweep_refused_before_anything_moves(tmp_path, capsys, args, message):
    out = tmp_path / "sweep.h5"
    code, _, err = run_cli(["sweep", *args, "--output", out], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    import re

    assert re.search(message, err)
    assert not out.exists()


def test_interrupted_sweep_writes_an_incomplete_artifact(tmp_path):
    out = tmp_path / "sweep.h5"
    table = FakeBackend(fail_on_frame=5)
    with pytest.raises(BackendError, match="incomplete"), table:
        sweep_stage(table, SweepSpec(4.0, 8.0, 10.0, 0.1 * G), {}, out)
    art = read_artifact(out, "sweep", allow_incomplete=True)
    assert art.status == "incomplete"
    assert art.array("response/acceleration").size == art.array("drive").size > 0


def test_beat_drive_is_the_double_integral_and_returns_to_centre():
    spec = BeatSpec(4.0, 0.3 * G, cycles=10, beats=3, pause=1.0)
    tb = spec.beat_seconds
    t = np.linspace(0, tb, 200001)
    d = beat_displacement(t, spec)
    h = t[1] - t[0]
    acc = np.gradient(np.gradient(d, h), h)
    assert np.max(np.abs(acc - beat_acceleration(t, spec))[5:-5]) < 1e-5 * spec.amplitude
    assert d[0] == pytest.approx(0.0, abs=1e-15)
    assert np.gradient(d, h)[-1] == pytest.approx(0.0, abs=1e-6)  # at rest after a beat
    bd = beat_drive(spec, 1000.0)
    x = bd.drive.data
    assert x[0] == 0.0 and x[-1] == 0.0 and len(bd.windows) == 3
    jerk = np.diff(x, 3) * 1000.0**3
    assert np.max(np.abs(jerk)) < 2 * spec.amplitude * 2 * np.pi * spec.freq  # no step in a
    with pytest.raises(InputError, match="--pause"):
        beat_drive(BeatSpec(4.0, 0.3 * G, pause=0.1), 1000.0)


def test_beat_on_lab_specimen_runs_and_reports(tmp_path, capsys):
    out = tmp_path / "beat.h5"
    code, stdout, _ = run_cli(["beat", "--freq", 6, "--cycles", 10, "--beats", 3,
                               "--amplitude", 0.2, "--pause", 1, "--plant",
                               "lab-specimen-light", "--output", out, "--json"], capsys)
    assert code == 0
    m = json.loads(stdout)
    assert len(m["beats"]) == 3
    assert m["amplitude_error_max_pct"] < 3.0   # the fitted beat amplitude
    assert m["peak_error_max_pct"] < 15.0        # raw peaks carry lab's friction spikes
    assert all(b["specimen_peak_g"] > 5 * b["peak_g"] for b in m["beats"])  # at resonance
    art = read_artifact(out, "beat")
    assert art.array("beats/peak").size == 3
    assert art.attrs["spec"]["cycles"] == 10
    code, _, err = run_cli(["beat", "--freq", 0.5, "--amplitude", 0.5, "--output",
                            tmp_path / "no.h5"], capsys)
    assert code == 2 and "exceeds" in err and not (tmp_path / "no.h5").exists()


def test_sweep_through_the_rig_names_the_specimen_channel_and_matches_the_simulator():
    from rig_helpers import client, running_emulator

    from shaketest.backends.sim import SimBackend

    spec = SweepSpec(4.5, 8.0, 6.0, 0.1 * G)
    with SimBackend("lab-specimen-light") as sim:
        local = run_sweep(sim, spec)
    with running_emulator(SimBackend("lab-specimen-light")) as emu, client(emu) as rig:
        remote = run_sweep(rig, spec, specimen_channel="specimen_acceleration")
    assert remote.specimen_channel == "specimen_acceleration"
    assert remote.resonances == local.resonances  # same plant, controller and seed
    (r,) = remote.resonances
    assert r.frequency_hz == pytest.approx(FN, rel=0.02)


def test_every_frame_is_checked_a_loop_driving_past_the_stroke_is_stopped(tmp_path):
    """The rigid-table drive fits (0.39 mm at 8 Hz in a 0.6 mm stroke) but the soft table
    needs about 2.7 times it: the frame that would pass the stroke is refused, the table
    ramped down, and what was measured kept."""
    table = LTIBackend(fn=5.0, zeta=0.7, limits=TableLimits(0.6e-3, 0.6, 6 * G, 22.2e3))
    out = tmp_path / "sweep.h5"
    with pytest.raises(BackendError, match="displacement .* exceeds 0.6 mm"), table:
        sweep_stage(table, SweepSpec(8.0, 16.0, 6.0, 0.1 * G), {}, out)
    art = read_artifact(out, "sweep", allow_incomplete=True)
    assert art.status == "incomplete" and "sweep frame" in art.attrs["incomplete_reason"]
    assert np.max(np.abs(art.array("drive"))) <= 0.6e-3
