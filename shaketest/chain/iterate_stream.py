"""An iterate pass written to its artifact frame by frame, as it is measured.

At the start of a pass the run's snapshot (reference, identification, the complete passes
copied from the artifact already on disk) is written to the artifact's temporary file
(:class:`shaketest.artifacts.writer.ArtifactWriter`), with the pass as an entry of ``iterations``
(``complete = false``) and its datasets ``iterations/NN/drive`` and
``iterations/NN/response/<channel>`` empty, chunked and of unlimited length. Every measured
frame is appended to them and flushed, and ``frames_done`` is updated. When the pass ends the
metrics and the run's status are set and the file is renamed to the artifact's name; when it
stops early (an interlock trip, a failure, Ctrl-C) the finite samples measured so far stay,
the reason and any trip are recorded, the artifact is ``incomplete`` and resumable, as
docs/artifacts.md describes. The name always holds a whole snapshot: after a ``kill -9`` it is
the one before the pass, and the pass is played again on ``--resume``; the frames of the pass
are in the temporary file until the next write in the folder (what that keeps, and what not:
:mod:`shaketest.artifacts.stream`, whose :class:`~shaketest.artifacts.stream.StepStream` this
and the multi-axis stream share).

A pass then holds in memory only the channels the metrics and the next pass use
(:data:`~shaketest.backends.interface.REQUIRED_CHANNELS`), not every channel of a long record.

A multi-axis pass (:class:`MimoPassStream`) is written by the same scheme to the
``iterate-mimo`` layout. When it starts, the run so far (the reference, the identification, the
baseline and the complete passes:
:func:`~shaketest.chain.mimo_iterate_artifact.mimo_iterate_artifact`) is written to the
temporary file, ``incomplete`` with the reason "pass N in progress", and the pass goes under
``partial/`` (``drive``, ``acceleration``, ``displacement`` and, on an over-actuated table,
``force_fight``; n × DOF, chunked, of unlimited length), described by the root attribute
``partial_pass``; each measured frame is appended and ``partial_pass.frames_done`` and
``samples`` updated. When the pass ends, ``partial/`` is renamed to its group (``passes/<k>``,
or ``baseline`` for the diagonal pass); when playback stops, the pass stays under ``partial/``
with the rest of a frame a trip cut short, the reason and the trip recorded: the file
:meth:`~shaketest.chain.dof_run.DofTestRun.save` writes at once. Its modules are
imported only when a multi-axis pass streams, so a single-axis command does not load them.
"""

from __future__ import annotations

import numpy as np

from ..artifacts import Artifact, Dataset
from ..artifacts.stream import StepStream
from ..backends.interface import Response
from .impedance_artifact import add_impedance_group
from .iterate_artifact import iterate_artifact, run_attrs
from .stopped import mark_stopped


