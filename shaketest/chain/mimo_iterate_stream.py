"""A multi-axis pass written to its ``iterate-mimo`` artifact frame by frame, as it is measured.

The single-axis scheme (:mod:`shaketest.chain.iterate_stream`) on the multi-axis layout, with the
same :class:`~shaketest.artifacts.stream.StepStream`. When a pass starts, the run so far (the
reference, the identification, the baseline and the complete passes:
:func:`~shaketest.chain.mimo_iterate_artifact.mimo_iterate_artifact`) is written to the
artifact's temporary file, ``incomplete`` with the reason "pass N in progress", and the pass goes
where an unfinished pass belongs: under ``partial/`` (``drive``, ``acceleration``,
``displacement`` and, on an over-actuated table, ``force_fight``; n × DOF, chunked, of unlimited
length), described by the root attribute ``partial_pass``. Every measured frame is appended to
them, ``partial_pass.frames_done`` and ``samples`` are updated and the file is flushed.

When the pass ends, ``partial/`` is renamed to its group (``passes/<k>``, or ``baseline`` for
the diagonal pass), the metrics and the run's status are set and the file is renamed to the
artifact's name. When playback stops, the pass stays under ``partial/`` with the rest of a
frame a trip cut short, and the reason and the trip are recorded: the file is the one
:meth:`~shaketest.chain.mimo_earthquake.MimoTestRun.save` writes at once. The name always holds
a whole snapshot: after a ``kill -9`` it is the one before the pass, which ``--resume`` plays
again, and the frames of the pass are in the temporary file until the next write in the folder
(what exactly survives: :mod:`shaketest.artifacts.stream`).
"""

from __future__ import annotations

from ..artifacts.stream import StepStream
from .mimo_iterate import MimoPass, pass_series
from .mimo_iterate_artifact import PARTIAL, in_progress, mimo_iterate_artifact, pass_datasets
from .stopped import mark_stopped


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
