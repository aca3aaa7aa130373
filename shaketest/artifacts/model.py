"""The artifact in memory (:class:`Artifact`), its attribute encoding, and reading it back.

Writing is :mod:`.writer`; the package docstring gives the rules every artifact follows.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ArtifactError, InputError, ShaketestWarning
from ..signals.trace import Trace

#: kind -> (schema version written and read, command that makes it)
KINDS: dict[str, tuple[int, str]] = {
    "sine": (1, "shaketest sine"),
    "pretest": (1, "shaketest pretest"),
    "impedance": (1, "shaketest identify"),
    "inverse": (1, "shaketest invert"),
    "drive": (1, "shaketest drive"),
    "iterate": (1, "shaketest iterate"),
    "iterate-mimo": (1, "shaketest iterate --plant biaxial"),
    "play": (1, "shaketest play"),
    "campaign-summary": (1, "shaketest campaign summary"),
    "friction": (1, "shaketest friction identify"),
    "sweep": (1, "shaketest sweep"),
    "beat": (1, "shaketest beat"),
}
#: kind -> every schema version still read, where a kind has more than the one it writes by
#: default: an ``iterate`` artifact of a staged run (``--levels``) is version 2, every other
#: stays version 1 (docs/artifacts.md, "iterate")
READABLE_VERSIONS: dict[str, tuple[int, ...]] = {"iterate": (1, 2)}

@dataclass
class Dataset:
    """An array with its units (SI) and optional extra attributes."""

    data: np.ndarray
    units: str
    attrs: dict = field(default_factory=dict)


@dataclass
class Artifact:
    """In-memory image of one artifact file.

    ``datasets`` maps slash paths (``"response/acceleration"``) to :class:`Dataset`.
    """

    kind: str
    datasets: dict[str, Dataset] = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)
    status: str = "complete"
    path: Path | None = None
    #: groups copied from another artifact file when written: key -> (file, key in it)
    copies: dict[str, tuple] = field(default_factory=dict)
    #: the schema version written (None: the kind's, :data:`KINDS`; another must be one of
    #: :data:`READABLE_VERSIONS`)
    schema_version: int | None = None

    def add(self, key: str, data, units: str, **attrs) -> None:
        self.datasets[key] = Dataset(np.asarray(data), units, attrs)

    def add_trace(self, key: str, trace: Trace) -> None:
        """Store a trace; its ``fs`` must agree with the artifact's root ``fs``.

        A trace of several channels is stored (n × channels) with the attributes
        ``channels`` and ``channel_units`` (docs/artifacts.md).
        """
        fs = self.attrs.setdefault("fs", float(trace.fs))
        if not np.isclose(fs, trace.fs):
            raise ValueError(f"trace {key!r} has fs={trace.fs} Hz, artifact has fs={fs} Hz")
        self.datasets[key] = trace_dataset(trace)

    def array(self, key: str) -> np.ndarray:
        try:
            return self.datasets[key].data
        except KeyError:
            raise ArtifactError(
                f"{self.path}: {self.kind} artifact has no dataset '{key}' "
                f"(re-make it with `{KINDS[self.kind][1]}`)"
            ) from None

    def trace(self, key: str, name: str | None = None) -> Trace:
        """A time-series dataset as a :class:`Trace` at the artifact's ``fs``."""
        ds = self.datasets.get(key)
        if ds is None:
            self.array(key)  # raises the standard message
        if "fs" not in self.attrs:
            raise ArtifactError(f"{self.path}: root attribute 'fs' is missing")
        if "channels" in ds.attrs:
            try:
                return Trace(ds.data, float(self.attrs["fs"]), ds.attrs.get("channel_units", ""),
                             name or key, channel_names=ds.attrs["channels"])
            except ValueError as exc:
                raise ArtifactError(f"{self.path}: dataset '{key}': {exc}") from None
        return Trace(ds.data, float(self.attrs["fs"]), ds.units, name or key)

    def has(self, key: str) -> bool:
        return key in self.datasets

    def keys_under(self, prefix: str) -> list[str]:
        """Dataset keys below a group, e.g. ``keys_under("iterations")``."""
        p = prefix.rstrip("/") + "/"
        return sorted(k for k in self.datasets if k.startswith(p))


