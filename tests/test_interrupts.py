"""Ctrl-C anywhere in a command: one line saying what was kept and how to continue, exit 130,
and with --json an error object (not typer's bare exit 130).

The interrupt is raised on an event (a stage function called), never on a timer, so the tests
cut the run at the same place on a loaded machine.
"""

import json
import os
import signal
import subprocess
import sys

import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact

RUN = ["iterate", "--record", "northridge-sylmar-090", "--pga", "0.05", "--controller", "pid",
       "--band", "0.5", "20"]


@pytest.fixture(scope="module")
def inverse(tmp_path_factory):
    """An inverse of the paper table under PID, so a run starts at its passes."""
    from shaketest.artifacts import write_artifact
    from shaketest.chain.impedance_artifact import identify_pretest
    from shaketest.chain.inverse_artifact import invert_impedance
    from shaketest.chain.pretest import PretestConfig, pretest_stage

    folder = tmp_path_factory.mktemp("inverse")
    pretest_stage(PretestConfig(duration=20.0, band=(0.5, 20.0), seed=1), "sim", "paper", "pid",
                  0, output=folder / "pretest.h5")
    _, imp_art = identify_pretest(folder / "pretest.h5")
    write_artifact(folder / "impedance.h5", imp_art)
    _, _, inv_art = invert_impedance(folder / "impedance.h5")
    return write_artifact(folder / "inverse.h5", inv_art)


def _interrupt(*_args, **_kwargs):
    raise KeyboardInterrupt


def test_ctrl_c_at_start_up_says_nothing_was_written(tmp_path, capsys, monkeypatch):
    import shaketest.chain.earthquake as eq

    monkeypatch.setattr(eq.EarthquakeTest, "new_backend", _interrupt)
    out = tmp_path / "run.h5"
    code, stdout, err = run_cli([*RUN, "--output", out, "--json"], capsys)
    assert code == 130
    line = err.strip()
    assert "\n" not in line and line.startswith("error: interrupted before anything was written")
    assert "run `shaketest" in line
    assert json.loads(stdout) == {"error": line.removeprefix("error: "), "exit_code": 130}
    assert not out.exists()


def test_ctrl_c_during_identification_names_the_untouched_output(tmp_path, capsys,
                                                                 monkeypatch):
    import shaketest.chain.impedance_artifact as impedance

    out = tmp_path / "run.h5"
    out.write_bytes(b"an earlier run")
    monkeypatch.setattr(impedance, "identify", _interrupt)
    code, _, err = run_cli(["identify", "--duration", "20", "--band", "0.5", "20",
                            "--output", out, "--overwrite",  # the earlier run survives anyway
                            "--pretest-output", tmp_path / "pt.h5"], capsys)
    assert code == 130
    assert err.count("\n") == 1 and "interrupted; kept" in err and "pt.h5 (complete)" in err
    assert out.read_bytes() == b"an earlier run"


def test_ctrl_c_between_passes_keeps_the_run_and_says_how_to_resume(inverse, tmp_path, capsys,
                                                                    monkeypatch):
    import shaketest.chain.earthquake as eq

    real, calls = eq.pass_backend, []

    def second_pass_interrupted(test, run):
        calls.append(len(run.completed))
        if len(calls) == 2:  # pass 1 is complete and stored
            raise KeyboardInterrupt
        return real(test, run)

    monkeypatch.setattr(eq, "pass_backend", second_pass_interrupted)
    out = tmp_path / "run.h5"
    code, stdout, err = run_cli([*RUN, "--inverse", inverse, "--iterations", "3",
                                 "--output", out, "--json"], capsys)
    assert code == 130, err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"error: interrupted; kept {out} (incomplete); continue with")
    assert f"--resume {out}`" in line and "--output" not in line.split("continue with")[1]
    assert json.loads(stdout)["exit_code"] == 130
    art = read_artifact(out, "iterate", allow_incomplete=True)
    assert [it["index"] for it in art.attrs["iterations"] if it["complete"]] == [1]
    monkeypatch.setattr(eq, "pass_backend", real)  # the line's command continues the run
    resume = line.split("continue with `")[1].rstrip("`").split()[1:]
    code, _, err = run_cli(resume, capsys)
    assert code == 0, err
    assert read_artifact(out, "iterate").status == "complete"


def test_a_real_sigint_while_starting_is_answered_in_one_line(tmp_path):
    """SIGINT (as a terminal sends it) on an event: the command has printed its first line."""
    script = ("import signal, sys\n"
              "signal.signal(signal.SIGINT, signal.default_int_handler)\n"  # nohup ignores it
              "import shaketest.chain.pretest as p\n"
              "real = p.check_config\n"
              "def stop(*a, **k):\n"
              "    print('ready', flush=True)\n"
              "    sys.stdin.readline()\n"  # the test sends SIGINT here
              "    return real(*a, **k)\n"
              "p.check_config = stop\n"
              "from shaketest.cli.entry import main\n"
              "main(sys.argv[1:])\n")
    proc = subprocess.Popen([sys.executable, "-c", script, "pretest", "--duration", "20",
                             "--output", str(tmp_path / "pt.h5"), "--json"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    assert proc.stdout.readline().strip() == "ready"
    os.kill(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.strip().startswith("error: interrupted before anything was written"), err
    assert err.strip().count("\n") == 0
    assert json.loads(out)["exit_code"] == 130
