"""The documented API example runs as a user would run it, and says what it measured."""

import re
import subprocess
import sys
from pathlib import Path

import shaketest
from shaketest.artifacts import read_artifact

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "api_example.py"


def test_the_api_names_are_the_calls():
    from shaketest import identify, invert, iterate, pretest, report

    assert all(callable(f) for f in (identify, invert, iterate, pretest, report))
    assert shaketest.read_record("elcentro").npts == 5372
    assert set(shaketest.__all__) >= {"read_record", "condition", "pretest", "identify",
                                      "invert", "iterate", "report", "make_backend"}


def test_api_example_runs(tmp_path):
    done = subprocess.run([sys.executable, str(EXAMPLE), str(tmp_path / "out")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-3000:]
    corr = float(re.search(r"correlation ([\d.]+) %", done.stdout).group(1))
    assert corr > 99.0 and "PASS" in done.stdout
    assert read_artifact(tmp_path / "out" / "run.h5", "iterate").status == "complete"
    assert (tmp_path / "out" / "report" / "report.html").is_file()
