"""Online correction of the drive within one run: the frames just measured correct the drive of
the frames still to come, so that a specimen that changes part-way through the run (a yielding
one softens) is still reproduced (docs/theory.md §6.2).

After frame j the ratio of what the frame was to reproduce to what it achieved, both projected
on the frame's drive,

    T_j(f) = S_dr(f) / S_dy(f)          (reference r and response y against the drive d)

says by how much the drive must change, per frequency, for the response to become the
reference: the frame, played with the factor M_j, needed N_j = M_j T_j. A running complex
factor M(f) (1 at the start of the run) is stepped towards the mean of two frames' needs,

    M ← M + μ (½ (N_j + N_{j−1}) − M)

only where, in both frames, both coherences (drive→response, drive→reference) reach
``coherence_min`` and |T − 1| exceeds both ``significance`` times the estimate's own
standard error and ``deadband``, and where the two frames agree with each other better than
with M (|N_j − N_{j−1}| ≤ ½ |½ (N_j + N_{j−1}) − M|). The step is clipped to ``step_max``, and M to
``|M − 1| ≤ correction_max``. Every frame still to be played is the run's drive filtered by M
(a zero-padded FFT over the whole record, so nothing is truncated; the rest taper kept). Where
the update is refused (every frequency gated out, or the corrected drive would pass the table's
limits or a storey's drift limit), M keeps its last accepted value.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..defaults import (
    CORRECTION_COHERENCE_MIN,
    CORRECTION_DEADBAND,
    CORRECTION_GAIN,
    CORRECTION_MAX,
    CORRECTION_NPERSEG,
    CORRECTION_SIGNIFICANCE,
    CORRECTION_STEP_MAX,
    ONLINE_CORRECTION,
    ONLINE_CORRECTION_MODES,
)
from ..errors import InputError


@dataclass(frozen=True)
class CorrectionSettings:
    """How far the online correction may go (dimensionless; docs/theory.md §6.2)."""

    gain: float = CORRECTION_GAIN
    coherence_min: float = CORRECTION_COHERENCE_MIN
    significance: float = CORRECTION_SIGNIFICANCE
    deadband: float = CORRECTION_DEADBAND
    step_max: float = CORRECTION_STEP_MAX
    correction_max: float = CORRECTION_MAX


@dataclass(frozen=True)
class FrameCorrection:
    """What one frame's measurement did to the correction.

    ``updated_bins`` frequencies took a step (of at most ``largest_step``, |ΔM|); ``largest``
    is max |M − 1| in band after it; ``refused`` says why M was kept as it was (None: updated).
    """

    frame: int
    updated_bins: int
    largest_step: float
    largest: float
    refused: str | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def resolve_mode(mode: str, yielding: bool) -> bool:
    """Whether the correction runs: ``on``, ``off``, or ``auto`` (on for a yielding specimen).

    Raises
    ------
    InputError
        On an unknown mode, naming the option and the choices.
    """
    if mode not in ONLINE_CORRECTION_MODES:
        raise InputError(f"--online-correction {mode}: choose one of "
                         f"{', '.join(ONLINE_CORRECTION_MODES)} (default {ONLINE_CORRECTION})")
    return mode == "on" or (mode == "auto" and yielding)


def corrector_for(config, fs: float, info) -> DriveCorrector | None:
    """The corrector of one pass: ``config.online_correction`` resolved for the backend
    ``info`` (a yielding specimen when it declares ``storeys``); None when off."""
    if not resolve_mode(config.online_correction, info.storeys is not None):
        return None
    return DriveCorrector(fs, config.band, CORRECTION_NPERSEG, CorrectionSettings())


def frame_ratio(drive: np.ndarray, reference: np.ndarray, response: np.ndarray, fs: float,
                nperseg: int):
    """T = S_dr / S_dy of one frame, its two coherences and the number of averages.

    Returns (f Hz, T, γ²_dy, γ²_dr, averages); Hann windows with half overlap. ``drive`` is
    best given prewhitened (:func:`prewhitened`): the ratio does not depend on it, but the
    window's leakage of a displacement's strong low frequencies would swamp the coherence.
    """
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import csd, welch

    kw = dict(fs=fs, nperseg=nperseg, noverlap=nperseg // 2, detrend=False)
    f, s_dd = welch(drive, **kw)
    _, s_dr = csd(drive, reference, **kw)
    _, s_dy = csd(drive, response, **kw)
    _, s_rr = welch(reference, **kw)
    _, s_yy = welch(response, **kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.abs(s_dy) > 0, s_dr / s_dy, 1.0)
        coh_dy = np.nan_to_num(np.abs(s_dy) ** 2 / (s_dd * s_yy))
        coh_dr = np.nan_to_num(np.abs(s_dr) ** 2 / (s_dd * s_rr))
    averages = max(1, (drive.size - nperseg) // (nperseg // 2) + 1)
    return f, ratio, coh_dy, coh_dr, averages


def prewhitened(drive: np.ndarray, fs: float) -> np.ndarray:
    """The drive's central second difference (m/s²; 0 at both ends): the displacement
    drive's spectrum falls as 1/f², its second difference is as flat as the reference's."""
    out = np.zeros(drive.size)
    out[1:-1] = (drive[2:] - 2.0 * drive[1:-1] + drive[:-2]) * fs * fs
    return out


def standard_error(coh: np.ndarray, averages: int) -> np.ndarray:
    """Relative standard error of an averaged FRF estimate, √((1 − γ²) / (2 n γ²))."""
    c = np.clip(coh, 1e-12, 1.0)
    return np.sqrt((1.0 - c) / (2.0 * averages * c))


def _clip_magnitude(z: np.ndarray, largest: float) -> np.ndarray:
    mag = np.abs(z)
    return np.where(mag > largest, z * largest / np.maximum(mag, 1e-300), z)


class DriveCorrector:
    """The running factor M(f) of one run and the drive it makes (module docstring).

    Parameters
    ----------
    fs : float
        Sample rate, Hz.
    band : (float, float)
        Where M may differ from 1, Hz.
    nperseg : int
        Welch segment of a frame's estimate, samples.
    """

    def __init__(self, fs: float, band, nperseg: int, settings: CorrectionSettings):
        self.fs, self.band, self.nperseg, self.settings = fs, tuple(band), nperseg, settings
        self.frequency = np.fft.rfftfreq(nperseg, 1.0 / fs)
        self.factor = np.ones(self.frequency.size, dtype=complex)
        self._accepted = self.factor.copy()
        self._played = self.factor.copy()
        self._previous = None  # (needed factor, significant) of the frame before
        self.log: list[FrameCorrection] = []
        self._filtered_for = None
        self._filtered = np.zeros(0)

    @property
    def active(self) -> bool:
        """Whether M differs from 1 anywhere (the drive is then filtered)."""
        return bool(np.any(self.factor != 1.0))

    def mark_played(self) -> None:
        """Note the factor the frame about to play is filtered with (M, or 1 if refused)."""
        self._played = self.factor.copy() if self.active else np.ones_like(self.factor)

    def step(self, frame: int, drive, reference, response) -> FrameCorrection:
        """Step M from one measured frame (m, m/s², m/s²); the step is provisional until the
        next frame is judged (:meth:`refuse` undoes it).

        The factor the frame needed is N = M_played · T. A frequency is stepped only where
        this frame and the one before both found N significantly away from 1 and agree with
        each other better than with the current M (a change seen twice, not one frame's
        content or noise); M then moves towards their mean.
        """
        s = self.settings
        if drive.size < 2 * self.nperseg:
            return self._record(frame, 0, 0.0, "frame shorter than two Welch segments")
        f, ratio, coh_dy, coh_dr, n = frame_ratio(prewhitened(drive, self.fs), reference,
                                                  response, self.fs, self.nperseg)
        sigma = np.hypot(standard_error(coh_dy, n), standard_error(coh_dr, n))
        in_band = (f >= self.band[0]) & (f <= self.band[1])
        significant = (in_band & (coh_dy >= s.coherence_min) & (coh_dr >= s.coherence_min)
                       & (np.abs(ratio - 1.0) > np.maximum(s.significance * sigma,
                                                            s.deadband)))
        needed = self._played * ratio
        previous, self._previous = self._previous, (needed, significant)
        if not significant.any():
            return self._record(frame, 0, 0.0, "nothing coherent and significant")
        if previous is None:
            return self._record(frame, 0, 0.0, "a change must be seen in two frames")
        target = 0.5 * (needed + previous[0])
        take = (significant & previous[1]
                & (np.abs(needed - previous[0]) <= 0.5 * np.abs(target - self.factor)))
        if not take.any():
            return self._record(frame, 0, 0.0, "not seen in two frames in a row")
        delta = np.where(take, _clip_magnitude(s.gain * (target - self.factor), s.step_max),
                         0.0)
        new = 1.0 + _clip_magnitude(self.factor + delta - 1.0, s.correction_max)
        largest_step = float(np.max(np.abs(new - self.factor)))
        self._accepted, self.factor = self.factor, new
        return self._record(frame, int(take.sum()), largest_step, None)

    def refuse(self, reason: str) -> bool:
        """Undo the last step (the corrected drive was refused), noting why; once no step is
        left to undo, M goes back to 1. Returns whether a correction is still active."""
        if np.array_equal(self.factor, self._accepted):
            self._accepted = np.ones_like(self.factor)
        self.factor = self._accepted
        last = self.log[-1] if self.log else FrameCorrection(0, 0, 0.0, 0.0)
        self.log[-1:] = [FrameCorrection(last.frame, 0, 0.0, self._largest(), reason)]
        return self.active

    def summary(self) -> dict:
        """What the artifact keeps of the pass's correction: every frame's record
        (:class:`FrameCorrection`) and the final factor's largest |M − 1|."""
        return {"frames": [r.as_dict() for r in self.log], "largest": self._largest(),
                "settings": asdict(self.settings)}

    def _largest(self) -> float:
        return float(np.max(np.abs(self.factor - 1.0)))

    def _record(self, frame, bins, step, refused) -> FrameCorrection:
        rec = FrameCorrection(frame, bins, step, self._largest(), refused)
        self.log.append(rec)
        return rec

    def apply(self, drive: np.ndarray, edges: np.ndarray) -> np.ndarray:
        """``drive`` (m) filtered by M, times the rest taper ``edges``; ``drive`` itself while
        M is 1. Cached for the same drive array and factor."""
        if not self.active:
            return drive
        source, factor = self._filtered_for or (None, None)
        if source is not drive or not np.array_equal(factor, self.factor):
            self._filtered = self.filtered(drive) * edges
            # the source array itself is kept, not its id: a freed array's id is reused
            self._filtered_for = (drive, self.factor.copy())
        return self._filtered

    def filtered(self, x: np.ndarray) -> np.ndarray:
        """``x`` filtered by M over the zero-padded record (the circular wrap in the padding)."""
        n = x.size
        nfft = 1 << int(np.ceil(np.log2(2 * n)))
        f = np.fft.rfftfreq(nfft, 1.0 / self.fs)
        m = (np.interp(f, self.frequency, self.factor.real)
             + 1j * np.interp(f, self.frequency, self.factor.imag))
        return np.fft.irfft(np.fft.rfft(x, nfft) * m, nfft)[:n]

    def predicted_acceleration(self, reference: np.ndarray) -> np.ndarray:
        """The table acceleration the corrected drive asks for if the table had not changed:
        the reference filtered by M (m/s²), what the storey-drift check judges."""
        return self.filtered(reference) if self.active else reference
