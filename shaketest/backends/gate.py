"""The rig's gate: accepts connections and runs every handshake in one thread, before any
session thread exists (docs/rig-protocol.md, "Before authentication").

Unauthenticated connections cost one buffer of at most one plain message each and no thread.
They are bounded three ways: each has ``handshake_timeout`` in all to authenticate; at most
``max_handshakes`` are held, and when a new one arrives and the table is full the *oldest* is
dropped (told ``BUSY``), so connections that sit idle cannot lock out a client that completes
its handshake promptly; and a refused connection is half-closed and drained for at most
:data:`CLOSE_LINGER` s. Only a connection that proved it holds the token is handed on
(``on_authenticated``), sealed with its session keys.
"""

from __future__ import annotations

import selectors
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from .auth import client_mac, macs_equal, new_nonce, session_keys
from .codes import PROTOCOL_VERSION, ErrorCode, MsgType, ProtocolError
from .throttle import AuthThrottle
from .transport import RECV_CHUNK, Connection

CLOSE_LINGER = 1.0  # s a refused peer has to hang up first (so it reads the error)
MAX_DRAIN_BYTES = 64 * 1024  # discarded at most from a refused peer
SEND_TIMEOUT = 0.2  # s: a handshake send is one small message into an empty socket buffer


@dataclass
class Pending:
    """One connection in the gate: handshaking, or refused and draining."""

    conn: Connection
    deadline: float
    host: str = ""  # the peer's address, without the port: what failed attempts count against
    nonce: str | None = None  # the challenge sent, once hello was accepted
    version: int = 0  # the version agreed in the challenge
    closing: bool = False
    drained: int = 0


def negotiate(offered: int, versions: tuple[int, ...] = (PROTOCOL_VERSION,)) -> int:
    """The version to speak with a client whose ``hello.protocol`` is ``offered``: the highest
    of ``versions`` (what this rig speaks, :func:`~.codes.rig_versions`) not above it.

    Raises
    ------
    ProtocolError
        ``UNSUPPORTED_VERSION`` naming the supported versions (also as ``x_versions``).
    """
    usable = [v for v in versions if v <= offered]
    if not usable:
        raise ProtocolError(ErrorCode.UNSUPPORTED_VERSION, f"client speaks protocol {offered}, "
                            f"this rig speaks {', '.join(map(str, versions))}; use a "
                            "matching shaketest", extra={"x_versions": list(versions)})
    return max(usable)


