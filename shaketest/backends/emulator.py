"""A rig emulator: serves any :class:`~shaketest.backends.interface.Backend` over the protocol.

``shaketest rig serve`` runs one around the simulated table so that every stage can be tested
against a "rig" over real sockets. Safety rules (docs/rig-protocol.md, "Obligations"):

- listens on loopback unless ``allow_remote`` is given;
- handshakes run in the gate (:mod:`.gate`), bounded and separate from the one session slot;
- one authenticated session at a time, a second client gets ``BUSY``;
- a malformed, unauthenticated, altered, replayed or out-of-sequence message never reaches the
  table: the rig answers with a typed error, ramps down and ends the session;
- every drive frame is checked again against the rig's own limits before it is played;
- a client silent for longer than the heartbeat timeout, a lost connection, or a shutdown all
  ramp the table down;
- after a ramp-down that failed, every new session is refused with ``TABLE_NOT_SAFE`` until the
  operator clears the latch (:func:`clear_latch`, ``shaketest rig clear``).
"""

from __future__ import annotations

import collections
import ipaddress
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from .. import numbers
from ..defaults import (
    RIG_HANDSHAKE_TIMEOUT_S,
    RIG_HEARTBEAT_TIMEOUT_S,
    RIG_HOST,
    RIG_PORT,
    RIG_RAMP_DOWN_S,
)
from ..errors import InputError
from .codes import MAX_FRAME_SAMPLES, ErrorCode, ProtocolError, rig_versions
from .emulator_session import RigSession
from .gate import Gate
from .interface import Backend
from .latch import clear_latch, marker_latch, read_latch, remove_record, write_marker
from .latch import marker_path as marker_path_of
from .latch import now as latch_time
from .latch import write_record as write_latch_record
from .throttle import AuthThrottle
from .transport import Connection

LOOPBACK = RIG_HOST
DEFAULT_PORT = RIG_PORT
DEFAULT_HEARTBEAT_TIMEOUT = RIG_HEARTBEAT_TIMEOUT_S  # s of client silence, then a ramp-down
DEFAULT_HANDSHAKE_TIMEOUT = RIG_HANDSHAKE_TIMEOUT_S  # s, in all, to authenticate
DEFAULT_RAMP_DOWN_SECONDS = RIG_RAMP_DOWN_S  # s a ramp-down may take (declared to the client)
DEFAULT_MAX_HANDSHAKES = 128  # unauthenticated connections held; a new one drops the oldest
MAX_SESSION_THREADS = 4  # authenticated connections being served or refused at once
ACCEPT_POLL = 0.1  # s between checks of the stop flag while listening
LISTEN_BACKLOG = 256  # absorbs a burst of connects while the gate accepts them
JOIN_TIMEOUT = 10.0  # s to wait for a session thread to ramp down on stop
EVENT_LOG_SIZE = 1000
CLOSE_LINGER = 1.0  # s a session waits for its client to hang up first


@dataclass(frozen=True)
class EmulatorConfig:
    """How the emulator listens and what it declares.

    Parameters
    ----------
    host, port : str, int
        Where to listen (port 0: an ephemeral port, see :attr:`RigEmulator.address`).
    allow_remote : bool
        Permit a non-loopback ``host``. Without it, anything but loopback is refused.
    heartbeat_timeout : float
        Client silence, s, after which the rig ramps down and ends the session.
    handshake_timeout : float
        Time, s, a new connection has in all to authenticate.
    ramp_down_seconds : float
        Longest a ramp-down may take, s (declared; the client waits this long for ``at_rest``).
    max_frame_samples : int
        Longest drive frame accepted (declared; the client splits longer frames).
    check_frames : bool
        Re-check every frame against the limits before playing it (keep on).
    max_handshakes : int
        Unauthenticated connections held at once; a new one beyond drops the oldest.
    latch_file : str or None
        Where the "table not safe" latch is kept (it then outlives the process and is
        cleared by deleting the file, ``shaketest rig clear``), and beside it the marker
        ``<latch_file>.moving`` while the table is away from rest (:mod:`.latch`); None keeps
        the latch in memory only, and writes no marker.
    """

    host: str = LOOPBACK
    port: int = DEFAULT_PORT
    allow_remote: bool = False
    heartbeat_timeout: float = DEFAULT_HEARTBEAT_TIMEOUT
    handshake_timeout: float = DEFAULT_HANDSHAKE_TIMEOUT
    ramp_down_seconds: float = DEFAULT_RAMP_DOWN_SECONDS
    max_frame_samples: int = MAX_FRAME_SAMPLES
    check_frames: bool = True
    max_handshakes: int = DEFAULT_MAX_HANDSHAKES
    latch_file: str | None = None

    def __post_init__(self):
        numbers.port(self.port, "port")


