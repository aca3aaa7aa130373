"""One client session of the rig emulator: handshake, then drive frames until the client leaves.

The state machine of docs/rig-protocol.md ("Session"): ``hello`` → ``challenge`` → ``auth`` →
``welcome``, then ``drive``/``heartbeat``/``ramp_down`` until ``bye``, ``abort``, an error, a
lost connection, client silence past the heartbeat timeout, or shutdown. However the session
ends, the table is ramped down (if it moved) and the backend closed.
"""

from __future__ import annotations

import concurrent.futures
import json
import secrets
import time
from typing import TYPE_CHECKING

import numpy as np

from ..limits import AT_REST, TableLimits, drive_exceedances, held_samples
from ..trace import Trace
from .auth import client_mac, macs_equal, new_nonce, server_mac
from .interface import BackendInfo
from .protocol import (
    PROTOCOL_VERSION,
    SUPPORTED_VERSIONS,
    WIRE_CODE_LIMIT,
    ErrorCode,
    Message,
    MsgType,
    ProtocolError,
)
from .transport import Connection

if TYPE_CHECKING:
    from .emulator import RigEmulator

HEARTBEATS_PER_TIMEOUT = 4  # heartbeat interval = timeout / this
IDLE_POLL = 0.05  # s between checks for client silence and shutdown
DERIVATIVE_MARGIN = 1.10  # rig-side tolerance on velocity/acceleration/force estimates
SESSION_TAG_BYTES = 3  # random part of a session id
REALTIME_ALLOWANCE = 2.0  # a frame may take this many times its duration on the table


