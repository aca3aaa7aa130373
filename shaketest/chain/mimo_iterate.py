"""Iterative control of a multi-axis earthquake test: the single-axis passes in matrix form.

The chain of :mod:`shaketest.chain.iterate` with vectors for signals and matrices for FRFs
(docs/multiaxis-chain.md §2). Pass 1 plays d₁ = T⁺ * r_d, passes k ≥ 2 play

    d_k = d_{k−1} + β · T⁺ * e_d,    e_d = E/D₂ of e = r − y_{k−1}      (vectors, n × DOF)

with T⁺ = H⁺ D₂ the matrix FIR of the regularised pseudo-inverse
(:func:`.identify.identify_mimo`, :func:`.invert.design_matrix_inverse`) times the
second-difference response, applied in the displacement domain
for the reason iterate.py gives (H⁺ holds a band-limited double integration whose FIR would ring
for tens of seconds). The error's double integral is the single-axis one per channel, with the
same noise-aware Wiener weight (:func:`shaketest.chain.iterate.double_integral`). Each pass is
played in frames (:func:`shaketest.chain.iterate.frame_bounds`) joined by the single-axis raised
cosine splice, every frame limit-checked by the backend before it moves, and the whole drive is
tapered to rest at both ends (:func:`shaketest.chain.iterate.rest_taper`).

The inverse is the one of the pretest for the whole run: the single-axis online update
re-identifies H from each frame, which in matrix form needs a frame whose drives are
uncorrelated enough to invert G_xx, and an earthquake's components (or one driven axis and the
small compensation of the others) are not; the splice is in place for an inverse that changes
between frames.

``compensation="diagonal"`` inverts only the diagonal of H (each axis as its own single-axis
table, no cross-axis compensation): the baseline against which the coupling the matrix inverse
removes is measured (:mod:`shaketest.chain.mimo_metrics`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..backends.interface import PlaybackInterrupted
from ..signals.frf import Frf
from ..signals.trace import Trace
from .framing import EDGE_SECONDS, frame_bounds, rest_taper, splice_window
from .identify import MimoImpedance, second_difference_response
from .invert import MatrixInverseFilter, design_matrix_inverse, filter_matrix
from .iterate import IterateConfig, double_integral
from .mimo_metrics import PassMetrics, pass_metrics
from .mimo_pretest import dof_acceleration, play_dof_frames
from .regularize import tikhonov_inverse

COMPENSATIONS = ("matrix", "diagonal")


def diagonal_impedance(mimp: MimoImpedance) -> MimoImpedance:
    """The impedance with H's off-diagonal terms dropped: each axis inverted on its own.

    H⁺ is then diag(H_ii⁺) with the same λ(f) and band taper (:func:`tikhonov_inverse`).
    """
    H = mimp.frf.H
    n = min(H.shape[1:])
    H_diag = np.zeros_like(H)
    idx = np.arange(n)
    H_diag[:, idx, idx] = H[:, idx, idx]
    inv = tikhonov_inverse(H_diag, mimp.lam, mimp.frequency, mimp.band)
    return replace(mimp, inverse=replace(mimp.inverse, H=inv))


def displacement_matrix_inverse(mimp: MimoImpedance, taps: int,
                                compensation: str = "matrix") -> MatrixInverseFilter:
    """Matrix FIR of T⁺ = H⁺ D₂ (drive per metre of reference displacement, dimensionless)."""
    if compensation not in COMPENSATIONS:
        raise ValueError(f"compensation {compensation!r}: one of {', '.join(COMPENSATIONS)}")
    if compensation == "diagonal":
        mimp = diagonal_impedance(mimp)
    d2 = second_difference_response(mimp.frequency, mimp.fs)
    inv = mimp.inverse
    scaled = Frf(inv.frequency, inv.H * d2[:, None, None], inv.inputs, inv.outputs,
                 "m", "m", fs=inv.fs)
    return design_matrix_inverse(replace(mimp, inverse=scaled), taps)


@dataclass
class MimoPass:
    """One pass: the DOF drive and DOF accelerations (n × DOF), every channel, and its metrics.

    A pass cut short (:attr:`MimoRun.partial`) has no metrics, and ``frames_done`` of its
    ``n_frames`` frames whole (its series may run into the frame a trip stopped).
    """

    index: int
    compensation: str
    drive: Trace
    acceleration: Trace
    displacement: Trace
    result: object  # MultiAxisResult: every measured channel
    metrics: PassMetrics | None
    frames_done: int | None = None
    n_frames: int | None = None

    @property
    def complete(self) -> bool:
        return self.metrics is not None


@dataclass
class MimoRun:
    """The state of a multi-axis iterative test; grows by one :class:`MimoPass` per pass.

    ``reference`` and ``reference_displacement`` are (n × DOF), m/s² and m (a zero column for
    an axis not driven); ``driven`` names the DOF with a reference. ``baseline`` is an optional
    pass with the diagonal-only inverse, played before the iteration and not part of it;
    ``partial`` the pass playback stopped in, as far as it was measured. ``impedance`` is None
    until the pretest is identified.
    """

    reference: Trace
    reference_displacement: Trace
    impedance: MimoImpedance | None
    config: IterateConfig
    driven: tuple[str, ...]
    info: object  # MultiAxisInfo
    acceleration_noise: np.ndarray | float = 0.0  # per DOF, RMS at fs (m/s², rad/s²)
    passes: list = field(default_factory=list)
    baseline: MimoPass | None = None
    rotd: dict | None = None  # RotD of the last pass against the reference (mimo_metrics)
    partial: MimoPass | None = None

    @property
    def dofs(self) -> tuple[str, ...]:
        return self.reference.channels

    @property
    def stop_reason(self) -> str | None:
        """:func:`shaketest.chain.update.stop_reason` on the worst driven axis's in-band error."""
        from .update import stop_reason

        errors = [p.metrics.worst_inband_error for p in self.passes]
        return stop_reason(errors, self.config.until, self.config.iterations,
                           self.config.stop_on_stall)


