"""Ctrl-C anywhere in a command: one line saying what was kept and how to continue.

typer (0.29) turns a :class:`KeyboardInterrupt` that reaches it into a bare exit code 130, with
nothing printed, before :func:`shaketest.cli.main.main` could say anything. So every command's
callback is wrapped (:func:`answer_interrupts`, applied once in ``cli/main.py``) to turn the
interrupt into an :class:`~shaketest.errors.Interrupted` error while the command's own options
are still at hand: the outputs it names are looked at, and the line says which of them this run
wrote (an artifact written after every pass is kept, and resumable), which are unchanged, and
the command that continues.

Playback stopped by Ctrl-C is reported by the stages themselves (the measured frames are kept
in an ``incomplete`` artifact), and a campaign says what it recorded
(:class:`shaketest.campaign.runner.CampaignInterrupted`); those errors pass through unchanged.
"""

from __future__ import annotations

import functools
import os
import shlex
import time
from pathlib import Path

from ..errors import Interrupted

#: the options of a command that name what it writes
OUTPUT_OPTIONS = ("output", "resume", "pretest_output")
#: the arguments of the command line being run (set by :func:`shaketest.cli.main.main`)
ARGV: list[str] = []


def _status(path: Path) -> str:
    """``complete``/``incomplete`` of an artifact, or "" for any other file."""
    if path.suffix != ".h5":
        return ""
    try:
        import h5py

        with h5py.File(path, "r") as f:
            status = f.attrs.get("status", "complete")
    except (OSError, RuntimeError):
        return ""
    return status.decode() if isinstance(status, bytes) else str(status)


def _written_since(path: Path, started: float) -> bool:
    try:
        return path.stat().st_mtime >= started
    except OSError:
        return False


def _again(argv: list[str] | None = None) -> str:
    """The command line as typed (``argv`` default: this process's)."""
    return shlex.join(["shaketest", *(ARGV if argv is None else argv)])


def _resumed(path: Path, params: dict) -> str:
    """The command line that continues the run kept in ``path``: the same options, with
    ``--resume`` (a flag: added; a path: ``--output PATH`` becomes ``--resume PATH``)."""
    argv = list(ARGV)
    if isinstance(params.get("resume"), bool):
        return _again(argv if "--resume" in argv else [*argv, "--resume"])
    if params.get("resume") is not None:
        return _again(argv)
    out, i = [], 0
    while i < len(argv):
        if argv[i] in ("--output", "-o"):
            i += 2
            continue
        if argv[i].startswith("--output="):
            i += 1
            continue
        out.append(argv[i])
        i += 1
    return _again([*out, "--resume", str(path)])


def interrupted_line(params: dict, started: float) -> str:
    """What an interrupt left, from the command's ``params`` (its options by name) and the
    time it ``started`` (s since the epoch): which outputs it wrote, and how to continue."""
    paths = list(dict.fromkeys(Path(params[k]) for k in OUTPUT_OPTIONS
                               if isinstance(params.get(k), (str, os.PathLike))))
    kept = [p for p in paths if _written_since(p, started)]
    if not kept:
        untouched = ", ".join(str(p) for p in paths if p.exists())
        note = f" ({untouched} unchanged)" if untouched else ""
        return (f"interrupted before anything was written{note}; run `{_again()}` again to "
                "start over")
    status = {p: _status(p) for p in kept}
    parts = ", ".join(f"{p} ({status[p]})" if status[p] else str(p) for p in kept)
    if isinstance(params.get("resume"), bool):  # a folder of steps (qualify): all resumable
        resumable = kept
    else:
        resumable = [p for p in kept if status[p] == "incomplete"] if "resume" in params else []
    if resumable:
        return f"interrupted; kept {parts}; continue with `{_resumed(resumable[0], params)}`"
    return f"interrupted; kept {parts}; run `{_again()}` again to start over"


def answer_interrupts(callback):
    """``callback`` with a Ctrl-C turned into :class:`~shaketest.errors.Interrupted` (exit
    130) carrying :func:`interrupted_line`; typer still sees the original signature."""
    @functools.wraps(callback)
    def command(*args, **kwargs):
        started = time.time()
        try:
            return callback(*args, **kwargs)
        except KeyboardInterrupt as exc:
            raise Interrupted(interrupted_line(kwargs, started)) from exc

    return command


def wrap_commands(app) -> None:
    """Apply :func:`answer_interrupts` to every command of ``app`` and of its groups."""
    for info in app.registered_commands:
        if info.callback is not None:
            info.callback = answer_interrupts(info.callback)
    for group in app.registered_groups:
        if group.typer_instance is not None:
            wrap_commands(group.typer_instance)
