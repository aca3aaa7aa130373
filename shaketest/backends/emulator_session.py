"""One authenticated session of the rig emulator: declaration, then drive frames until the client
leaves.

The gate (:mod:`.gate`) has run the handshake and sealed the connection; from here every message
both ways is sealed. The state machine of docs/rig-protocol.md ("Messages", "Heartbeats,
ramp-down and the end of a session"): ``welcome``, then ``drive``/``heartbeat``/``ramp_down``
until ``bye``, ``abort``, an error (either side's), a lost connection, client silence past the
heartbeat timeout, or shutdown. However the session ends, the table is ramped down (if it moved)
and the backend closed; if that ramp-down fails, the emulator latches "table not safe".
"""

from __future__ import annotations

import concurrent.futures
import secrets
import time
from typing import Any, Protocol

import numpy as np

from ..errors import InputError, LimitError
from ..safety.interlocks import InterlockTrip
from ..safety.limits import HELD_SAMPLES, held_samples, require_within_limits
from ..signals.trace import Trace
from .codes import (
    MAX_QUANTITY,
    MAX_TEXT,
    WIRE_CODE_LIMIT,
    ErrorCode,
    Message,
    MsgType,
    ProtocolError,
    rig_versions,
)
from .declaration import declare, drive_channels, trip_fields
from .interface import Backend, BackendInfo
from .transport import Connection

HEARTBEATS_PER_TIMEOUT = 4  # heartbeat interval = timeout / this
IDLE_POLL = 0.05  # s between checks for client silence and shutdown
SESSION_TAG_BYTES = 3  # random part of a session id
REALTIME_ALLOWANCE = 2.0  # a frame may take this many times its duration on the table
CLEAR_HINT = "inspect the table, then clear the latch (shaketest rig clear)"


class SessionHost(Protocol):
    """What a session needs of the emulator that serves it (``RigEmulator`` is one).

    Written out here so that the session does not import the emulator that imports it.
    """

    backend: Backend
    config: Any  # an EmulatorConfig

    @property
    def latch(self) -> dict | None: ...
    @property
    def at_rest(self) -> bool: ...
    @property
    def stopping(self) -> bool: ...
    settings_id: str  # the id of the settings the table runs with ('' when set otherwise)
    def stage_settings(self, backend: Backend, settings_id: str) -> None: ...
    def set_latch(self, reason: str) -> None: ...
    def event(self, text: str) -> None: ...
    def claim(self, session: RigSession) -> bool: ...
    def release(self, session: RigSession) -> None: ...
    def mark_moved(self) -> None: ...
    def mark_at_rest(self) -> None: ...
    def count_frame(self) -> None: ...