def trace_dataset(trace: Trace) -> Dataset:
    """A trace as it is stored: one channel with its units; several (n × channels) with the
    attributes ``channels`` and ``channel_units`` and their common unit or ``per channel``."""
    if trace.data.ndim == 1:
        return Dataset(np.asarray(trace.data), trace.units)
    units = sorted(set(trace.channel_units))
    return Dataset(np.asarray(trace.data), units[0] if len(units) == 1 else "per channel",
                   {"channels": list(trace.channels),
                    "channel_units": list(trace.channel_units)})


def command_line() -> str:
    """The command that is running, for provenance."""
    return " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])


def _encode_attr(value):
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, default=_json_default)
    if value is None:
        return "null"
    return value


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot store {type(obj).__name__} in an artifact attribute")


def _decode_attr(value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, str) and value[:1] in "{[" or value == "null":
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return value
    if isinstance(value, np.generic):
        return value.item()
    return value


def _refuse_overwriting_input(path: Path, artifact: Artifact) -> None:
    """An artifact never replaces the file it was made from (``source.input``): that input
    may be the only copy of a measurement."""
    source = artifact.attrs.get("source")
    given = source.get("input") if isinstance(source, dict) else None
    if given and path.exists() and path.resolve() == Path(given).resolve():
        raise InputError(f"{path}: the output is this stage's input ({given}); choose another "
                         "--output")


#: temporary artifacts are named ``.<name><TMP_MARK><pid>`` next to their final name
TMP_MARK = ".tmp-"


def _fsync(path: Path) -> None:
    """Flush a file's (or a directory's) data and metadata to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True


#: kinds whose temporary file may hold a pass measured frame by frame (artifacts/stream.py)
STREAMED_KINDS = ("iterate", "iterate-mimo")
#: what a killed writer's streamed measurement is renamed to: ``<stem>.killed-<pid><suffix>``
KILLED_MARK = ".killed-"


def _streamed_measurement(path: Path) -> bool:
    """True if ``path`` opens as an incomplete artifact of a streamed kind: a pass a killed
    writer was measuring frame by frame (a file cut in the middle of a write does not open)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return (f.attrs.get("kind") in STREAMED_KINDS
                    and f.attrs.get("status") == "incomplete")
    except (OSError, ValueError, KeyError):
        return False


def _keep_killed(entry: Path, final_name: str, pid: str) -> Path:
    """Rename a killed writer's measurement to a visible ``<stem>.killed-<pid><suffix>``."""
    final = Path(final_name)
    kept = entry.with_name(f"{final.stem}{KILLED_MARK}{pid}{final.suffix}")
    os.replace(entry, kept)
    warnings.warn(ShaketestWarning(
        f"{kept}: the frames a killed run had measured in its last pass, kept (the run's "
        f"artifact holds the passes before it; --resume plays that pass again)"), stacklevel=2)
    return kept


def remove_stale_temporaries(folder) -> list[Path]:
    """Clear ``.X.tmp-PID`` files in ``folder`` whose process is dead; return those removed.

    A writer killed between creating its temporary file and the rename leaves one behind; a
    live writer's file (this process included) is never touched. One that opens as an
    incomplete ``iterate`` or ``iterate-mimo`` artifact holds frames measured before a kill
    (artifacts/stream.py): nothing measured is thrown away, so it is renamed beside the
    artifact to ``<stem>.killed-<pid><suffix>`` (``run.killed-4242.h5``), with a warning.
    """
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for entry in entries:
        name = entry.name
        head, mark, pid = name.rpartition(TMP_MARK)
        if not (name.startswith(".") and mark and head and pid.isdigit()):
            continue
        if int(pid) == os.getpid() or _pid_alive(int(pid)) or not entry.is_file():
            continue
        try:
            if _streamed_measurement(entry):
                _keep_killed(entry, head[1:], pid)
                continue
            entry.unlink()
            removed.append(entry)
        except FileNotFoundError:  # another writer cleared it first
            pass
        except OSError:
            pass  # not ours to clear (permissions): leave it
    return removed


