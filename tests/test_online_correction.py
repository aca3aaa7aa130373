"""The online correction of the drive within a run (docs/theory.md §6.2), against known answers.

The table is the LTI test table: a drive made with its exact inverse reproduces the reference
up to the sensor noise. Stepping the table's command gain down to 0.8 part-way through a run
(a table that suddenly follows only 80 % of its command, as a specimen that softens makes the
table fall short) has the known answer M = 1/0.8 = 1.25 at every frequency; the correction must
find it, and on the unchanged table it must change nothing beyond the noise.
"""

from dataclasses import replace

import numpy as np
import pytest
from lti_backend import LTIBackend

from shaketest.chain.identify import identify
from shaketest.chain.iterate import IterateConfig, IterationRun, run_pass
from shaketest.chain.online_correction import (
    CorrectionSettings,
    DriveCorrector,
    frame_ratio,
    resolve_mode,
)
from shaketest.chain.pretest import PretestConfig, run_pretest
from shaketest.errors import InputError
from shaketest.signals.band_metrics import band_metrics
from shaketest.signals.trace import Trace

BAND = (0.25, 20.0)
FS = 1000.0
NOISE = 0.01  # m/s² RMS, the lab preset's accelerometer


class SteppedLTI(LTIBackend):
    """The LTI table whose command gain drops to ``gain_after`` at sample ``step_at``."""

    def __init__(self, step_at: int | None = None, gain_after: float = 0.8, **kw):
        super().__init__(**kw)
        self.step_at, self.gain_after, self.B0 = step_at, gain_after, self.B.copy()

    def open(self):
        self.played, self.B = 0, self.B0.copy()
        return super().open()

    def play(self, drive):
        if self.step_at is not None and self.played <= self.step_at < self.played + drive.size:
            k = self.step_at - self.played
            first = super().play(drive[:k]) if k else None
            self.B = self.B0 * self.gain_after
            rest = super().play(drive[k:])
            self.played += drive.size
            if first is None:
                return rest
            return type(rest)({c: np.concatenate([first.channels[c], rest.channels[c]])
                               for c in rest.channels}, rest.fs, rest.units)
        self.played += drive.size
        return super().play(drive)


