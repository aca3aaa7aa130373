"""A protocol connection over one TCP socket: framed send, bounded receive with deadlines.

Both ends of the rig protocol use :class:`Connection`. Received bytes accumulate in a buffer
kept across calls, so a wait that times out (or is interrupted) never loses half a message; the
12-byte prefix is checked as soon as it arrives, before the rest of a message is waited for, and
before authentication at most one plain message's worth is read at a time. Once
:meth:`Connection.seal` has given it the session keys, every message sent is sealed and every
message received must be (docs/rig-protocol.md, "Session keys and sealed messages"). Sends are
serialised by a lock so a heartbeat thread can share the socket (and the message counter).
"""

from __future__ import annotations

import select
import socket
import threading
import time

from .protocol import (
    MAGIC,
    MAX_TEXT,
    PREAUTH_MAX_HEADER_BYTES,
    PREFIX,
    SEAL,
    SEALED_MAGIC,
    ErrorCode,
    Message,
    MsgType,
    ProtocolError,
    check_magic,
    decode_body,
    decode_prefix,
    encode,
    open_seal,
    seal,
)

RECV_CHUNK = 1 << 18  # bytes read per recv call
DEFAULT_IO_TIMEOUT = 5.0  # s, bound on one blocking send
MAX_DRAIN_BYTES = 1 << 20  # discarded at most while waiting for the peer to close
PREAUTH_READ = PREFIX.size + PREAUTH_MAX_HEADER_BYTES  # bytes read per recv before the keys


