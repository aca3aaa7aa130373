"""The MIMO pretest: uncorrelated band-limited noise on every DOF at once, on a multi-axis table.

Every DOF gets its own noise drive (:func:`shaketest.chain.pretest.noise_drive`, the single-axis
pretest's shape and level, with seeds ``seed``, ``seed + 1``, ...), all played together in one
run (docs/multiaxis-chain.md §1). Independent seeds make the drives uncorrelated, so the input
cross-spectral matrix G_xx is nearly diagonal and H1 = G_yx G_xx⁻¹ is well conditioned with
one run, and every column of H is excited under the same bearing state (the planar bearing's
friction depends on the speed vector, so a pretest of one axis at a time would identify the
cross terms with the other axis at rest, where the bearing is much stiffer). Yaw (rad) is
scaled to the same actuator stroke as the translations (its noise is the translational noise
divided by the largest lever arm of the geometry matrix), and down to a peak of half the yaw
limit where that is less.

The whole drive is limit-checked before anything moves
(:meth:`~shaketest.backends.multiaxis_backend.MultiAxisSimBackend.check`, every actuator and
yaw), then played with :func:`play_dof_frames`: each frame is checked again by the backend as it
is played, and a failure ramps every actuator down.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..backends.interface import PlaybackInterrupted
from ..backends.multiaxis_sim import MultiAxisResult
from ..defaults import MULTIAXIS_PRETEST_FRAME_S, MULTIAXIS_PRETEST_YAW_FRACTION
from ..signals.trace import Trace
from .pretest import PretestConfig, noise_drive
from .stopped import trip_of

#: frames of a played multi-axis drive, s
FRAME_SECONDS = MULTIAXIS_PRETEST_FRAME_S
#: the yaw noise's peak is at most this fraction of the yaw limit
YAW_FRACTION = MULTIAXIS_PRETEST_YAW_FRACTION


def join_results(parts: list[MultiAxisResult]) -> MultiAxisResult:
    """One result of consecutive frames (same channels)."""
    first = parts[0]
    return MultiAxisResult(np.concatenate([p.data for p in parts]), first.names, first.units,
                           first.fs)


def play_dof_frames(backend, frames, n_frames: int, on_frame=None) -> MultiAxisResult:
    """Play (n × DOF) frames on an open multi-axis session, lazily, as :func:`play_frames` does.

    ``frames`` is consumed one at a time, after ``on_frame(j, n_frames, result)`` has seen the
    previous frame's response (a stage may compute frame j+1 from frame j).

    Raises
    ------
    PlaybackInterrupted
        On any failure (a refused frame, a trip, Ctrl-C), after ramping the table down; its
        ``partial`` is what was measured (:func:`measured_so_far`) and ``frames_done`` the
        whole frames among it.
    """
    parts: list[MultiAxisResult] = []
    try:
        for j, frame in enumerate(frames):
            parts.append(backend.play(frame))
            if on_frame is not None:
                on_frame(j, n_frames, parts[-1])
    except (Exception, KeyboardInterrupt) as exc:
        try:
            backend.ramp_down()
        except Exception:  # the original failure is the one to report
            pass
        why = ("interrupted by user" if isinstance(exc, KeyboardInterrupt)
               else str(exc) or type(exc).__name__)  # MemoryError() says nothing itself
        raise PlaybackInterrupted(f"playback stopped after {len(parts)} of {n_frames} frames: "
                                  f"{why}", measured_so_far(parts, exc), len(parts)) from exc
    return join_results(parts)


def measured_so_far(parts: list[MultiAxisResult], exc: BaseException):
    """The whole frames played and, after an interlock trip, the tripped frame up to the trip
    (its ``partial``), cut before the first sample that is not finite; None if nothing."""
    tripped = getattr(trip_of(exc), "partial", None)
    if isinstance(tripped, MultiAxisResult):
        parts = parts + [tripped]
    if not parts:
        return None
    joined = join_results(parts)
    bad = np.flatnonzero(~np.all(np.isfinite(joined.data), axis=1))
    n = int(bad[0]) if bad.size else joined.data.shape[0]
    if n == 0:
        return None
    return MultiAxisResult(joined.data[:n], joined.names, joined.units, joined.fs)


def dof_noise_drive(config: PretestConfig, info) -> Trace:
    """Uncorrelated noise drives, one per DOF of ``info`` (n × DOF; m, and rad for roll, pitch
    and yaw: the stroke's level over the largest lever arm, at most :data:`YAW_FRACTION` of the
    angle's limit)."""
    from ..plant.multiaxis_model import ROTATIONS

    cols, units = [], []
    for k, dof in enumerate(info.dofs):
        d = noise_drive(replace(config, seed=config.seed + k), info.fs).data
        if dof in ROTATIONS:
            d = d / _arm(info, dof)
            peak = float(np.max(np.abs(d)))
            limit = YAW_FRACTION * info.dof_limits[dof].stroke
            d = d * min(1.0, limit / peak) if peak > 0 else d
        cols.append(d)
        units.append(info.drive_units[k])
    return Trace(np.column_stack(cols), info.fs, tuple(units), "drive",
                 {"pretest": dict(config.as_dict(), seeds=[config.seed + k for k in
                                                            range(len(info.dofs))],
                                  simultaneous=True)},
                 info.dofs, history=(f"MIMO pretest: uncorrelated noise on {len(info.dofs)} "
                                     f"DOF at {config.level:g} {config.level_units} RMS each",))


def _arm(info, dof: str) -> float:
    """The largest lever arm of a rotational DOF in the transformation matrix, m."""
    return float(np.max(np.abs(info.transformation[:, info.dofs.index(dof)])))


@dataclass
class MimoPretest:
    """A played MIMO pretest: the drive (n × DOF), the DOF accelerations (n × DOF) and every
    measured channel."""

    drive: Trace
    response: Trace
    result: MultiAxisResult
    config: PretestConfig


def dof_acceleration(result: MultiAxisResult, dofs, fs: float) -> Trace:
    """The measured DOF accelerations (``x.acceleration`` ...) as one (n × DOF) trace."""
    cols = [result[f"{d}.acceleration"] for d in dofs]
    units = tuple(result.unit(f"{d}.acceleration") for d in dofs)
    return Trace(np.column_stack(cols), fs, units, "acceleration", {}, tuple(dofs))


def run_mimo_pretest(backend, config: PretestConfig, on_frame=None) -> MimoPretest:
    """Make and play the MIMO pretest on an open multi-axis session."""
    info = backend.info
    drive = dof_noise_drive(config, info)
    backend.check(drive.data)
    n = int(round(FRAME_SECONDS * info.fs))
    starts = range(0, drive.npts, n)
    result = play_dof_frames(backend, (drive.data[s:s + n] for s in starts), len(starts),
                             on_frame)
    return MimoPretest(drive, dof_acceleration(result, info.dofs, info.fs), result, config)