def resolve_listen_address(host: str, allow_remote: bool) -> tuple[int, str]:
    """(address family, numeric address) for ``host``, refusing non-loopback without permission.

    Raises
    ------
    InputError
        If ``host`` does not resolve, or is not loopback and ``allow_remote`` is false.
    """
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise InputError(f"--host {host}: cannot resolve ({exc.strerror})") from None
    family, _, _, _, sockaddr = infos[0]
    addresses = {ipaddress.ip_address(info[4][0].split("%")[0]) for info in infos}
    if not allow_remote and not all(a.is_loopback for a in addresses):
        raise InputError(f"--host {host}: refusing to listen on a non-loopback interface "
                         "(anyone on that network could move the table); pass --allow-remote "
                         "to do it on purpose")
    return family, sockaddr[0]


class RigEmulator:
    """Serve ``backend`` over the rig protocol, one authenticated client at a time.

    Parameters
    ----------
    backend : Backend
        The table to serve (opened at the start of each session, closed at its end).
    token : bytes
        Shared secret (:func:`shaketest.backends.auth.load_token`).
    config : EmulatorConfig, optional
    on_event : callable, optional
        Called with a one-line description of each connection, refusal and ramp-down.
    clock : callable, optional
        Monotonic seconds for the failed-authentication throttle (:mod:`.throttle`); tests
        pass their own.
    """

    def __init__(self, backend: Backend, token: bytes, config: EmulatorConfig | None = None,
                 on_event: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.throttle = AuthThrottle(clock=clock)
        self.backend = backend
        self.token = token
        self.config = config or EmulatorConfig()
        self.on_event = on_event
        self.events: collections.deque[str] = collections.deque(maxlen=EVENT_LOG_SIZE)
        self.frames_played = 0
        self.sessions_served = 0
        self._moved = False
        #: the id of the settings the table runs with ('' until settings are accepted), and
        #: the table with accepted settings waiting for the session to end (section 25)
        self.settings_id = ""
        self._staged: tuple[Backend, str] | None = None
        #: the latch in memory: always when config.latch_file is None, else only while the
        #: file could not be written (retried at every look)
        self._latch: dict | None = None
        self._lock = threading.Lock()
        self._active: RigSession | None = None
        self._threads: set[threading.Thread] = set()
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self._acceptor: threading.Thread | None = None
        self.address: tuple[str, int] | None = None
        info = getattr(backend, "info", None)  # a table that knows itself before a session
        #: the protocol versions this rig speaks: v2 for one drive channel, v3 for several
        self.versions = rig_versions(len(info.drive_channels) if info is not None else 1)

    # ---- life cycle -------------------------------------------------------------------------
    def start(self) -> RigEmulator:
        """Latch if the last rig stopped with the table away from rest; bind and start
        accepting in a background thread; returns self."""
        self._recover()
        family, numeric = resolve_listen_address(self.config.host, self.config.allow_remote)
        try:
            listener = socket.create_server((numeric, self.config.port), family=family,
                                            backlog=LISTEN_BACKLOG)
        except OSError as exc:
            raise InputError(f"cannot listen on {self.config.host}:{self.config.port} "
                             f"({exc.strerror}); pick another --port") from None
        self._listener = listener
        self.address = listener.getsockname()[:2]
        self._stop.clear()
        gate = Gate(listener, self.token, handshake_timeout=self.config.handshake_timeout,
                    max_handshakes=self.config.max_handshakes,
                    on_authenticated=self._authenticated, event=self.event,
                    stopping=self._stop.is_set, poll=ACCEPT_POLL, versions=self.versions,
                    throttle=self.throttle)
        self._gate = gate
        self._acceptor = threading.Thread(target=gate.run, name="rig-gate", daemon=True)
        self._acceptor.start()
        self.event(f"listening on {self.url}")
        return self

    def stop(self) -> None:
        """Stop accepting, ramp down and end any session, wait for the threads; idempotent."""
        self._stop.set()
        if self._acceptor is not None:
            self._acceptor.join(JOIN_TIMEOUT)
        for thread in list(self._threads):
            thread.join(JOIN_TIMEOUT)
        if self._listener is not None:
            self._listener.close()
            self._listener = None

    def request_stop(self) -> None:
        """Ask :meth:`serve_forever` to stop (safe from a signal handler; does not wait)."""
        self._stop.set()

    def serve_forever(self, poll: float = ACCEPT_POLL) -> None:
        """Block until :meth:`stop` is called (or Ctrl-C, which stops cleanly and re-raises)."""
        try:
            while not self._stop.wait(poll):
                pass
        finally:
            self.stop()

    def __enter__(self) -> RigEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ---- state ------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        host, port = self.address or (self.config.host, self.config.port)
        return f"rig://[{host}]:{port}" if ":" in host else f"rig://{host}:{port}"

    @property
    def at_rest(self) -> bool:
        """True when no frame has been played since the table was last brought to rest."""
        return not self._moved

    @property
    def busy(self) -> bool:
        """True while an authenticated session holds the table."""
        return self._active is not None

    @property
    def connections(self) -> int:
        """Connections held: handshakes in the gate plus authenticated connections."""
        gate = getattr(self, "_gate", None)
        pending = len(gate.pending) if gate is not None else 0
        return pending + sum(t.is_alive() for t in list(self._threads))

    # ---- the "table not safe" latch (docs/rig-protocol.md, "Obligations"; :mod:`.latch`) ------
    @property
    def latch(self) -> dict | None:
        """Why the table is not safe ({"reason", "time"}), or None when it may be used."""
        path = self.config.latch_file
        if path is None:
            return self._latch
        if self._latch is not None and self._write_latch(self._latch):
            self._latch = None  # now on disk, where `rig clear` can lift it
        return read_latch(path) or self._latch

    def set_latch(self, reason: str) -> None:
        """Refuse every new session until the operator clears it (a ramp-down failed or was
        never confirmed). Written durably before this returns; kept in memory (and refused
        on) if the file cannot be written."""
        latch = {"reason": reason, "time": latch_time()}
        if self.config.latch_file is None or not self._write_latch(latch):
            self._latch = latch
        self.event(f"TABLE NOT SAFE, new sessions refused until cleared: {reason}")

    def _write_latch(self, latch: dict) -> bool:
        try:
            write_latch_record(self.config.latch_file, latch)
        except OSError as exc:
            if self._latch is None:  # said once, not at every retry
                self.event(f"cannot write latch file {self.config.latch_file} "
                           f"({exc.strerror or exc}): the latch is kept in memory, every "
                           "session is refused until this rig is stopped")
            return False
        return True

    def clear_latch(self) -> None:
        self._latch = None
        if self.config.latch_file is not None:
            clear_latch(self.config.latch_file)

    def _recover(self) -> None:
        """A marker left by a rig that stopped away from rest becomes the latch."""
        if self.config.latch_file is None:
            return
        left = marker_latch(self.config.latch_file)
        if left is not None:
            self.set_latch(f"{left['reason']}, since {left['time']}")
            if self._latch is None:  # the latch is on disk: the marker has done its work
                try:
                    remove_record(marker_path_of(self.config.latch_file))
                except OSError:
                    pass

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def event(self, text: str) -> None:
        """Record (and report) one thing that happened."""
        line = f"{time.strftime('%H:%M:%S')} {text}"
        self.events.append(line)
        if self.on_event is not None:
            try:
                self.on_event(line)
            except Exception:  # a broken printer must not take the rig down
                pass

    # ---- sessions (called by RigSession) ----------------------------------------------------
    def claim(self, session: RigSession) -> bool:
        """Take the single session slot; False if another client holds it."""
        with self._lock:
            if self._active is not None:
                return False
            self._active = session
            self.sessions_served += 1
            return True

    def release(self, session: RigSession) -> None:
        """Free the slot; settings accepted in the session take over the table now (its
        backend is closed), so the next session runs them."""
        with self._lock:
            if self._active is session:
                self._active = None
                if self._staged is not None:
                    self.backend, self.settings_id = self._staged
                    self._staged = None
                    self.event(f"inner loop set: {self.backend.describe().name} (settings "
                               f"{self.settings_id!r})")

    def stage_settings(self, backend: Backend, settings_id: str) -> None:
        """Run ``backend`` (the same table with accepted settings) from the next session."""
        with self._lock:
            self._staged = (backend, settings_id)

    def mark_moved(self) -> None:
        """The table is about to leave rest: record it durably first (the marker of
        :mod:`.latch`), so that a rig killed from here on latches at its next start.

        Raises
        ------
        OSError
            If the marker cannot be written; nothing may move then.
        """
        if not self._moved and self.config.latch_file is not None:
            write_marker(self.config.latch_file)
            self.event(f"table leaving rest (recorded in {marker_path_of(self.config.latch_file)})")
        self._moved = True

    def mark_at_rest(self) -> None:
        """A ramp-down was confirmed: the table is at rest, the marker goes."""
        self._moved = False
        if self.config.latch_file is not None:
            try:
                remove_record(marker_path_of(self.config.latch_file))
            except OSError as exc:  # it stays: the next start latches, the safe side
                self.event(f"cannot remove {marker_path_of(self.config.latch_file)}: {exc}")

    def count_frame(self) -> None:
        self.frames_played += 1

    # ---- authenticated connections (called by the gate) -------------------------------------
    def _authenticated(self, conn: Connection, version: int) -> None:
        self._threads = {t for t in self._threads if t.is_alive()}
        conn.sock.settimeout(self.config.handshake_timeout)
        if len(self._threads) >= MAX_SESSION_THREADS:
            conn.send_error(ErrorCode.BUSY, "rig busy: too many authenticated connections")
            conn.close()
            return
        thread = threading.Thread(target=self._handle, args=(conn, version),
                                  name=f"rig-session-{conn.peer}", daemon=True)
        self._threads.add(thread)
        thread.start()

    def _handle(self, conn: Connection, version: int) -> None:
        try:
            RigSession(self, conn, version).run()
        except ProtocolError as exc:  # defensive: a session never takes the server down
            self.event(f"{conn.peer}: session ended ({exc})")
        except Exception as exc:
            self.event(f"{conn.peer}: internal error {type(exc).__name__}: {exc}")
        finally:
            conn.close(linger=CLOSE_LINGER)
