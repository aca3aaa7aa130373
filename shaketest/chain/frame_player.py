"""One pass's frames: each frame's drive from the inverse identified so far, spliced into the
previous frame's, checked against the table's limits before it plays, and the inverse
re-identified from what the frame measured (paper Steps 4–8; the equations are in
:mod:`shaketest.chain.iterate`'s docstring).
"""

from __future__ import annotations

import numpy as np

from ..backends.interface import Response
from ..safety.limits import AT_REST, held_samples, require_within_limits
from ..signals.trace import Trace
from .framing import EDGE_SECONDS, frame_bounds, rest_taper, splice_window
from .identify import Impedance, SpectraConfig, identify, second_difference_response
from .impedance_merge import merge
from .invert import InverseFilter, design_inverse, filter_aligned
from .online_correction import DriveCorrector, corrector_for
from .pass_buffer import PassBuffer


def displacement_inverse(imp: Impedance, taps: int) -> InverseFilter:
    """FIR of T⁻¹ = H⁻¹ D₂: drive per metre of reference displacement, dimensionless.

    D₂(f) = −(2 fs sin(πf/fs))² is the response of the central second difference, the exact
    relation between the conditioned reference displacement and acceleration.
    """
    from dataclasses import replace

    d2 = second_difference_response(imp.frequency, imp.fs)
    return design_inverse(replace(imp, H_inv=imp.H_inv * d2), taps)


class FramePlayer:
    """Produces one pass's frames and learns from each response (Steps 4–8).

    ``run`` is the :class:`~shaketest.chain.iterate.IterationRun` the pass belongs to (its
    ``impedance`` is updated frame by frame when the configuration asks for the online update).
    ``reference`` (m/s²) is what the pass is to reproduce: ``run.reference``, or a staged
    level's (:func:`shaketest.chain.levels.level_reference`).
    """

    def __init__(self, run, base: np.ndarray | None, error: Trace, gain: float,
                 info, on_frame=None, keep=None, sink=None, reference: Trace | None = None):
        self.run, self.base, self.error, self.gain = run, base, error, gain
        self.reference = run.reference if reference is None else reference
        self.info, self.on_frame = info, on_frame
        cfg = run.config
        fs = run.reference.fs
        self.bounds = frame_bounds(run.reference.npts, int(round(cfg.frame_seconds * fs)))
        self.n_splice = int(round(cfg.splice_seconds * fs))
        self.inverse = displacement_inverse(run.impedance, cfg.taps)
        # the pass's drive and response are filled in place, frame by frame: a long pass
        # then holds each array once, without per-frame pieces left to fragment the heap
        self._drive = np.empty(run.reference.npts)
        self.filled = 0
        self.measured = PassBuffer(run.reference.npts, keep)
        self.sink = sink
        self.n_held = held_samples(self.info.fs, self.info.specimen)
        self.held = AT_REST  # the commands the next frame continues from
        self.edges = rest_taper(run.reference.npts, int(round(EDGE_SECONDS * fs)))
        self._candidate_for: InverseFilter | None = None
        self._candidate = np.zeros(0)
        #: the online correction of the drive still to play (None: off; docs/theory.md §6.2)
        self.corrector: DriveCorrector | None = corrector_for(cfg, fs, info)

    def candidate(self) -> np.ndarray:
        """The whole drive as the current inverse would make it, at rest at both ends.

        Recomputed only when the inverse has changed since the last frame.
        """
        if self._candidate_for is not self.inverse:
            corr = filter_aligned(self.error.data, self.inverse) * self.edges
            self._candidate = (self.gain * corr if self.base is None
                               else self.base + self.gain * corr)
            self._candidate_for = self.inverse
        return self._candidate

    def _segment(self, drive, previous, s, e) -> np.ndarray:
        seg = drive[s:e].copy()
        if previous is not None and self.n_splice:
            w = splice_window(min(self.n_splice, e - s))
            n = w.size
            seg[:n] = (1 - w) * previous[s:s + n] + w * seg[:n]
        return seg

    def frames(self):
        previous = None
        for j, (s, e) in enumerate(self.bounds):
            drive = self.candidate()
            if self.corrector is not None:
                if self.corrector.active:
                    drive = self._corrected(drive, previous, s, e)
                self.corrector.mark_played()
            seg = self._segment(drive, previous, s, e)
            t0 = s / self.run.reference.fs
            require_within_limits(Trace(seg, self.info.fs, "m", "drive"), self.info.limits,
                                  self.info.moving_mass, self.info.friction_force,
                                  what=f"drive frame {j + 1} (from t = {t0:.2f} s)", held=self.held,
                                  specimen=self.info.specimen)
            previous = drive
            self.held = np.concatenate([self.held, seg])[-self.n_held:]
            self._drive[s:e] = seg
            self.filled = e
            yield seg

    def _corrected(self, drive, previous, s, e) -> np.ndarray:
        """The drive filtered by the online correction, or with its last step undone when that
        would pass the table's limits or a storey's drift limit (docs/theory.md §6.2)."""
        from ..safety.limits import drive_exceedances
        from ..safety.storey_drift import predict_storey_drifts

        c = self.corrector
        while c.active:
            corrected = c.apply(drive, self.edges)
            seg = self._segment(corrected, previous, s, e)
            info = self.info
            if drive_exceedances(Trace(seg, info.fs, "m", "drive"), info.limits,
                                 info.moving_mass, info.friction_force, self.held,
                                 info.specimen):
                reason = "the corrected drive would pass the table's limits"
            elif info.storeys is not None and np.any(predict_storey_drifts(
                    c.predicted_acceleration(self.reference.data), info.fs,
                    info.storeys).bound >= info.storeys.drift_limit):
                reason = "the corrected drive would pass a storey's drift limit"
            else:
                return corrected
            c.refuse(reason)  # back to the last accepted factor; none left: M = 1
        return drive

    def observe(self, j: int, n: int, response: Response) -> None:
        cfg = self.run.config
        s, e = self.bounds[j]
        self.measured.add(response)
        if self.sink is not None:
            self.sink.frame(self._drive[s:e], response)
        if self.corrector is not None:
            self.corrector.step(j + 1, self._drive[s:e], self.reference.data[s:e],
                                response.acceleration.data)
        if cfg.online_update:
            drive = Trace(self._drive[s:e], self.info.fs, "m", "drive")
            new = identify(drive, response.acceleration, cfg.band,
                           config=SpectraConfig(nperseg=cfg.frame_nperseg),
                           coherence_min=self.run.impedance.coherence_min)
            self.run.impedance = merge(self.run.impedance, new, cfg.coherence_min,
                                       cfg.merge_alpha)
            self.inverse = displacement_inverse(self.run.impedance, cfg.taps)
        if self.on_frame is not None:
            self.on_frame(j, n, response)

    @property
    def drive(self) -> np.ndarray:
        """The drive of the frames played so far, m."""
        return self._drive[:self.filled]
