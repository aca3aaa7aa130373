"""An artifact written in steps: its temporary file grows until it is renamed (docs/artifacts.md).

:func:`write_artifact` is this writer committed at once.
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import ArtifactError
from .model import (
    KINDS,
    TMP_MARK,
    Artifact,
    Dataset,
    _encode_attr,
    _fsync,
    _refuse_overwriting_input,
    _require_finite,
    command_line,
    remove_stale_temporaries,
)


class ArtifactWriter:
    """An artifact being written: its temporary file stays open until :meth:`commit`.

    It starts as :func:`write_artifact` would write ``artifact`` (plus the groups named in
    ``artifact.copies``, copied from another artifact file); a stage that measures in steps
    then grows datasets made with :meth:`extendable` as each step is measured (flushed to disk
    after every :meth:`append`), updates root attributes, and commits: the temporary file is
    fsynced and renamed to ``path`` (docs/artifacts.md). Until then ``path`` keeps the previous
    snapshot; :meth:`discard` removes the temporary file.
    """

    def __init__(self, path, artifact: Artifact, command: str | None = None):
        import h5py

        self.path = path = Path(path)
        if artifact.kind not in KINDS:
            raise ValueError(f"unknown artifact kind {artifact.kind!r}")
        _refuse_overwriting_input(path, artifact)
        _require_finite(path, artifact)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ArtifactError(f"{path.parent}: cannot create output directory "
                                f"({exc.strerror})") from None
        remove_stale_temporaries(path.parent)
        self.artifact = artifact
        self.tmp = path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}")
        try:
            self.file = f = h5py.File(self.tmp, "w")
            f.attrs["kind"] = artifact.kind
            f.attrs["schema_version"] = KINDS[artifact.kind][0]
            f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
            f.attrs["shaketest_version"] = __version__
            f.attrs["command"] = command if command is not None else command_line()
            self.set_attrs(**{"status": artifact.status, **artifact.attrs})
            for key, ds in artifact.datasets.items():
                self._create(key, ds)
            for key, (source, skey) in artifact.copies.items():
                with h5py.File(source, "r") as src:
                    src.copy(src[skey], f, name=key)
        except OSError as exc:
            self.discard()
            raise ArtifactError(f"{path}: cannot write artifact ({exc})") from exc
        except BaseException:
            self.discard()
            raise

    def _create(self, key: str, ds: Dataset) -> None:
        d = self.file.create_dataset(key, data=ds.data, track_times=False)
        d.attrs["units"] = ds.units
        for k, v in ds.attrs.items():
            d.attrs[k] = _encode_attr(v)

    def set_attrs(self, **attrs) -> None:
        """Set root attributes (dicts and lists stored as JSON, as on every artifact)."""
        for key, value in attrs.items():
            self.file.attrs[key] = _encode_attr(value)

    def delete_attr(self, key: str) -> None:
        if key in self.file.attrs:
            del self.file.attrs[key]

    def set_status(self, status: str, attrs: dict) -> None:
        """Set ``status`` and the root ``attrs``; an ``incomplete_reason`` not among them (the
        artifact is complete now) is removed."""
        self.set_attrs(status=status, **attrs)
        if "incomplete_reason" not in attrs:
            self.delete_attr("incomplete_reason")

    def add(self, key: str, ds: Dataset) -> None:
        """Store ``ds`` under ``key``, replacing a dataset already there."""
        _require_finite(self.path, Artifact(self.artifact.kind, {key: ds}))
        if key in self.file:
            del self.file[key]
        self._create(key, ds)

    def remove(self, key: str) -> None:
        """Remove a dataset or group written earlier."""
        if key in self.file:
            del self.file[key]

    def move(self, source: str, dest: str) -> None:
        """Rename a dataset or group written earlier (its data is not copied)."""
        self.file.move(source, dest)

    def extendable(self, key: str, units: str, chunk: int = 1 << 14, columns: int | None = None,
                   **attrs) -> None:
        """An empty float dataset that :meth:`append` grows (chunked, unlimited length), of
        shape (0,) or, with ``columns``, (0 × columns); ``attrs`` are its attributes."""
        tail = () if columns is None else (int(columns),)
        d = self.file.create_dataset(key, shape=(0, *tail), maxshape=(None, *tail), dtype=float,
                                     chunks=(chunk, *tail), track_times=False)
        d.attrs["units"] = units
        for k, v in attrs.items():
            d.attrs[k] = _encode_attr(v)

    def append(self, key: str, data) -> None:
        """Append finite samples (rows, for a dataset of several columns) to an
        :meth:`extendable` dataset."""
        data = np.asarray(data, dtype=float)
        if not np.all(np.isfinite(data)):
            raise ArtifactError(f"{self.path}: refusing to append NaN or inf to '{key}' "
                                "(store only the finite samples)")
        import h5py

        if data.size == 0:
            return
        d = self.file[key].id  # the low-level calls: a third of the high-level's cost
        if data.shape[1:] != d.shape[1:]:
            raise ArtifactError(f"{self.path}: rows of shape {data.shape[1:]} do not fit "
                                f"'{key}' of shape {d.shape}")
        n = d.shape[0]
        d.set_extent((n + data.shape[0], *d.shape[1:]))
        space = d.get_space()
        space.select_hyperslab((n, *(0,) * (data.ndim - 1)), data.shape)
        d.write(h5py.h5s.create_simple(data.shape), space, np.ascontiguousarray(data))

    def extend_to(self, key: str, ds: Dataset) -> None:
        """Make ``key`` hold ``ds``. An :meth:`extendable` dataset holding at most as many rows
        (taken to be ``ds``'s first: a step stored as it was measured) gets the rows missing;
        any other is stored anew unless it has ``ds``'s shape already."""
        have, data = self.file.get(key), np.asarray(ds.data)
        if (have is not None and have.maxshape[0] is None and have.shape[1:] == data.shape[1:]
                and have.shape[0] <= data.shape[0]):
            self.append(key, data[have.shape[0]:])
        elif have is None or have.shape != data.shape:
            self.add(key, ds)

    def flush(self) -> None:
        """Hand what was written so far to the operating system (h5py ``flush``)."""
        self.file.flush()

    def commit(self) -> Path:
        """Close, fsync and rename the temporary file to ``path``; return ``path``."""
        try:
            self.file.close()
            _fsync(self.tmp)
            os.replace(self.tmp, self.path)
            _fsync(self.path.parent)
        except OSError as exc:
            self.discard()
            raise ArtifactError(f"{self.path}: cannot write artifact ({exc})") from exc
        self.artifact.path = self.path
        return self.path

    def discard(self) -> None:
        """Close and remove the temporary file (``path`` keeps its previous snapshot)."""
        file = getattr(self, "file", None)
        if file is not None:
            try:
                file.close()
            except Exception:  # already closed, or the file is gone: nothing to keep
                pass
        self.tmp.unlink(missing_ok=True)


def write_artifact(path, artifact: Artifact, command: str | None = None) -> Path:
    """Write ``artifact`` to ``path`` atomically and durably.

    The file is written under a temporary name, flushed to disk (fsync), renamed, and the
    directory is flushed too, so after a crash or ``kill -9`` the final name holds either the
    old snapshot or the new one, never a torn file. Temporary files left in the folder by
    processes that are no longer alive are removed first (:func:`remove_stale_temporaries`).

    Raises
    ------
    ArtifactError
        If the directory cannot be created or written, or a dataset holds NaN or inf (a stage
        must store only finite measurements; see docs/safety.md).
    """
    writer = ArtifactWriter(path, artifact, command)
    try:
        return writer.commit()
    except BaseException:
        writer.discard()
        raise
