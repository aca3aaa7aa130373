"""The live view's side channel (shaketest/live/channel.py): what the frame loop writes, read
back whole; nothing written when it is off; a channel that fails never stops the test."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shaketest.backends import make_backend
from shaketest.backends.interface import play_drive
from shaketest.live import channel as live
from shaketest.live.channel import ChannelReader, channel_path, decode, encode
from shaketest.signals.trace import Trace


def _drive(fs: float, seconds: float = 2.0) -> Trace:
    t = np.arange(int(seconds * fs)) / fs
    return Trace(1e-3 * np.sin(2 * np.pi * 2.0 * t) * np.sin(np.pi * t / seconds) ** 2, fs,
                 "m", "drive")


def test_arrays_round_trip_exactly():
    a = np.random.default_rng(1).standard_normal((7, 3))
    assert np.array_equal(decode(encode(a)), a)
    assert decode(encode(a, "<f4")).dtype == np.float32
    assert np.array_equal(decode(json.loads(json.dumps(encode(a[:, 0])))), a[:, 0])


def test_channel_path_beside_an_artifact_and_in_a_folder(tmp_path):
    assert channel_path(tmp_path / "run.h5") == tmp_path / "run.h5.live"
    assert channel_path(tmp_path) == tmp_path / "live.jsonl"
    assert channel_path(tmp_path / "qual", folder=True) == tmp_path / "qual" / "live.jsonl"


def test_off_the_hooks_write_nothing(tmp_path):
    assert not live.active()
    backend = make_backend("sim", plant="lab")
    with backend:
        play_drive(backend, _drive(backend.info.fs), frame_samples=500)
    live.stage("pass", reference=np.zeros(3))
    live.note("pass_end")
    assert list(tmp_path.iterdir()) == []


def test_every_frame_is_written_as_measured(tmp_path):
    path = tmp_path / "run.h5.live"
    seen = []
    backend = make_backend("sim", plant="lab")
    with live.writing(path, command="test"), backend:
        live.stage("play", fs=backend.info.fs)
        drive = _drive(backend.info.fs)
        response = play_drive(backend, drive, frame_samples=500,
                              on_frame=lambda i, n, r: seen.append(r.channels["acceleration"]))
    records = ChannelReader(path).read()
    kinds = [r["t"] for r in records]
    assert kinds == ["run", "stage", "play"] + ["frame"] * 4 + ["end"]
    assert records[-1]["ok"] is True
    play = records[2]
    assert play["fs"] == backend.info.fs and play["n_frames"] == 4
    assert play["interlocks"]["displacement"] == backend.info.interlocks.displacement
    frames = [r for r in records if r["t"] == "frame"]
    assert [f["i"] for f in frames] == [0, 1, 2, 3] and [f["seq"] for f in frames] == [1, 2, 3, 4]
    acc = np.concatenate([decode(f["channels"]["acceleration"]) for f in frames])
    assert np.array_equal(acc, response.channels["acceleration"])  # float64: exact
    for f, s in zip(frames, seen, strict=True):
        assert np.array_equal(decode(f["channels"]["acceleration"]), s)
    played = np.concatenate([decode(f["drive"]) for f in frames])
    assert np.allclose(played, drive.data, rtol=1e-6, atol=1e-12)  # float32


def test_a_stop_is_recorded_and_the_end_says_why(tmp_path):
    path = tmp_path / "run.h5.live"
    with pytest.raises(RuntimeError), live.writing(path):
        live.stopped("interlock tripped", {"detector": "velocity", "value": float("inf")})
        raise RuntimeError("table lost")
    stop, end = ChannelReader(path).read()[-2:]
    assert stop["t"] == "stop" and stop["trip"]["value"] == "inf"  # JSON has no inf
    assert end == {"t": "end", "ok": False, "why": "table lost", "time": end["time"]}


def test_the_reader_returns_whole_lines_only_and_follows_a_new_run(tmp_path):
    path = tmp_path / "c.live"
    reader = ChannelReader(path)
    assert reader.read() == []  # not there yet
    path.write_bytes(b'{"t": "run"}\n{"t": "fr')
    assert reader.read() == [{"t": "run"}]
    with open(path, "ab") as f:
        f.write(b'ame", "i": 0}\n{"t": "frame", "i": 1}\n')
    assert reader.read(most=1) == [{"t": "frame", "i": 0}]
    assert reader.read() == [{"t": "frame", "i": 1}]
    assert not reader.restarted
    path.write_bytes(b'{"t": "run", "n": 2}\n')  # a new run at the same name: shorter file
    assert reader.read() == [{"t": "run", "n": 2}] and reader.restarted


def test_a_channel_that_cannot_be_written_never_stops_the_test(tmp_path, capsys):
    path = tmp_path / "run.h5.live"
    backend = make_backend("sim", plant="lab")
    with live.writing(path) as writer, backend:
        writer.stream.close()  # as a full disk would: every later write fails
        response = play_drive(backend, _drive(backend.info.fs), frame_samples=500)
    assert response.npts == 2000
    err = capsys.readouterr().err
    assert err.count("could not be written") == 1 and "the test goes on" in err


def test_an_unwritable_channel_is_refused_in_one_line(tmp_path):
    from shaketest.errors import InputError

    (tmp_path / "a-file").write_text("")
    with pytest.raises(InputError, match=r"^--live: cannot write .*choose a writable"):
        with live.writing(tmp_path / "a-file" / "x.live"):
            pass
