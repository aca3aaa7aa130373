"""``rig://HOST:PORT``: a real (or emulated) table behind the streaming protocol.

:class:`RigBackend` is a faithful :class:`~shaketest.backends.interface.Backend`: ``open``
authenticates, derives the session keys, and turns the rig's sealed declaration (rate, channels,
limits, moving mass, interlocks) into :class:`BackendInfo`, so
:func:`~shaketest.backends.interface.play_drive` checks every drive against the limits *the rig
declared* before any frame leaves; ``play`` streams a frame with a sequence number and waits for
its response (heartbeats keep the wait alive, a deadline bounds it). Every message after the
handshake is sealed both ways, so an altered, replayed or reordered message is refused. On any
failure the client asks the rig to ramp down, and if that cannot be confirmed it drops the
connection, which makes the rig ramp down by itself; an interlock trip on the rig is raised
here as :class:`~shaketest.safety.interlocks.InterlockTrip`. A heartbeat thread keeps the session
alive while a stage computes between frames.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from .. import __version__
from ..defaults import RIG_TIMEOUT_S
from ..errors import BackendError, InputError
from ..safety.interlocks import InterlockTrip
from .auth import client_mac, load_token, new_nonce, session_keys
from .codes import (
    MAX_HELLO_TEXT,
    MAX_TEXT,
    SUPPORTED_VERSIONS,
    WIRE_CODE_LIMIT,
    ErrorCode,
    Message,
    MsgType,
    ProtocolError,
)
from .declaration import adopt
from .interface import Backend, BackendInfo, Response
from .rig_errors import REPORTED, RigError, remote_error
from .transport import Connection
from .url import parse_backend_url

DEFAULT_TIMEOUT = RIG_TIMEOUT_S  # s for a prompt answer (handshake steps, confirmations)
DEFAULT_CONNECT_TIMEOUT = RIG_TIMEOUT_S  # s
REALTIME_ALLOWANCE = 2.0  # a frame may take this many times its own duration on the rig
HEARTBEATS_PER_TIMEOUT = 4  # client heartbeat interval = rig's timeout / this

@dataclass(frozen=True)
class SettingsResult:
    """A rig's answer to inner-loop settings (docs/rig-protocol.md §25)."""

    id: str
    controller: str
    accepted: bool
    message: str


def parse_rig_url(url: str) -> tuple[str, int]:
    """``rig://HOST:PORT`` (``rig://[::1]:PORT`` for IPv6) → (host, port).

    Raises
    ------
    InputError
        Wrong scheme, no host or no valid port (:func:`~shaketest.backends.url.parse_backend_url`).
    """
    parsed = parse_backend_url(url)
    if parsed.kind != "rig":
        raise InputError(f"--backend {url}: expected rig://HOST:PORT, e.g. rig://127.0.0.1:50020")
    return parsed.host, parsed.port


class _Heartbeat(threading.Thread):
    """Sends a heartbeat whenever the client has sent nothing for ``interval`` s."""

    def __init__(self, conn: Connection, interval: float):
        super().__init__(name="rig-heartbeat", daemon=True)
        self.conn, self.interval = conn, interval
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.wait(self.interval / 2):
            if self.conn.idle_for >= self.interval:
                try:
                    self.conn.send(MsgType.HEARTBEAT)
                except ProtocolError:
                    return

    def stop(self) -> None:
        self._halt.set()
        if self is not threading.current_thread() and self.is_alive():
            self.join(self.interval)


