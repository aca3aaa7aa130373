"""Shared pieces for the rig tests: short timeouts, an emulator on an ephemeral loopback port,
a raw authenticated client, and a TCP proxy that can stall or corrupt the link."""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import socket
import threading
import time

from fake_backend import FakeBackend

from shaketest.artifacts import Artifact, write_artifact
from shaketest.backends.auth import client_mac, new_nonce, session_keys
from shaketest.backends.emulator import EmulatorConfig, RigEmulator
from shaketest.backends.interface import Backend
from shaketest.backends.protocol import PREFIX, PROTOCOL_VERSION, MsgType
from shaketest.backends.rig import RigBackend
from shaketest.backends.transport import Connection

TOKEN = b"c60d5bc0751d46d05805aed41f8a831db1ed2cef0c269fc33f6a3433f2ffc5b8"  # as `rig token new`
HEARTBEAT = 0.3  # s, rig's heartbeat timeout in tests
TIMEOUT = 0.5  # s, client's prompt-answer timeout in tests
WAIT = 3.0  # s, bound on any polling loop in a test
POLL = 0.01
PREFIX_SIZE = PREFIX.size
PLANT, CONTROLLER, SEED = "paper", "backstepping", 0  # the simulated table in stage tests


def short_config(**changes) -> EmulatorConfig:
    base = dict(port=0, heartbeat_timeout=HEARTBEAT, handshake_timeout=TIMEOUT,
                ramp_down_seconds=TIMEOUT)
    return EmulatorConfig(**{**base, **changes})


@contextlib.contextmanager
def running_emulator(backend=None, **config):
    emu = RigEmulator(backend or FakeBackend(), TOKEN, short_config(**config)).start()
    try:
        yield emu
    finally:
        emu.stop()


def client(emu_or_addr, token: bytes = TOKEN, **kw) -> RigBackend:
    host, port = emu_or_addr.address if hasattr(emu_or_addr, "address") else emu_or_addr
    return RigBackend(host, port, token, timeout=kw.pop("timeout", TIMEOUT), **kw)


