"""HDF5 artifacts: the only way stages talk to each other.

Every artifact has root attributes ``kind``, ``schema_version``, ``created``,
``shaketest_version``, ``command``, ``status`` (``complete`` or ``incomplete``), ``fs`` (Hz) where
it holds time series, plus stage-specific attributes (``parameters``, ``source`` ...). Every
dataset has a ``units`` attribute and is finite (NaN or inf is refused on write and on read).
Files are written to a temporary name, flushed to disk and renamed, so a file that exists under
its final name is always a consistent snapshot, also after a crash; stages that measure in steps
(iterate) grow the next snapshot in its temporary file as each step is measured
(:class:`shaketest.artifacts.writer.ArtifactWriter`) and rename it with
``status = "incomplete"`` until the last step.

Dict and list attributes are stored as JSON strings. See ``docs/artifacts.md`` for the schema of
each kind.
"""

from .model import (
    KINDS,
    TMP_MARK,
    Artifact,
    Dataset,
    command_line,
    file_digest,
    read_artifact,
    remove_stale_temporaries,
    trace_dataset,
)
from .writer import ArtifactWriter, write_artifact

__all__ = ["KINDS", "TMP_MARK", "Artifact", "ArtifactWriter", "Dataset", "command_line",
           "file_digest", "read_artifact", "remove_stale_temporaries", "trace_dataset",
           "write_artifact"]
