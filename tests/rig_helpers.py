"""Shared pieces for the rig tests: short timeouts, an emulator on an ephemeral loopback port,
a raw authenticated client, and a TCP proxy that can stall or corrupt the link."""

from __future__ import annotations

import _thread
import contextlib
import os
import socket
import threading
import time

from fake_backend import FakeBackend

from shaketest.artifacts import Artifact, write_artifact
from shaketest.backends.auth import client_mac, new_nonce
from shaketest.backends.emulator import EmulatorConfig, RigEmulator
from shaketest.backends.interface import Backend
from shaketest.backends.protocol import PROTOCOL_VERSION, MsgType
from shaketest.backends.rig import RigBackend
from shaketest.backends.transport import Connection

TOKEN = b"test-token-0123456789abcdef"
HEARTBEAT = 0.3  # s, rig's heartbeat timeout in tests
TIMEOUT = 0.5  # s, client's prompt-answer timeout in tests
WAIT = 3.0  # s, bound on any polling loop in a test
POLL = 0.01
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


def authenticated(address, token: bytes = TOKEN) -> tuple[Connection, dict]:
    """A raw connection through the handshake; returns it and the rig's declaration."""
    conn = raw_connection(address)
    conn.send(MsgType.HELLO, {"protocol": PROTOCOL_VERSION, "client": "raw test client"})
    nonce = conn.recv(TIMEOUT).fields["nonce"]
    cn = new_nonce()
    conn.send(MsgType.AUTH, {"client_nonce": cn, "mac": client_mac(token, nonce, cn)})
    welcome = conn.recv(TIMEOUT)
    assert welcome.type is MsgType.WELCOME, welcome
    return conn, welcome.fields


class FaultProxy:
    """Forward TCP between a client and ``target``; ``stall()`` freezes both directions,
    ``corrupt_downstream(data)`` injects bytes towards the client."""

    def __init__(self, target: tuple[str, int]):
        self.target = target
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.listener.settimeout(POLL * 10)
        self.address = self.listener.getsockname()[:2]
        self.stalled = threading.Event()
        self._inject: list[bytes] = []
        self._stop = threading.Event()
        self._sockets: list[socket.socket] = []
        self._threads = [threading.Thread(target=self._accept, daemon=True)]
        self._threads[0].start()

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

    def close(self) -> None:
        self._stop.set()
        self.listener.close()
        for s in self._sockets:
            with contextlib.suppress(OSError):
                s.close()
        for t in self._threads:
            t.join(WAIT)


def write_drive_artifact(path, drive):
    """A minimal ``drive`` artifact holding ``drive`` (a Trace)."""
    art = Artifact("drive", attrs={"parameters": {"record": "test"}, "source": {"test": True}})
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
