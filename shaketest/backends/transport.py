"""A protocol connection over one TCP socket: framed send, bounded receive with deadlines.

Both ends of the rig protocol use :class:`Connection`. Received bytes accumulate in a buffer
kept across calls, so a wait that times out (or is interrupted) never loses half a message; the
12-byte prefix is checked as soon as it arrives, before the rest of a message is waited for.
Sends are serialised by a lock so a heartbeat thread can share the socket.
"""

from __future__ import annotations

import select
import socket
import threading
import time

from .protocol import (
    MAGIC,
    MAX_TEXT,
    PREFIX,
    ErrorCode,
    Message,
    MsgType,
    ProtocolError,
    check_magic,
    decode_body,
    decode_prefix,
    encode,
)

RECV_CHUNK = 1 << 18  # bytes read per recv call
DEFAULT_IO_TIMEOUT = 5.0  # s, bound on one blocking send
MAX_DRAIN_BYTES = 1 << 20  # discarded at most while waiting for the peer to close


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
        self._send_lock = threading.Lock()
        self.last_send = time.monotonic()
        self.recv_broken = False  # the inbound stream can no longer be parsed
        self.send_broken = False  # a send failed part-way: the outbound stream is unusable
        sock.settimeout(io_timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    # ---- sending ----------------------------------------------------------------------------
    def send(self, mtype: MsgType, fields: dict | None = None, payload=None) -> None:
        """Encode, validate and send one message.

        Raises
        ------
        ProtocolError
            ``BAD_VALUE``/``BAD_FRAMING`` if the message is invalid (nothing is sent),
            ``TIMEOUT`` or ``CONNECTION_LOST`` if the socket fails.
        """
        data = encode(mtype, fields, payload)
        self.send_raw(data)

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

    def send_error(self, code: ErrorCode, message: str, fatal: bool = True) -> None:
        """Best-effort ``error`` message (a dead socket is ignored: the peer is gone anyway)."""
        try:
            self.send(MsgType.ERROR, {"code": int(code), "message": message[:MAX_TEXT],
                                      "fatal": fatal})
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

    def _fill(self, timeout: float) -> bool:
        """Read what is available within ``timeout``; False if nothing arrived."""
        if self.recv_broken:
            raise ProtocolError(ErrorCode.BAD_FRAMING, f"{self.peer}: inbound stream is unusable "
                                "after an earlier malformed message")
        try:
            ready, _, _ = select.select([self.sock], [], [], timeout)
            if not ready:
                return False
            chunk = self.sock.recv(RECV_CHUNK)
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

    def _take(self) -> Message | None:
        """Pop one complete message off the buffer, validating it."""
        try:
            check_magic(bytes(self._buf[:len(MAGIC)]))
            if len(self._buf) < PREFIX.size:
                return None
            header_len, payload_len = decode_prefix(bytes(self._buf[:PREFIX.size]))
            total = PREFIX.size + header_len + payload_len
            if len(self._buf) < total:
                return None
            start = PREFIX.size + header_len
            raw_header = bytes(self._buf[PREFIX.size:start])
            raw_payload = bytes(self._buf[start:total])
            del self._buf[:total]
        except ProtocolError:
            self.recv_broken = True
            raise
        return decode_body(raw_header, raw_payload)  # a bad header leaves the stream in sync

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

