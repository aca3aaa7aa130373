"""What the rig protocol costs on loopback, for ``shaketest bench``.

The same backend is played in-process and through :class:`RigEmulator` + :class:`RigBackend`
on 127.0.0.1; the difference per frame is the protocol's overhead (framing, sealing and
checking every message, validation, the rig's own limit check, two copies through the kernel,
heartbeats). The time to open a session is measured alone and with 100 idle unauthenticated
connections held open against the rig (docs/rig-protocol.md, "Before authentication").
By default the backend is :class:`EchoBackend`, which costs almost nothing itself, so the
numbers are the protocol's alone; pass ``backend_factory`` (e.g.
``lambda: make_backend("sim")``) to measure a real table.
"""

from __future__ import annotations

import secrets
import socket
import statistics
import time
from collections.abc import Callable

import numpy as np

from ..backends.codes import SEAL
from ..backends.emulator import EmulatorConfig, RigEmulator
from ..backends.interface import REQUIRED_CHANNELS, Backend, BackendInfo, Response
from ..backends.rig import RigBackend
from ..defaults import (
    BENCH_RIG_DRIVE_AMPLITUDE,
    BENCH_RIG_DRIVE_FREQUENCY_HZ,
    BENCH_RIG_FRAME_S,
    BENCH_RIG_FS,
)
from ..plant.paper import paper_limits, paper_moving_mass

BENCH_FS = BENCH_RIG_FS  # Hz
BENCH_CHANNELS = 10  # about what the simulator returns (acceleration ... observers)
DRIVE_AMPLITUDE = BENCH_RIG_DRIVE_AMPLITUDE  # m
DRIVE_FREQUENCY = BENCH_RIG_DRIVE_FREQUENCY_HZ  # Hz
TOKEN_BYTES = 32
MS = 1e3
IDLE_CONNECTIONS = 100  # unauthenticated connections an attacker holds open
SESSION_OPENS = 10  # sessions opened (and timed) with and without them


class EchoBackend(Backend):
    """A free table: displacement = drive, acceleration = its second difference, plus copies
    of the drive to make up ``n_channels``. Only for measuring the protocol."""

    def __init__(self, n_channels: int = BENCH_CHANNELS, fs: float = BENCH_FS):
        extra = {f"echo_{i}": "m" for i in range(n_channels - len(REQUIRED_CHANNELS))}
        self.info = BackendInfo("echo", fs, {**REQUIRED_CHANNELS, **extra}, paper_limits(),
                                paper_moving_mass(), 0.0, {"backend": "echo"})

    def open(self) -> BackendInfo:
        return self.info

    def play(self, drive: np.ndarray) -> Response:
        x = np.asarray(drive, dtype=float)
        acc = np.gradient(np.gradient(x)) * self.info.fs**2 if x.size > 2 else np.zeros_like(x)
        channels = {name: x for name in self.info.channels}
        channels["acceleration"] = acc
        return Response(channels, self.info.fs, dict(self.info.channels))

    def ramp_down(self) -> None:
        pass

    def close(self) -> None:
        pass


def _frames(fs: float, frame_seconds: float, count: int) -> list[np.ndarray]:
    n = max(1, int(round(frame_seconds * fs)))
    t = np.arange(n * count) / fs
    x = DRIVE_AMPLITUDE * np.sin(2 * np.pi * DRIVE_FREQUENCY * t) * np.minimum(1.0, t)
    return [x[i * n:(i + 1) * n] for i in range(count)]


def _time_frames(backend: Backend, frames: list[np.ndarray]) -> float:
    """Mean seconds per ``play`` call, after one untimed frame of zeros (warm-up: compiled
    kernels loaded, buffers allocated)."""
    backend.play(np.zeros_like(frames[0]))
    start = time.perf_counter()
    for frame in frames:
        backend.play(frame)
    return (time.perf_counter() - start) / len(frames)


