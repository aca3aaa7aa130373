"""The amplitude of sine-type tests (sine, sine-beat, sweep): predicted, corrected and guarded.

Three pieces, docs/safety.md "Resonant specimens and the amplitude bound":

* :func:`table_ratio`: R(f), the table's predicted displacement per drive displacement, from
  the backend's linear model of its closed loop (:meth:`~shaketest.backends.interface.
  Backend.response_model`), or 1 where it has none. Near a specimen's resonance or a weakly
  damped loop R is far from 1, and a drive made for a rigid table over- or under-shoots.
* :func:`feedforward_gain`: 1/R, the drive correction that makes the predicted table motion
  the command; refused beyond :data:`~shaketest.defaults.FEEDFORWARD_MAX_GAIN`.
* :class:`OvershootGuard`: while the test plays, the fundamental of the measured table
  acceleration in every whole cycle against the command's amplitude; the test stops (the
  table is ramped down) once it exceeds it by more than
  :data:`~shaketest.defaults.AMPLITUDE_OVERSHOOT`, or a measured specimen acceleration
  exceeds its limit.
"""

from __future__ import annotations

import numpy as np

from ..defaults import AMPLITUDE_OVERSHOOT, FEEDFORWARD_MAX_GAIN, GUARD_FRAME_S, SINE_MAX_RISE
from ..errors import BackendError, InputError, LimitError
from ..signals.units import G


def table_ratio(backend, f_hz) -> np.ndarray:
    """R(f) = predicted Y/D at ``f_hz`` (complex), ones where the backend has no model."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    try:
        r = backend.response_model(f)
    except InputError:  # a controller without an analytic law: no prediction
        r = None
    return np.ones(f.shape, dtype=complex) if r is None else np.asarray(r, dtype=complex)


def feedforward_gain(ratio: np.ndarray, what: str,
                     max_gain: float = FEEDFORWARD_MAX_GAIN) -> np.ndarray:
    """1/R, the drive correction, its boost clipped at ``max_gain`` (the table then falls
    short of the command: the safe side); refused where R exceeds ``max_gain``, a prediction
    of an amplification too large to trust a cut to.

    Raises
    ------
    LimitError
        Naming ``what``: the prediction asks for a cut of more than ``max_gain``.
    """
    ratio = np.asarray(ratio, dtype=complex)
    mag = np.abs(ratio)
    if np.any(mag > max_gain):
        raise LimitError(f"{what} refused: the table's predicted response is "
                         f"{np.max(mag):.3g}× its drive (a resonance of the loop or the "
                         f"specimen), beyond the {max_gain:g}× a feedforward may take out; "
                         f"choose another frequency, or retune the inner loop")
    return np.exp(-1j * np.angle(ratio)) / np.maximum(mag, 1.0 / max_gain)


#: frames a sine or a beat is played in, s: the overshoot guard judges each as it is measured
GUARD_FRAME_SECONDS = GUARD_FRAME_S


def cycle_fundamentals(x: np.ndarray, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fundamental amplitude of ``x`` (n,) or (n, k) in each whole cycle of ``phase`` (rad),
    least squares on mean, sin φ and cos φ; returns (amplitudes (cycles, ...), cycle ends).

    ``phase[0]`` is taken to start a cycle (the test's start, or the end of the last cycle
    judged)."""
    k = np.floor(phase / (2 * np.pi) + 1e-9)
    edges = np.concatenate([[0], np.flatnonzero(np.diff(k)) + 1])
    amps = []
    for s, e in zip(edges[:-1], edges[1:], strict=True):
        basis = np.column_stack([np.ones(e - s), np.sin(phase[s:e]), np.cos(phase[s:e])])
        coef, *_ = np.linalg.lstsq(basis, x[s:e], rcond=None)
        amps.append(np.hypot(coef[1], coef[2]))
    return np.array(amps), edges[1:]


