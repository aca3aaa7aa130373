"""A multi-axis pass goes to its artifact frame by frame (chain/iterate_stream.py, MimoPassStream).

The short biaxial run of :func:`mimo_failing.short_test` (the baseline and two passes of three
frames) is played whole with a copy of the temporary file taken after every frame, as a reader
on disk sees it then; and in a child process that is sent ``kill -9`` once the second frame of
pass 2 is stored (the child says so on a pipe and waits), then resumed.
"""

import os
import select
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
from mimo_failing import assert_same_file, pass_bounds, patch_play, short_test

import shaketest.artifacts as artifacts
from shaketest.artifacts import ArtifactWriter, read_artifact, write_artifact
from shaketest.chain.earthquake import run_earthquake_test
from shaketest.chain.mimo_iterate_artifact import MORE_PASSES, in_progress, mimo_iterate_artifact
from shaketest.chain.stopped import mark_stopped
from shaketest.errors import ArtifactError, BackendError, ShaketestWarning

KIND = "iterate-mimo"
SERIES = ("drive", "acceleration", "displacement")
PASS_2 = 3  # session seed of pass 2: the pretest 0, the baseline 1, pass 1 2
WAIT = 300.0  # s, for the child to reach the frame: an event awaited, not a timer raced

#: the short run in a child process that stops, once pass 2's second frame is stored, to be
#: killed: it prints "stored" on its stdout and waits on its stdin, which is never written
CHILD = """
import sys
from mimo_failing import short_test
from shaketest.chain.earthquake import run_earthquake_test

done = []

def on_frame(j, n, result):
    if len(done) == 2 and j == 1:  # the baseline and pass 1 done, pass 2's frame 2 stored
        print("stored", flush=True)
        sys.stdin.read()

run_earthquake_test(short_test(), sys.argv[1], on_frame=on_frame,
                    on_pass=lambda run, p: done.append(p.index))
"""


def _temporaries(folder):
    return sorted(p.name for p in folder.iterdir() if artifacts.TMP_MARK in p.name)


@pytest.fixture(scope="module")
def watched(tmp_path_factory):
    """The whole run, and (frame, copy of the temporary file after that frame) of every frame
    of its passes, in order."""
    folder, seen = tmp_path_factory.mktemp("mimo-watched"), tmp_path_factory.mktemp("seen")
    out, copies = folder / "run.h5", []

    def on_frame(j, n, result):
        tmp = [p for p in folder.iterdir() if artifacts.TMP_MARK in p.name]
        if tmp:  # a pass (the pretest is written once identified)
            assert len(tmp) == 1
            copy = seen / f"{len(copies)}.h5"
            shutil.copyfile(tmp[0], copy)
            copies.append((j, copy))

    run = run_earthquake_test(short_test(), out, on_frame=on_frame)
    return out, run, copies


def test_every_frame_of_a_pass_is_on_disk_as_soon_as_it_is_measured(watched):
    out, _, copies = watched
    final = read_artifact(out, KIND)
    bounds = pass_bounds(final)
    assert [j for j, _ in copies] == [0, 1, 2] * 3  # the baseline, pass 1, pass 2
    for k, (j, copy) in enumerate(copies):
        index = k // 3
        seen = read_artifact(copy, KIND, allow_incomplete=True)  # a whole, valid file
        assert seen.status == "incomplete"
        assert seen.attrs["incomplete_reason"] == in_progress(index)
        n = bounds[j][1]
        assert seen.attrs["partial_pass"] == {
            "index": index, "compensation": "diagonal" if index == 0 else "matrix",
            "frames_done": j + 1, "n_frames": 3, "samples": n}
        group = "baseline" if index == 0 else f"passes/{index}"
        for name in SERIES:
            got, want = seen.array(f"partial/{name}"), final.array(f"{group}/{name}")
            assert got.shape == (n, 2) and np.array_equal(got, want[:n]), (k, name)
            assert seen.datasets[f"partial/{name}"].attrs == final.datasets[
                f"{group}/{name}"].attrs
        assert [m["index"] for m in seen.attrs["metrics"]] == list(range(1, index))
        assert seen.has("baseline/drive") == (index > 0) and not seen.has(f"{group}/drive")


def test_a_streamed_run_ends_with_the_file_written_at_once(watched, tmp_path):
    out, run, _ = watched
    stored = read_artifact(out, KIND)
    at_once = tmp_path / "at-once.h5"
    write_artifact(at_once, mimo_iterate_artifact(run, short_test().parameters(),
                                                  stored.attrs["source"]))
    assert_same_file(out, at_once)
    assert _temporaries(out.parent) == []