def _open_ms(address, token: bytes, count: int) -> float:
    """Median time, ms, of ``open()`` (connect, handshake, sealed declaration)."""
    times = []
    for _ in range(count):
        rig = RigBackend(*address, token)
        start = time.perf_counter()
        rig.open()
        times.append(time.perf_counter() - start)
        rig.close()
    return statistics.median(times) * MS


def idle_connection_delay(backend_factory: Callable[[], Backend] | None = None, *,
                          idle: int = IDLE_CONNECTIONS, opens: int = SESSION_OPENS) -> dict:
    """How much ``idle`` unauthenticated connections delay a legitimate client's ``open()``.

    Returns
    -------
    dict
        ``session_open_ms`` (median, no idle connections), ``session_open_ms_with_idle``
        (median, with them held), ``idle_delay_ms`` (the difference) and ``idle_connections``.
    """
    token = secrets.token_hex(TOKEN_BYTES).encode()
    with RigEmulator((backend_factory or EchoBackend)(), token, EmulatorConfig(port=0)) as emu:
        alone = _open_ms(emu.address, token, opens)
        held = [socket.create_connection(emu.address) for _ in range(idle)]
        try:
            crowded = _open_ms(emu.address, token, opens)
        finally:
            for s in held:
                s.close()
    return {"idle_connections": idle, "session_open_ms": alone,
            "session_open_ms_with_idle": crowded, "idle_delay_ms": crowded - alone}


def protocol_overhead(backend_factory: Callable[[], Backend] | None = None, *,
                      frame_seconds: float = BENCH_RIG_FRAME_S, frames: int = 20,
                      tiny_frames: int = 200) -> dict:
    """Measure the rig protocol's overhead on loopback.

    Parameters
    ----------
    backend_factory : callable, optional
        Makes a fresh backend (called twice: in-process and behind the emulator).
        Default :class:`EchoBackend` (10 channels at 1 kHz).
    frame_seconds : float
        Length of the timed frames, s (5 s is what stages play by default).
    frames : int
        How many such frames to time.
    tiny_frames : int
        How many one-sample frames to time (round-trip latency).

    Returns
    -------
    dict
        ``in_process_ms_per_frame``, ``rig_ms_per_frame``, ``added_ms_per_frame`` (the
        overhead per ``frame_seconds`` frame), ``added_fraction_of_real_time`` (overhead /
        frame duration), ``rig_frames_per_second`` and ``in_process_frames_per_second`` (for
        those frames), ``round_trip_ms`` and ``tiny_frames_per_second`` (one-sample frames), and
        the backend, rate, channel count and payload bytes per frame, and
        :func:`idle_connection_delay`'s numbers.
    """
    factory = backend_factory or EchoBackend
    local = factory()
    info = local.open()
    timed = _frames(info.fs, frame_seconds, frames)
    tiny = _frames(info.fs, 1.0 / info.fs, tiny_frames)
    try:
        in_process = _time_frames(local, timed)
    finally:
        local.close()
    token = secrets.token_hex(TOKEN_BYTES).encode()
    with RigEmulator(factory(), token, EmulatorConfig(port=0)) as emu:
        host, port = emu.address
        with RigBackend(host, port, token) as rig:
            over_rig = _time_frames(rig, timed)
            rig.ramp_down()
            round_trip = _time_frames(rig, tiny)
    added = over_rig - in_process
    return {
        "backend": info.name, "fs_hz": info.fs, "channels": len(info.channels),
        "frame_seconds": frame_seconds, "frame_samples": timed[0].size, "frames": frames,
        "payload_bytes_per_frame": timed[0].size * 8 * (1 + len(info.channels)),
        "seal_bytes_per_message": SEAL.size,
        "in_process_ms_per_frame": in_process * MS, "rig_ms_per_frame": over_rig * MS,
        "added_ms_per_frame": added * MS,
        "added_fraction_of_real_time": added / frame_seconds,
        "in_process_frames_per_second": 1.0 / in_process if in_process > 0 else float("inf"),
        "rig_frames_per_second": 1.0 / over_rig,
        "round_trip_ms": round_trip * MS, "tiny_frames_per_second": 1.0 / round_trip,
        **idle_connection_delay(backend_factory),
    }