def _require_finite(path: Path, artifact: Artifact) -> None:
    """Refuse a dataset holding NaN or inf: no stage may store a diverged measurement."""
    for key, ds in artifact.datasets.items():
        data = np.asarray(ds.data)
        if np.issubdtype(data.dtype, np.number) and not np.all(np.isfinite(data)):
            bad = int(np.size(data) - np.count_nonzero(np.isfinite(data)))
            raise ArtifactError(f"{path}: dataset '{key}' holds {bad} NaN or inf value(s); "
                                "refusing to write it (store only the finite samples)")


def read_artifact(path, kind: str | tuple[str, ...] | None = None,
                  allow_incomplete: bool = False, only: tuple[str, ...] | None = None
                  ) -> Artifact:
    """Read and validate an artifact.

    Parameters
    ----------
    path : path-like
    kind : str or tuple of str, optional
        Accepted kind(s); anything else is refused with a message naming the command that makes
        the right one.
    allow_incomplete : bool
        Accept an artifact whose run was interrupted (``status = "incomplete"``).
    only : tuple of str, optional
        Read just these datasets (those present) besides the attributes, and check just
        them: for a reader that needs little of a large file whose digest it has verified (the
        campaign summary). None: every dataset.

    Raises
    ------
    ArtifactError
        Missing, not HDF5, truncated, foreign, wrong kind or version, incomplete, or holding
        NaN/inf values.
    """
    import h5py

    path = Path(path)
    wanted = (kind,) if isinstance(kind, str) else kind
    hint = f" (make one with `{KINDS[wanted[0]][1]}`)" if wanted else ""
    if not path.is_file():
        raise ArtifactError(f"{path}: no such artifact file{hint}")
    if not h5py.is_hdf5(path):
        raise ArtifactError(f"{path}: not an HDF5 file (truncated or not a shaketest artifact)")
    try:
        with h5py.File(path, "r") as f:
            attrs = {k: _decode_attr(v) for k, v in f.attrs.items()}
            datasets: dict[str, Dataset] = {}

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    dattrs = {k: _decode_attr(v) for k, v in obj.attrs.items()}
                    units = dattrs.pop("units", None)
                    datasets[name] = Dataset(obj[()], units, dattrs)

            if only is None:
                f.visititems(visit)
            for name in only or ():
                visit(name, f.get(name))
    except (OSError, RuntimeError, KeyError) as exc:
        raise ArtifactError(f"{path}: corrupt or truncated HDF5 file ({exc})") from exc
    art_kind = attrs.get("kind")
    if art_kind not in KINDS:
        raise ArtifactError(f"{path}: not a shaketest artifact (no known 'kind' attribute){hint}")
    if wanted and art_kind not in wanted:
        raise ArtifactError(
            f"{path}: is a '{art_kind}' artifact, expected '{' or '.join(wanted)}'{hint}"
        )
    version = attrs.get("schema_version")
    readable = READABLE_VERSIONS.get(art_kind, (KINDS[art_kind][0],))
    if version not in readable:
        raise ArtifactError(
            f"{path}: schema_version {version} of '{art_kind}' is not supported "
            f"(this shaketest reads {', '.join(map(str, readable))}); re-make it with "
            f"`{KINDS[art_kind][1]}`"
        )
    status = attrs.get("status", "complete")
    if status != "complete" and not allow_incomplete:
        reason = attrs.get("incomplete_reason", "interrupted")
        raise ArtifactError(f"{path}: artifact is incomplete ({reason}); re-run or --resume it")
    for key, ds in datasets.items():
        if ds.units is None:
            raise ArtifactError(f"{path}: dataset '{key}' has no 'units' attribute")
        if np.issubdtype(np.asarray(ds.data).dtype, np.number) and not np.all(
            np.isfinite(ds.data)
        ):
            raise ArtifactError(
                f"{path}: dataset '{key}' contains NaN or inf; re-make it with "
                f"`{KINDS[art_kind][1]}`"
            )
    extra = {k: v for k, v in attrs.items() if k not in ("kind", "status")}
    return Artifact(art_kind, datasets, extra, status, path, schema_version=int(version))


def file_digest(path) -> str:
    """SHA-256 of a file, hex (for provenance and campaign verification)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