class RigBackend(Backend):
    """Client of a rig speaking protocol v2 (docs/rig-protocol.md).

    Parameters
    ----------
    host, port : str, int
        Where the rig listens.
    token : bytes
        Shared secret (:func:`shaketest.backends.auth.load_token`).
    timeout : float
        Longest wait, s, for a prompt answer; frames get this plus
        :data:`REALTIME_ALLOWANCE` × their duration, and no wait lasts longer than the rig's
        heartbeat timeout without a heartbeat.
    connect_timeout : float
        Longest wait for the TCP connection, s.
    """

    def __init__(self, host: str, port: int, token: bytes, *, timeout: float = DEFAULT_TIMEOUT,
                 connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
                 client: str = f"shaketest {__version__}"):
        self.host, self.port, self._token = host, int(port), token
        self.timeout, self.connect_timeout, self.client = timeout, connect_timeout, client
        self.url = f"rig://[{host}]:{port}" if ":" in host else f"rig://{host}:{port}"
        self._conn: Connection | None = None
        self._heartbeat: _Heartbeat | None = None
        self._decl: dict = {}
        self._seq = 0
        self._at_rest = True
        self.ended = ""  # why the session ended, once it has

    @classmethod
    def from_url(cls, url: str, token_file=None, **kwargs) -> RigBackend:
        """A backend for ``rig://HOST:PORT`` with the token from ``token_file`` or the env."""
        host, port = parse_rig_url(url)
        return cls(host, port, load_token(token_file), **kwargs)

    # ---- Backend ----------------------------------------------------------------------------
    @property
    def declaration(self) -> dict:
        """A copy of the rig's ``welcome`` declaration of the last session opened (empty before)."""
        return dict(self._decl)

    def describe(self) -> BackendInfo:
        """The open session's declaration, or a session opened and closed for it."""
        return self.info if self._conn is not None else super().describe()

    def open(self) -> BackendInfo:
        """Connect, authenticate both ways, and adopt the rig's declaration."""
        if self._conn is not None:
            raise BackendError(f"{self.url}: session already open")
        try:
            sock = socket.create_connection((self.host, self.port), self.connect_timeout)
        except OSError as exc:
            raise BackendError(f"cannot connect to {self.url} ({exc.strerror or exc}); is "
                               "`shaketest rig serve` (or the rig) running there?") from None
        conn = Connection(sock, self.url, self.timeout)
        self._decl = {}  # an earlier session's declaration says nothing about this one
        try:
            self._conn = conn
            self.info = self._handshake(conn)
        except BaseException as exc:
            self._report(exc)
            self._drop("handshake failed")
            raise
        self._heartbeat = _Heartbeat(conn, self._decl["heartbeat_timeout"] /
                                     HEARTBEATS_PER_TIMEOUT)
        self._heartbeat.start()
        self._seq, self._at_rest, self.ended = 0, True, ""
        return self.info

    def play(self, drive: np.ndarray) -> Response:
        """Stream one frame (split at the rig's ``max_frame_samples``); return its response.

        ``drive`` is (n,) for a single-channel rig, (n × channels) in the order of
        ``info.drive_channels`` for a multi-channel one (protocol 3).
        """
        self._require_session()
        x = np.asarray(drive, dtype=float)
        n_drive = len(self.info.drive_channels)
        shape_ok = x.ndim == 1 if n_drive == 1 else (x.ndim == 2 and x.shape[1] == n_drive)
        if not shape_ok or not np.all(np.isfinite(x)):
            names = ", ".join(self.info.drive_channels)
            want = "1-D" if n_drive == 1 else f"n × {n_drive} ({names})"
            raise BackendError(f"{self.url}: a drive frame must be {want} and finite, got "
                               f"shape {x.shape}")
        if x.shape[0] == 0:
            return Response({n: np.zeros(0) for n in self.info.channels}, self.info.fs,
                            dict(self.info.channels))
        step, parts = self._decl["max_frame_samples"], []
        try:
            for start in range(0, x.shape[0], step):
                parts.append(self._play_chunk(x[start:start + step]))
        except InterlockTrip as trip:  # its time counts from this call's first sample
            self._after_failure(trip)
            raise InterlockTrip(trip.detector, trip.value, trip.limit, trip.units,
                                trip.time + start / self.info.fs) from None
        except BaseException as exc:
            self._after_failure(exc)
            raise
        return Response.concatenate(parts)

    def ramp_down(self) -> None:
        """Ask the rig to bring the table to rest and wait for ``at_rest``.

        Returns at once if no frame was played since the table was last at rest, or if the
        session has already ended (the rig ramps down by itself when a session ends).

        Raises
        ------
        BackendError
            If the ramp-down could not be confirmed (the connection is then closed).
        """
        if self._conn is None or self._at_rest:
            return
        self._request_ramp_down("requested by the client")

    def close(self) -> None:
        """End the session politely (``bye``, rig ramps down); never raises; safe twice."""
        conn = self._conn
        if conn is None:
            return
        try:
            if not conn.send_broken:
                conn.send(MsgType.BYE)
                self._await(MsgType.AT_REST, self._confirm_deadline(), skip={MsgType.RESPONSE})
        except ProtocolError:
            pass
        finally:
            self._drop("closed by the client")

    # ---- inner-loop settings (docs/rig-protocol.md §25) -------------------------------------
    def settings_capability(self) -> dict | None:
        """The ``x_settings`` of the open session's declaration (None: the rig takes none)."""
        cap = self._decl.get("x_settings")
        return None if cap is None else dict(cap)

    def send_settings(self, settings) -> SettingsResult:
        """Send ``settings`` (:class:`~shaketest.plant.settings.ControllerSettings`) to a rig
        that declared ``x_settings``; the rig's answer. Accepted settings run from the next
        session (confirm them by its ``x_settings.id``).

        Raises
        ------
        BackendError
            No open session, or the rig does not take settings or that controller (nothing
            is sent then).
        """
        self._require_session()
        cap = self.settings_capability()
        if cap is None:
            raise BackendError(f"{self.url}: the rig does not declare that it takes inner-loop "
                               "settings (no x_settings); set them at its console")
        if settings.controller not in cap["controllers"]:
            raise BackendError(f"{self.url}: the rig runs {', '.join(cap['controllers'])}, "
                               f"not '{settings.controller}'")
        sid = settings.id
        self._conn.send(MsgType.SETTINGS, {"id": sid, **settings.as_dict()})
        fields = self._await(MsgType.SETTINGS_RESULT, time.monotonic() + self.timeout).fields
        if fields["id"] != sid:
            raise ProtocolError(ErrorCode.SEQUENCE, f"{self.url}: settings_result for "
                                f"{fields['id']!r} answers settings {sid!r}")
        return SettingsResult(sid, settings.controller, fields["accepted"], fields["message"])

    # ---- handshake ----------------------------------------------------------------------
    def _handshake(self, conn: Connection) -> BackendInfo:
        conn.send(MsgType.HELLO, {"protocol": max(SUPPORTED_VERSIONS),
                                  "client": self.client[:MAX_HELLO_TEXT]})
        challenge = self._await(MsgType.CHALLENGE, time.monotonic() + self.timeout).fields
        if challenge["protocol"] not in SUPPORTED_VERSIONS:
            raise ProtocolError(ErrorCode.UNSUPPORTED_VERSION, f"{self.url}: the rig chose "
                                f"protocol {challenge['protocol']}, this client speaks "
                                f"{', '.join(map(str, SUPPORTED_VERSIONS))}")
        version = challenge["protocol"]
        client_nonce = new_nonce()
        conn.send(MsgType.AUTH, {"client_nonce": client_nonce,
                                 "mac": client_mac(self._token, challenge["nonce"],
                                                   client_nonce, version)})
        to_rig, to_client = session_keys(self._token, challenge["nonce"], client_nonce, version)
        conn.seal(send_key=to_rig, recv_key=to_client)
        conn.allow_plain_error = True  # the rig refuses a wrong proof before it has keys
        try:
            welcome = self._await(MsgType.WELCOME, time.monotonic() + self.timeout).fields
        except ProtocolError as exc:
            if exc.code is not ErrorCode.BAD_MAC:
                raise
            raise ProtocolError(ErrorCode.RIG_AUTH_FAILED, f"{self.url}: the rig's declaration "
                                "failed authentication: the rig does not hold this token, or "
                                "something on the path altered it; refusing to trust it "
                                "(check SHAKETEST_RIG_TOKEN or --token-file)") from None
        self._decl = welcome
        return adopt(welcome, self.url, version)

    # ---- frames -----------------------------------------------------------------------------
    def _play_chunk(self, chunk: np.ndarray) -> Response:
        seq, n = self._seq + 1, chunk.shape[0]
        rows = chunk[np.newaxis] if chunk.ndim == 1 else chunk.T  # channel-major
        self._at_rest = False
        self._conn.send(MsgType.DRIVE, {"seq": seq, "n_samples": n,
                                        "n_channels": rows.shape[0]}, rows)
        deadline = time.monotonic() + self.timeout + REALTIME_ALLOWANCE * n / self.info.fs
        msg = self._await(MsgType.RESPONSE, deadline)
        fields = msg.fields
        names = list(self.info.channels)
        if fields["seq"] != seq or fields["n_samples"] != n or fields["n_channels"] != len(names):
            raise ProtocolError(ErrorCode.SEQUENCE, f"{self.url}: response {fields['seq']} "
                                f"({fields['n_channels']} x {fields['n_samples']}) does not "
                                f"answer frame {seq} ({len(names)} x {n})")
        self._seq = seq
        return Response(dict(zip(names, msg.payload, strict=True)), self.info.fs,
                        dict(self.info.channels))

    def _await(self, mtype: MsgType, deadline: float, skip=frozenset()) -> Message:
        """Next ``mtype`` message, skipping heartbeats and ``skip``; rig errors raise RigError."""
        per_message = self._decl.get("heartbeat_timeout", self.timeout)
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise ProtocolError(ErrorCode.TIMEOUT, f"{self.url}: no '{mtype}' before the "
                                    "deadline (the rig keeps sending heartbeats but no answer)")
            try:
                msg = self._conn.recv(min(per_message, remaining),
                                      waiting_for=f"'{mtype}' or heartbeat from the rig")
            except ProtocolError as exc:
                if exc.code not in REPORTED:
                    raise
                raise ProtocolError(exc.code, f"{self.url}: {exc.code.name}: refused a message "
                                    f"from the rig: {exc}", exc.fatal, exc.extra) from None
            if msg.type is MsgType.HEARTBEAT or msg.type in skip:
                continue
            if msg.type is MsgType.AT_REST and mtype is MsgType.AT_REST:
                self._seq = msg.fields["last_seq"]  # a frame cut short still used its seq
            if msg.type is MsgType.ERROR:
                raise remote_error(self.url, msg)
            if msg.type is not mtype:
                raise ProtocolError(ErrorCode.UNEXPECTED_MESSAGE,
                                    f"{self.url}: expected '{mtype}', the rig sent '{msg.type}'")
            return msg

    # ---- failure handling -------------------------------------------------------------------
    def _require_session(self) -> None:
        if self._conn is None:
            ended = f" (session ended: {self.ended})" if self.ended else ""
            raise BackendError(f"{self.url}: no open session{ended}; open() it first")

    def _confirm_deadline(self) -> float:
        return time.monotonic() + self.timeout + self._decl.get("ramp_down_seconds", 0.0)

    def _after_failure(self, exc: BaseException) -> None:
        """Make sure the table is brought to rest after ``exc`` interrupted a frame."""
        conn = self._conn
        if conn is None:
            return
        fatal_on_rig = isinstance(exc, RigError) and exc.fatal
        if fatal_on_rig or isinstance(exc, InterlockTrip):  # the rig ramped down and ended
            self._at_rest = True
            self._drop(str(exc))
            return
        if self._report(exc):  # what the rig sent cannot be trusted: leave (it ramps down)
            self._drop(f"refused a message from the rig: {exc}")
            return
        if conn.send_broken or conn.recv_broken:  # closing makes the rig ramp down itself
            self._drop(f"link unusable after: {exc}")
            return
        why = "interrupted by the user" if isinstance(exc, KeyboardInterrupt) else str(exc)
        try:
            self._request_ramp_down(f"client failure: {why}"[:MAX_TEXT])
        except BackendError:
            pass  # the original failure is the one to report; the link is closed now

    def _report(self, exc: BaseException) -> bool:
        """Tell the rig, best effort, why the client leaves after finding a fault in what the
        rig sent (docs/rig-protocol.md: the client may send ``error``). True if reported."""
        conn = self._conn
        if (conn is None or isinstance(exc, RigError) or not isinstance(exc, ProtocolError)
                or conn.send_broken):
            return False
        code = ErrorCode.BAD_MAC if exc.code is ErrorCode.RIG_AUTH_FAILED else exc.code
        if code not in REPORTED or code >= WIRE_CODE_LIMIT or not conn.sealed:
            return False
        conn.send_error(code, str(exc), fatal=True)
        return True

    def _request_ramp_down(self, reason: str) -> None:
        try:
            self._conn.send(MsgType.RAMP_DOWN, {"reason": reason[:MAX_TEXT]})
            self._await(MsgType.AT_REST, self._confirm_deadline(), skip={MsgType.RESPONSE})
        except ProtocolError as exc:
            self._drop(f"ramp-down not confirmed: {exc}")
            raise BackendError(f"{self.url}: ramp-down not confirmed ({exc}); the connection "
                               "is closed, which makes the rig ramp down by itself") from exc
        self._at_rest = True

    def _drop(self, why: str) -> None:
        if self._heartbeat is not None:
            self._heartbeat.stop()
            self._heartbeat = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        self.ended = self.ended or why
