"""``rig://HOST:PORT``: a real (or emulated) table behind the streaming protocol.

:class:`RigBackend` is a faithful :class:`~shaketest.backends.interface.Backend`: ``open``
authenticates and turns the rig's declaration (rate, channels, limits, moving mass) into
:class:`BackendInfo`, so :func:`~shaketest.backends.interface.play_drive` checks every drive
against the limits *the rig declared* before any frame leaves; ``play`` streams a frame with a
sequence number and waits for its response (heartbeats keep the wait alive, a deadline bounds
it); on any failure it asks the rig to ramp down, and if that cannot be confirmed it drops the
connection, which makes the rig ramp down by itself. A heartbeat thread keeps the session alive
while a stage computes between frames.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass
from urllib.parse import urlsplit

import numpy as np

from .. import __version__
from ..errors import BackendError, InputError
from ..limits import Specimen, TableLimits
from .auth import client_mac, load_token, macs_equal, new_nonce, server_mac
from .interface import REQUIRED_CHANNELS, Backend, BackendInfo, Response
from .protocol import MAX_TEXT, PROTOCOL_VERSION, ErrorCode, Message, MsgType, ProtocolError
from .transport import Connection

RIG_SCHEME = "rig"
DEFAULT_TIMEOUT = 5.0  # s for a prompt answer (handshake steps, confirmations)
DEFAULT_CONNECT_TIMEOUT = 5.0  # s
REALTIME_ALLOWANCE = 2.0  # a frame may take this many times its own duration on the rig
HEARTBEATS_PER_TIMEOUT = 4  # client heartbeat interval = rig's timeout / this
ZERO_FRAME_SECONDS = 0.1  # length of the frame `shaketest rig check` round-trips

_HINTS = {
    ErrorCode.AUTH_FAILED: "check that SHAKETEST_RIG_TOKEN or --token-file holds the rig's token",
    ErrorCode.BUSY: "another client is using the table; wait for it to finish",
    ErrorCode.UNSUPPORTED_VERSION: "client and rig speak different protocol versions",
    ErrorCode.LIMIT_EXCEEDED: "the rig's own limit check refused the frame; nothing moved",
}


class RigError(ProtocolError):
    """The rig answered with an ``error`` message."""


def parse_rig_url(url: str) -> tuple[str, int]:
    """``rig://HOST:PORT`` (``rig://[::1]:PORT`` for IPv6) → (host, port).

    Raises
    ------
    InputError
        Wrong scheme, no host or no valid port.
    """
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme != RIG_SCHEME or not parts.hostname or port is None or parts.path:
        raise InputError(f"--backend {url}: expected rig://HOST:PORT, e.g. rig://127.0.0.1:50020")
    return parts.hostname, port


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
    """Client of a rig speaking protocol v1 (docs/rig-protocol.md).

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
        try:
            self._conn = conn
            self.info = self._handshake(conn)
        except BaseException:
            self._drop("handshake failed")
            raise
        self._heartbeat = _Heartbeat(conn, self._decl["heartbeat_timeout"] /
                                     HEARTBEATS_PER_TIMEOUT)
        self._heartbeat.start()
        self._seq, self._at_rest, self.ended = 0, True, ""
        return self.info

    def play(self, drive: np.ndarray) -> Response:
        """Stream one frame (split at the rig's ``max_frame_samples``); return its response."""
        x = np.asarray(drive, dtype=float)
        if x.ndim != 1 or not np.all(np.isfinite(x)):
            raise BackendError(f"{self.url}: a drive frame must be 1-D and finite")
        self._require_session()
        if x.size == 0:
            return Response({n: np.zeros(0) for n in self.info.channels}, self.info.fs,
                            dict(self.info.channels))
        step = self._decl["max_frame_samples"]
        try:
            parts = [self._play_chunk(x[s:s + step]) for s in range(0, x.size, step)]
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

    # ---- handshake --------------------------------------------------------------------------
    def _handshake(self, conn: Connection) -> BackendInfo:
        conn.send(MsgType.HELLO, {"protocol": PROTOCOL_VERSION, "client": self.client[:MAX_TEXT]})
        deadline = time.monotonic() + self.timeout
        challenge = self._await(MsgType.CHALLENGE, deadline).fields
        client_nonce = new_nonce()
        conn.send(MsgType.AUTH, {"client_nonce": client_nonce,
                                 "mac": client_mac(self._token, challenge["nonce"],
                                                   client_nonce)})
        welcome = self._await(MsgType.WELCOME, time.monotonic() + self.timeout).fields
        proof = server_mac(self._token, challenge["nonce"], client_nonce)
        if not macs_equal(proof, welcome["server_mac"]):
            raise ProtocolError(ErrorCode.RIG_AUTH_FAILED, f"{self.url}: the rig could not prove "
                                "it holds the token; refusing to trust its declaration")
        self._decl = welcome
        return self._info_from(welcome)

    def _info_from(self, decl: dict) -> BackendInfo:
        channels = dict(decl["channels"])
        for name, units in REQUIRED_CHANNELS.items():
            if channels.get(name) != units:
                raise ProtocolError(ErrorCode.BAD_VALUE, f"{self.url}: the rig declares no "
                                    f"'{name}' channel in {units} (it has {channels})")
        # what the rig says measured the data stays as declared (e.g. backend "sim" behind
        # the emulator, so stages treat it exactly as in-process); the link is under "via"
        provenance = {"backend": "rig", **decl["provenance"], "via": "rig", "url": self.url,
                      "protocol": PROTOCOL_VERSION, "rig_session": decl["session"],
                      "rig_name": decl["name"]}
        return BackendInfo(name=f"{self.url} ({decl['name']})", fs=decl["fs"],
                           channels=channels, limits=TableLimits(**decl["limits"]),
                           moving_mass=decl["moving_mass"],
                           friction_force=decl["friction_force"], provenance=provenance,
                           specimen=self._declared_specimen(decl))

    def _declared_specimen(self, decl: dict) -> Specimen | None:
        specimen = Specimen.from_dict(decl["specimen"])
        if specimen is not None and specimen.mass >= decl["moving_mass"]:
            raise ProtocolError(ErrorCode.BAD_VALUE, f"{self.url}: the rig declares a "
                                f"{specimen.mass:g} kg specimen on a {decl['moving_mass']:g} kg "
                                "moving mass; the specimen is part of the moving mass")
        return specimen

    # ---- frames -----------------------------------------------------------------------------
    def _play_chunk(self, chunk: np.ndarray) -> Response:
        seq, n = self._seq + 1, chunk.size
        self._at_rest = False
        self._conn.send(MsgType.DRIVE, {"seq": seq, "n_samples": n}, chunk)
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
            msg = self._conn.recv(min(per_message, remaining),
                                  waiting_for=f"'{mtype}' or heartbeat from the rig")
            if msg.type is MsgType.HEARTBEAT or msg.type in skip:
                continue
            if msg.type is MsgType.ERROR:
                raise self._remote_error(msg.fields)
            if msg.type is not mtype:
                raise ProtocolError(ErrorCode.UNEXPECTED_MESSAGE,
                                    f"{self.url}: expected '{mtype}', the rig sent '{msg.type}'")
            return msg

    def _remote_error(self, fields: dict) -> RigError:
        code = fields["code"]
        hint = f"; {_HINTS[code]}" if code in _HINTS else ""
        return RigError(code, f"{self.url}: {code.name}: {fields['message']}{hint}",
                        fatal=fields["fatal"])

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
        if isinstance(exc, RigError) and exc.fatal:  # the rig ramped down and ended the session
            self._at_rest = True
            self._drop(str(exc))
            return
        if conn.send_broken or conn.recv_broken:  # closing makes the rig ramp down itself
            self._drop(f"link unusable after: {exc}")
            return
        why = "interrupted by the user" if isinstance(exc, KeyboardInterrupt) else str(exc)
        try:
            self._request_ramp_down(f"client failure: {why}"[:MAX_TEXT])
        except BackendError:
            pass  # the original failure is the one to report; the link is closed now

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


@dataclass
class RigCheck:
    """What ``shaketest rig check`` found: the declaration and a zero-frame round trip."""

    info: BackendInfo
    declaration: dict
    round_trip_s: float
    zero_frame_samples: int
    zero_frame_peaks: dict


def check_rig(backend: RigBackend, seconds: float = ZERO_FRAME_SECONDS) -> RigCheck:
    """Open ``backend``, round-trip a frame of zeros, close; return what was seen."""
    info = backend.open()
    try:
        zeros = np.zeros(max(1, int(round(seconds * info.fs))))
        start = time.perf_counter()
        response = backend.play(zeros)
        elapsed = time.perf_counter() - start
        backend.ramp_down()
    finally:
        backend.close()
    peaks = {name: float(np.max(np.abs(v))) for name, v in response.channels.items()}
    decl = {k: v for k, v in backend._decl.items() if k != "server_mac"}
    return RigCheck(info, decl, elapsed, zeros.size, peaks)
