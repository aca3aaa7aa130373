"""Durations of a qualification motion (shaketest.synthesis.duration): Arias intensity,
D5-95 and the bracketed duration against closed forms, the envelope solved for a D5-95, and
the synthesised motions' own D5-95 and TRS margin on seeds the synthesis was not tuned on
(tuning seeds 10-14; these tests use the qualification example's seed 0 and 3, 6 and 8)."""

import math

import numpy as np
import pytest

from shaketest.signals.intensity import bracketed_duration, intensity_measures
from shaketest.signals.trace import Trace
from shaketest.signals.units import G
from shaketest.synthesis.duration import (
    DurationCheck,
    Envelope,
    d5_95_of,
    durations_of,
    envelope_for,
)

FS = 1000.0


def sine(amplitude, f, seconds, fs=FS, start=0.0, total=None):
    """``amplitude sin(2π f (t - start))`` for ``start <= t < start + seconds``, zero elsewhere."""
    total = start + seconds if total is None else total
    t = np.arange(int(round(total * fs))) / fs
    on = (t >= start) & (t < start + seconds)
    return Trace(np.where(on, amplitude * np.sin(2 * np.pi * f * (t - start)), 0.0), fs,
                 "m/s^2")


def test_arias_intensity_of_a_sine_is_the_closed_form():
    # Ia = π/(2g) ∫ A² sin² = π/(2g) A² T/2 over whole cycles
    a, f, T = 3.0, 2.0, 10.0
    im = intensity_measures(sine(a, f, T))
    assert im.arias_intensity == pytest.approx(math.pi / (2 * G) * a * a * T / 2, rel=1e-4)


def test_d5_95_of_a_constant_envelope_sine_is_nine_tenths_of_its_length():
    # the Husid build-up of a steady sine is linear to within a quarter cycle, so D5-95 = 0.9 T
    for f, T in ((2.0, 10.0), (5.0, 24.0)):
        assert d5_95_of(sine(1.0, f, T)) == pytest.approx(0.9 * T, abs=1 / (4 * f))


def test_d5_95_of_a_linearly_growing_sine_is_the_closed_form():
    # a = (t/T) sin: the build-up goes as t³, so t_q = T q^(1/3)
    T, f = 20.0, 10.0
    t = np.arange(int(T * FS)) / FS
    acc = Trace(t / T * np.sin(2 * np.pi * f * t), FS, "m/s^2")
    assert d5_95_of(acc) == pytest.approx(T * (0.95 ** (1 / 3) - 0.05 ** (1 / 3)), abs=0.02)


def test_bracketed_duration_of_a_sine_burst_is_the_closed_form():
    # 0.1 g for 10 s from t = 2 s: |a| first reaches 0.05 g where sin = 1/2, 1/(12 f) after the
    # start, and last 1/(12 f) before the end
    f = 2.0
    acc = sine(0.1 * G, f, 10.0, start=2.0, total=15.0)
    assert bracketed_duration(acc, 0.05 * G) == pytest.approx(10.0 - 1 / (6 * f), abs=2 / FS)
    assert bracketed_duration(acc, 0.2 * G) == 0.0  # never reached
    d = durations_of(acc)
    assert d.bracketed == pytest.approx(10.0 - 1 / (6 * f), abs=2 / FS)
    assert d.total == pytest.approx(15.0) and d.d5_95 == pytest.approx(9.0, abs=0.2)


def test_envelope_is_solved_for_its_d5_95_and_matches_the_closed_form():
    env = envelope_for(30, 20, margin=0.5)
    assert env.total == pytest.approx(30.0) and env.rise / env.decay == pytest.approx(0.3 / 0.7)
    assert env.d5_95 == pytest.approx(20.5, abs=0.02)
    # e² integrates to r/5 over the rise, s over the plateau, d/8 (1 - e^-8) over the decay;
    # with 5 % and 95 % inside the plateau, D5-95 is 90 % of the total
    total = env.rise / 5 + env.strong + env.decay / 8 * (1 - math.exp(-8))
    assert env.d5_95 == pytest.approx(0.9 * total, abs=0.02)
    # the old rule, a 20 s plateau, gives 19.3 s: short of 20 s
    assert Envelope(3.0, 20.0, 7.0).d5_95 == pytest.approx(19.33, abs=0.02)


