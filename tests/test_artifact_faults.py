"""Artifacts under faults: no NaN written, durable renames, stale temporaries, kill -9."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

import shaketest.artifacts as artifacts
from shaketest.artifacts import Artifact, read_artifact, remove_stale_temporaries, write_artifact
from shaketest.backends.sim import SimBackend
from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
from shaketest.chain.iterate import IterateConfig
from shaketest.chain.iterate_artifact import NOT_STARTED
from shaketest.errors import ArtifactError


def _art(data):
    art = Artifact("sine", attrs={"fs": 1000.0})
    art.add("response/acceleration", data, "m/s^2")
    return art


def _temporaries(folder):
    return sorted(p.name for p in folder.iterdir() if artifacts.TMP_MARK in p.name)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_dataset_is_refused_and_nothing_is_written(tmp_path, bad):
    path = tmp_path / "out" / "sine.h5"
    with pytest.raises(ArtifactError, match="'response/acceleration' holds 1 NaN or inf"):
        write_artifact(path, _art(np.array([0.0, bad, 1.0])))
    assert not path.exists() and not (tmp_path / "out").exists()


def test_stale_temporaries_of_dead_writers_are_removed_on_the_next_write(tmp_path):
    writer = subprocess.Popen([sys.executable, "-c", "pass"])
    writer.wait()  # exited and reaped: its pid is dead
    stale = tmp_path / f".run.h5.tmp-{writer.pid}"
    alive = tmp_path / f".other.h5.tmp-{os.getppid()}"  # our parent: a live writer
    own = tmp_path / f".mine.h5.tmp-{os.getpid()}"
    unrelated = tmp_path / ".notes.tmp-x"
    for p in (stale, alive, own, unrelated):
        p.write_bytes(b"half an HDF5 file")
    write_artifact(tmp_path / "sine.h5", _art(np.zeros(3)))
    assert not stale.exists()
    assert alive.exists() and own.exists() and unrelated.exists()
    assert remove_stale_temporaries(tmp_path) == []


def test_a_killed_writers_streamed_pass_is_kept_not_removed(tmp_path):
    from shaketest.errors import ShaketestWarning

    writer = subprocess.Popen([sys.executable, "-c", "pass"])
    writer.wait()  # exited and reaped: its pid is dead
    measured = Artifact("iterate", status="incomplete", attrs={"fs": 1000.0,
                                                                "incomplete_reason": "pass 2"})
    measured.add("iterations/02/drive", np.arange(5.0), "m")
    write_artifact(tmp_path / "frames.h5", measured)
    done = Artifact("sine", attrs={"fs": 1000.0})  # a complete snapshot, killed before its rename
    done.add("response/acceleration", np.zeros(3), "m/s^2")
    write_artifact(tmp_path / "done.h5", done)
    stale = tmp_path / f".run.h5.tmp-{writer.pid}"
    os.replace(tmp_path / "frames.h5", stale)  # as a killed stream leaves it
    finished = tmp_path / f".sine.h5.tmp-{writer.pid}"
    os.replace(tmp_path / "done.h5", finished)
    with pytest.warns(ShaketestWarning, match=rf"run\.killed-{writer.pid}\.h5: the frames"):
        write_artifact(tmp_path / "next.h5", _art(np.zeros(3)))
    kept = tmp_path / f"run.killed-{writer.pid}.h5"
    assert not stale.exists() and not finished.exists() and _temporaries(tmp_path) == []
    art = read_artifact(kept, "iterate", allow_incomplete=True)
    assert np.array_equal(art.array("iterations/02/drive"), np.arange(5.0))


def test_the_file_and_its_folder_are_flushed_around_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    path = write_artifact(tmp_path / "sine.h5", _art(np.zeros(3)))
    tmp = str(tmp_path / f".sine.h5.tmp-{os.getpid()}")
    assert events == [("fsync", tmp), ("replace", tmp), ("fsync", str(tmp_path))]
    assert read_artifact(path).status == "complete"


def _short_record(folder):
    """The first 20 s of El Centro as a user's two-column file: a quick 2-frame pass."""
    from shaketest.signals.records import read_record

    rec = read_record("elcentro")
    keep = rec.time < 20.0
    rows = "\n".join(f"{t:.4f},{a / 9.80665:.6e}" for t, a in zip(rec.time[keep],
                                                                  rec.data[keep], strict=True))
    path = folder / "short.csv"
    path.write_text("# units: g\ntime,acceleration\n" + rows + "\n")
    return path


