"""A rig emulator: serves any :class:`~shaketest.backends.interface.Backend` over the protocol.

``shaketest rig serve`` runs one around the simulated table so that every stage can be tested
against a "rig" over real sockets. Safety rules (docs/rig-protocol.md, "Rig obligations"):

- listens on loopback unless ``allow_remote`` is given;
- one authenticated session at a time, a second client gets ``BUSY``;
- a malformed, unauthenticated or out-of-sequence message never reaches the table: the rig
  answers with a typed error, ramps down and ends the session;
- every drive frame is checked again against the rig's own limits before it is played;
- a client silent for longer than the heartbeat timeout, a lost connection, or a shutdown all
  ramp the table down.
"""

from __future__ import annotations

import collections
import ipaddress
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import InputError
from .emulator_session import RigSession
from .interface import Backend
from .protocol import MAX_FRAME_SAMPLES, ErrorCode, ProtocolError
from .transport import Connection

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 50020
DEFAULT_HEARTBEAT_TIMEOUT = 3.0  # s of client silence before the rig ramps down by itself
DEFAULT_HANDSHAKE_TIMEOUT = 5.0  # s for a new client to authenticate
DEFAULT_RAMP_DOWN_SECONDS = 5.0  # s a ramp-down may take (declared to the client)
MAX_CONNECTIONS = 4  # sessions + handshakes in progress; more are told BUSY at once
ACCEPT_POLL = 0.1  # s between checks of the stop flag while listening
LISTEN_BACKLOG = 64  # absorbs a burst of connects while the acceptor hands them off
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
        Time, s, a new client has for each handshake step.
    ramp_down_seconds : float
        Longest a ramp-down may take, s (declared; the client waits this long for ``at_rest``).
    max_frame_samples : int
        Longest drive frame accepted (declared; the client splits longer frames).
    check_frames : bool
        Re-check every frame against the limits before playing it (keep on).
    """

    host: str = LOOPBACK
    port: int = DEFAULT_PORT
    allow_remote: bool = False
    heartbeat_timeout: float = DEFAULT_HEARTBEAT_TIMEOUT
    handshake_timeout: float = DEFAULT_HANDSHAKE_TIMEOUT
    ramp_down_seconds: float = DEFAULT_RAMP_DOWN_SECONDS
    max_frame_samples: int = MAX_FRAME_SAMPLES
    check_frames: bool = True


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
    """

    def __init__(self, backend: Backend, token: bytes, config: EmulatorConfig | None = None,
                 on_event: Callable[[str], None] | None = None):
        self.backend = backend
        self.token = token
        self.config = config or EmulatorConfig()
        self.on_event = on_event
        self.events: collections.deque[str] = collections.deque(maxlen=EVENT_LOG_SIZE)
        self.frames_played = 0
        self.sessions_served = 0
        self._moved = False
        self._lock = threading.Lock()
        self._active: RigSession | None = None
        self._threads: set[threading.Thread] = set()
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self._acceptor: threading.Thread | None = None
        self.address: tuple[str, int] | None = None

    # ---- life cycle -------------------------------------------------------------------------
    def start(self) -> RigEmulator:
        """Bind and start accepting in a background thread; returns self."""
        family, numeric = resolve_listen_address(self.config.host, self.config.allow_remote)
        try:
            listener = socket.create_server((numeric, self.config.port), family=family,
                                            backlog=LISTEN_BACKLOG)
        except OSError as exc:
            raise InputError(f"cannot listen on {self.config.host}:{self.config.port} "
                             f"({exc.strerror}); pick another --port") from None
        listener.settimeout(ACCEPT_POLL)
        self._listener = listener
        self.address = listener.getsockname()[:2]
        self._stop.clear()
        self._acceptor = threading.Thread(target=self._accept_loop, name="rig-accept",
                                          daemon=True)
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
        """Connections being served: sessions plus handshakes in progress (at most
        ``MAX_CONNECTIONS``; beyond that a new client is told ``BUSY``)."""
        return sum(t.is_alive() for t in list(self._threads))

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
        with self._lock:
            if self._active is session:
                self._active = None

    def mark_moved(self) -> None:
        self._moved = True

    def mark_at_rest(self) -> None:
        self._moved = False

    def count_frame(self) -> None:
        self.frames_played += 1

    # ---- accepting --------------------------------------------------------------------------
    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                sock, addr = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    break
                time.sleep(ACCEPT_POLL)  # e.g. out of file descriptors: try again shortly
                continue
            self._threads = {t for t in self._threads if t.is_alive()}
            peer = f"{addr[0]}:{addr[1]}"
            if len(self._threads) >= MAX_CONNECTIONS:
                self._refuse(sock, peer)
                continue
            thread = threading.Thread(target=self._handle, args=(sock, peer),
                                      name=f"rig-session-{peer}", daemon=True)
            self._threads.add(thread)
            thread.start()

    def _refuse(self, sock: socket.socket, peer: str) -> None:
        conn = Connection(sock, peer, self.config.handshake_timeout)
        conn.send_error(ErrorCode.BUSY, "rig busy: too many connections; try again later")
        conn.close()  # no linger: the acceptor must not wait on a refused peer
        self.event(f"{peer}: refused, too many connections")

    def _handle(self, sock: socket.socket, peer: str) -> None:
        conn = Connection(sock, peer, self.config.handshake_timeout)
        try:
            RigSession(self, conn).run()
        except ProtocolError as exc:  # defensive: a session never takes the server down
            self.event(f"{peer}: session ended ({exc})")
        except Exception as exc:
            self.event(f"{peer}: internal error {type(exc).__name__}: {exc}")
        finally:
            conn.close(linger=CLOSE_LINGER)
