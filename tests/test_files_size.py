"""files:DIR reads response files in bounded chunks under a declared size limit: a 1 GiB response
is refused unread (memory measured in a subprocess, the file sparse so the test costs no disk);
a response that does not match its marker is not read again until it changes; a hard link,
whose other name may lie outside the exchange folder, is refused; a MemoryError is named."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from files_helpers import header_value, write_marker
from test_files_integrity import N, backend_with, complete, response_text

from shaketest.backends import files_response
from shaketest.backends.files import declaration_example
from shaketest.backends.interface import Backend, BackendInfo, PlaybackInterrupted, play_drive
from shaketest.defaults import FILES_MAX_RESPONSE_BYTES
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

GIB = 1 << 30
RSS_BOUND_MB = 100.0

#: in a fresh interpreter: a files session whose frame-1 answer is a sparse 1 GiB response with
#: its marker; prints the error and the process's peak resident memory before and after the
#: frame (the imports alone hold about 200 MB; the frame must add under RSS_BOUND_MB)
CHILD = r"""
import json, os, resource, sys
import numpy as np
from shaketest.backends.files import FileBackend

folder = sys.argv[1]
def lab(prompt):
    if not prompt.startswith("frame "):
        return
    d = backend.session_dir
    with open(d / "response_0001.csv", "wb") as f:
        f.write(b"time_s,acceleration_m/s^2,displacement_m\n")
        f.truncate(1 << 30)  # sparse: 1 GiB that takes no disk
    (d / "response_0001.done").write_text(
        f'session = "{backend.session_id}"\nframe = 1\nsamples = 400\nsha256 = "{64 * "0"}"\n')
def high_water_mb():  # peak resident memory so far
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0

backend = FileBackend(folder, poll=0.01, timeout=30.0, prompt=lab)
backend.open()
before = high_water_mb()  # the interpreter and its imports
try:
    backend.play(np.zeros(400))
    error = ""
except Exception as exc:
    error = f"{type(exc).__name__}: {exc}"
print(json.dumps({"error": error, "before_mb": before, "peak_mb": high_water_mb()}))
"""


def test_a_1_gib_response_is_refused_unread_with_memory_under_100_mb(tmp_path):
    (tmp_path / "rig.toml").write_text(declaration_example())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path)], capture_output=True,
                         text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["error"].startswith("InputError: ")
    assert f"is {GIB} bytes, over the {FILES_MAX_RESPONSE_BYTES}-byte limit" in result["error"]
    assert result["peak_mb"] - result["before_mb"] < RSS_BOUND_MB, result
    response = next(tmp_path.glob("session-*/response_0001.csv"))
    assert response.stat().st_size == GIB and response.stat().st_blocks * 512 < 1 << 20


def test_a_declared_limit_refuses_a_larger_response_and_is_itself_checked(tmp_path):
    (tmp_path / "rig.toml").write_text("max_response_bytes = 1000\n" + declaration_example())
    with backend_with(tmp_path, complete) as backend:
        with pytest.raises(InputError, match="over the 1000-byte limit.*max_response_bytes"):
            backend.play(np.zeros(N))
    for bad in ("0", "1.5", "true", str(2 * GIB), '"64M"'):
        (tmp_path / "rig.toml").write_text(f"max_response_bytes = {bad}\n"
                                           + declaration_example())
        with pytest.raises(InputError, match="max_response_bytes"):
            backend_with(tmp_path, complete).open()


def test_a_hard_link_to_a_file_outside_the_exchange_folder_is_refused(table_dir_outside):
    table_dir, elsewhere = table_dir_outside

    def answer(folder, drive_text, frame):
        os.link(elsewhere, folder / "response_0001.csv")
        write_marker(folder / "response_0001.csv", header_value(drive_text, "session"), 1, N)

    with backend_with(table_dir, answer) as backend:
        with pytest.raises(InputError, match="response_0001.csv: response file is a hard link"):
            backend.play(np.zeros(N))


@pytest.fixture
def table_dir_outside(tmp_path):
    table = tmp_path / "exchange"
    table.mkdir()
    (table / "rig.toml").write_text(declaration_example())
    elsewhere = tmp_path / "private" / "r.csv"  # same file system, outside the exchange
    elsewhere.parent.mkdir()
    elsewhere.write_text(response_text())
    return table, elsewhere


def test_a_response_that_does_not_match_is_not_read_again_until_it_changes(tmp_path,
                                                                           monkeypatch):
    reads = []
    real = files_response._read_bounded
    monkeypatch.setattr(files_response, "_read_bounded",
                        lambda *a, **k: reads.append(a[1].name) or real(*a, **k))
    path = tmp_path / "response_0001.csv"
    path.write_text(response_text())
    marker = {"session": "s", "frame": 1, "samples": N, "sha256": "0" * 64}
    cache: dict = {}
    for _ in range(5):  # five polls of an unchanged file: one read
        with pytest.raises(files_response.NotYet, match="does not match"):
            files_response.complete_text(tmp_path, path.name, marker, "m.done", cache=cache)
    assert reads == [path.name]
    path.write_text(response_text() + "\n")  # it changed: read again, and now it matches
    import hashlib

    marker["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    assert files_response.complete_text(tmp_path, path.name, marker, "m.done", cache=cache)
    assert reads == [path.name, path.name]


class Starved(Backend):
    """A table that runs out of memory in its first frame."""

    def open(self):
        from fake_backend import FakeBackend

        self.info: BackendInfo = FakeBackend().open()
        return self.info

    def play(self, drive):
        raise MemoryError()

    def ramp_down(self):
        pass

    def close(self):
        pass


def test_a_memory_error_is_named_not_left_empty():
    backend = Starved()
    backend.open()
    with pytest.raises(PlaybackInterrupted, match="after 0 of 1 frames: MemoryError$"):
        play_drive(backend, Trace(np.zeros(100), 1000.0, "m", "drive"))