class Gate:
    """Accept on ``listener`` and authenticate, in the calling thread, until ``stopping()``."""

    def __init__(self, listener: socket.socket, token: bytes, *, handshake_timeout: float,
                 max_handshakes: int, on_authenticated: Callable[[Connection, int], None],
                 event: Callable[[str], None], stopping: Callable[[], bool], poll: float,
                 versions: tuple[int, ...] = (PROTOCOL_VERSION,),
                 throttle: AuthThrottle | None = None):
        self.listener, self.token = listener, token
        self.throttle = throttle or AuthThrottle()
        self.handshake_timeout, self.max_handshakes = handshake_timeout, max_handshakes
        self.on_authenticated, self.event, self.stopping, self.poll = (
            on_authenticated, event, stopping, poll)
        self.versions = versions
        self.pending: dict[socket.socket, Pending] = {}
        self.sel = selectors.DefaultSelector()

    def run(self) -> None:
        self.listener.setblocking(False)
        self.sel.register(self.listener, selectors.EVENT_READ)
        try:
            while not self.stopping():
                for key, _ in self.sel.select(self._wait()):
                    if key.fileobj is self.listener:
                        self._accept()
                    elif key.fileobj in self.pending:
                        self._step(self.pending[key.fileobj])
                self._expire()
        finally:
            for p in list(self.pending.values()):
                if not p.closing:
                    p.conn.send_error(ErrorCode.SHUTTING_DOWN, "rig is shutting down")
                self._drop(p)
            self.sel.close()

    def _wait(self) -> float:
        now = time.monotonic()
        soonest = min((p.deadline for p in self.pending.values()), default=now + self.poll)
        return min(self.poll, max(soonest - now, 0.0))

    # ---- connections ---------------------------------------------------------------------
    def _accept(self) -> None:
        while True:
            try:
                sock, addr = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:  # e.g. out of file descriptors: the next select retries
                self.event(f"accept failed: {exc}")
                return
            if len(self.pending) >= self.max_handshakes:
                self._evict_oldest()
            conn = Connection(sock, f"{addr[0]}:{addr[1]}", SEND_TIMEOUT)
            self.pending[sock] = Pending(conn, time.monotonic() + self.handshake_timeout,
                                         host=str(addr[0]))
            self.sel.register(sock, selectors.EVENT_READ)

    def _evict_oldest(self) -> None:
        oldest = min(self.pending.values(), key=lambda p: (not p.closing, p.deadline))
        if not oldest.closing:
            oldest.conn.send_error(ErrorCode.BUSY, "rig busy: too many connections waiting to "
                                   "authenticate; this one waited longest; try again")
            self.event(f"{oldest.conn.peer}: dropped unauthenticated, too many handshakes")
        self._drop(oldest)

    def _drop(self, p: Pending) -> None:
        self.pending.pop(p.conn.sock, None)
        try:
            self.sel.unregister(p.conn.sock)
        except (KeyError, ValueError):
            pass
        p.conn.close()

    def _refuse(self, p: Pending, exc: ProtocolError) -> None:
        """Send the error (plain), half-close, and drain until the peer hangs up."""
        self.event(f"{p.conn.peer}: refused before authentication: {exc.code.name}: {exc}")
        if exc.code >= ErrorCode.CONNECTION_LOST:
            self._drop(p)
            return
        p.conn.send_error(exc.code, str(exc), fatal=True, extra=exc.extra)
        try:
            p.conn.sock.shutdown(socket.SHUT_WR)
        except OSError:
            self._drop(p)
            return
        p.closing, p.deadline = True, time.monotonic() + CLOSE_LINGER

    def _expire(self) -> None:
        now = time.monotonic()
        for p in [p for p in self.pending.values() if p.deadline <= now]:
            if p.closing:
                self._drop(p)
            else:
                self._refuse(p, ProtocolError(ErrorCode.TIMEOUT, f"not authenticated within "
                                              f"{self.handshake_timeout:g} s"))

    # ---- the handshake -------------------------------------------------------------------
    def _step(self, p: Pending) -> None:
        if p.closing:
            self._drain(p)
            return
        try:
            msg = p.conn.read_available()
            while msg is not None:
                if msg.type is MsgType.ERROR:  # the client gives up (e.g. a version it lacks)
                    self.event(f"{p.conn.peer}: client reported {msg.fields['code'].name} "
                               f"before authentication: {msg.fields['message'][:200]}")
                    self._drop(p)
                    return
                if msg.type is not MsgType.HEARTBEAT and self._handle(p, msg):
                    return  # handed on
                msg = p.conn.take()  # another complete message already buffered
        except ProtocolError as exc:
            self._refuse(p, exc)

    def _handle(self, p: Pending, msg) -> bool:
        """Advance the handshake by one message; True once the connection is handed on."""
        if p.nonce is None:
            if msg.type is not MsgType.HELLO:
                raise ProtocolError(ErrorCode.UNEXPECTED_MESSAGE,
                                    f"expected 'hello', got '{msg.type}'")
            p.version = negotiate(msg.fields["protocol"], self.versions)
            p.nonce = new_nonce()
            p.conn.send(MsgType.CHALLENGE, {"protocol": p.version, "nonce": p.nonce})
            return False
        if msg.type is not MsgType.AUTH:
            raise ProtocolError(ErrorCode.UNEXPECTED_MESSAGE, f"expected 'auth', got '{msg.type}'")
        client_nonce = msg.fields["client_nonce"]
        wait = self.throttle.wait(p.host)
        if wait > 0:  # not even checked: a guesser learns nothing from it
            raise ProtocolError(ErrorCode.AUTH_FAILED, f"too many failed authentications from "
                                f"{p.host}; the next attempt is checked in {wait:.1f} s")
        if not macs_equal(client_mac(self.token, p.nonce, client_nonce, p.version),
                          msg.fields["mac"]):
            delay = self.throttle.failed(p.host)
            later = f"; the next attempt from {p.host} is checked in {delay:g} s" if delay else ""
            raise ProtocolError(ErrorCode.AUTH_FAILED, "authentication failed: the client's "
                                f"token does not match the rig's{later}")
        self.throttle.succeeded(p.host)
        to_rig, to_client = session_keys(self.token, p.nonce, client_nonce, p.version)
        self.pending.pop(p.conn.sock)
        self.sel.unregister(p.conn.sock)
        p.conn.seal(send_key=to_client, recv_key=to_rig)
        self.on_authenticated(p.conn, p.version)
        return True

    def _drain(self, p: Pending) -> None:
        try:
            chunk = p.conn.sock.recv(RECV_CHUNK)
        except OSError:
            chunk = b""
        p.drained += len(chunk)
        if not chunk or p.drained > MAX_DRAIN_BYTES:
            self._drop(p)
