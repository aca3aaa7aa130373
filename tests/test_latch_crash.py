"""`kill -9` of `shaketest rig serve` while it plays a frame that takes the table away from rest,
then a restart: the next session is refused with TABLE_NOT_SAFE until `rig clear` (the rig
wrote its "away from rest" marker before playing, and its next start turned it into the latch).

Real subprocesses; every wait is on the child's own output (bounded, never a timer racing)."""

import signal

import numpy as np
import pytest
from cli_helpers import run_cli
from rig_helpers import authenticated, client, drive_fields
from serve_helpers import ANSWER, Rig

from shaketest.backends.latch import marker_path, read_latch
from shaketest.errors import BackendError


def test_kill_9_mid_frame_away_from_rest_latches_until_rig_clear(tmp_path, capsys):
    rig = Rig(tmp_path)
    try:
        conn, welcome = authenticated(("127.0.0.1", rig.port))
        n = 5000  # 5 s at 1 kHz: a half-cosine to 10 mm in 2 s, then held there
        t = np.arange(n) / welcome["fs"]
        frame = np.where(t < 2.0, 0.005 * (1 - np.cos(np.pi * t / 2.0)), 0.01)
        conn.send(*_drive(frame))
        rig.wait_for("table leaving rest", ANSWER)  # the marker is on disk, the frame plays
        rig.proc.send_signal(signal.SIGKILL)
        assert rig.proc.wait(ANSWER) == -signal.SIGKILL
        conn.close()
    finally:
        rig.stop()
    assert marker_path(rig.latch).exists() and not rig.latch.exists()

    rig = Rig(tmp_path)  # the restart
    try:
        assert any("TABLE NOT SAFE" in line for line in rig.seen)
        assert "away from rest" in read_latch(rig.latch)["reason"]
        for _ in range(2):  # refused, and again: it stays until the operator clears it
            with pytest.raises(BackendError, match="TABLE_NOT_SAFE.*away from rest"):
                client(("127.0.0.1", rig.port), timeout=ANSWER).open()
        code, out, _ = run_cli(["rig", "clear", "--latch-file", rig.latch], capsys)
        assert code == 0 and "away from rest" in " ".join(out.split())
        with client(("127.0.0.1", rig.port), timeout=ANSWER) as session:
            assert session.play(np.zeros(50)).npts == 50
    finally:
        rig.stop()
    assert rig.proc.returncode == 0
    assert not rig.latch.exists() and not marker_path(rig.latch).exists()


def _drive(frame):
    from shaketest.backends.protocol import MsgType

    return MsgType.DRIVE, drive_fields(1, frame.size), frame
