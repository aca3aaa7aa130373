"""Iterative control of an earthquake test: paper Steps 3–8 within a run, drive correction
between runs.

Every pass plays the drive frame by frame. Before frame j is played its drive is recomputed
with the inverse identified so far,

    d⁽ʲ⁾ = d_{k−1} + g · (h⁻¹_j * (r − y_{k−1}))      (pass 1: d_0 = 0, y_0 = 0, g = 1)

(the whole error convolved at once with scipy's overlap-add convolution, so every frame's
convolution tail is carried into the frames after it and nothing is cut). H⁻¹ maps acceleration
to displacement and so contains a band-limited double integration, 1/ω² at the band's lower
edge, whose impulse response rings for tens of seconds: truncated to a practical FIR it leaves
the drive off rest at t = 0 (a step the table turns into an acceleration spike). The convolution
is therefore done in the displacement domain, with the identical product written as
H⁻¹ R = (H⁻¹ D₂)(R / D₂): T⁻¹ = H⁻¹ D₂ (D₂ the second-difference response, so T⁻¹ ≈ 1 in
band and its FIR is short) applied to the reference displacement (the conditioned record, whose
second difference is r exactly) and, between passes, to the measured acceleration error
double-integrated over the whole record in the frequency domain (E/D₂, band-limited like H⁻¹):
the correction drives the measured acceleration to the reference, which is what is judged.
The drive is then spliced into the
previous frame's drive with complementary raised-cosine windows over ``splice_seconds``, so the
drive is continuous in value and slope at every joint. After the frame is measured, H⁻¹ is
re-identified from that frame's drive and response (averaged spectra, :func:`identify.identify`)
and merged into the running estimate where the frame's coherence is high
(:func:`.impedance_merge.merge`; elsewhere the previous estimate is kept); the next frame uses
the new h⁻¹ (Steps 4–8). Pass 1 is the paper's online procedure; passes 2… add the run-to-run
correction with gain g = β.

β defaults to 0.8: with an inverse accurate to a fraction ε, the error shrinks each pass by
about |1 − β(1 + ε)|; β < 1 keeps that below 1 for ε up to (2 − β)/β ≈ 150 %, where an
identified inverse of a frictional table may well be off by tens of percent at some frequencies,
and still removes 80 % or more of the error per pass.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..backends.interface import (
    REQUIRED_CHANNELS,
    Backend,
    PlaybackInterrupted,
    Response,
    play_frames,
)
from ..defaults import (
    BAND_HZ,
    BETA,
    BETA_MAX,
    FRAME_COHERENCE_MIN,
    FRAME_NPERSEG,
    FRAME_S,
    FRAME_TAPS,
    ITERATIONS,
    MERGE_ALPHA,
    ONLINE_CORRECTION,
    ONLINE_UPDATE,
    SPLICE_S,
    STOP_ON_STALL,
)
from ..errors import InputError
from ..live import channel as live
from ..memory import release_free_memory
from ..safety.storey_drift import require_storey_drift_within
from ..signals.metrics import Metrics, compute_metrics
from ..signals.trace import Trace
from .frame_player import FramePlayer
from .identify import Impedance
from .online_correction import resolve_mode
from .update import double_integral  # noqa: F401  (here since the passes were; levels.py too)


@dataclass(frozen=True)
class IterateConfig:
    """How the iteration runs (all times in s).

    A frame's estimate comes from a few seconds of non-stationary motion and scatters by a few
    percent about the pretest's; it is therefore merged only where its coherence is at least
    ``coherence_min`` and with weight ``merge_alpha``, so the running H⁻¹ follows a real change
    of the table over a few frames without inheriting one frame's scatter.

    ``until`` (fraction) stops the passes once the in-band RMS error is at most that;
    ``stop_on_stall`` stops them when a pass no longer improves (:mod:`shaketest.chain.update`).
    """

    iterations: int = ITERATIONS
    frame_seconds: float = FRAME_S
    splice_seconds: float = SPLICE_S
    beta: float = BETA
    online_update: bool = ONLINE_UPDATE
    frame_nperseg: int = FRAME_NPERSEG
    coherence_min: float = FRAME_COHERENCE_MIN
    merge_alpha: float = MERGE_ALPHA
    taps: int = FRAME_TAPS
    band: tuple = BAND_HZ
    until: float | None = None
    stop_on_stall: bool = STOP_ON_STALL
    #: the online correction of the drive within a pass (docs/theory.md §6.2): "auto" (on for
    #: a yielding specimen), "on" or "off" (:mod:`shaketest.chain.online_correction`)
    online_correction: str = ONLINE_CORRECTION

    def check(self, reference: Trace) -> None:
        """Refuse settings that cannot work on this reference, naming the option."""
        if self.iterations < 1:
            raise InputError(f"--iterations {self.iterations}: need at least 1")
        if self.until is not None and not 0.0 < self.until < 1.0:
            raise InputError(f"--until {100 * self.until:g} %: the target in-band RMS error "
                             "must be between 0 and 100 %")
        if not 0.0 < self.beta <= BETA_MAX:
            raise InputError(f"--beta {self.beta}: the correction gain must be in "
                             f"(0, {BETA_MAX:g}]")
        if self.frame_seconds * reference.fs < 4 * self.frame_nperseg:
            raise InputError(f"--frame {self.frame_seconds:g} s is too short to identify "
                             f"from; use at least {4 * self.frame_nperseg / reference.fs:g} s")
        if self.frame_seconds > reference.duration:
            raise InputError(f"--frame {self.frame_seconds:g} s is longer than the record "
                             f"({reference.duration:.1f} s); use a shorter frame")
        resolve_mode(self.online_correction, False)  # an unknown mode, named
        if not 0.0 <= self.splice_seconds < self.frame_seconds / 2:
            raise InputError(f"splice {self.splice_seconds:g} s must be shorter than half a "
                             f"frame ({self.frame_seconds / 2:g} s)")

    def as_dict(self) -> dict:
        d = asdict(self)
        d["band"] = list(self.band)
        if self.online_correction == ONLINE_CORRECTION:  # stored only when given: the runs
            del d["online_correction"]                  # made before it still resume
        return d


@dataclass
class Iteration:
    """One pass: what was played, what was measured, and how close it came."""

    index: int
    drive: Trace
    response: Response
    metrics: Metrics | None
    frames_done: int
    n_frames: int
    #: True when the artifact holds every channel of this pass and ``response`` only
    #: :data:`~shaketest.backends.interface.REQUIRED_CHANNELS`
    #: (:mod:`shaketest.chain.iterate_stream`)
    stored: bool = False
    #: the level the pass played at, a fraction of the reference (:mod:`.levels`)
    level: float = 1.0
    #: the pass's online correction (:class:`~shaketest.chain.online_correction.DriveCorrector`:
    #: its per-frame log and final factor); None when it was off
    correction: object | None = None

    @property
    def complete(self) -> bool:
        return self.frames_done == self.n_frames


@dataclass
class IterationRun:
    """The state of an iterative test; grows by one :class:`Iteration` per pass."""

    reference: Trace
    reference_displacement: Trace
    impedance: Impedance
    config: IterateConfig
    iterations: list = field(default_factory=list)
    acceleration_noise: float = 0.0  # declared sensor noise, m/s² RMS (BackendInfo)
    #: what the metrics of every pass share: the reference's PSD and response spectrum
    metrics_cache: dict = field(default_factory=dict, repr=False, compare=False)
    #: the acceptance specification the passes are judged on
    #: (:func:`shaketest.signals.criteria.resolve_spec`; None: the defaults)
    acceptance: dict | None = None
    #: the floors measured by replaying the best pass (:mod:`shaketest.chain.floor_replay`)
    measured_floor: dict | None = None
    #: the levels of a staged run (:class:`shaketest.chain.levels.Staging`; None: 100 % only)
    staging: object | None = None
    #: the simulated specimen's state after the last complete pass, carried into the next
    #: (:mod:`shaketest.chain.specimen_carry`; None: a new specimen, or none that yields)
    specimen_state: dict | None = None

    @property
    def completed(self) -> list:
        return [it for it in self.iterations if it.complete]

    @property
    def signal_band(self) -> tuple:
        """The reference's band, Hz: the conditioning's (its corner may have been raised)."""
        band = self.reference.meta.get("conditioning", {}).get("band_hz")
        return tuple(band) if band else tuple(self.config.band)

    @property
    def stop_reason(self) -> str | None:
        """Why no further pass is due (None: play another), see :func:`update.stop_reason`."""
        from .update import stop_reason

        if self.staging is not None:
            from .levels import staged_stop_reason

            return staged_stop_reason(self)
        errors = [it.metrics.bands.inband_rms_error for it in self.completed]
        return stop_reason(errors, self.config.until, self.config.iterations,
                           self.config.stop_on_stall)


    @property
    def noise_context(self):
        """The reference and declared noise the verdict's floors come from
        (:class:`shaketest.signals.criteria.NoiseContext`), computed once."""
        from ..signals.criteria import NoiseContext
        from .levels import level_cache, level_reference

        level = self.judged[-1].level if self.judged else 1.0
        cache = level_cache(self, level)
        ctx = cache.get("noise_context")
        if ctx is None:
            ref = level_reference(self, level)[0]
            ctx = NoiseContext.of(ref.data, ref.fs, self.signal_band, self.acceleration_noise)
            cache["noise_context"] = ctx
        return ctx

    @property
    def judged(self) -> list:
        """The passes the verdict and the best pass judge: every complete pass, or in a
        staged run those of the highest level played (:func:`.levels.judged_passes`)."""
        if self.staging is None:
            return self.completed
        from .levels import judged_passes

        return judged_passes(self)

    def verdicts(self) -> list:
        """The :class:`~shaketest.signals.criteria.Verdict` of every complete pass."""
        from ..signals.criteria import judge

        ctx = self.noise_context
        floors = (self.measured_floor or {}).get("floors")
        return [judge(it.metrics.as_dict(), self.acceptance, ctx, it.index, floors)
                for it in self.judged]

    @property
    def best(self) -> Iteration | None:
        """The best complete pass (:func:`shaketest.signals.criteria.best_index`): the fewest
        failing criteria, then the lowest in-band RMS error."""
        from ..signals.criteria import best_index

        done = self.judged
        if not done:
            return None
        errors = [it.metrics.bands.inband_rms_error for it in done]
        return done[best_index(self.verdicts(), errors)]


def iteration_metrics(run: IterationRun, response: Response, level: float = 1.0) -> Metrics:
    """Achieved vs reference (acceleration and displacement) over the whole pass; and, when the
    stroke fit changed the record, the TRS against the record as given (``trs_given``).

    ``level`` (fraction) judges a pass of a staged run against the reference at its level.
    """
    from .levels import level_cache, level_reference

    reference, displacement = level_reference(run, level)
    m = compute_metrics(reference, response.acceleration, run.config.band,
                        displacement, response.displacement,
                        signal_band=run.signal_band,
                        acceleration_noise=run.acceleration_noise,
                        cache=level_cache(run, level))
    judged = run.reference.meta.get("conditioning", {}).get("judgement")
    if not judged:
        return m
    from ..signals.metrics import response_spectrum

    f = np.asarray(judged["given_psa_frequency_hz"])
    ratio = (response_spectrum(response.acceleration, f).psa
             / (level * np.asarray(judged["given_psa_m_per_s2"])))
    return replace(m, trs_given=(float(ratio.min()), float(ratio.max())))


def next_pass_inputs(run: IterationRun) -> tuple[np.ndarray | None, Trace, float]:
    """Base drive, error and gain of the next pass (pass 1: no base, error = r, gain 1; a
    staged run's: :func:`.levels.staged_inputs`)."""
    if run.staging is not None:
        from .levels import staged_inputs

        return staged_inputs(run)
    done = run.completed
    if not done:
        return None, run.reference_displacement, 1.0
    last = done[-1]
    err = run.reference.with_data(run.reference.data - last.response.channels["acceleration"])
    return (last.drive.data, double_integral(err, run.config.band, run.acceleration_noise),
            run.config.beta)


def run_pass(backend: Backend, run: IterationRun, on_frame=None, sink=None,
             inputs: tuple | None = None) -> Iteration:
    """Play one pass on an open backend and append it to ``run``.

    ``inputs`` (base drive, error, gain) replace :func:`next_pass_inputs` (a rehearsed first
    pass plays the twin's drive: chain/rehearse.py).

    With ``sink`` (:class:`shaketest.chain.iterate_stream.PassStream`) every frame's drive and
    response go to it as each frame is measured, and the pass keeps in memory only the
    channels in :data:`~shaketest.backends.interface.REQUIRED_CHANNELS`.

    Raises
    ------
    PlaybackInterrupted
        After appending the partial pass (frames measured so far) to ``run``; the impedance is
        put back as it was before the pass, so a resumed run repeats the pass exactly.
    """
    from .levels import current_level, level_reference

    index = len(run.completed) + 1
    level = 1.0 if run.staging is None else current_level(run)
    reference = level_reference(run, level)[0]
    # the reference the pass is to reproduce, judged for a yielding specimen's storey drifts
    record = run.reference.meta.get("record", "the reference")
    require_storey_drift_within(reference.data, reference.fs, backend.info.storeys,
                                what=f"pass {index} of {record}")
    start_impedance = run.impedance  # before a staged level's prediction changes it
    base, error, gain = inputs if inputs is not None else next_pass_inputs(run)
    keep = None if sink is None else set(REQUIRED_CHANNELS)
    player = FramePlayer(run, base, error, gain, backend.info, on_frame, keep, sink,
                         reference=reference)
    n_frames = len(player.bounds)
    if sink is not None:
        sink.begin(run, index, n_frames)
    if live.active():  # the live view judges the pass as it grows (shaketest/live/)
        live.stage("pass", index=index, n_frames=n_frames, fs=run.reference.fs,
                   reference=reference.data, band=list(run.config.band),
                   signal_band=list(run.signal_band), acceptance=run.acceptance,
                   acceleration_noise=run.acceleration_noise, iterations=run.config.iterations)
    del base, error  # the player holds what it needs
    try:
        play_frames(backend, player.frames(), n_frames, player.observe, keep=False)
    except PlaybackInterrupted as exc:
        run.impedance = start_impedance
        if sink is not None and exc.partial is not None:
            sink.frame(player.drive[player.measured.n:], exc.partial)
        partial = player.measured.response(run.reference.fs, exc.partial)
        exc.partial = partial
        if partial is not None:
            run.iterations.append(Iteration(index, run.reference.with_data(
                player.drive[:partial.npts], units="m", name="drive"), partial, None,
                exc.frames_done, n_frames, stored=sink is not None, level=level))
        raise
    response = player.measured.response(run.reference.fs)
    drive = run.reference.with_data(player.drive, units="m", name="drive")
    correction = player.corrector
    del player  # its copies of the drive and the error are not needed for the metrics
    release_free_memory()  # the pass's temporaries, under the metrics' FFTs
    it = Iteration(index, drive, response, iteration_metrics(run, response, level), n_frames,
                   n_frames, stored=sink is not None, level=level, correction=correction)
    run.iterations = run.completed + [it]
    live.note("pass_end", index=index, metrics=it.metrics.as_dict())
    return it


def run_iterations(make_backend: Callable[[], Backend], run: IterationRun,
                   on_iteration: Callable[[IterationRun], None] | None = None,
                   on_frame=None, sink=None) -> IterationRun:
    """Run passes until ``run.stop_reason`` (``iterations`` done, ``until`` reached or
    stalled), each on a fresh session.

    A simulated yielding specimen is carried from session to session as the pass before left
    it, brought to rest (docs/theory.md §8.6): a real specimen keeps its damage.

    ``on_iteration(run)`` is called after each complete pass (to save it); ``sink`` receives
    every frame as it is measured (:func:`run_pass`). An interruption
    propagates as :class:`PlaybackInterrupted` with the partial pass already in ``run``.
    """
    while run.stop_reason is None:
        backend = make_backend()
        carry = hasattr(backend, "carry_specimen")  # a simulator: its specimen keeps its damage
        if carry:
            backend.carry_specimen(run.specimen_state)
        with backend:
            run_pass(backend, run, on_frame, sink)
        if carry:
            run.specimen_state = backend.specimen_state()
        if on_iteration is not None:
            on_iteration(run)
    return run


from ..callable_module import make_callable  # noqa: E402  (docs/api.md)

make_callable(__name__, "shaketest.chain.earthquake:run_earthquake_test")