class PassStream(StepStream):
    """Writes each pass of a run to the artifact ``output`` as its frames are measured.

    ``parameters``, ``source``, ``conditioning`` and ``initial`` (the first impedance) are
    those :func:`shaketest.chain.iterate_artifact.iterate_artifact` takes.
    """

    def __init__(self, output, parameters: dict, source: dict, conditioning: dict, initial):
        super().__init__(output)
        self.parameters, self.source, self.conditioning = parameters, source, conditioning
        self.initial = initial

    def begin(self, run, index: int, n_frames: int) -> None:
        """Open the pass: the snapshot so far plus the pass's empty datasets."""
        art = iterate_artifact(run, self.initial, self.parameters, self.source,
                               self.conditioning, f"pass {index} in progress",
                               previous=self.output)
        self.entries = list(art.attrs["iterations"]) + [
            {"index": index, "complete": False, "frames_done": 0, "n_frames": n_frames,
             "metrics": None}]
        art.attrs["iterations"] = self.entries
        self.key = f"iterations/{index:02d}"
        self.open(art)
        self.writer.extendable(f"{self.key}/drive", "m")
        self.channels: dict | None = None
        self.progress()

    def frame(self, drive: np.ndarray, response: Response, whole: bool = True) -> None:
        """Append one measured frame (``whole`` False: the frame a stop cut short)."""
        if not self.taking:
            return
        if self.channels is None:
            self.channels = dict(response.units)
        pieces = {f"{self.key}/drive": Dataset(drive, "m")}
        for name, units in self.channels.items():
            pieces[f"{self.key}/response/{name}"] = Dataset(response.channels[name], units)
        self.append_finite(pieces)
        if whole:
            self.entries[-1]["frames_done"] += 1
            self.progress(iterations=self.entries)
        else:
            self.progress()

    def end(self, run, reason: str | None = None, stop: BaseException | None = None) -> None:
        """Close the pass: its metrics (or why it stopped), the run's status; rename."""
        with self.closing() as w:
            status, attrs = run_attrs(run, self.parameters, self.source, self.conditioning,
                                      reason)
            extra = Artifact("iterate")
            add_impedance_group(extra, "impedance/current", run.impedance)
            if stop is not None:
                mark_stopped(extra, stop)
                attrs.update(extra.attrs)
                status = extra.status
            w.set_status(status, attrs)
            for key, ds in extra.datasets.items():
                w.add(key, ds)
            if not any(e["index"] == self.entries[-1]["index"] for e in attrs["iterations"]):
                w.remove(self.key)  # stopped before its first frame was measured


class MimoPassStream(StepStream):
    """Writes a pass of a multi-axis run to the artifact ``output`` as its frames are measured.

    ``parameters`` and ``source`` are those
    :func:`~shaketest.chain.mimo_iterate_artifact.mimo_iterate_artifact` takes.
    """

    def __init__(self, output, parameters: dict, source: dict):
        super().__init__(output)
        self.parameters, self.source = parameters, source

    def begin(self, run, index: int, compensation: str, n_frames: int) -> None:
        """Open pass ``index`` (0: the diagonal baseline): the run so far, no frame yet."""
        from .mimo_iterate_artifact import in_progress, mimo_iterate_artifact

        self.run = run
        self.group = "baseline" if compensation == "diagonal" else f"passes/{index}"
        art = mimo_iterate_artifact(run, self.parameters, self.source, in_progress(index))
        self.entry = {"index": index, "compensation": compensation, "frames_done": 0,
                      "n_frames": n_frames, "samples": 0}
        art.attrs["partial_pass"] = self.entry
        self.open(art)
        self.progress()

    def frame(self, drive, result) -> None:
        """Append one measured frame: its drive rows as played (n × DOF) and its result."""
        from .mimo_iterate import MimoPass, pass_series
        from .mimo_iterate_artifact import PARTIAL, pass_datasets

        if not self.taking:
            return
        piece = MimoPass(self.entry["index"], self.entry["compensation"],
                         *pass_series(self.run, [drive], result), result, None)
        datasets = pass_datasets(piece)
        self.entry["samples"] += self.append_finite(
            {f"{PARTIAL}/{name}": ds for name, ds in datasets.items()})
        self.entry["frames_done"] += 1
        self.progress(partial_pass=self.entry)

    def end(self, run, reason: str | None = None, stop: BaseException | None = None) -> None:
        """Close the pass: complete, in its group with its metrics; or stopped (``reason``,
        ``stop``), under ``partial/`` as far as it was measured. Then rename."""
        from .mimo_iterate_artifact import PARTIAL, mimo_iterate_artifact

        with self.closing() as w:
            art = mimo_iterate_artifact(run, self.parameters, self.source, reason)
            if stop is not None:
                mark_stopped(art, stop)
            if art.has(f"{self.group}/drive") and PARTIAL in w.file:
                w.move(PARTIAL, self.group)
            elif not art.has(f"{PARTIAL}/drive"):
                w.remove(PARTIAL)  # stopped before its first frame was measured
            for key, ds in art.datasets.items():
                w.extend_to(key, ds)  # what only the end knows: the trip's, a cut frame's rest
            w.set_status(art.status, art.attrs)
