"""An artifact written in steps: its temporary file grows until it is renamed (docs/artifacts.md).

:func:`write_artifact` is this writer committed at once.
"""

from __future__ import annotations

import datetime as _dt
import errno
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .. import __version__
from ..defaults import OUTPUT_SPACE_SLACK_BYTES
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
from .outputs import CHUNK_ROWS, SAMPLE_BYTES, free_bytes, is_out_of_space, size_text


class _NoRoom(OSError):
    """A write refused by :meth:`ArtifactWriter._room` (ENOSPC, before HDF5 saw it)."""


def _group_bytes(obj) -> int:
    """Bytes of the datasets in an HDF5 group (or of one dataset)."""
    import h5py

    if isinstance(obj, h5py.Dataset):
        return int(obj.nbytes)
    sizes = []
    obj.visititems(lambda _, o: sizes.append(o.nbytes) if isinstance(o, h5py.Dataset) else None)
    return int(sum(sizes))


_STRING_TYPES: list = []  # h5py's variable-length UTF-8 string types, made once


def set_attr(obj, name: str, value) -> None:
    """``obj.attrs[name] = value``; a ``str`` by HDF5's own calls (h5py's high-level attribute
    assignment costs several times the write: dtype guessing, array building).

    A string gets exactly the attribute h5py's ``attrs[name] = value`` makes: a scalar,
    variable-length UTF-8 string (tests/test_artifact_attrs.py reads both back alike); anything
    else goes through h5py.
    """
    if type(value) is not str:
        obj.attrs[name] = value
        return
    import h5py
    from h5py import h5a, h5s, h5t

    if not _STRING_TYPES:
        _STRING_TYPES[:] = [h5t.py_create(h5py.string_dtype(), logical=True),
                            h5t.py_create(h5py.string_dtype())]
    file_type, memory_type = _STRING_TYPES
    key = name.encode()
    if h5a.exists(obj.id, key):
        h5a.delete(obj.id, key)
    attr = h5a.create(obj.id, key, file_type, h5s.create(h5s.SCALAR))
    try:
        attr.write(np.array(value, dtype=h5py.string_dtype()), mtype=memory_type)
    except BaseException:
        attr.close()
        h5a.delete(obj.id, key)
        raise
    attr.close()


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
        self.failure: ArtifactError | None = None
        #: the datasets :meth:`extendable` made, and their chunk's bytes: an :meth:`append`
        #: per frame then looks nothing up by path (h5py's lookups cost more than the write)
        self._grown: dict = {}
        try:
            with self._writing():
                self._room(0)
                self.file = f = h5py.File(self.tmp, "w")
                set_attr(f, "kind", artifact.kind)
                f.attrs["schema_version"] = artifact.schema_version or KINDS[artifact.kind][0]
                set_attr(f, "created", _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))
                set_attr(f, "shaketest_version", __version__)
                set_attr(f, "command", command if command is not None else command_line())
                self.set_attrs(**{"status": artifact.status, **artifact.attrs})
                for key, ds in artifact.datasets.items():
                    self._create(key, ds)
                by_source: dict = {}  # each source file opened once, however many groups
                for key, (source, skey) in artifact.copies.items():
                    by_source.setdefault(source, []).append((key, skey))
                for source, pairs in by_source.items():
                    with h5py.File(source, "r") as src:
                        for key, skey in pairs:
                            self._room(_group_bytes(src[skey]))
                            src.copy(src[skey], f, name=key)
        except BaseException:
            self.discard()
            raise

    @contextmanager
    def _writing(self):
        """Turn a failed write into one :class:`ArtifactError` and drop the temporary file.

        A full disk or a file system that fails under the writer reaches h5py as an
        ``OSError`` or a ``RuntimeError``; after one, the HDF5 file is not written to again
        (its state is unknown: closing it is all that is safe), the temporary file is removed
        (on a full disk that also gives its space back) and every later call raises the same
        error, so the first failure is the one reported (docs/artifacts.md, "Outputs").
        """
        if self.failure is not None:
            raise self.failure
        try:
            yield
        except (OSError, RuntimeError) as exc:
            if is_out_of_space(exc):
                detail = f": {exc.strerror}" if isinstance(exc, _NoRoom) else ""
                why = (f"no space left on its file system{detail}; free space or choose "
                       "another --output")
            else:  # HDF5's messages run over several lines
                why = " ".join(str(exc).split())
            self.failure = ArtifactError(f"{self.path}: cannot write the artifact ({why})")
            self.discard()
            raise self.failure from exc

    def _room(self, nbytes: int) -> None:
        """Refuse a write the disk cannot take, before HDF5 is given it.

        HDF5 keeps some of what it is given in its caches and writes it later; a write that
        then fails leaves the library unable to close the file (with h5py 3.16 / HDF5 2.0 the
        process ends in a segmentation fault). So every write needs its own size free plus
        :data:`~shaketest.defaults.OUTPUT_SPACE_SLACK_BYTES` for what the caches still hold
        and for closing the file: a full disk is then an error here, and the file closes."""
        need = int(nbytes) + OUTPUT_SPACE_SLACK_BYTES
        try:
            free = free_bytes(self.tmp.parent)
        except OSError:  # nothing to measure with: HDF5 will say
            return
        if free < need:
            raise _NoRoom(errno.ENOSPC, f"{size_text(free)} free, the write needs "
                          f"{size_text(need)} with the room kept to close the file")

    def _create(self, key: str, ds: Dataset) -> None:
        self._room(np.asarray(ds.data).nbytes)
        d = self.file.create_dataset(key, data=ds.data, track_times=False)
        set_attr(d, "units", ds.units)
        for k, v in ds.attrs.items():
            set_attr(d, k, _encode_attr(v))

    def set_attrs(self, **attrs) -> None:
        """Set root attributes (dicts and lists stored as JSON, as on every artifact)."""
        with self._writing():
            for key, value in attrs.items():
                set_attr(self.file, key, _encode_attr(value))

    def delete_attr(self, key: str) -> None:
        with self._writing():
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
        with self._writing():
            self._forget(key)
            if key in self.file:
                del self.file[key]
            self._create(key, ds)

    def remove(self, key: str) -> None:
        """Remove a dataset or group written earlier."""
        with self._writing():
            self._forget(key)
            if key in self.file:
                del self.file[key]

    def move(self, source: str, dest: str) -> None:
        """Rename a dataset or group written earlier (its data is not copied)."""
        with self._writing():
            self._forget(source)
            self.file.move(source, dest)

    def has(self, key: str) -> bool:
        """True if the file holds a dataset or group ``key``."""
        return key in self._grown or key in self.file

    def _forget(self, key: str) -> None:
        """Drop the cached datasets at or under ``key`` (it is removed or moved)."""
        for k in [k for k in self._grown if k == key or k.startswith(f"{key}/")]:
            del self._grown[k]

    def extendable(self, key: str, units: str, chunk: int = CHUNK_ROWS,
                   columns: int | None = None, **attrs) -> None:
        """An empty float dataset that :meth:`append` grows (chunked, unlimited length), of
        shape (0,) or, with ``columns``, (0 × columns); ``attrs`` are its attributes."""
        tail = () if columns is None else (int(columns),)
        with self._writing():
            self._room(0)
            d = self.file.create_dataset(key, shape=(0, *tail), maxshape=(None, *tail),
                                         dtype=float, chunks=(chunk, *tail), track_times=False)
            set_attr(d, "units", units)
            for k, v in attrs.items():
                set_attr(d, k, _encode_attr(v))
            self._grown[key] = (d.id, SAMPLE_BYTES * int(np.prod(d.chunks)))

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
        with self._writing():
            if key in self._grown:
                d, chunk_bytes = self._grown[key]
            else:
                chunk = self.file[key].chunks
                d, chunk_bytes = self.file[key].id, SAMPLE_BYTES * int(np.prod(chunk or (0,)))
            self._room(max(data.nbytes, chunk_bytes))  # a new chunk is allocated whole
            # d: the low-level calls, a third of the high-level's cost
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
        with self._writing():
            self.file.flush()

    def commit(self) -> Path:
        """Close, fsync and rename the temporary file to ``path``; return ``path``."""
        with self._writing():
            self._room(0)
            self.file.close()
            _fsync(self.tmp)
            os.replace(self.tmp, self.path)
            _fsync(self.path.parent)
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
        try:
            self.tmp.unlink(missing_ok=True)
        except OSError:  # a folder gone read-only: the error that brought us here is the one
            pass  # to report (remove_stale_temporaries clears it on a later write)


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
