"""Following a run's side channel: ``shaketest watch RUN.h5`` and the viewer ``--live`` starts
(docs/live.md).

:func:`follow` reads the channel (:class:`~.channel.ChannelReader`) as the run appends to it,
folds every record into a :class:`~.state.LiveState` and hands each update (one per frame at
least) to ``publish``: the page's feed (:class:`~.server.Feed`) or the terminal view. It never
writes to the run's files and never holds them open between two looks.

:func:`start_viewer` is what a run's ``--live`` does: it opens the page's port itself (so a
port in use is refused before the table moves) and passes it to a second process,
``shaketest watch --listen-fd``, which computes the view and serves it. The run only appends
lines to a file; the view's work (the running criteria, the server, the page) takes none of
its time, and a viewer that fails or is killed leaves the run as it was.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from ..defaults import LIVE_LINGER_S, LIVE_POLL_S
from .channel import ChannelReader
from .state import LiveState

#: records folded between two updates at most, when the viewer is behind (each frame still
#: gives its own update)
BATCH = 64


def _alive(pid: int | None) -> bool:
    if not pid:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def follow(path: Path, publish: Callable[[dict], None], linger: float | None = None,
           poll: float = LIVE_POLL_S, follow_pid: bool = True) -> LiveState:
    """Follow the channel at ``path``, publishing an update after every frame and stage.

    Returns once the run has ended (its ``end`` record, or its process gone with nothing
    more written) and ``linger`` s have passed; with ``linger`` None it follows for ever
    (``watch`` without ``--exit``: a run started again at the same name is followed too).
    """
    reader, state = ChannelReader(Path(path)), LiveState()
    ended_at = None
    while True:
        records = reader.read(BATCH)
        if reader.restarted:
            state, ended_at = LiveState(), None
        for rec in records:
            if state.apply(rec):
                publish(state.update())
            if rec.get("t") == "end":
                ended_at = time.monotonic()
            elif rec.get("t") == "run":
                ended_at = None
        if records:
            continue
        if (ended_at is None and state.run and follow_pid
                and state.run.get("host") == socket.gethostname()
                and not _alive(state.run.get("pid"))):
            state.status, state.message = "stopped", "the run's process has gone"
            publish(state.update())
            ended_at = time.monotonic()
        if ended_at is not None and linger is not None and time.monotonic() - ended_at >= linger:
            return state
        time.sleep(poll)


def start_viewer(channel: Path, port: int, terminal: bool = False,
                 linger: float = LIVE_LINGER_S) -> tuple[subprocess.Popen, str | None]:
    """Start the viewer of ``channel`` in its own process; (the process, the page's URL or
    None for the terminal view).

    Raises
    ------
    InputError
        If the port cannot be listened on (before anything moves).
    """
    cmd = [sys.executable, "-c", "from shaketest.cli.entry import main; main()", "watch",
           str(channel), "--exit-after", str(linger)]
    if terminal:
        return subprocess.Popen(cmd + ["--terminal", "--append"], stdin=subprocess.DEVNULL,
                                start_new_session=True), None
    from .server import listening_socket

    sock = listening_socket(port)
    try:
        host, bound = sock.getsockname()[:2]
        proc = subprocess.Popen(cmd + ["--listen-fd", str(sock.fileno())],
                                pass_fds=(sock.fileno(),), stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, start_new_session=True)
    finally:
        sock.close()  # the viewer holds its own copy
    return proc, f"http://{host}:{bound}/"


def resolve_channel(run: Path) -> Path:
    """The side channel ``watch RUN`` follows: RUN itself when it is one, else the channel
    beside the artifact (or in the folder). A channel not there yet is waited for, but only
    in a folder that exists, and not beside an artifact that was written without one.

    Raises
    ------
    InputError
        Naming the path and what to do, in one line.
    """
    from ..errors import InputError
    from .channel import FOLDER_NAME, SUFFIX, channel_path

    run = Path(run)
    if run.name.endswith(SUFFIX) or run.name == FOLDER_NAME:
        channel = run
    else:
        channel = channel_path(run)
    if not channel.parent.is_dir():
        raise InputError(f"watch {run}: the folder {channel.parent} does not exist; give the "
                         "--output of a run started with --live")
    if not channel.exists() and run.is_file() and run != channel:
        raise InputError(f"watch {run}: it has no live channel ({channel.name} beside it): "
                         "the run was not started with --live")
    return channel


def watch_page(channel: Path, port: int, listen_fd: int | None, exit_after: float | None,
               say: Callable[[str], None]) -> None:
    """Serve the live page of ``channel`` until the run ends (+ ``exit_after`` s) or Ctrl-C."""
    from .server import Feed, listening_socket, serve

    sock = (listening_socket(port) if listen_fd is None
            else socket.socket(fileno=listen_fd))
    feed = Feed()
    server = serve(feed, sock)
    say(f"live view of {channel}: {server.url}")
    try:
        follow(channel, feed.publish, exit_after)
    finally:
        feed.close()
        server.shutdown()


def watch_terminal(channel: Path, exit_after: float | None, append: bool) -> None:
    """Draw the view of ``channel`` in this terminal until the run ends (+ ``exit_after`` s)."""
    from .terminal import TerminalView

    view = TerminalView(append=append)
    try:
        follow(channel, view, exit_after)
    finally:
        view.close()