class RigSession:
    """Serve one connection for ``emulator`` (see module docstring)."""

    def __init__(self, emulator: RigEmulator, conn: Connection):
        self.emu = emulator
        self.conn = conn
        self.cfg = emulator.config
        self.seq = 0
        self.tail = AT_REST.copy()
        self.info: BackendInfo | None = None
        self.opened = False
        self.finished = False
        self._pool: concurrent.futures.ThreadPoolExecutor | None = None

    # ---- entry ------------------------------------------------------------------------------
    def run(self) -> None:
        """Handshake, claim the table, serve; never raises for anything the client does."""
        try:
            proof = self._handshake()
            if not self.emu.claim(self):
                self.emu.event(f"{self.conn.peer}: authenticated but refused, rig busy")
                self.conn.send_error(ErrorCode.BUSY, "rig busy: another client's session is "
                                     "running; wait for it to end and retry")
                return
            try:
                self._serve(proof)
            finally:
                self._finish()
        except ProtocolError as exc:
            self._fail(exc)

    def _fail(self, exc: ProtocolError) -> None:
        self.emu.event(f"{self.conn.peer}: {exc.code.name}: {exc}")
        if exc.code < WIRE_CODE_LIMIT:
            self.conn.send_error(exc.code, str(exc), fatal=True)

    # ---- handshake --------------------------------------------------------------------------
    def _expect(self, mtype: MsgType, timeout: float) -> Message:
        """The next message other than a heartbeat, which must be ``mtype``."""
        deadline = time.monotonic() + timeout
        msg = self.conn.recv(timeout, waiting_for=f"'{mtype}' message")
        while msg.type is MsgType.HEARTBEAT:
            msg = self.conn.recv(deadline - time.monotonic(), waiting_for=f"'{mtype}' message")
        if msg.type is not mtype:
            raise ProtocolError(ErrorCode.UNEXPECTED_MESSAGE,
                                f"expected '{mtype}', got '{msg.type}'")
        return msg

    def _handshake(self) -> str:
        """Version check and HMAC challenge; returns the rig's proof for ``welcome``."""
        hello = self._expect(MsgType.HELLO, self.cfg.handshake_timeout)
        version = hello.fields["protocol"]
        if version not in SUPPORTED_VERSIONS:
            raise ProtocolError(ErrorCode.UNSUPPORTED_VERSION,
                                f"client speaks protocol {version}, this rig speaks "
                                f"{', '.join(map(str, SUPPORTED_VERSIONS))}; "
                                "use a matching shaketest")
        nonce = new_nonce()
        self.conn.send(MsgType.CHALLENGE, {"protocol": PROTOCOL_VERSION, "nonce": nonce})
        auth = self._expect(MsgType.AUTH, self.cfg.handshake_timeout)
        expected = client_mac(self.emu.token, nonce, auth.fields["client_nonce"])
        if not macs_equal(expected, auth.fields["mac"]):
            raise ProtocolError(ErrorCode.AUTH_FAILED, "authentication failed: the client's "
                                "token does not match the rig's")
        return server_mac(self.emu.token, nonce, auth.fields["client_nonce"])

    # ---- session ----------------------------------------------------------------------------
    def _serve(self, proof: str) -> None:
        self._pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="rig-backend")
        self.info = self._busy(self.emu.backend.open)
        self.opened = True
        self.emu.mark_at_rest()
        self.conn.send(MsgType.WELCOME, self._declaration(proof))
        self.emu.event(f"{self.conn.peer}: session started ({self.info.name})")
        self._loop()

    def _declaration(self, proof: str) -> dict:
        info = self.info
        return {
            "server_mac": proof,
            "session": f"{time.strftime('%Y%m%dT%H%M%S')}-{secrets.token_hex(SESSION_TAG_BYTES)}",
            "name": info.name, "fs": float(info.fs),
            "channels": [[str(k), str(v)] for k, v in info.channels.items()],
            "limits": {k: float(v) for k, v in info.limits.as_dict().items()},
            "moving_mass": float(info.moving_mass),
            "friction_force": float(info.friction_force),
            "specimen": info.specimen.as_dict() if info.specimen else None,
            "heartbeat_timeout": float(self.cfg.heartbeat_timeout),
            "ramp_down_seconds": float(self.cfg.ramp_down_seconds),
            "max_frame_samples": int(self.cfg.max_frame_samples),
            "provenance": json.loads(json.dumps(info.provenance, default=str)),
        }

    def _loop(self) -> None:
        handlers = {MsgType.HEARTBEAT: lambda m: True, MsgType.DRIVE: self._on_drive,
                    MsgType.RAMP_DOWN: self._on_ramp_down, MsgType.ABORT: self._on_leave,
                    MsgType.BYE: self._on_leave}
        last_seen = time.monotonic()
        while True:
            if self.emu.stopping:
                raise ProtocolError(ErrorCode.SHUTTING_DOWN, "rig is shutting down; the table "
                                    "was ramped down")
            msg = self.conn.poll(IDLE_POLL)
            if msg is None:
                silent = time.monotonic() - last_seen
                if silent > self.cfg.heartbeat_timeout:
                    raise ProtocolError(ErrorCode.TIMEOUT, f"client silent for {silent:.2f} s "
                                        f"(heartbeat timeout {self.cfg.heartbeat_timeout:g} s); "
                                        "the table was ramped down")
                continue
            handler = handlers.get(msg.type)
            if handler is None:
                raise ProtocolError(ErrorCode.UNEXPECTED_MESSAGE,
                                    f"'{msg.type}' is not allowed during a session")
            if not handler(msg):
                return
            last_seen = time.monotonic()

    # ---- handlers: True to continue the session ---------------------------------------------
    def _on_drive(self, msg: Message) -> bool:
        seq, drive = msg.fields["seq"], msg.payload[0]
        if seq != self.seq + 1:
            raise ProtocolError(ErrorCode.SEQUENCE, f"drive frame {seq} out of sequence "
                                f"(expected {self.seq + 1})")
        if drive.size > self.cfg.max_frame_samples:
            raise ProtocolError(ErrorCode.BAD_VALUE, f"drive frame of {drive.size} samples, "
                                f"over this rig's {self.cfg.max_frame_samples}")
        refusal = self._limit_refusal(seq, drive)
        if refusal:
            self.emu.event(f"{self.conn.peer}: {refusal}")
            self.conn.send_error(ErrorCode.LIMIT_EXCEEDED, refusal, fatal=False)
            return True
        self.emu.mark_moved()
        response = self._busy(lambda: self.emu.backend.play(drive), drive.size / self.info.fs)
        rows = self._rows(response, drive.size)
        self.seq = seq
        self.tail = np.concatenate([self.tail, drive])[-held_samples(self.info.fs,
                                                                    self.info.specimen):]
        self.emu.count_frame()
        self.conn.send(MsgType.RESPONSE, {"seq": seq, "n_samples": drive.size,
                                          "n_channels": rows.shape[0]}, rows)
        return True

    def _on_ramp_down(self, msg: Message) -> bool:
        self.emu.event(f"{self.conn.peer}: ramp-down requested ({msg.fields['reason']})")
        self._ramp_down()
        self.conn.send(MsgType.AT_REST, {"frames": self.seq})
        return True

    def _on_leave(self, msg: Message) -> bool:
        why = msg.fields.get("reason", "session ended")
        self.emu.event(f"{self.conn.peer}: {msg.type} ({why})")
        self._ramp_down()
        self._finish()  # free the table before confirming, so the client may reconnect at once
        self.conn.send(MsgType.AT_REST, {"frames": self.seq})
        return False

    # ---- table ------------------------------------------------------------------------------
    def _limit_refusal(self, seq: int, drive: np.ndarray) -> str:
        """'' if the frame, continuing from the held command, is within the rig's limits."""
        if not self.cfg.check_frames:
            return ""
        info, lim = self.info, self.info.limits
        loose = TableLimits(lim.stroke, lim.velocity * DERIVATIVE_MARGIN,
                            lim.acceleration * DERIVATIVE_MARGIN, lim.force * DERIVATIVE_MARGIN)
        found = drive_exceedances(Trace(drive, info.fs, "m", "drive"), loose, info.moving_mass,
                                  info.friction_force, held=self.tail, specimen=info.specimen)
        if not found:
            return ""
        return (f"drive frame {seq} refused by the rig (times from the frame start): "
                + "; ".join(str(e) for e in found))

    def _rows(self, response, n: int) -> np.ndarray:
        """The backend's response as declared-channel rows, checked before it is sent."""
        rows = []
        for name in self.info.channels:
            data = np.asarray(response.channels.get(name, ()), dtype=float)
            if data.shape != (n,) or not np.all(np.isfinite(data)):
                raise ProtocolError(ErrorCode.BACKEND_FAILURE, f"backend returned a bad "
                                    f"'{name}' channel (shape {data.shape}, or NaN/inf)")
            rows.append(data)
        return np.vstack(rows)

    def _busy(self, fn, seconds: float = 0.0):
        """Run ``fn`` on the backend thread, sending heartbeats while it works.

        ``seconds`` is the real time the work may legitimately take (a frame's duration); the
        table gets :data:`REALTIME_ALLOWANCE` times that plus ``ramp_down_seconds`` before it
        is declared failed.
        """
        interval = self.cfg.heartbeat_timeout / HEARTBEATS_PER_TIMEOUT
        limit = REALTIME_ALLOWANCE * seconds + self.cfg.ramp_down_seconds
        deadline = time.monotonic() + limit
        future = self._pool.submit(fn)
        while not concurrent.futures.wait([future], timeout=interval).done:
            if time.monotonic() > deadline:
                raise ProtocolError(ErrorCode.BACKEND_FAILURE, f"the table did not answer "
                                    f"within {limit:.3g} s")
            self.conn.send(MsgType.HEARTBEAT)
        try:
            return future.result()
        except ProtocolError:
            raise
        except Exception as exc:
            raise ProtocolError(ErrorCode.BACKEND_FAILURE, f"the table failed: "
                                f"{type(exc).__name__}: {exc}") from exc

    def _ramp_down(self) -> None:
        if not self.emu.at_rest:
            self._busy(self.emu.backend.ramp_down)
            self.emu.mark_at_rest()
            self.emu.event(f"{self.conn.peer}: table ramped down, at rest")
        self.tail = AT_REST.copy()

    def _finish_timeout(self) -> float:
        """Bound on a frame still playing plus the ramp-down, s."""
        return self.cfg.ramp_down_seconds + self.cfg.max_frame_samples / self.info.fs

    def _finish(self) -> None:
        """However the session ended: ramp down, close the backend, free the slot (once)."""
        if self.finished:
            return
        self.finished = True
        try:
            if self.opened and not self.emu.at_rest:
                future = self._pool.submit(self.emu.backend.ramp_down)
                future.result(timeout=self._finish_timeout())
                self.emu.mark_at_rest()
                self.emu.event(f"{self.conn.peer}: session over, table ramped down, at rest")
        except Exception as exc:
            self.emu.event(f"{self.conn.peer}: RAMP-DOWN FAILED: {type(exc).__name__}: {exc}")
        finally:
            if self.opened:
                try:
                    self.emu.backend.close()
                except Exception as exc:
                    self.emu.event(f"{self.conn.peer}: backend close failed: {exc}")
            if self._pool is not None:
                self._pool.shutdown(wait=False)
            self.emu.release(self)
