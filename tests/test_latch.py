"""The "table not safe" latch is durable (docs/rig-protocol.md, "Obligations"): written whole and
fsynced, kept in memory when its file cannot be written, refused on when it cannot be read, and
set by the rig's next start when the rig itself died with the table away from rest."""

import os
import shutil

import numpy as np
import pytest
from cli_helpers import run_cli
from fake_backend import FakeBackend
from rig_helpers import (
    TIMEOUT,
    TOKEN,
    authenticated,
    client,
    drive_fields,
    running_emulator,
    wait_until,
)

from shaketest.backends import latch as latch_module
from shaketest.backends.emulator import EmulatorConfig, RigEmulator
from shaketest.backends.latch import marker_path, read_latch
from shaketest.backends.protocol import ErrorCode, MsgType
from shaketest.errors import BackendError


class StuckTable(FakeBackend):
    """A table whose ramp-down fails (a valve that does not answer)."""

    def ramp_down(self):
        raise RuntimeError("servo-valve does not answer")


def test_a_latch_file_that_is_not_utf8_refuses_sessions(tmp_path):
    latch = tmp_path / "rig-not-safe.json"
    latch.write_bytes(b'{"reason": "\xff\xfe ramp-down failed"}\n')
    assert "not a latch record" in read_latch(latch)["reason"]
    with running_emulator(latch_file=str(latch)) as emu:
        with pytest.raises(BackendError, match="TABLE_NOT_SAFE.*not a latch record"):
            client(emu).open()
        assert emu.sessions_served == 0 and emu.backend.frames == 0


@pytest.mark.parametrize("content", [b"\xff\xfe\x00", b"", b"[1, 2]", b'{"time": "x"}'])
def test_rig_clear_removes_any_latch_file_and_says_what_it_was(tmp_path, capsys, content):
    latch = tmp_path / "rig-not-safe.json"
    latch.write_bytes(content)
    code, out, err = run_cli(["rig", "clear", "--latch-file", latch], capsys)
    assert code == 0, err
    assert "cleared" in out and not latch.exists()


def test_a_latch_path_that_is_a_folder_refuses_sessions_and_rig_clear_says_so(tmp_path, capsys):
    latch = tmp_path / "latch-dir"
    latch.mkdir()
    with running_emulator(latch_file=str(latch)) as emu:
        with pytest.raises(BackendError, match="TABLE_NOT_SAFE.*cannot be read"):
            client(emu).open()
    code, _, err = run_cli(["rig", "clear", "--latch-file", latch], capsys)
    assert code == 2 and "cannot remove the latch" in err and len(err.strip().splitlines()) == 1


def test_the_latch_is_kept_in_memory_when_its_file_cannot_be_written(tmp_path):
    folder = tmp_path / "latch-folder"
    folder.mkdir()
    latch = folder / "rig-not-safe.json"
    with running_emulator(StuckTable(), latch_file=str(latch)) as emu:
        with client(emu) as rig:
            rig.play(np.linspace(0, 1e-3, 50))
            shutil.rmtree(folder)  # the latch can no longer be written where it was configured
            with pytest.raises(BackendError):
                rig.ramp_down()
        assert wait_until(lambda: not emu.busy)
        assert not latch.exists()
        assert any("kept in memory" in e for e in emu.events)
        with pytest.raises(BackendError, match="TABLE_NOT_SAFE.*ramp-down failed"):
            client(emu).open()
        folder.mkdir()  # the folder is back: the latch goes to disk, where rig clear lifts it
        assert emu.latch is not None and latch.exists()
        latch_module.clear_latch(latch)
        with client(emu) as rig:
            assert rig.play(np.zeros(5)).npts == 5


def test_the_latch_is_fsynced_and_on_disk_before_the_rig_answers(tmp_path, monkeypatch):
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(latch_module.os, "fsync",
                        lambda fd: (synced.append(os.readlink(f"/proc/self/fd/{fd}")
                                                  if os.path.exists(f"/proc/self/fd/{fd}")
                                                  else fd), real_fsync(fd)))
    latch = tmp_path / "rig-not-safe.json"
    with running_emulator(StuckTable(), latch_file=str(latch)) as emu:
        conn, _ = authenticated(emu.address)
        conn.send(MsgType.DRIVE, drive_fields(1, 50), np.linspace(0, 1e-3, 50))
        assert conn.recv(TIMEOUT).type is MsgType.RESPONSE
        conn.send(MsgType.BYE)
        reply = conn.recv(TIMEOUT)
        assert reply.type is MsgType.ERROR and reply.fields["code"] is ErrorCode.BACKEND_FAILURE
        assert "ramp-down failed" in read_latch(latch)["reason"]  # already there, no waiting
        conn.close()
    assert any(str(p).startswith(str(tmp_path / ".rig-not-safe.json.")) for p in synced)
    assert not list(tmp_path.glob(".*.tmp"))


def test_the_table_away_from_rest_is_marked_until_a_confirmed_ramp_down(tmp_path):
    latch = tmp_path / "rig-not-safe.json"
    with running_emulator(latch_file=str(latch)) as emu:
        with client(emu) as rig:
            assert not marker_path(latch).exists()
            rig.play(np.linspace(0, 1e-3, 50))
            assert marker_path(latch).exists()  # written before the frame was played
            rig.ramp_down()
            assert not marker_path(latch).exists()
        assert wait_until(lambda: not emu.busy) and emu.latch is None


def test_a_rig_that_died_away_from_rest_latches_at_its_next_start(tmp_path):
    latch = tmp_path / "rig-not-safe.json"
    latch_module.write_marker(latch)  # what a rig killed mid-frame leaves behind
    config = EmulatorConfig(port=0, latch_file=str(latch), heartbeat_timeout=0.3,
                            handshake_timeout=TIMEOUT, ramp_down_seconds=TIMEOUT)
    emu = RigEmulator(FakeBackend(), TOKEN, config).start()
    try:
        assert "away from rest" in read_latch(latch)["reason"]
        assert not marker_path(latch).exists()
        with pytest.raises(BackendError, match="TABLE_NOT_SAFE.*away from rest"):
            client(emu).open()
    finally:
        emu.stop()


def test_nothing_moves_when_the_marker_cannot_be_written(tmp_path):
    folder = tmp_path / "gone"
    with running_emulator(latch_file=str(folder / "rig-not-safe.json")) as emu:
        conn, _ = authenticated(emu.address)
        conn.send(MsgType.DRIVE, drive_fields(1, 50), np.linspace(0, 1e-3, 50))
        reply = conn.recv(TIMEOUT)
        assert reply.type is MsgType.ERROR and reply.fields["code"] is ErrorCode.BACKEND_FAILURE
        assert "nothing was played" in reply.fields["message"]
        assert emu.backend.frames == 0 and emu.frames_played == 0
        conn.close()
