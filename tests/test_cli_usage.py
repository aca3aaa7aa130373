"""Command-line usage errors through a real process: one error line and a usage hint, exit 2.

Run through the installed console script, so the test sees what a user sees with whichever
typer/click the dependency bounds allow (typer >= 0.22 raises its own vendored click).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from shaketest import __version__

SCRIPT = Path(sys.executable).with_name("shaketest")


def run(*args: str, stdin=subprocess.DEVNULL) -> subprocess.CompletedProcess:
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, stdin=stdin,
                          timeout=120)


@pytest.mark.parametrize("args", [
    ["iterate", "--pga", "abc"],
    ["iterate", "--band", "0.25"],
    ["campaign", "run", "--workers", "0", "plan.toml"],
    ["no-such-command"],
    ["sine", "--no-such-option"],
])
def test_usage_error_is_one_line_and_exit_2(args):
    done = run(*args)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    errors = [line for line in done.stderr.splitlines() if line.startswith("Error:")]
    assert len(errors) == 1, done.stderr


@pytest.mark.parametrize("args, code", [
    (["records", "show", "no-such-record", "--json"], 2),  # an input error
    (["iterate", "--pga", "abc", "--json"], 2),              # a usage error
])
def test_json_errors_are_one_object_on_stdout(args, code):
    import json

    done = run(*args)
    assert done.returncode == code
    out = json.loads(done.stdout)
    assert out["exit_code"] == code and out["error"]
    assert "error" in done.stderr.lower()


def test_version():
    done = run("--version")
    assert done.returncode == 0
    assert done.stdout.strip() == f"shaketest {__version__}"


def test_python_dash_m_is_the_same_command_line():
    """``python -m shaketest`` answers as the console script does: its version, and a bad
    option with the same message (under its own name) and exit 2."""
    version = subprocess.run([sys.executable, "-m", "shaketest", "--version"],
                             capture_output=True, text=True, stdin=subprocess.DEVNULL,
                             timeout=120)
    assert (version.returncode, version.stdout.strip()) == (0, f"shaketest {__version__}")
    bad = subprocess.run([sys.executable, "-m", "shaketest", "sine", "--no-such-option"],
                         capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=120)
    script = run("sine", "--no-such-option")
    assert bad.returncode == script.returncode == 2
    assert bad.stderr.replace("python -m shaketest", "shaketest") == script.stderr


@pytest.mark.parametrize("args", [[], ["campaign"]])
def test_no_arguments_prints_help(args):
    done = run(*args)
    assert done.returncode == 0, done.stderr
    assert "Usage:" in done.stdout
    assert "Traceback" not in done.stderr


def test_completion_script_is_offered():
    # typer finds the shell from the process tree: start under bash, as a user's terminal
    # would, so a suite started detached (nohup, a service) sees the same thing.
    # ("; exit $?" keeps bash alive as the parent: a lone command would be exec'd in its place)
    done = subprocess.run(["bash", "-c", f"'{SCRIPT}' --show-completion; exit $?"],
                          capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "complete" in done.stdout


CLOSED_PIPE = """
import sys
from shaketest.cli.main import main

class ClosedPipe:  # stdout whose reader has gone, as in `shaketest records list | head -1`
    def __init__(self, real):
        self.real = real
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")
    def flush(self):
        pass
    def fileno(self):
        return self.real.fileno()
    def isatty(self):
        return False

sys.stdout = ClosedPipe(sys.stdout)
main(["records", "list"])
"""


def test_closed_pipe_exits_cleanly():
    done = subprocess.run([sys.executable, "-c", CLOSED_PIPE], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr


def test_many_passes_are_announced_before_anything_runs():
    done = run("iterate", "--iterations", "1000", "--record", "no-such-record")
    assert done.returncode == 2  # the record is refused, after the warning
    assert "warning: --iterations 1000: every pass plays the whole record" in done.stderr
    assert "passes stop once they no longer improve" in done.stderr


def test_command_list_keeps_whole_summaries():
    # click ends a summary at the first full stop: "Impedance (Eq. 32)…" once listed as
    # "Impedance (Eq." (the commands with an equation number now give their own)
    done = subprocess.run([str(SCRIPT), "--help"], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=120, env={**os.environ,
                                                                      "COLUMNS": "80"})
    listed = [line.split(None, 1) for line in done.stdout.splitlines()
              if line.startswith("  ") and len(line.split(None, 1)) == 2]
    assert {"identify", "invert", "iterate"} <= {name for name, _ in listed}
    cut = [summary for _, summary in listed if summary.rstrip().endswith(("Eq.", "e.g.", "i.e."))]
    assert not cut, cut