def error_displacement(run: MimoRun, acceleration: Trace) -> np.ndarray:
    """E/D₂ of the error r − y per DOF (n × DOF, m): the single-axis double integral per
    column, noise-weighted; zero for an axis whose error is identically zero."""
    err = run.reference.data - acceleration.data
    noise = np.broadcast_to(run.acceleration_noise, (err.shape[1],))
    cols = []
    for k in range(err.shape[1]):
        e = Trace(err[:, k], run.reference.fs, "m/s^2", "error")
        cols.append(double_integral(e, run.config.band, float(noise[k])).data)
    return np.column_stack(cols)


class MatrixFramePlayer:
    """One pass's frames of n × DOF drive, spliced, each limit-checked as it is played."""

    def __init__(self, run: MimoRun, base: np.ndarray | None, error: np.ndarray, gain: float,
                 inverse: MatrixInverseFilter):
        cfg, fs = run.config, run.reference.fs
        self.bounds = frame_bounds(run.reference.npts, int(round(cfg.frame_seconds * fs)))
        self.n_splice = int(round(cfg.splice_seconds * fs))
        edges = rest_taper(run.reference.npts, int(round(EDGE_SECONDS * fs)))[:, None]
        corr = filter_matrix(error, inverse) * edges
        self.drive = gain * corr if base is None else base + gain * corr
        self.played: list[np.ndarray] = []

    def frames(self):
        previous = None
        for s, e in self.bounds:
            seg = self.drive[s:e].copy()
            if previous is not None and self.n_splice:
                w = splice_window(min(self.n_splice, e - s))[:, None]
                n = w.shape[0]
                seg[:n] = (1 - w) * previous[s:s + n] + w * seg[:n]
            previous = self.drive
            self.played.append(seg)
            yield seg


def run_mimo_pass(backend, run: MimoRun, compensation: str = "matrix",
                  on_frame=None, sink=None) -> MimoPass:
    """Play one pass on an open multi-axis session; the iteration's passes are appended to
    ``run.passes``, a diagonal baseline is returned only.

    The first matrix pass (and the baseline) plays T⁺ * r_d; later ones correct the last
    matrix pass by β T⁺ * e_d. With ``sink``
    (:class:`shaketest.chain.iterate_stream.MimoPassStream`) the pass is opened in it
    before its first frame and every frame goes to it as soon as it is measured, before
    ``on_frame`` sees it.
    """
    cfg = run.config
    run.partial = None
    inverse = displacement_matrix_inverse(run.impedance, cfg.taps, compensation)
    if compensation == "diagonal" or not run.passes:
        base, error, gain = None, run.reference_displacement.data, 1.0
    else:
        last = run.passes[-1]
        base, error, gain = last.drive.data, error_displacement(run, last.acceleration), cfg.beta
    player = MatrixFramePlayer(run, base, error, gain, inverse)
    backend.check(player.drive)  # the whole pass, before anything moves
    index = 0 if compensation == "diagonal" else len(run.passes) + 1
    if sink is not None:
        sink.begin(run, index, compensation, len(player.bounds))
    try:
        result = play_dof_frames(backend, player.frames(), len(player.bounds),
                                 _stored_first(player, sink, on_frame))
    except PlaybackInterrupted as exc:
        run.partial = _cut_short(run, index, compensation, player, exc)
        raise
    drive, acc, disp = pass_series(run, player.played, result)
    p = MimoPass(index, compensation, drive, acc, disp, result,
                 pass_metrics(run, acc, disp, result))
    if compensation == "matrix":
        run.passes.append(p)
    return p


def _stored_first(player: MatrixFramePlayer, sink, on_frame):
    """The frame callback: frame j to ``sink`` (its drive as played), then ``on_frame``."""
    if sink is None:
        return on_frame

    def observe(j: int, n: int, result) -> None:
        sink.frame(player.played[j], result)
        if on_frame is not None:
            on_frame(j, n, result)
    return observe


def pass_series(run: MimoRun, played: list, result) -> tuple[Trace, Trace, Trace]:
    """The DOF drive, acceleration and displacement (n × DOF) of the frames ``played`` and
    their ``result`` (the drive cut to the samples measured)."""
    fs, dofs = run.reference.fs, run.dofs
    n = result.data.shape[0]
    drive = run.reference.with_data(np.concatenate(played)[:n], units=run.info.drive_units,
                                    name="drive")
    acc = dof_acceleration(result, dofs, fs)
    disp = Trace(np.column_stack([result[f"{d}.displacement"] for d in dofs]), fs,
                 tuple(result.unit(f"{d}.displacement") for d in dofs), "displacement", {},
                 dofs)
    return drive, acc, disp


def _cut_short(run: MimoRun, index: int, compensation: str, player: MatrixFramePlayer,
               exc: PlaybackInterrupted) -> MimoPass | None:
    """The pass as far as it was measured when playback stopped (None if nothing was)."""
    if exc.partial is None:
        return None
    drive, acc, disp = pass_series(run, player.played, exc.partial)
    return MimoPass(index, compensation, drive, acc, disp, exc.partial, None,
                    exc.frames_done, len(player.bounds))
