"""Faults on the rig link: each gives a clear error, keeps every measured frame, and leaves the
emulator (where still alive) with the table at rest."""

import _thread
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fake_backend import FakeBackend, smooth_drive
from rig_helpers import (
    HEARTBEAT,
    TIMEOUT,
    WAIT,
    FaultProxy,
    authenticated,
    client,
    drive_fields,
    running_emulator,
    sigint_raises_keyboard_interrupt,
    wait_until,
)

from shaketest.backends.interface import PlaybackInterrupted, play_drive
from shaketest.backends.protocol import MAGIC, PREFIX, ErrorCode, MsgType, ProtocolError
from shaketest.errors import BackendError

FRAME = 500
TESTS = Path(__file__).resolve().parent
EMULATOR_SCRIPT = f"""
import sys
sys.path.insert(0, {str(TESTS)!r})
from fake_backend import FakeBackend
from rig_helpers import TOKEN, short_config
from shaketest.backends.emulator import RigEmulator
emu = RigEmulator(FakeBackend(), TOKEN, short_config()).start()
print(emu.address[1], flush=True)
emu.serve_forever()
"""


def expected_frames(drive, frames: int):
    """What the in-process table measures over the first ``frames`` frames."""
    backend = FakeBackend()
    backend.open()
    return play_drive(backend, drive.slice(0, frames * FRAME), frame_samples=FRAME)


def assert_partial(exc: PlaybackInterrupted, drive, frames: int):
    assert exc.frames_done == frames
    expected = expected_frames(drive, frames)
    for name, data in expected.channels.items():
        assert np.array_equal(exc.partial.channels[name], data), name


def stop_after(index: int, action):
    def on_frame(i, n, response):
        if i == index:
            action()
    return on_frame


def test_emulator_killed_mid_playback():
    drive = smooth_drive(3.0, peak=0.02)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-c", EMULATOR_SCRIPT], stdout=subprocess.PIPE,
                            env=env, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 30.0)
        assert ready, "emulator subprocess did not start"
        port = int(proc.stdout.readline())
        with client(("127.0.0.1", port)) as rig:
            def kill():
                proc.send_signal(signal.SIGKILL)
                proc.wait(WAIT)
            with pytest.raises(PlaybackInterrupted) as info:
                play_drive(rig, drive, frame_samples=FRAME, on_frame=stop_after(1, kill))
        assert "playback stopped after 2 of 6 frames" in str(info.value)
        assert "connection" in str(info.value)
        assert_partial(info.value, drive, 2)
    finally:
        proc.kill()
        proc.wait(WAIT)


def test_network_stall_past_the_timeout():
    drive = smooth_drive(3.0, peak=0.02)
    with running_emulator() as emu:
        proxy = FaultProxy(emu.address)
        try:
            with client(proxy.address) as rig:
                with pytest.raises(PlaybackInterrupted) as info:
                    play_drive(rig, drive, frame_samples=FRAME,
                               on_frame=stop_after(2, proxy.stall))
            assert "no 'response' or heartbeat from the rig within" in str(info.value)
            assert_partial(info.value, drive, 3)
            # the rig hears nothing either: it ramps the table down by itself
            assert wait_until(lambda: emu.at_rest and not emu.busy, HEARTBEAT + WAIT)
            assert emu.backend.at_rest
            assert any("client silent" in e for e in emu.events)
        finally:
            proxy.close()


def test_malformed_frame_from_the_rig():
    drive = smooth_drive(3.0, peak=0.02)
    with running_emulator() as emu:
        proxy = FaultProxy(emu.address)
        garbage = PREFIX.pack(MAGIC, 9, 0) + b"{not json"
        try:
            with client(proxy.address) as rig:
                with pytest.raises(PlaybackInterrupted) as info:
                    play_drive(rig, drive, frame_samples=FRAME, on_frame=stop_after(
                        1, lambda: proxy.corrupt_downstream(garbage)))
            assert "expected a message starting with b'SHKS'" in str(info.value)
            assert_partial(info.value, drive, 2)
            assert wait_until(lambda: emu.at_rest and not emu.busy)
            assert emu.backend.at_rest
        finally:
            proxy.close()


def _message(header: bytes, payload: bytes) -> bytes:
    return PREFIX.pack(MAGIC, len(header), len(payload)) + header + payload


SEALED = True  # sealed with the session key: authentic, but malformed inside


@pytest.mark.parametrize("bad, sealed, code", [
    (_message(b'{"type":"drive","seq":2,"n_samples":3,"n_channels":1}', b"\0" * 16),
     SEALED, ErrorCode.BAD_FRAMING),  # 2 samples, 3 announced
    (_message(b'{"type":"drive","seq":2,"n_samples":1,"n_channels":1}',
              np.array([np.nan]).tobytes()), SEALED, ErrorCode.BAD_VALUE),
    (_message(b'{"type":42}', b""), SEALED, ErrorCode.BAD_HEADER),
    (_message(b'{"type":"drive","seq":2,"n_samples":1,"n_channels":1,"gain":9}', b"\0" * 8),
     SEALED, ErrorCode.BAD_HEADER),
    (_message(b'{"type":"drive","seq":2,"seq":2,"n_samples":1,"n_channels":1}', b"\0" * 8),
     SEALED, ErrorCode.BAD_HEADER),  # a duplicate key
    (_message(b'{"type":"drive","seq":2,"n_samples":1,"n_channels":' + b"9" * 400 + b"}",
              b"\0" * 8), SEALED, ErrorCode.BAD_VALUE),  # a 400-digit integer
    (b"SHKX" + b"\0" * 20, not SEALED, ErrorCode.BAD_FRAMING),
    (_message(b'{"type":"bye"}', b""), not SEALED, ErrorCode.BAD_FRAMING),  # unauthenticated
], ids=["short-payload", "nan", "bad-type", "unknown-field", "duplicate-key", "400-digits",
        "bad-magic", "plain-message"])
