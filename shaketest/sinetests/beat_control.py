"""The sine-beat's amplitude control: each beat's drive gain from the one before it.

A beat starts from rest at the same frequency as every other beat, so the table answers each
the same way: a gain g = M/(c A) (measured fitted amplitude over the commanded one times the
drive gain c). The first beat is played at the gain the prediction asks for, c₀ = 1/|R(f)| cut
only (never boosted, :func:`shaketest.chain.amplitude.feedforward_gain`); after each beat the
next is played at c_{k+1} = c_k / r_k (r_k = M_k/A), raised by at most
:data:`~shaketest.defaults.BEAT_MAX_RISE` and kept where the measured specimen peak stays
within :data:`~shaketest.defaults.STROKE_MARGIN` of its limit (docs/qualification-sweep.md
§6a). The gain is changed only between beats, when the table rests at the centre, so the
drive stays continuous.
"""

from __future__ import annotations

import numpy as np

from ..backends.interface import Backend, Response, play_frames
from ..defaults import BEAT_MAX_RISE, FEEDFORWARD_MAX_GAIN, STROKE_MARGIN
from ..safety.limits import AT_REST, held_samples, require_within_limits
from ..signals.trace import Trace
from ..signals.units import G


def first_beat_gain(backend: Backend, freq: float, what: str) -> float:
    """c₀: the rigid drive cut by the predicted table response |R(f)| where it is above 1
    (refused beyond :data:`~shaketest.defaults.FEEDFORWARD_MAX_GAIN`), else 1."""
    from ..chain.amplitude import feedforward_gain, table_ratio

    ratio = table_ratio(backend, [freq])
    return float(min(1.0, abs(feedforward_gain(ratio, what)[0])))


def beat_amplitude(x: np.ndarray, t: np.ndarray, spec) -> float:
    """Least-squares amplitude of sin(Ωt)(a sin ωt + b cos ωt) in ``x`` at local times ``t``:
    √(a² + b²), units of ``x`` (the lag of the table shows in b, not in the amplitude)."""
    env = np.sin(np.pi * np.clip(t, 0, spec.beat_seconds) / spec.beat_seconds)
    w = 2 * np.pi * spec.freq
    basis = np.column_stack([env * np.sin(w * t), env * np.cos(w * t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(*coef))


class BeatPlayer:
    """Frames of at most ``frame_samples`` of each beat period (beat and pause), the beat's
    drive gain set at its start from the beat before (:meth:`next_gain`)."""

    def __init__(self, spec, bd, info, c0: float, frame_samples: int,
                 specimen_channel: str | None, specimen_limit: float | None, on_frame=None):
        self.spec, self.bd, self.info, self.on_frame = spec, bd, info, on_frame
        self.specimen_channel, self.specimen_limit = specimen_channel, specimen_limit
        n = bd.drive.npts
        starts = list(bd.windows[:, 0]) + [n]
        self.periods = [(int(s), int(e)) for s, e in zip(starts[:-1], starts[1:], strict=True)]
        self.bounds = [(s + k, min(s + k + frame_samples, e)) for s, e in self.periods
                       for k in range(0, e - s, frame_samples)]
        self.gains = np.full(len(self.periods), np.nan)  # c per beat, as played
        self.gain = np.ones(n)
        self.c = c0
        self.acc: list[np.ndarray] = []
        self.specimen: list[np.ndarray] = []
        self.n_held = held_samples(info.fs, info.specimen)
        self.held = AT_REST

    def frames(self):
        beat = -1
        for s, e in self.bounds:
            k = int(np.searchsorted([p[0] for p in self.periods], s, side="right")) - 1
            if k != beat:
                beat = k
                if k > 0:
                    self.c = self.next_gain(k - 1)
                self.gains[k] = self.c
            self.gain[s:e] = self.c
            seg = self.bd.drive.data[s:e] * self.c
            require_within_limits(Trace(seg, self.info.fs, "m", "drive"), self.info.limits,
                                  self.info.moving_mass, self.info.friction_force,
                                  what=f"beat {k + 1} at {self.spec.amplitude / G:.3g} g "
                                       f"(drive gain {self.c:.3g})",
                                  held=self.held, specimen=self.info.specimen)
            self.held = np.concatenate([self.held, seg])[-self.n_held:]
            yield seg

    def observe(self, j: int, n: int, response: Response) -> None:
        self.acc.append(np.asarray(response.channels["acceleration"], dtype=float))
        if self.specimen_channel is not None:
            self.specimen.append(np.asarray(response.channels[self.specimen_channel]))
        if self.on_frame is not None:
            self.on_frame(j, n, response)

    def next_gain(self, k: int) -> float:
        """c_{k+1} from beat k as measured up to the next beat (§6a): the largest fundamental
        of its whole cycles (what the overshoot guard judges; a table slow to answer at a
        resonance carries it past the beat's window) and its specimen peak."""
        from ..chain.amplitude import cycle_fundamentals

        s, e = self.periods[k]
        acc = np.concatenate(self.acc)[s:e]
        phase = 2 * np.pi * self.spec.freq * np.arange(acc.size) / self.info.fs
        amps, _ = cycle_fundamentals(acc, phase)
        # and the beat's fitted amplitude, which a response flatter than the half-sine
        # envelope puts above its largest cycle (by up to 4/π)
        w = min(int(self.bd.windows[k][1]) - s, acc.size)
        fitted = beat_amplitude(acc[:w], np.arange(w) / self.info.fs, self.spec)
        top = max(float(amps.max()) if amps.size else 0.0, fitted)
        # a specimen still ringing when the next beat starts shakes the table by the
        # fundamental of the pause's last cycles, which may add to that beat: aimed below by it
        ring = float(amps[-2:].max()) if amps.size > 2 else 0.0
        target = max(self.spec.amplitude - ring, 0.5 * self.spec.amplitude)
        c = self.c
        if top > 0:
            c = min(c * target / top, c * BEAT_MAX_RISE)
        if self.specimen:
            peak = float(np.max(np.abs(np.concatenate(self.specimen)[s:e]), initial=0.0))
            if peak > 0 and self.specimen_limit is not None:
                c = min(c, self.c * STROKE_MARGIN * self.specimen_limit / peak)
        return float(min(c, FEEDFORWARD_MAX_GAIN))

    @property
    def drive(self) -> np.ndarray:
        return self.bd.drive.data * self.gain


def play_beats(backend: Backend, spec, bd, guard, player: BeatPlayer) -> Response:
    """Play the beats through ``guard`` (an OvershootGuard calling ``player.observe``)."""
    return play_frames(backend, player.frames(), len(player.bounds), guard)