class OvershootGuard:
    """``on_frame`` wrapper that stops a test whose table overshoots its command.

    Parameters
    ----------
    command : ndarray
        The commanded table acceleration at every sample of the test, m/s².
    phase : ndarray
        Its carrier phase φ at the same samples, rad (rising; cycles are 2π of it).
    amplitude : float
        The command's amplitude A (a sine's or a sweep's, a beat's envelope peak), m/s²: the
        overshoot of a cycle is M/A − 1, M the fundamental of the measured acceleration in it
        (T, the command's, is named in the message).
    what : str
        The test, for the message.
    specimen_channel, specimen_limit :
        A measured specimen acceleration channel and its limit (m/s²), checked per frame.
    on_frame : callable, optional
        Called after the checks, as ``on_frame(index, n_frames, response)``.
    """

    def __init__(self, command, phase, amplitude: float, what: str,
                 specimen_channel: str | None = None, specimen_limit: float | None = None,
                 on_frame=None, bound: float = AMPLITUDE_OVERSHOOT, fs: float = 1.0):
        self.command, self.phase = np.asarray(command), np.asarray(phase)
        self.amplitude, self.what, self.bound, self.fs = amplitude, what, bound, fs
        self.specimen_channel, self.specimen_limit = specimen_channel, specimen_limit
        self.on_frame = on_frame
        self.start = 0       # first sample not yet judged (a cycle still open)
        self.tail = np.zeros(0)
        self.worst = 0.0     # largest M/A − 1 so far

    def __call__(self, index: int, n: int, response) -> None:
        acc = np.asarray(response.channels["acceleration"], dtype=float)
        self._check_specimen(response)
        x = np.concatenate([self.tail, acc])
        stop = self.start + x.size
        phase = self.phase[self.start:stop]
        if phase.size > 2:
            amps, ends = cycle_fundamentals(
                np.column_stack([x, self.command[self.start:stop]]), phase)
            if amps.size:
                over = amps[:, 0] / self.amplitude - 1.0
                i = int(np.argmax(over))
                self.worst = max(self.worst, float(over[i]))
                if over[i] > self.bound:
                    t = (self.start + ends[i]) / self.fs
                    raise BackendError(
                        f"{self.what}: the table's acceleration reached {amps[i, 0] / G:.3g} g "
                        f"(commanded {amps[i, 1] / G:.3g} g in that cycle) at t = {t:.2f} s, "
                        f"more than {self.bound:.0%} over the {self.amplitude / G:.3g} g "
                        f"command; stopped and ramped down")
                cut = int(ends[-1])
                self.tail, self.start = x[cut:], self.start + cut
            else:
                self.tail = x
        else:
            self.tail = x
        if self.on_frame is not None:
            self.on_frame(index, n, response)

    def _check_specimen(self, response) -> None:
        if self.specimen_channel is None or self.specimen_limit is None:
            return
        peak = float(np.max(np.abs(response.channels[self.specimen_channel]), initial=0.0))
        if peak > self.specimen_limit:
            raise BackendError(f"{self.what}: the specimen's acceleration reached "
                               f"{peak / G:.3g} g, above its {self.specimen_limit / G:.3g} g "
                               f"limit ([specimen.limits]); stopped and ramped down")


def fitted_amplitude(drive, command: np.ndarray, info, amplitude: float, what: str) -> float:
    """The largest amplitude ≤ ``amplitude`` (m/s²) whose ``drive`` (Trace, m, at that
    amplitude) fits :data:`~shaketest.defaults.STROKE_MARGIN` of the table's limits and whose
    commanded table acceleration ``command`` (m/s²), times the overshoot bound, keeps the
    specimen within its limits: for a default level the user did not choose (docs/safety.md,
    "Levels that fit the table")."""
    from ..defaults import STROKE_MARGIN
    from ..safety.fit import fit_scale
    from ..safety.specimen import SpecimenLimits, predict_specimen

    scale = fit_scale(drive, info.limits, info.moving_mass, info.friction_force, STROKE_MARGIN,
                      what, specimen=info.specimen).scale
    if info.specimen_model is not None:
        lim = info.specimen_limits or SpecimenLimits()
        p = predict_specimen((1 + AMPLITUDE_OVERSHOOT) * command, info.fs, info.specimen_model)
        scale = min(scale, STROKE_MARGIN * lim.acceleration / p.acceleration,
                    STROKE_MARGIN * lim.relative_displacement / p.drift)
    return amplitude * min(1.0, scale)