def _reference(seconds: float = 60.0, seed: int = 3) -> tuple[Trace, Trace]:
    """A band-limited random 'record' at rest at both ends: acceleration (its second
    difference) and displacement."""
    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    f = np.fft.rfftfreq(n, 1 / FS)
    spec = (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    spec *= ((f > 0.5) & (f < 15.0)) / np.maximum(f, 0.5) ** 2
    x = np.fft.irfft(spec, n) * np.hanning(n) ** 0.25
    x *= 0.02 / np.max(np.abs(x))  # 20 mm peak
    x[:500] = x[-500:] = 0.0
    x = np.convolve(x, np.hanning(51) / np.hanning(51).sum(), mode="same")
    a = np.zeros(n)
    a[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) * FS ** 2
    return Trace(a, FS, "m/s^2", "reference"), Trace(x, FS, "m", "displacement")


@pytest.fixture(scope="module")
def table():
    return converged_table()


def converged_table():
    """The table's impedance from a pretest, and the third pass's drive on the unchanged table
    (the drive an iteration at a lower level would hand the full-level run)."""
    b = LTIBackend(acceleration_noise=NOISE)
    with b:
        pt = run_pretest(b, PretestConfig(band=BAND, duration=60.0, seed=4))
    imp = identify(pt.drive, pt.response.acceleration, BAND)
    ref, disp = _reference()
    run = IterationRun(ref, disp, imp, IterateConfig(online_update=False,
                                                     online_correction="off"),
                       acceleration_noise=NOISE)
    for k in range(3):  # the iteration converges on the unchanged table
        with LTIBackend(acceleration_noise=NOISE, seed=11 + k) as b:
            last = run_pass(b, run)
    return imp, ref, disp, last.drive.data


def _final(table, correction: str, step_at=None, seed=21):
    imp, ref, disp, drive = table
    cfg = IterateConfig(online_update=False, online_correction=correction)
    run = IterationRun(ref, disp, imp, cfg, acceleration_noise=NOISE)
    with SteppedLTI(step_at, acceleration_noise=NOISE, seed=seed) as b:
        it = run_pass(b, run, inputs=(drive, disp.with_data(np.zeros(disp.npts)), 0.0))
    return it, it.correction


def _inband(it, ref, start: int = 0) -> float:
    y = it.response.channels["acceleration"]
    return band_metrics(ref.data[start:], y[start:], FS, BAND, NOISE).inband_rms_error


def test_on_the_unchanged_table_the_correction_changes_nothing_beyond_the_noise(table):
    _, ref, _, _ = table
    off, _ = _final(table, "off")
    on, corrector = _final(table, "on")
    assert corrector is not None
    # the drive is the uncorrected one wherever the frames found nothing significant
    assert max(r.largest for r in corrector.log) < 0.05
    assert _inband(on, ref) == pytest.approx(_inband(off, ref), abs=0.003)
    assert _inband(off, ref) < 0.02  # the drive reproduces the reference to the noise


def test_after_the_table_steps_down_the_correction_finds_the_known_factor(table):
    _, ref, _, _ = table
    step = 10000  # 10 s into the 60 s run: the start of frame 2 of 6
    off, _ = _final(table, "off", step)
    on, corrector = _final(table, "on", step)
    f = corrector.frequency
    strong = (f > 1.0) & (f < 12.0)
    # the known answer: 1 / 0.8 in magnitude, no phase, where the record has content
    assert np.median(np.abs(corrector.factor[strong])) == pytest.approx(1.25, abs=0.03)
    assert np.median(np.abs(np.angle(corrector.factor[strong]))) < 0.03
    after = 31000  # seen in frames 2 and 3, corrected from frame 4 on (after its splice)
    assert _inband(off, ref, after) > 0.15  # uncorrected: the 20 % shortfall
    assert _inband(on, ref, after) < 0.25 * _inband(off, ref, after)
    assert _inband(on, ref) < 0.9 * _inband(off, ref)  # frames 1–3 play uncorrected


def test_the_steps_are_bounded_and_noise_is_refused():
    rng = np.random.default_rng(0)
    n = 10000
    d = rng.standard_normal(n)
    c = DriveCorrector(FS, BAND, 1024, CorrectionSettings())
    # a response twice the reference: nothing moves on one frame's evidence, then the factor
    # moves by step_max per frame only
    assert c.step(1, d, d, 2 * d).refused == "a change must be seen in two frames"
    c.mark_played()
    c.step(2, d, d, 2 * d)
    s = CorrectionSettings()
    assert np.max(np.abs(c.factor - 1)) == pytest.approx(s.step_max, rel=1e-9)
    for j in range(20):
        c.mark_played()
        c.step(j + 3, d, d, 2 * d / c.factor[5].real)
    assert np.max(np.abs(c.factor - 1)) <= s.correction_max + 1e-12
    # pure noise on the response: incoherent, nothing is corrected
    quiet = DriveCorrector(FS, BAND, 1024, CorrectionSettings())
    rec = quiet.step(1, d, d, d + 1e-3 * rng.standard_normal(n))
    assert rec.refused == "nothing coherent and significant" and not quiet.active


def test_the_frame_ratio_is_the_known_gain():
    rng = np.random.default_rng(1)
    d = rng.standard_normal(20000)
    f, ratio, coh_dy, coh_dr, n = frame_ratio(d, 3 * d, 2 * d, FS, 1024)
    assert np.allclose(ratio[1:-1], 1.5) and n == 38
    assert np.allclose(coh_dy[1:-1], 1.0) and np.allclose(coh_dr[1:-1], 1.0)


def test_modes():
    assert resolve_mode("auto", True) and not resolve_mode("auto", False)
    assert resolve_mode("on", False) and not resolve_mode("off", True)
    with pytest.raises(InputError, match="--online-correction maybe: choose one of auto"):
        resolve_mode("maybe", True)
    with pytest.raises(InputError, match="--online-correction"):
        IterateConfig(online_correction="yes").check(_reference(20.0)[0])
    assert "online_correction" not in IterateConfig().as_dict()
    assert replace(IterateConfig(), online_correction="on").as_dict()["online_correction"] == "on"


def test_a_correction_that_would_pass_the_limits_is_refused(table):
    """The stepped table with its stroke set just above the uncorrected drive's peak: the
    correction (which asks for 25 % more) is refused frame by frame, and what plays stays
    within the stroke."""
    from dataclasses import replace as _replace

    from shaketest.plant.paper import paper_limits

    imp, ref, disp, drive = table
    stroke = 1.05 * float(np.max(np.abs(drive)))
    limits = _replace(paper_limits(), stroke=stroke)
    cfg = IterateConfig(online_update=False, online_correction="on")
    run = IterationRun(ref, disp, imp, cfg, acceleration_noise=NOISE)
    with SteppedLTI(10000, acceleration_noise=NOISE, seed=21, limits=limits) as b:
        it = run_pass(b, run, inputs=(drive, disp.with_data(np.zeros(disp.npts)), 0.0))
    refused = [r.refused for r in it.correction.log]
    assert "the corrected drive would pass the table's limits" in refused, refused
    assert np.max(np.abs(it.drive.data)) <= stroke


def test_a_correction_that_would_pass_a_storey_drift_limit_is_refused(table):
    """A yielding SDOF declared on the stepped table, its drift limit 5 % above the bound the
    reference itself gives: the correction, which asks 25 % more of an unchanged table, is
    refused by the storey-drift pre-check."""
    import warnings
    from dataclasses import replace as _replace

    from shaketest.safety.storey_drift import StoreyModel, predict_storey_drifts

    imp, ref, disp, drive = table
    k = 100.0 * (2 * np.pi * 3.0) ** 2
    model = StoreyModel((100.0,), (k,), (2 * 0.02 / (2 * np.pi * 3.0) * k,), 0.004, 1.0, 0.1,
                        0.02)
    bound = float(predict_storey_drifts(ref.data, FS, model).bound[0])
    model = _replace(model, drift_limit=1.05 * bound)
    cfg = IterateConfig(online_update=False, online_correction="on")
    run = IterationRun(ref, disp, imp, cfg, acceleration_noise=NOISE)
    b = SteppedLTI(10000, acceleration_noise=NOISE, seed=21)
    b.info = _replace(b.info, storeys=model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the substitute structures' warning on the reference
        with b:
            it = run_pass(b, run, inputs=(drive, disp.with_data(np.zeros(disp.npts)), 0.0))
    refused = [r.refused for r in it.correction.log]
    assert "the corrected drive would pass a storey's drift limit" in refused, refused