class Connection:
    """One framed, validated message stream.

    Parameters
    ----------
    sock : socket.socket
        A connected TCP socket (owned by the connection from now on).
    peer : str
        How to name the other end in messages (``"rig://127.0.0.1:5020"``).
    io_timeout : float
        Bound on one send, s.
    """

    def __init__(self, sock: socket.socket, peer: str, io_timeout: float = DEFAULT_IO_TIMEOUT):
        self.sock = sock
        self.peer = peer
        self._buf = bytearray()
        self._send_lock = threading.RLock()
        self.last_send = time.monotonic()
        self.recv_broken = False  # the inbound stream can no longer be parsed
        self.send_broken = False  # a send failed part-way: the outbound stream is unusable
        self._send_key: bytes | None = None
        self._recv_key: bytes | None = None
        self.sent_count = 0  # sealed messages sent (the next one's counter)
        self.received_count = 0  # sealed messages accepted (the next expected counter)
        self.allow_plain_error = False  # while sealed: accept one plain `error` (auth refused)
        sock.settimeout(io_timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    # ---- keys -------------------------------------------------------------------------------
    def seal(self, send_key: bytes, recv_key: bytes) -> None:
        """From now on, seal every message sent and require every message received sealed."""
        with self._send_lock:
            self._send_key, self._recv_key = send_key, recv_key
            self.sent_count = self.received_count = 0

    @property
    def sealed(self) -> bool:
        return self._send_key is not None

    # ---- sending ----------------------------------------------------------------------------
    def send(self, mtype: MsgType, fields: dict | None = None, payload=None) -> None:
        """Encode, validate, seal (once keys are set) and send one message.

        Raises
        ------
        ProtocolError
            ``BAD_VALUE``/``BAD_FRAMING`` if the message is invalid (nothing is sent),
            ``TIMEOUT`` or ``CONNECTION_LOST`` if the socket fails.
        """
        data = encode(mtype, fields, payload)
        with self._send_lock:  # the counter goes on the wire in the order it is taken
            if self._send_key is not None:
                data = seal(data, self._send_key, self.sent_count)
                self.sent_count += 1
            self.send_raw(data)

    def sealed_bytes(self, mtype: MsgType, fields: dict | None = None, payload=None) -> bytes:
        """A sealed message as bytes, using up the next counter, without sending it (tests use
        it to replay, reorder or alter messages)."""
        return self.seal_raw(encode(mtype, fields, payload))

    def seal_raw(self, plain: bytes) -> bytes:
        """Seal bytes built by hand (tests: malformed headers that still authenticate)."""
        with self._send_lock:
            out = seal(plain, self._send_key, self.sent_count)
            self.sent_count += 1
        return out

    def send_raw(self, data: bytes) -> None:
        """Send bytes as they are (tests use it to send malformed messages)."""
        if self.send_broken:
            raise ProtocolError(ErrorCode.CONNECTION_LOST, f"{self.peer}: connection is closed")
        with self._send_lock:
            try:
                self.sock.sendall(data)
            except TimeoutError:
                self.send_broken = True
                raise ProtocolError(ErrorCode.TIMEOUT, f"{self.peer}: send timed out") from None
            except OSError as exc:
                self.send_broken = True
                raise ProtocolError(ErrorCode.CONNECTION_LOST,
                                    f"{self.peer}: connection lost while sending ({exc})") from None
            except BaseException:
                self.send_broken = True  # interrupted part-way: the stream is desynchronised
                raise
            self.last_send = time.monotonic()

    def send_error(self, code: ErrorCode, message: str, fatal: bool = True,
                   extra: dict | None = None) -> None:
        """Best-effort ``error`` message (a dead socket is ignored: the peer is gone anyway).

        ``extra``: the typed fields some errors carry (``x_versions``, ``trip``).
        """
        try:
            self.send(MsgType.ERROR, {"code": int(code), "message": message[:MAX_TEXT],
                                      "fatal": fatal, **(extra or {})})
        except ProtocolError:
            pass

    # ---- receiving --------------------------------------------------------------------------
    def poll(self, timeout: float) -> Message | None:
        """The next complete message, or None if none arrives within ``timeout`` s.

        Raises
        ------
        ProtocolError
            ``BAD_FRAMING``/``BAD_HEADER``/``BAD_VALUE`` for a malformed message (the stream is
            then unusable), ``CONNECTION_LOST`` if the peer closed or reset the connection.
        """
        deadline = time.monotonic() + max(timeout, 0.0)
        while True:
            msg = self._take()
            if msg is not None:
                return msg
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._fill(remaining):
                return None

    def recv(self, timeout: float, waiting_for: str = "a message") -> Message:
        """Like :meth:`poll`, but a timeout raises ``ProtocolError(TIMEOUT)``."""
        msg = self.poll(timeout)
        if msg is None:
            raise ProtocolError(ErrorCode.TIMEOUT, f"{self.peer}: no {waiting_for} within "
                                f"{timeout:.3g} s")
        return msg

    def read_available(self) -> Message | None:
        """Read once without waiting (the socket is known to be readable), then return a
        complete message if there is one (the rig's handshake loop uses it)."""
        msg = self._take()
        if msg is None and self._fill(0.0):
            msg = self._take()
        return msg

    def _fill(self, timeout: float) -> bool:
        """Read what is available within ``timeout``; False if nothing arrived."""
        if self.recv_broken:
            raise ProtocolError(ErrorCode.BAD_FRAMING, f"{self.peer}: inbound stream is unusable "
                                "after an earlier malformed message")
        try:
            ready, _, _ = select.select([self.sock], [], [], timeout)
            if not ready:
                return False
            # before authentication, never more than one plain message's worth at a time
            chunk = self.sock.recv(RECV_CHUNK if self._recv_key else PREAUTH_READ)
        except (OSError, ValueError) as exc:  # ValueError: socket closed locally
            raise ProtocolError(ErrorCode.CONNECTION_LOST,
                                f"{self.peer}: connection lost ({exc})") from None
        if not chunk:
            self.recv_broken = True
            what = "in the middle of a message" if self._buf else ""
            raise ProtocolError(ErrorCode.CONNECTION_LOST,
                                f"{self.peer}: connection closed by the other end {what}".strip())
        self._buf += chunk
        return True

    def take(self) -> Message | None:
        """A complete message already buffered, without reading (None if there is none)."""
        return self._take()

    def _allowed_magic(self) -> tuple[bytes, ...]:
        if self._recv_key is None:
            return (MAGIC,)
        return (SEALED_MAGIC, MAGIC) if self.allow_plain_error else (SEALED_MAGIC,)

    def _take(self) -> Message | None:
        """Pop one complete message off the buffer: bounds, then seal, then header."""
        try:
            check_magic(bytes(self._buf[:len(MAGIC)]), self._allowed_magic())
            if len(self._buf) < PREFIX.size:
                return None
            sealed, header_len, payload_len = decode_prefix(bytes(self._buf[:PREFIX.size]))
            total = PREFIX.size + header_len + payload_len + (SEAL.size if sealed else 0)
            if len(self._buf) < total:
                return None
            raw = bytes(self._buf[:total])
            del self._buf[:total]
            if sealed:
                open_seal(raw, self._recv_key, self.received_count)
                self.received_count += 1
                self.allow_plain_error = False
        except ProtocolError:
            self.recv_broken = True
            raise
        start = PREFIX.size + header_len
        msg = decode_body(raw[PREFIX.size:start], raw[start:start + payload_len], sealed)
        if not sealed and self._recv_key is not None and msg.type is not MsgType.ERROR:
            self.recv_broken = True
            raise ProtocolError(ErrorCode.UNEXPECTED_MESSAGE, f"{self.peer}: an unauthenticated "
                                f"'{msg.type}' where only a sealed message or an error may come")
        return msg

    @property
    def idle_for(self) -> float:
        """Seconds since the last message was sent."""
        return time.monotonic() - self.last_send

    def close(self, linger: float = 0.0) -> None:
        """Close the socket; safe to call twice.

        With ``linger`` > 0 (the rig's side), first stop sending and discard what the peer still
        sends for up to ``linger`` s or :data:`MAX_DRAIN_BYTES`, waiting for it to close first:
        closing with unread input would reset the connection and could destroy the error
        message just sent, and letting the client close first keeps TIME_WAIT on its side.
        """
        already = self.send_broken and self.recv_broken
        self.send_broken = self.recv_broken = True
        if linger > 0 and not already:
            self._drain(linger)
        try:
            self.sock.close()
        except OSError:
            pass

    def _drain(self, linger: float) -> None:
        deadline, drained = time.monotonic() + linger, 0
        try:
            self.sock.shutdown(socket.SHUT_WR)
            while drained < MAX_DRAIN_BYTES:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not select.select([self.sock], [], [], remaining)[0]:
                    return
                chunk = self.sock.recv(RECV_CHUNK)
                if not chunk:
                    return
                drained += len(chunk)
        except (OSError, ValueError):
            return