def test_envelope_refuses_a_strong_motion_its_duration_cannot_hold():
    from shaketest.errors import InputError

    with pytest.raises(InputError, match="--duration of at least 22.2 s"):
        envelope_for(21, 20)
    flat = envelope_for(22.5, 20, margin=0.5)  # 20 s fits, 20.5 s does not: all plateau
    assert flat.strong == pytest.approx(22.5) and flat.d5_95 >= 20


def test_duration_check_judges_the_d5_95_not_an_envelope():
    assert DurationCheck(30, 20.1, 28).passed
    assert not DurationCheck(30, 19.2, 28, plateau=20.0).passed  # a 20 s plateau is not enough
    assert not DurationCheck(29, 21, 28).passed
    assert DurationCheck(30, 20.1, 28).as_dict()["strong_motion_measure"] == "D5-95"


@pytest.fixture(scope="module")
def lab_motions():
    """AC156 S_DS 1.5 g, z/h 0 on the example's table: the example's seed 0 and seeds 3, 6, 8,
    all kept apart from tuning (10-14)."""
    from shaketest.backends import make_backend
    from shaketest.synthesis.rrs import ac156
    from shaketest.synthesis.synthesize import synthesize

    info = make_backend("sim", plant="lab-specimen-light").describe()
    rrs = ac156(1.5, 0.0)
    return rrs, [synthesize(rrs, 30, 20, seed, limits=info.limits, fs_out=info.fs,
                            moving_mass=info.moving_mass, friction_force=info.friction_force,
                            specimen=info.specimen) for seed in (0, 3, 6, 8)]


def test_synthesised_motions_reach_the_strong_motion_by_their_own_d5_95(lab_motions):
    _, motions = lab_motions
    for syn in motions:
        d = syn.duration
        assert d.d5_95 >= 20.0 and d.passed  # measured on the motion (19.2 s before)
        assert d.d5_95 == pytest.approx(d5_95_of(syn.motion), rel=1e-12)
        assert d.plateau > 20.0 and d.bracketed > d.d5_95


def test_synthesised_motions_keep_their_trs_inside_both_bounds_and_their_peak_held(
        lab_motions):
    import pyrotd

    from shaketest.synthesis.verdict import zpa_check

    rrs, motions = lab_motions
    for syn in motions:
        c = syn.compliance
        assert c.margin >= 0.05  # 0.945-1.235 x RRS at every 1/12-octave point
        assert 0.9 * 1.05 <= c.ratio.min() and c.ratio.max() <= 1.3 * 0.95
        z = zpa_check(syn.motion, rrs)
        # the motion's own TRS(33 Hz)/PGA: 1.02-1.14 on seeds 0-9 (the table's, whose friction
        # spikes raise the peak, is lower); the peak is held at 1.08 x the ZPA
        assert z.frequency == 33.0 and z.passed and z.rigidity <= 1.15
        assert z.pga <= 1.08 * rrs.psa[-1] * 1.01  # resampled to 1 kHz: a little between samples
        # independent: pyrotd's frequency-domain oscillators at the corners and at 33 Hz
        f = np.array([1.3, 8.3, 33.0])
        theirs = pyrotd.calc_spec_accels(syn.motion.dt, syn.motion.data, f, 0.05).spec_accel
        ratio = theirs / rrs.at(f)
        assert np.all((ratio >= 0.9) & (ratio <= 1.3))
        assert theirs[-1] == pytest.approx(z.trs, rel=5e-3)