def test_malformed_frame_from_the_client(bad, sealed, code):
    with running_emulator() as emu:
        conn, _ = authenticated(emu.address)
        conn.send(MsgType.DRIVE, drive_fields(1, 4), np.zeros(4))
        assert conn.recv(TIMEOUT).type is MsgType.RESPONSE
        conn.send_raw(conn.seal_raw(bad) if sealed else bad)
        reply = conn.recv(TIMEOUT)
        assert reply.type is MsgType.ERROR and reply.fields["code"] is code
        assert reply.fields["fatal"]
        assert emu.backend.frames == 1  # the bad frame never reached the table
        assert wait_until(lambda: emu.at_rest and not emu.busy) and emu.backend.at_rest
        conn.close()


def test_keyboard_interrupt_between_frames():
    drive = smooth_drive(3.0, peak=0.02)
    with running_emulator() as emu, client(emu) as rig:
        def interrupt():
            raise KeyboardInterrupt
        with pytest.raises(PlaybackInterrupted, match="interrupted by user") as info:
            play_drive(rig, drive, frame_samples=FRAME, on_frame=stop_after(2, interrupt))
        assert_partial(info.value, drive, 3)
        assert emu.at_rest and emu.backend.at_rest  # ramp-down confirmed before returning
        assert rig.play(np.zeros(5)).npts == 5  # and the session is still usable


def test_keyboard_interrupt_while_the_rig_is_playing(sigint):
    drive = smooth_drive(2.0, peak=0.02)
    slow = FakeBackend(delay=4 * TIMEOUT / 10)
    with sigint_raises_keyboard_interrupt(), running_emulator(slow) as emu, client(emu) as rig:
        def ctrl_c_during_frame_2(i, n, response):
            if i == 0:
                threading.Thread(target=lambda: (slow.playing.wait(WAIT),
                                                 _thread.interrupt_main())).start()
        with pytest.raises(PlaybackInterrupted, match="interrupted by user") as info:
            play_drive(rig, drive, frame_samples=FRAME, on_frame=ctrl_c_during_frame_2)
        assert info.value.frames_done == 1
        # confirmed by at_rest, or, if the interrupt broke a message in half, by the rig
        # ramping down on the dropped link (docs/rig-protocol.md): either way, shortly
        assert wait_until(lambda: emu.at_rest and slow.at_rest)
        assert slow.frames == 2  # the frame in flight finished on the rig, then it ramped down


def test_rig_failure_mid_playback():
    drive = smooth_drive(3.0, peak=0.02)
    with running_emulator(FakeBackend(fail_on_frame=3)) as emu, client(emu) as rig:
        with pytest.raises(PlaybackInterrupted, match="BACKEND_FAILURE.*actuator fault") as info:
            play_drive(rig, drive, frame_samples=FRAME)
        assert_partial(info.value, drive, 2)
        assert emu.at_rest and emu.backend.at_rest
        with pytest.raises(BackendError, match="session ended"):
            rig.play(np.zeros(3))


def test_a_hung_table_is_reported_not_waited_for_forever():
    hung = FakeBackend(delay=3 * TIMEOUT)  # > 2 x 0.05 s frame + ramp_down_seconds (0.5 s)
    with running_emulator(hung, heartbeat_timeout=WAIT) as emu, client(emu, timeout=WAIT) as rig:
        with pytest.raises(PlaybackInterrupted, match="BACKEND_FAILURE.*did not answer"):
            play_drive(rig, smooth_drive(0.05, peak=1e-4))
        assert wait_until(lambda: not emu.busy, 3 * WAIT) and emu.at_rest


def test_silent_client_is_ramped_down_by_the_rig():
    with running_emulator() as emu:
        conn, _ = authenticated(emu.address)
        conn.send(MsgType.DRIVE, drive_fields(1, 100), np.linspace(0, 1e-3, 100))
        assert conn.recv(TIMEOUT).type is MsgType.RESPONSE
        assert not emu.at_rest
        start = time.monotonic()
        reply = conn.recv(HEARTBEAT + WAIT)  # say nothing
        assert reply.fields["code"] is ErrorCode.TIMEOUT and "ramped down" in \
            reply.fields["message"]
        assert HEARTBEAT <= time.monotonic() - start < HEARTBEAT + WAIT
        assert emu.at_rest and emu.backend.at_rest and emu.backend.ramp_downs == 1
        conn.close()


def test_emulator_shutdown_during_a_session():
    """Only the shutdown can end this session (no heartbeat timer can fire first): the rig
    ramps down, says SHUTTING_DOWN and closes; stop() returns once the session thread has."""
    with running_emulator(heartbeat_timeout=60.0) as emu, client(emu, timeout=WAIT) as rig:
        rig.play(np.linspace(0, 1e-3, 100))
        emu.stop()
        assert emu.connections == 0
        assert emu.at_rest and emu.backend.at_rest and emu.backend.ramp_downs == 1
        assert any("SHUTTING_DOWN" in e for e in emu.events)
        with pytest.raises(ProtocolError, match="SHUTTING_DOWN|connection"):
            rig.play(np.zeros(10))
