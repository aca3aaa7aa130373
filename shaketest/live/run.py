"""A command's ``--live``: its side channel written while it runs, and its viewer started
beside it (docs/live.md)."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .channel import channel_path, writing
from .watch import start_viewer


@dataclass(frozen=True)
class LiveView:
    """A command's live view: its side channel, the viewer's process and the page's URL (None
    for the terminal view)."""

    channel: Path
    viewer: subprocess.Popen
    url: str | None


@contextmanager
def live_view(output, command: str, page: bool = False, terminal: bool = False,
              port: int = 0, folder: bool | None = None,
              say: Callable[[str], None] = print):
    """Write ``output``'s side channel while the block runs; with ``page`` serve the live page
    (its URL is said first), with ``terminal`` print the view; yields the :class:`LiveView`.
    Neither: nothing happens (yields None).

    The viewer's port is opened before the block starts (a port in use is refused before the
    table moves); the viewer runs in its own process and outlives the block by
    :data:`~shaketest.defaults.LIVE_LINGER_S` at most.
    """
    if not (page or terminal):
        yield None
        return
    path = channel_path(output, folder)
    proc, url = start_viewer(path, port, terminal=terminal and not page)
    try:
        with writing(path, command=command, output=str(output)):
            say(f"live view: {url} (follow it elsewhere with `shaketest watch {output}`)"
                if url else f"live view in this terminal (channel {path})")
            yield LiveView(path, proc, url)
    except BaseException:
        if proc.poll() is None and not path.exists():  # the channel never opened
            proc.terminate()
        raise
