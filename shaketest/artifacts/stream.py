"""A step of a run (an iterate pass) written to its artifact piece by piece, as it is measured.

:class:`StepStream` is what the single-axis and the multi-axis pass streams share
(:mod:`shaketest.chain.iterate_stream`, single- and multi-axis). At the
start of the step the run as it stands is written to the artifact's temporary file
(:class:`~.writer.ArtifactWriter`, :meth:`StepStream.open`); every measured piece (a frame) is
appended to datasets of unlimited length (:meth:`~StepStream.append_finite`) and its progress
set in root attributes, and the file is flushed (:meth:`~StepStream.progress`); when the step
ends the file is completed and renamed to the artifact's name (:meth:`~StepStream.closing`).

What that keeps: the artifact's name always holds a whole snapshot, the one before the step
until the step ends (renames are fsynced: also after a power cut). The pieces are flushed to
the operating system, not fsynced: after a ``kill -9`` between two pieces the temporary file
``.<name>.tmp-<pid>`` holds the step up to its last piece, readable as an artifact; the next
write in that folder renames it to ``<stem>.killed-<pid><suffix>`` and says so
(:func:`~.model.remove_stale_temporaries`). A kill in the middle of a write, or a power cut, may
leave it unreadable or short; an unreadable one is removed.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from .model import Artifact, Dataset
from .writer import ArtifactWriter


def finite_rows(pieces) -> tuple[int, int]:
    """(rows before the first row that is not finite in any of ``pieces``, rows they share)."""
    arrays = [np.asarray(p.data) for p in pieces]
    shared = min(a.shape[0] for a in arrays)
    n = shared
    for a in arrays:
        finite = np.isfinite(a[:n])
        bad = np.flatnonzero(~(finite.all(axis=1) if finite.ndim > 1 else finite))
        if bad.size:
            n = int(bad[0])
    return n, shared


class StepStream:
    """The next snapshot of the artifact ``output``, grown in its temporary file during a step.

    After a piece that holds NaN or inf nothing more is stored (:attr:`cut`): an artifact holds
    only finite samples.
    """

    def __init__(self, output):
        self.output = output
        self.writer: ArtifactWriter | None = None
        self.cut = False

    @property
    def active(self) -> bool:
        return self.writer is not None

    @property
    def taking(self) -> bool:
        """A step is open and still stores what it is given."""
        return self.writer is not None and not self.cut

    def open(self, artifact: Artifact) -> None:
        """Start the step: ``artifact`` (the run so far) in the temporary file."""
        self.writer = ArtifactWriter(self.output, artifact)
        self.cut = False

    def append_finite(self, pieces: dict[str, Dataset]) -> int:
        """Append the rows the ``pieces`` (key -> rows) share, up to the first row that is not
        finite in any of them; a dataset missing is made :meth:`~.writer.ArtifactWriter.extendable`
        with its piece's units, columns and attributes. Returns the rows appended."""
        if not self.taking:
            return 0
        w = self.writer
        n, shared = finite_rows(pieces.values())
        for key, piece in pieces.items():
            data = np.asarray(piece.data)
            if not w.has(key):
                w.extendable(key, piece.units, columns=data.shape[1] if data.ndim > 1 else None,
                             **piece.attrs)
            w.append(key, data[:n])
        self.cut = n < shared
        return n

    def progress(self, **attrs) -> None:
        """Set root attributes (the step's progress) and flush the file to the system."""
        self.writer.set_attrs(**attrs)
        self.writer.flush()

    @contextmanager
    def closing(self):
        """The writer, to complete the step's snapshot in; then renamed to the artifact's name.

        On any failure the temporary file is removed (the name keeps the snapshot before)."""
        w, self.writer = self.writer, None
        try:
            yield w
            w.commit()
        except BaseException:
            w.discard()
            raise

    def discard(self) -> None:
        """Drop the step being written (the artifact keeps its previous snapshot)."""
        if self.writer is not None:
            self.writer.discard()
            self.writer = None