class Killed(BaseException):
    """Stands for ``kill -9``: nothing below catches it, so nothing is saved on the way out."""


class KilledInPass1(SimBackend):
    sessions = 0

    def open(self):
        type(self).sessions += 1
        return super().open()

    def play(self, drive):
        if type(self).sessions == 2:  # session 1 is the pretest
            raise Killed
        return super().play(drive)


@dataclasses.dataclass(frozen=True)
class KilledTest(EarthquakeTest):
    def new_backend(self):
        return KilledInPass1(self.plant, self.controller, seed=self.seed)


def test_a_run_killed_in_pass_1_resumes_without_repeating_the_pretest(tmp_path, monkeypatch):
    record = str(_short_record(tmp_path))
    config = IterateConfig(iterations=1)
    whole = run_earthquake_test(EarthquakeTest(record=record, config=config), tmp_path / "w.h5")
    path = tmp_path / "run.h5"
    KilledInPass1.sessions = 0
    with pytest.raises(Killed):
        run_earthquake_test(KilledTest(record=record, config=config), path)
    art = read_artifact(path, "iterate", allow_incomplete=True)
    assert art.attrs["incomplete_reason"] == NOT_STARTED and art.attrs["iterations"] == []
    assert art.has("impedance/initial/H") and "identification" in art.attrs["source"]

    def no_pretest(*args, **kwargs):
        raise AssertionError("the pretest was run again")

    monkeypatch.setattr("shaketest.chain.earthquake.initial_impedance", no_pretest)
    resumed = run_earthquake_test(EarthquakeTest(record=record, config=config), path,
                                  resume=True)
    assert np.array_equal(resumed.completed[-1].response.channels["acceleration"],
                          whole.completed[-1].response.channels["acceleration"])


def _kill_when(proc, deadline_s, folder, at_write):
    """SIGKILL ``proc`` after ``deadline_s`` or, with ``at_write``, as soon as it has a
    temporary file open in ``folder``; True if it was killed (it may finish first)."""
    import time

    end = time.monotonic() + deadline_s
    while proc.poll() is None and time.monotonic() < end:
        if at_write and any(n.endswith(f"-{proc.pid}") for n in _temporaries(folder)):
            break
        time.sleep(0.001)  # polling only: where the kill lands changes no assertion
    if proc.poll() is not None:
        return False
    proc.kill()  # SIGKILL: no handler runs, nothing is cleaned up
    proc.wait()
    return True


def test_ten_kill_9_during_iterate_leave_no_temporaries_and_a_resumable_artifact(tmp_path):
    record = _short_record(tmp_path)
    args = [sys.executable, "-m", "shaketest.cli.main", "iterate", "--record", str(record),
            "--iterations", "6", "--json"]
    whole = tmp_path / "whole.h5"
    subprocess.run([*args, "--output", str(whole)], check=True, capture_output=True)
    folder = tmp_path / "killed"
    folder.mkdir()
    out = folder / "run.h5"

    def command():
        return [*args, "--resume", str(out)] if out.exists() else [*args, "--output", str(out)]

    # every other kill at a seeded random time, the others in the middle of a write
    for k, delay in enumerate(np.random.default_rng(11).uniform(0.5, 4.0, 10)):
        before = out.stat().st_mtime_ns if out.exists() else None
        proc = subprocess.Popen(command(), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        _kill_when(proc, delay, folder, at_write=k % 2 == 1)
        if out.exists():  # a file under the final name is always whole
            read_artifact(out, "iterate", allow_incomplete=True)
            if out.stat().st_mtime_ns != before:  # it wrote: older leftovers are gone
                assert set(_temporaries(folder)) <= {f".run.h5.tmp-{proc.pid}"}
    done = subprocess.run(command(), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert _temporaries(folder) == []
    a, b = read_artifact(out, "iterate"), read_artifact(whole, "iterate")
    assert a.attrs["final_metrics"] == b.attrs["final_metrics"]
    for key in ("iterations/06/drive", "iterations/06/response/acceleration"):
        assert np.array_equal(a.array(key), b.array(key))