class RigSession:
    """Serve one authenticated connection for ``emulator`` (see module docstring)."""

    def __init__(self, emulator: SessionHost, conn: Connection, version: int = 2):
        self.emu = emulator
        self.conn = conn
        self.version = version  # negotiated in the gate
        self.cfg = emulator.config
        self.seq = 0
        self.tail = np.zeros(HELD_SAMPLES)  # m: at rest (one column per drive channel, v3)
        self.info: BackendInfo | None = None
        self.opened = False
        self.finished = False
        self.settings: dict | None = None  # what the welcome declared of x_settings
        self._pool: concurrent.futures.ThreadPoolExecutor | None = None

    # ---- entry ------------------------------------------------------------------------------
    def run(self) -> None:
        """Claim the table, serve; never raises for anything the client does."""
        try:
            latch = self.emu.latch
            if latch is not None:
                raise ProtocolError(ErrorCode.TABLE_NOT_SAFE, f"the table is not known to be "
                                    f"safe since {latch['time']}: {latch['reason']}; the "
                                    f"operator must {CLEAR_HINT}")
            if not self.emu.claim(self):
                raise ProtocolError(ErrorCode.BUSY, "rig busy: another client's session is "
                                    "running; wait for it to end and retry")
            try:
                self._serve()
            finally:
                self._finish()
        except ProtocolError as exc:
            self._fail(exc)

    def _fail(self, exc: ProtocolError) -> None:
        self.emu.event(f"{self.conn.peer}: {exc.code.name}: {exc}")
        if exc.code < WIRE_CODE_LIMIT:
            self.conn.send_error(exc.code, str(exc), fatal=True, extra=exc.extra)

    # ---- session ----------------------------------------------------------------------------
    def _serve(self) -> None:
        self._pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="rig-backend")
        self.info = self._busy(self.emu.backend.open)
        self.opened = True
        self.emu.mark_at_rest()
        self.tail = self._at_rest()
        if rig_versions(len(self.info.drive_channels)) != (self.version,):
            raise ProtocolError(ErrorCode.BACKEND_FAILURE, f"the table opened with "
                                f"{len(self.info.drive_channels)} drive channels, which protocol "
                                f"{self.version} (negotiated before it opened) cannot declare")
        session = f"{time.strftime('%Y%m%dT%H%M%S')}-{secrets.token_hex(SESSION_TAG_BYTES)}"
        capability = self.emu.backend.settings_capability()
        self.settings = None if capability is None else {**capability,
                                                         "id": self.emu.settings_id}
        self.conn.send(MsgType.WELCOME, declare(
            self.info, session, heartbeat_timeout=self.cfg.heartbeat_timeout,
            ramp_down_seconds=self.cfg.ramp_down_seconds,
            max_frame_samples=self.cfg.max_frame_samples, settings=self.settings))
        self.emu.event(f"{self.conn.peer}: session started ({self.info.name})")
        self._loop()

    def _loop(self) -> None:
        handlers = {MsgType.HEARTBEAT: lambda m: True, MsgType.DRIVE: self._on_drive,
                    MsgType.RAMP_DOWN: self._on_ramp_down, MsgType.ABORT: self._on_leave,
                    MsgType.BYE: self._on_leave, MsgType.ERROR: self._on_client_error}
        if self.settings is not None:  # section 25: only a rig that declared it takes them
            handlers[MsgType.SETTINGS] = self._on_settings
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
        seq, rows = msg.fields["seq"], msg.payload
        n_drive = len(self.info.drive_channels)
        if rows.shape[0] != n_drive:
            raise ProtocolError(ErrorCode.BAD_VALUE, f"drive frame {seq} has {rows.shape[0]} "
                                f"channels, the declaration has {n_drive}")
        drive = rows[0] if n_drive == 1 else rows.T  # (n,) or (n × channels), as play takes
        n = rows.shape[1]
        if seq != self.seq + 1:
            raise ProtocolError(ErrorCode.SEQUENCE, f"drive frame {seq} out of sequence "
                                f"(expected {self.seq + 1})")
        if n > self.cfg.max_frame_samples:
            raise ProtocolError(ErrorCode.BAD_VALUE, f"drive frame of {n} samples, "
                                f"over this rig's {self.cfg.max_frame_samples}")
        refusal = self._limit_refusal(seq, drive)
        if refusal:
            self.emu.event(f"{self.conn.peer}: {refusal}")
            self.conn.send_error(ErrorCode.LIMIT_EXCEEDED, refusal, fatal=False)
            return True
        try:
            self.emu.mark_moved()
        except OSError as exc:
            raise ProtocolError(ErrorCode.BACKEND_FAILURE, f"cannot record that the table "
                                f"leaves rest ({exc.strerror or exc}), so nothing was played; "
                                "make the rig's latch folder writable") from None
        response = self._busy(lambda: self.emu.backend.play(drive), n / self.info.fs)
        self.seq = seq  # the frame was played: its seq is used up
        rows = self._rows(response, n)
        self.tail = np.concatenate([self.tail, drive])[-held_samples(self.info.fs,
                                                                    self.info.specimen):]
        self.emu.count_frame()
        self.conn.send(MsgType.RESPONSE, {"seq": seq, "n_samples": n,
                                          "n_channels": rows.shape[0]}, rows)
        return True

    def _on_ramp_down(self, msg: Message) -> bool:
        self.emu.event(f"{self.conn.peer}: ramp-down requested ({msg.fields['reason']})")
        self._ramp_down()
        self.conn.send(MsgType.AT_REST, {"last_seq": self.seq})
        return True

    def _on_leave(self, msg: Message) -> bool:
        why = msg.fields.get("reason", "session ended")
        self.emu.event(f"{self.conn.peer}: {msg.type} ({why})")
        self._ramp_down()
        self._finish()  # free the table before confirming, so the client may reconnect at once
        self.conn.send(MsgType.AT_REST, {"last_seq": self.seq})
        return False

    def _on_settings(self, msg: Message) -> bool:
        """Check the inner-loop settings and stage them for the next session (section 25);
        answer accepted or refused, never ending the session for them."""
        from ..plant.settings import ControllerSettings

        f = msg.fields
        settings = ControllerSettings(f["controller"], f["gains"], f["model"])
        refusal = ""
        if settings.controller not in self.settings["controllers"]:
            refusal = (f"this rig runs {', '.join(self.settings['controllers'])}, not "
                       f"'{settings.controller}'")
        else:
            try:
                staged = self.emu.backend.with_settings(settings)
            except InputError as exc:
                refusal = str(exc)
            else:
                if rig_versions(len(staged.info.drive_channels)) != (self.version,):
                    refusal = "these settings would change the table's drive channels"
        if refusal:
            self.emu.event(f"{self.conn.peer}: settings {f['id']!r} refused: {refusal}")
            self.conn.send(MsgType.SETTINGS_RESULT, {"id": f["id"], "accepted": False,
                                                     "message": refusal[:MAX_TEXT]})
            return True
        self.emu.stage_settings(staged, f["id"])
        self.emu.event(f"{self.conn.peer}: settings {f['id']!r} accepted ({settings.controller}"
                       "), in effect from the next session")
        self.conn.send(MsgType.SETTINGS_RESULT, {
            "id": f["id"], "accepted": True, "message": f"stored: the inner loop runs "
            f"{settings.controller} with them from the next session"})
        return True

    def _on_client_error(self, msg: Message) -> bool:
        """The client reports a fault (e.g. a rig message that failed authentication) and
        leaves: ramp down and end the session, without an answer."""
        self.emu.event(f"{self.conn.peer}: client reported {msg.fields['code'].name}: "
                       f"{msg.fields['message']}")
        self._ramp_down()
        return False

    # ---- table ------------------------------------------------------------------------------
    def _limit_refusal(self, seq: int, drive: np.ndarray) -> str:
        """'' if the frame, joined to the commands held before it, is within the limits.

        The very check the client makes (docs/rig-protocol.md, "Limit check"), with no margin.
        """
        if not self.cfg.check_frames:
            return ""
        info = self.info
        what = f"drive frame {seq} (times from the frame start)"
        try:
            if drive.ndim == 1:
                trace = Trace(drive, info.fs, "m", "drive")
            else:
                names, units = zip(*drive_channels(info), strict=True)
                trace = Trace(drive, info.fs, units, "drive", channel_names=names)
            require_within_limits(trace, info.limits, info.moving_mass, info.friction_force,
                                  what=what, held=self.tail, specimen=info.specimen)
            self.emu.backend.check_frame(drive)  # the table's own checks (e.g. per actuator)
        except LimitError as exc:
            return f"the rig's check: {exc}"
        return ""

    def _rows(self, response, n: int) -> np.ndarray:
        """The backend's response as declared-channel rows, checked before it is sent."""
        rows = []
        for name in self.info.channels:
            data = np.asarray(response.channels.get(name, ()), dtype=float)
            if (data.shape != (n,) or not np.all(np.isfinite(data))
                    or np.max(np.abs(data), initial=0.0) > MAX_QUANTITY):
                raise ProtocolError(ErrorCode.BACKEND_FAILURE, f"backend returned a bad "
                                    f"'{name}' channel (shape {data.shape}, NaN/inf, or "
                                    f"beyond ±{MAX_QUANTITY:g})")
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
        except InterlockTrip as trip:  # the table ramped itself down; the session ends
            raise ProtocolError(ErrorCode.INTERLOCK_TRIP, str(trip),
                                extra={"trip": trip_fields(trip)}) from trip
        except Exception as exc:
            raise ProtocolError(ErrorCode.BACKEND_FAILURE, f"the table failed: "
                                f"{type(exc).__name__}: {exc}") from exc

    def _ramp_down(self) -> None:
        if not self.emu.at_rest:
            self._busy(self.emu.backend.ramp_down)
            self.emu.mark_at_rest()
            self.emu.event(f"{self.conn.peer}: table ramped down, at rest")
        self.tail = self._at_rest()

    def _at_rest(self) -> np.ndarray:
        """The commands held by a table at rest: (K,), or (K × channels) for several."""
        n_drive = len(self.info.drive_channels) if self.info is not None else 1
        return np.zeros(HELD_SAMPLES) if n_drive == 1 else np.zeros((HELD_SAMPLES, n_drive))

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
            why = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            self.emu.event(f"{self.conn.peer}: RAMP-DOWN FAILED: {why}")
            self.emu.set_latch(f"ramp-down failed at the end of a session ({why})")
        finally:
            if self.opened:
                try:
                    self.emu.backend.close()
                except Exception as exc:
                    self.emu.event(f"{self.conn.peer}: backend close failed: {exc}")
            if self._pool is not None:
                self._pool.shutdown(wait=False)
            self.emu.release(self)
