"""Where a command's output goes, checked before the table moves (docs/artifacts.md, "Outputs").

Every command that writes a file calls :func:`check_output` on its output before it opens a
session: the output must not be one of its inputs, not an existing folder (for a file) or file
(for a folder), not an existing file unless the command resumes it or the user allowed
replacing it, and its folder must exist (it is made here, and the caller says so) and be
writable. A stage that knows how much it will measure then calls :func:`require_room` before
it plays, so a disk that cannot hold the artifact is found before anything moves, not after.
Every refusal is an :class:`~shaketest.errors.InputError` (exit 2) naming the file and the fix.
"""

from __future__ import annotations

import errno
import os
from dataclasses import dataclass
from pathlib import Path

from ..defaults import OUTPUT_SPACE_MARGIN, OUTPUT_SPACE_SLACK_BYTES
from ..errors import InputError
from .model import TMP_MARK

#: bytes of one stored sample (float64)
SAMPLE_BYTES = 8
#: rows of a chunk of a dataset grown as it is measured: a dataset so grown takes whole chunks
CHUNK_ROWS = 1 << 14
#: the folders this process made for its outputs, (folder, topmost made), so that a command
#: refused after its output was checked can take back those it wrote nothing into
_MADE: list[tuple[Path, Path]] = []


@dataclass(frozen=True)
class Output:
    """A checked output: its path, and the folder made for it (None if it existed)."""

    path: Path
    created: Path | None = None


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist: compare where they would be
        return a.resolve() == b.resolve()


def _nearest_existing(folder: Path) -> Path:
    folder = folder.absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _probe_writable(folder: Path, path: Path) -> None:
    """Create and remove a file in ``folder`` under the writer's temporary name, so what the
    writer will do is what is tried (read-only mounts and permissions, for root too)."""
    probe = folder / f".{path.name}{TMP_MARK}{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # this process's own writer is at work there: it could write
        return
    except OSError as exc:
        raise InputError(f"{path}: cannot write in {folder} ({_reason(exc)}); choose another "
                         "--output") from None
    os.close(fd)
    try:
        probe.unlink()
    except OSError:
        pass


def _make_folder(folder: Path, path: Path) -> Path | None:
    """Make ``folder`` if it is missing; return the topmost folder made (None if none was)."""
    if folder.is_dir():
        return None
    if folder.exists():
        raise InputError(f"{path}: {folder} is a file, not a folder; choose another --output")
    top = folder
    while not top.parent.exists() and top != top.parent:
        top = top.parent
    try:
        folder.mkdir(parents=True)
    except OSError as exc:
        raise InputError(f"{path}: cannot create the folder {folder} ({_reason(exc)}); "
                         "choose another --output") from None
    _MADE.append((folder.absolute(), top.absolute()))
    return top


def remove_unused_folders() -> list[Path]:
    """Remove the folders :func:`check_output` made that are still empty, deepest first up to
    the topmost one made, and return the topmost of each removed.

    A command refused after its output was checked (an unreadable input, say) leaves no empty
    folder behind; a folder holding anything (a partial artifact kept on purpose, another
    program's file) is kept, as ``rmdir`` removes only an empty one.
    """
    removed = []
    while _MADE:
        folder, top = _MADE.pop()
        while True:
            try:
                folder.rmdir()
            except OSError:  # not empty, or gone already
                break
            if folder == top or folder == folder.parent:
                removed.append(folder)
                break
            folder = folder.parent
    return removed


def check_output(path, *, inputs: dict | None = None, overwrite: bool = False,
                 resume: bool = False, folder: bool = False, fills=()) -> Output:
    """Check where a command will write, before anything moves.

    Parameters
    ----------
    path : path-like
        The output (a file, or with ``folder`` a folder the command fills).
    inputs : dict, optional
        What the command reads: option name -> path (or any string; only those naming a
        file that exists are compared).
    overwrite : bool
        The user passed ``--overwrite``: an existing file may be replaced.
    resume : bool
        The command continues ``path`` itself (``--resume``).
    folder : bool
        ``path`` is a folder; an existing one is the command's to continue (its own manifest
        decides), an existing file is refused.
    fills : sequence of str
        With ``folder``: the files the command writes into it, each refused if it exists
        (unless ``overwrite``).

    Returns
    -------
    Output
        With ``created`` the folder that was made for it, for the command to name.

    Raises
    ------
    InputError
        The output is an input, a folder (or, for ``folder``, a file), exists, or its folder
        cannot be made or written.
    """
    path = Path(path)
    for option, given in (inputs or {}).items():
        if given is None or not Path(str(given)).is_file():
            continue
        if _same_file(path, Path(str(given))):
            raise InputError(f"{path}: is also this command's input ({option} {given}); "
                             "writing it would destroy it, choose another --output")
    if folder:
        if path.exists() and not path.is_dir():
            raise InputError(f"{path}: is a file, not a folder; choose another --output")
        for name in fills:
            if (path / name).exists() and not (overwrite or resume):
                raise InputError(f"{path / name}: exists already; pass --overwrite to replace "
                                 "it, or choose another --output")
        created = _make_folder(path, path)
        _probe_writable(path, path / "output")
        return Output(path, created)
    if path.is_dir():
        raise InputError(f"{path}: is a folder; give a file name, e.g. --output "
                         f"{path / 'out.h5'}")
    if path.exists() and not (overwrite or resume):
        raise InputError(f"{path}: exists already; pass --overwrite to replace it, or "
                         "choose another --output")
    created = _make_folder(path.parent, path)
    _probe_writable(path.parent, path)
    return Output(path, created)


def series_bytes(samples: int, series: int, copies: int = 1, grown: bool = False) -> int:
    """Bytes of ``copies`` × ``series`` float64 series of ``samples`` samples (``grown``: as
    datasets grown frame by frame store them, in whole chunks of :data:`CHUNK_ROWS`)."""
    if grown:
        samples = -(-int(samples) // CHUNK_ROWS) * CHUNK_ROWS
    return int(samples) * int(series) * int(copies) * SAMPLE_BYTES


def room_needed(nbytes: int) -> int:
    """Free bytes an artifact of about ``nbytes`` needs: the estimate, its margin, the slack."""
    return int(nbytes * (1 + OUTPUT_SPACE_MARGIN)) + OUTPUT_SPACE_SLACK_BYTES


def free_bytes(folder) -> int:
    """Bytes an unprivileged writer may still use on ``folder``'s file system."""
    st = os.statvfs(_nearest_existing(Path(folder)))
    return st.f_bavail * st.f_frsize


def require_room(path, nbytes: int) -> None:
    """Refuse, before anything moves, an output whose file system cannot hold about
    ``nbytes`` (with :data:`~shaketest.defaults.OUTPUT_SPACE_MARGIN` and the slack).

    Raises
    ------
    InputError
        Not enough free space.
    """
    path = Path(path)
    need = room_needed(nbytes)
    try:
        free = free_bytes(path.parent)
    except OSError:  # nothing to measure it with: the writer will say if it does not fit
        return
    if free < need:
        raise InputError(f"{path}: needs about {size_text(need)} free for its artifact "
                         f"(~{size_text(nbytes)} of measurements, with margin), its file system "
                         f"has {size_text(free)}; free space or choose another --output")


def size_text(nbytes: int) -> str:
    """``2.1 MB``: a size for a message."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes} B"


def is_out_of_space(exc: BaseException) -> bool:
    """Whether a write failed because the disk (or a quota) is full; h5py reports that as an
    ``OSError`` or a ``RuntimeError`` whose text names it."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    text = str(exc).lower()
    return "no space left" in text or "disk quota" in text or "errno = 28" in text