def test_a_pass_stopped_by_a_trip_ends_with_the_file_written_at_once(tmp_path, monkeypatch):
    path, runs = tmp_path / "run.h5", []
    patch_play(monkeypatch, fail=(PASS_2, 1), trip_samples=1234)  # pass 2, its second frame
    with pytest.raises(BackendError, match="interlock tripped") as info:
        run_earthquake_test(short_test(), path, on_pass=lambda run, p: runs.append(run))
    stop = info.value.__cause__
    art = read_artifact(path, KIND, allow_incomplete=True)
    assert art.attrs["partial_pass"]["samples"] == pass_bounds(art)[0][1] + 1234
    at_once = mimo_iterate_artifact(runs[-1], short_test().parameters(), art.attrs["source"],
                                    str(stop))
    mark_stopped(at_once, stop)
    write_artifact(tmp_path / "at-once.h5", at_once)
    assert_same_file(path, tmp_path / "at-once.h5")


def test_a_kill_9_mid_pass_keeps_the_last_snapshot_and_the_frames_and_resumes(watched,
                                                                              tmp_path,
                                                                              monkeypatch):
    whole = read_artifact(watched[0], KIND)
    path = tmp_path / "run.h5"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert select.select([proc.stdout], [], [], WAIT)[0], "the child never reached pass 2"
        line = proc.stdout.readline()
        assert line == "stored\n", proc.stderr.read()
        proc.send_signal(signal.SIGKILL)  # no handler runs, nothing is saved on the way out
        assert proc.wait(WAIT) == -signal.SIGKILL
    finally:
        proc.kill()
        proc.wait(WAIT)
    assert _temporaries(tmp_path) == [f".run.h5.tmp-{proc.pid}"]
    # the name: the whole snapshot written after pass 1
    named = read_artifact(path, KIND, allow_incomplete=True)
    assert named.attrs["incomplete_reason"] == MORE_PASSES
    assert named.attrs["partial_pass"] is None and not named.has("partial/drive")
    assert [m["index"] for m in named.attrs["metrics"]] == [1]
    # the temporary file: that snapshot and pass 2's two measured frames under partial/
    tmp = read_artifact(tmp_path / f".run.h5.tmp-{proc.pid}", KIND, allow_incomplete=True)
    n = pass_bounds(tmp)[1][1]
    assert tmp.attrs["incomplete_reason"] == "pass 2 in progress"
    assert tmp.attrs["partial_pass"] == {"index": 2, "compensation": "matrix",
                                         "frames_done": 2, "n_frames": 3, "samples": n}
    for name in SERIES:
        assert np.array_equal(tmp.array(f"partial/{name}"), whole.array(f"passes/2/{name}")[:n])
        for art in (named, tmp):
            for group in ("baseline", "passes/1"):
                assert np.array_equal(art.array(f"{group}/{name}"),
                                      whole.array(f"{group}/{name}")), (group, name)
    log = patch_play(monkeypatch)
    with pytest.warns(ShaketestWarning, match=rf"run\.killed-{proc.pid}\.h5: the frames"):
        run_earthquake_test(short_test(), path, resume=True)
    assert {seed for seed, _ in log} == {PASS_2}  # only pass 2, played again
    assert _temporaries(tmp_path) == []  # the killed writer's file: kept by the next write
    kept = read_artifact(tmp_path / f"run.killed-{proc.pid}.h5", KIND, allow_incomplete=True)
    for name in SERIES:
        assert np.array_equal(kept.array(f"partial/{name}"), whole.array(f"passes/2/{name}")[:n])
    assert_same_file(path, watched[0])


def test_rows_of_another_width_are_refused(tmp_path):
    writer = ArtifactWriter(tmp_path / "a.h5", artifacts.Artifact("sine", attrs={"fs": 10.0}))
    writer.extendable("x", "m", columns=2, channels=["x", "y"])
    writer.append("x", np.ones((3, 2)))
    with pytest.raises(ArtifactError, match=r"rows of shape \(3,\) do not fit 'x'"):
        writer.append("x", np.ones((2, 3)))
    writer.commit()
    art = read_artifact(tmp_path / "a.h5", "sine")
    assert art.array("x").shape == (3, 2) and art.datasets["x"].attrs == {"channels": ["x", "y"]}