def wait_until(predicate, timeout: float = WAIT) -> bool:
    """Poll ``predicate`` for at most ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(POLL)
    return bool(predicate())


def raw_connection(address) -> Connection:
    sock = socket.create_connection(address, timeout=TIMEOUT)
    return Connection(sock, "test-client", TIMEOUT)


def send_auth(conn: Connection, token: bytes = TOKEN) -> None:
    """Hello, challenge, auth on a raw connection; the connection is sealed afterwards."""
    conn.send(MsgType.HELLO, {"protocol": PROTOCOL_VERSION, "client": "raw test client"})
    nonce = conn.recv(TIMEOUT).fields["nonce"]
    cn = new_nonce()
    conn.send(MsgType.AUTH, {"client_nonce": cn, "mac": client_mac(token, nonce, cn)})
    to_rig, to_client = session_keys(token, nonce, cn)
    conn.seal(send_key=to_rig, recv_key=to_client)


def authenticated(address, token: bytes = TOKEN) -> tuple[Connection, dict]:
    """A raw, sealed connection through the handshake; returns it and the declaration."""
    conn = raw_connection(address)
    send_auth(conn, token)
    welcome = conn.recv(TIMEOUT)
    assert welcome.type is MsgType.WELCOME and welcome.sealed, welcome
    return conn, welcome.fields


def declaration(**changes) -> dict:
    """A valid ``welcome`` declaration (the paper table's), with ``changes``."""
    from shaketest.backends.declaration import declare

    info = FakeBackend().info
    base = declare(info, "test-session", heartbeat_timeout=1.0, ramp_down_seconds=1.0,
                   max_frame_samples=1000)
    return {**base, **changes}


def drive_fields(seq: int, n: int) -> dict:
    return {"seq": seq, "n_samples": n, "n_channels": 1}


@contextlib.contextmanager
def sigint_raises_keyboard_interrupt():
    """Ctrl-C tests set their own SIGINT disposition (under ``nohup`` it is ignored, and
    ``_thread.interrupt_main`` then does nothing); the old one is restored after."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _Relay:
    """A loopback listener in front of ``target``; ``close()`` ends it and every connection it
    relayed. Subclasses set their own state, then call ``_start()`` to accept."""

    def __init__(self, target: tuple[str, int]):
        self.target = target
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.address = self.listener.getsockname()[:2]
        self._stop = threading.Event()
        self._sockets: list[socket.socket] = []
        self._threads: list[threading.Thread] = []

    def _start(self) -> None:
        self._threads.append(threading.Thread(target=self._accept, daemon=True))
        self._threads[0].start()

    def close(self) -> None:
        self._stop.set()
        self.listener.close()
        for s in self._sockets:
            with contextlib.suppress(OSError):
                s.close()
        for t in self._threads:
            t.join(WAIT)


class FaultProxy(_Relay):
    """Forward TCP between a client and ``target``; ``stall()`` freezes both directions,
    ``corrupt_downstream(data)`` injects bytes towards the client."""

    def __init__(self, target: tuple[str, int]):
        super().__init__(target)
        self.listener.settimeout(POLL * 10)
        self.stalled = threading.Event()
        self._inject: list[bytes] = []
        self._start()

    def stall(self) -> None:
        self.stalled.set()

    def corrupt_downstream(self, data: bytes) -> None:
        self._inject.append(data)

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                down, _ = self.listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            up = socket.create_connection(self.target, timeout=WAIT)
            self._sockets += [down, up]
            for src, dst, to_client in ((down, up, False), (up, down, True)):
                t = threading.Thread(target=self._pump, args=(src, dst, to_client), daemon=True)
                self._threads.append(t)
                t.start()

    def _pump(self, src: socket.socket, dst: socket.socket, to_client: bool) -> None:
        src.settimeout(POLL * 10)
        while not self._stop.is_set():
            if self.stalled.is_set():
                time.sleep(POLL)
                continue
            try:
                data = src.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            while self.stalled.is_set() and not self._stop.is_set():
                time.sleep(POLL)  # hold what arrived during the stall: it is never delivered
            if to_client and self._inject:
                data = self._inject.pop(0) + data
            try:
                dst.sendall(data)
            except OSError:
                break
        with contextlib.suppress(OSError):
            dst.shutdown(socket.SHUT_WR)


#: the table a drive artifact says it was made for (the paper's envelope)
TEST_TABLE = {"name": "test table", "fs": 1000.0,
              "limits": {"stroke": 0.05, "velocity": 0.6, "acceleration": 58.8399,
                         "force": 22.2e3},
              "moving_mass": 200.0, "friction_force": 500.0, "specimen": None}


def write_drive_artifact(path, drive, table=TEST_TABLE):
    """A minimal ``drive`` artifact holding ``drive`` (a Trace) and the table it is for."""
    art = Artifact("drive", attrs={"parameters": {"record": "test"}, "source": {"test": True}})
    if table is not None:
        art.attrs["table"] = table
    art.add_trace("drive", drive)
    return write_artifact(path, art, command="test")


class FlakyTable(Backend):
    """The simulator, with one fault injected at the ``fault_at``-th frame played (counted over
    every session): ``"fail"`` raises (the rig reports BACKEND_FAILURE), ``"ctrl-c"`` plays the
    frame but interrupts the main thread (the client's, in-process: Ctrl-C in the CLI),
    ``"exit"`` kills the emulator's process on the spot."""

    EXIT_CODE = 17

    def __init__(self, fault_at: int, mode: str):
        from shaketest.backends.sim import SimBackend

        self.table = SimBackend(PLANT, CONTROLLER, SEED)
        self.info = self.table.info
        self.fault_at, self.mode, self.played = fault_at, mode, 0

    def open(self):
        return self.table.open()

    def play(self, drive):
        self.played += 1
        if self.played == self.fault_at and self.mode == "fail":
            raise RuntimeError("servo-valve fault (injected)")
        if self.played == self.fault_at and self.mode == "exit":
            os._exit(self.EXIT_CODE)
        response = self.table.play(drive)
        if self.played == self.fault_at and self.mode == "ctrl-c":
            _thread.interrupt_main()
        return response

    def ramp_down(self):
        self.table.ramp_down()

    def close(self):
        self.table.close()

    @property
    def at_rest(self):
        return self.table.at_rest


def split_messages(buf: bytearray) -> list[bytes]:
    """Pop the complete messages (plain or sealed) off the front of ``buf``."""
    from shaketest.backends.protocol import SEAL, SEALED_MAGIC

    out = []
    while len(buf) >= PREFIX_SIZE:
        magic, header_len, payload_len = PREFIX.unpack(bytes(buf[:PREFIX_SIZE]))
        total = PREFIX_SIZE + header_len + payload_len + (SEAL.size if magic == SEALED_MAGIC
                                                          else 0)
        if len(buf) < total:
            break
        out.append(bytes(buf[:total]))
        del buf[:total]
    return out


def header_of(message: bytes) -> dict:
    """The JSON header of one message (as bytes), unchecked."""
    import json

    _, header_len, _ = PREFIX.unpack(message[:PREFIX_SIZE])
    return json.loads(message[PREFIX_SIZE:PREFIX_SIZE + header_len])


def rewrite_header(message: bytes, edit) -> bytes:
    """``message`` with its JSON header replaced by ``edit(header_dict)`` (seal kept as is:
    what a proxy without the key can do)."""
    import json

    _, header_len, payload_len = PREFIX.unpack(message[:PREFIX_SIZE])
    header = json.loads(message[PREFIX_SIZE:PREFIX_SIZE + header_len])
    new = json.dumps(edit(header)).encode()
    rest = message[PREFIX_SIZE + header_len:]
    return PREFIX.pack(message[:4], len(new), payload_len) + new + rest


class EditingProxy(_Relay):
    """A man in the middle without the token: forwards client→rig bytes as they are, and
    rig→client *messages* through ``edit(index, message) -> list of messages to forward``
    (drop one with [], duplicate with [m, m], or alter it)."""

    def __init__(self, target: tuple[str, int], edit):
        super().__init__(target)
        self.edit = edit
        self.seen: list[bytes] = []
        self._start()

    def _accept(self) -> None:
        try:
            down, _ = self.listener.accept()
        except OSError:
            return
        up = socket.create_connection(self.target, timeout=WAIT)
        self._sockets += [down, up]
        for fn, args in ((self._upstream, (down, up)), (self._downstream, (up, down))):
            t = threading.Thread(target=fn, args=args, daemon=True)
            self._threads.append(t)
            t.start()

    @staticmethod
    def _upstream(src, dst) -> None:
        with contextlib.suppress(OSError):
            while data := src.recv(65536):
                dst.sendall(data)
        with contextlib.suppress(OSError):
            dst.shutdown(socket.SHUT_WR)

    def _downstream(self, src, dst) -> None:
        buf = bytearray()
        with contextlib.suppress(OSError):
            while data := src.recv(65536):
                buf += data
                for message in split_messages(buf):
                    self.seen.append(message)
                    for out in self.edit(len(self.seen) - 1, message):
                        dst.sendall(out)
        with contextlib.suppress(OSError):
            dst.shutdown(socket.SHUT_WR)


class ScriptedRig:
    """A rig that holds the token but sends what a test scripts: ``script(conn)`` runs after a
    correct handshake (the connection sealed), e.g. to send a malformed declaration."""

    def __init__(self, script, token: bytes = TOKEN, version: int = PROTOCOL_VERSION):
        self.script, self.token, self.version = script, token, version
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.address = self.listener.getsockname()[:2]
        self.received: list = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        from shaketest.backends.protocol import ProtocolError

        sock, _ = self.listener.accept()
        conn = Connection(sock, "scripted rig", WAIT)
        try:
            conn.recv(WAIT)
            nonce = new_nonce()
            conn.send(MsgType.CHALLENGE, {"protocol": self.version, "nonce": nonce})
            cn = conn.recv(WAIT).fields["client_nonce"]
            to_rig, to_client = session_keys(self.token, nonce, cn)
            conn.seal(send_key=to_client, recv_key=to_rig)
            self.script(conn)
            with contextlib.suppress(ProtocolError):
                self.received.append(conn.recv(WAIT))  # the client's report, if any
        except ProtocolError as exc:
            self.received.append(exc)
        finally:
            conn.close()

    def close(self) -> None:
        self.thread.join(2 * WAIT)
        self.listener.close()
