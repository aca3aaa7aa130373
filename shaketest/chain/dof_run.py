"""A multi-axis earthquake test's run: components → pretest → H, H⁺ → passes in matrix form.

:func:`run_dof_test` runs an :class:`~shaketest.chain.earthquake.EarthquakeTest` on a
multi-axis plant for :func:`shaketest.chain.earthquake.run_earthquake_test` (the one entry
for every table; docs/multiaxis-chain.md): it conditions the record's components per axis
(:mod:`.components`), plays the MIMO pretest (:mod:`.mimo_pretest`), identifies H1 and its
Tikhonov pseudo-inverse (:func:`shaketest.chain.identify.identify_mimo`), runs the passes
(:mod:`.mimo_iterate`) and writes the ``iterate-mimo`` artifact once the pretest is identified
and every pass frame by frame as it is measured (:class:`.iterate_stream.MimoPassStream`).
Each pass (and the pretest) runs on a fresh session whose sensor noise is seeded ``seed + pass``
(see :func:`shaketest.chain.earthquake.pass_backend`: one noise realisation repeated every pass
would be learnt by the drive update); the pass number also keeps a resumed run
(:func:`.iterate_artifact.resume_mimo_run`) identical to an uninterrupted one.
"""

from __future__ import annotations

import numpy as np

from ..artifacts import write_artifact
from ..backends.interface import PlaybackInterrupted
from ..errors import BackendError, InputError
from .stopped import mark_stopped


def new_run(test) -> tuple:
    """The run before its pretest: the components conditioned per axis, no impedance yet;
    and its ``source`` (the table's provenance)."""
    from .components import condition_components, select_components
    from .mimo_iterate import MimoRun

    info = test.new_backend().describe()
    chosen = select_components(test.record, info.dofs, test.components, test.axes)
    ref, ref_d, _ = condition_components(chosen, info, info.moving_mass, test.pga_g,
                                         test.config.band, test.fit_stroke)
    test.config.check(ref.channel(0))
    run = MimoRun(ref, ref_d, None, test.config, tuple(chosen), info,
                  np.asarray(info.acceleration_noise, dtype=float))
    return run, {"backend": info.provenance, "backend_name": info.name}


def identify_table(test, run, source: dict, on_frame=None) -> None:
    """Play the MIMO pretest on a fresh session and set ``run.impedance`` (H1, H⁺) and
    ``source["identification"]``."""
    from .identify import identify_mimo, require_enough_segments
    from .mimo_pretest import run_mimo_pretest

    fs = run.info.fs  # refused before anything plays
    require_enough_segments(int(round(test.pretest.duration * fs)), fs, test.config.band,
                            len(run.info.dofs))
    with test.new_backend() as backend:
        pt = run_mimo_pretest(backend, test.pretest, on_frame)
    mimp = identify_mimo(pt.drive, pt.response, test.config.band)
    sel = mimp.in_band()
    source["identification"] = {
        "pretest": "run in-line, uncorrelated noise on every DOF at once",
        "coherence_min_in_band": mimp.frf.coherence[sel].min(axis=0).tolist(),
        "condition_max_in_band": float(mimp.frf.condition[sel].max()),
        "regularised_fraction": float(np.mean(mimp.lam[sel] > 0))}
    run.impedance = mimp