class SineLoop:
    """Closed-loop amplitude of a sine at one frequency (docs/qualification-sweep.md §3a).

    Plays ``base`` (the rigid drive, m) in frames of whole cycles of at least ``frame_s``
    seconds at a drive gain c that ramps (raised cosine) from frame to frame. After each
    frame the fundamental M of the measured table acceleration against the command's gives
    c* = c̄ A_T/M; a falling c* is taken at once, a rising one by (c*/c̄)^γ and never above
    (1 + margin) times the smallest c* within ``hold_s`` (the specimen's free vibration
    fills a dip again within a few 1/(ζωₙ)), nor where the measured specimen peak would pass
    ``specimen_margin`` of its limit.
    """

    def __init__(self, base: np.ndarray, command: np.ndarray, phase: np.ndarray, c0: float,
                 info, frame_s: float, hold_s: float, specimen_channel=None,
                 specimen_limit=None, on_frame=None):
        from ..defaults import STROKE_MARGIN, SWEEP_RISE_MARGIN
        from ..safety.limits import AT_REST, held_samples

        self.base, self.command, self.phase, self.info = base, command, phase, info
        self.c_end = self.c_next = c0
        self.hold_s, self.margin, self.specimen_margin = hold_s, SWEEP_RISE_MARGIN, STROKE_MARGIN
        self.specimen_channel, self.specimen_limit = specimen_channel, specimen_limit
        self.on_frame = on_frame
        self.gain = np.full(base.size, c0)
        k = np.floor(phase / (2 * np.pi) + 1e-9)
        ends = np.concatenate([np.flatnonzero(np.diff(k)) + 1, [base.size]])
        n_min, start, self.bounds = max(1, int(round(frame_s * info.fs))), 0, []
        for e in ends:
            if e - start >= n_min or e == base.size:
                self.bounds.append((start, int(e)))
                start = int(e)
        # the prediction opens the hold: a response still building up is not boosted
        self.history: list[tuple[float, float]] = [(0.0, c0)]
        self.n_held, self.held, self.played = held_samples(info.fs, info.specimen), AT_REST, []

    def frames(self, what: str):
        from ..safety.limits import require_within_limits
        from ..signals.trace import Trace

        for s, e in self.bounds:
            k = (np.arange(e - s) + 1.0) / (e - s)  # raised cosine: the slope stays continuous
            self.gain[s:e] = self.c_end + (self.c_next - self.c_end) * 0.5 * (1 - np.cos(np.pi * k))
            self.c_end = self.c_next
            seg = self.base[s:e] * self.gain[s:e]
            require_within_limits(Trace(seg, self.info.fs, "m", "drive"), self.info.limits,
                                  self.info.moving_mass, self.info.friction_force,
                                  what=f"{what}, from t = {s / self.info.fs:.2f} s (drive "
                                       f"gain {self.c_end:.3g})",
                                  held=self.held, specimen=self.info.specimen)
            self.held = np.concatenate([self.held, seg])[-self.n_held:]
            self.played.append(seg)
            yield seg

    def observe(self, j: int, n: int, response) -> None:
        s, e = self.bounds[j]
        target = self.command[s:e]
        x = np.column_stack([response.channels["acceleration"][:e - s], target,
                             self.gain[s:e] * target])
        basis = np.column_stack([np.ones(e - s), np.sin(self.phase[s:e]),
                                 np.cos(self.phase[s:e])])
        coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
        m, t, u = np.hypot(coef[1], coef[2])
        peak_t = float(np.max(np.abs(target), initial=0.0))
        if t > 0.25 * np.max(np.abs(self.command)) and m > 0:
            c_bar, c_ideal = u / t, u / m
            t_mid = 0.5 * (s + e) / self.info.fs
            self.history.append((t_mid, c_ideal))
            if c_ideal < c_bar:
                c = c_ideal
            else:
                held = min(ci for ti, ci in self.history if ti >= t_mid - self.hold_s)
                c = min(c_bar * (c_ideal / c_bar) ** 0.8, (1 + self.margin) * held,
                        c_bar * SINE_MAX_RISE)  # a rise excites the specimen: slowly
            self.c_next = float(np.clip(c, 1 / FEEDFORWARD_MAX_GAIN, FEEDFORWARD_MAX_GAIN))
        if self.specimen_channel is not None and self.specimen_limit is not None and t > 0:
            peak = float(np.max(np.abs(response.channels[self.specimen_channel][:e - s]),
                                initial=0.0))
            if peak > 0 and peak_t > 0:
                self.c_next = min(self.c_next, self.specimen_margin * self.specimen_limit
                                  / peak * u / t)
        if self.on_frame is not None:
            self.on_frame(j, n, response)

    @property
    def drive(self) -> np.ndarray:
        return np.concatenate(self.played) if self.played else np.zeros(0)