class DofTestRun:
    """One run of ``test`` written to ``output`` (None: kept in memory only): started afresh
    (:meth:`start`) or from the file (:meth:`resume`), then played pass by pass (:meth:`play`)."""

    def __init__(self, test, output=None, on_pass=None, on_frame=None):
        self.test, self.output, self.on_pass, self.on_frame = test, output, on_pass, on_frame
        self.parameters = test.parameters()
        self.run = self.source = self.stream = None

    def save(self, reason: str | None = None, stop: BaseException | None = None) -> None:
        """Write the run as it stands (``reason``: why it is incomplete; ``stop``: the
        interruption, recorded with :func:`~shaketest.chain.stopped.mark_stopped`); a pass
        being written frame by frame is closed in its file
        (:class:`.iterate_stream.MimoPassStream`)."""
        from .mimo_iterate_artifact import mimo_iterate_artifact

        if self.output is None:
            return
        if self.stream is not None and self.stream.active:
            self.stream.end(self.run, reason, stop)
            return
        art = mimo_iterate_artifact(self.run, self.parameters, self.source, reason)
        if stop is not None:
            mark_stopped(art, stop)
        write_artifact(self.output, art)

    def start(self) -> None:
        """Condition the components, play the pretest and identify (or take the test's
        ``inverse``, :func:`.given_identification.given_identification`); write the run."""
        from .mimo_iterate_artifact import NOT_STARTED

        self.run, self.source = new_run(self.test)
        if self.test.inverse is not None:
            self.take_identification(self.test.inverse)
        else:
            try:
                identify_table(self.test, self.run, self.source, self.on_frame)
            except PlaybackInterrupted as exc:  # the pretest stopped: nothing to resume from
                self.save(str(exc), exc)
                raise BackendError(f"pretest: {exc}; the run in {self.output} (incomplete) has "
                                   "no identification to resume from, start it again") from exc
        self.save(NOT_STARTED)  # a stop in pass 1 keeps the identification

    def take_identification(self, path) -> None:
        """The run's H and H⁺ from an earlier identification, checked against this table."""
        from pathlib import Path

        from .given_identification import given_identification

        if self.output is not None and Path(path).resolve() == Path(self.output).resolve():
            raise InputError(f"{self.output}: the output is the --inverse input; choose "
                             "another --output")
        self.run.impedance, self.source["identification"] = given_identification(
            path, self.run.info, self.test.config.band)

    def resume(self) -> None:
        """Read the run back up to its last complete pass
        (:func:`.iterate_artifact.resume_mimo_run`)."""
        from .iterate_artifact import resume_mimo_run

        self.run, self.source = resume_mimo_run(self.output, self.test,
                                                self.test.new_backend().describe())

    @property
    def wants_baseline(self) -> bool:
        """The diagonal baseline is played when asked, or by default when an axis is undriven."""
        if self.test.baseline is not None:
            return self.test.baseline
        from ..plant.multiaxis_model import ROTATIONS

        return len(self.run.driven) < len([d for d in self.run.dofs if d not in ROTATIONS])

    def play(self, compensation: str) -> None:
        """One pass on a fresh session seeded ``seed + k`` (pass k, the baseline counted),
        written to the file frame by frame as it is measured."""
        from .iterate_stream import MimoPassStream
        from .mimo_iterate import run_mimo_pass

        run = self.run
        if self.output is not None:
            self.stream = MimoPassStream(self.output, self.parameters, self.source)
        with self.test.new_backend(1 + len(run.passes) + (run.baseline is not None)) as table:
            p = run_mimo_pass(table, run, compensation, self.on_frame, self.stream)
        if compensation == "diagonal":
            run.baseline = p
        elif run.stop_reason is not None and len(run.driven) >= 2:
            run.rotd = last_pass_rotd(run)
        self.save()
        if self.on_pass is not None:
            self.on_pass(run, p)

    def discard(self) -> None:
        """Drop a pass still being written (the file keeps its last snapshot)."""
        if self.stream is not None:
            self.stream.discard()


def run_dof_test(test, output=None, resume: bool = False, on_pass=None, on_frame=None):
    """Run (or, ``resume``, continue) the test; ``output`` (a path) is written as soon as the
    pretest is identified and every pass frame by frame as it is measured (after a ``kill -9``
    it holds the run before the pass, the pass's frames are in its temporary file:
    :class:`.iterate_stream.MimoPassStream`). Returns the MimoRun.

    A resumed run starts from the last complete pass stored in ``output``
    (:func:`shaketest.chain.iterate_artifact.resume_mimo_run`) and plays the pass it stopped
    in again; pass k's noise is seeded ``seed + k`` (counting the baseline), so it ends exactly
    as the run would have without the interruption.

    Raises
    ------
    BackendError
        If playback was interrupted; the artifact then holds the passes done and the frames of
        the pass it stopped in, marked incomplete with the reason (and the interlock trip).
    InputError
        ``resume`` with a file of another test, or of a run stopped before its identification.
    """
    this = DofTestRun(test, output, on_pass, on_frame)
    if resume:
        this.resume()
    else:
        this.start()
    try:
        if this.wants_baseline and this.run.baseline is None:
            this.play("diagonal")
        while this.run.stop_reason is None:
            this.play("matrix")
    except PlaybackInterrupted as exc:
        this.save(str(exc), exc)
        raise BackendError(f"{exc}; every measured frame is in {output} (incomplete), "
                           "continue with --resume") from exc
    finally:
        this.discard()  # any other error mid-pass: the file keeps its last snapshot
    return this.run


def last_pass_rotd(run) -> dict | None:
    """The horizontal pair's RotD, reference against the last pass."""
    from .mimo_metrics import rotd_ratio

    return rotd_ratio(run.reference, run.passes[-1].acceleration)
