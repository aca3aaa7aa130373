"""The README, run top to bottom in a fresh clone; then every artifact it names is checked.

    python tests/readme_walk.py [--full] [--keep DIR]

Every command of the README's code blocks (``$ shaketest ...`` lines, the lines of ``sh``
blocks, the ``python`` blocks) is run in order, as written, in a clean clone of the
repository, with the installed ``shaketest``. A command is either run or listed in
:data:`SKIPPED` with the reason (a placeholder for the user's own file or host, a make target
that installs or takes half an hour); a README command that is neither fails the walk, so a new
command cannot slip past it. ``--full`` runs every command; without it the slow ones
(:data:`SLOW`, minutes of simulation that touch no other command's files) are left out, which
is what the test suite runs (tests/test_readme_walk.py).

After the walk each artifact the README names is opened and must hold what the README says:
its kind and the record, plant, controller and level of the command that wrote it, so a later
command that overwrote it (the multi-axis, qualification and rig steps all once wrote
``run.h5``) fails the walk.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: README commands the walk does not run, by a substring of the command, and why
SKIPPED = {
    "make demo": "installs a virtual environment; its commands (iterate, report) run below",
    "make test": "the test suite itself",
    "make robustness": "252 simulated tests, 12-25 minutes",
    "make bench": "timings, machine-dependent (`shaketest bench`)",
    "make lint": "ruff, run by CI on its own",
    "make lock": "refreshes the pinned versions from the package index",
    "--install-completion": "changes the user's shell set-up",
    "files:/lab/exchange": "a file-exchange controller at the user's own folder",
    "records show raw.txt": "the user's own record file",
    "--from my-rrs.csv": "the user's own RRS file",
    "--scheduler tcp://HOST": "a Dask cluster at the user's host",
    "rig clear": "clears a failed ramp-down; none happened",
}

#: commands whose refusal the README shows, and their exit code
REFUSED = {"shaketest sine --freq 0.5 --amplitude 0.2": 2}

#: commands the fast walk leaves out: minutes of simulation writing only their own files
SLOW = ("shaketest sweep", "--plant biaxial", "--plant 3dof", "shaketest qualify",
        "shaketest reproduce", "shaketest campaign", "--plant lab --pga 0.2 --until",
        "--no-stop-on-stall", "--strict", "report biaxial-2.h5", "motion.csv --pga",
        "from shaketest import", "--plant lab-specimen-yielding", "--plant triaxial",
        "--plant examples/platen")

#: files the README's commands read that the user brings: made here, small and smooth
def _fixtures(where: Path) -> None:
    import numpy as np

    t = np.arange(0, 4.0, 1e-3)
    mm = 5.0 * np.sin(2 * np.pi * 1.0 * t) * np.sin(np.pi * t / t[-1]) ** 2
    np.savetxt(where / "drive.csv", mm, fmt="%.6f")


@dataclass
class Command:
    """One README command: its text and the block it came from (python: a script)."""

    text: str
    python: bool = False

    def skip_reason(self) -> str | None:
        return next((why for key, why in SKIPPED.items() if key in self.text), None)

    def slow(self) -> bool:
        return any(key in self.text for key in SLOW)


def _strip_comment(line: str) -> str:
    """``line`` without a trailing ``  # comment``."""
    cut = re.search(r"\s#(\s|$)", line)
    return line[:cut.start()].rstrip() if cut else line.rstrip()


def readme_commands(text: str) -> list[Command]:
    """The commands of the README's code blocks, in order (continuation lines joined)."""
    out: list[Command] = []
    for lang, body in re.findall(r"^```(\w*)\n(.*?)^```", text, re.S | re.M):
        if lang == "python":
            out.append(Command(body, python=True))
            continue
        lines = body.splitlines()
        i = 0
        while i < len(lines):
            line = lines[i]
            is_command = (lang == "sh" and line.strip() and not line.lstrip().startswith("#")
                          ) or line.startswith("$ ") or (
                not lang and re.match(r"(shaketest|make) ", line))
            if not is_command:
                i += 1
                continue
            command = line.removeprefix("$ ")
            while command.rstrip().endswith("\\") and i + 1 < len(lines):
                i += 1
                command = command.rstrip()[:-1].rstrip() + " " + lines[i].strip()
            out.append(Command(_strip_comment(command)))
            i += 1
    return out


# ------------------------------------------------------------------ what the artifacts hold

def _attrs(path: Path) -> tuple[str, dict, dict]:
    import h5py

    with h5py.File(path, "r") as f:
        def load(key):
            value = f.attrs.get(key)
            return json.loads(value) if isinstance(value, str) and value[:1] in "{[" else {}
        return str(f.attrs["kind"]), load("parameters"), load("source")


def _holds(kind: str, **params):
    def check(path: Path) -> str | None:
        got_kind, got, _ = _attrs(path)
        if got_kind != kind:
            return f"kind {got_kind!r}, the README says {kind!r}"
        wrong = {k: got.get(k) for k, v in params.items() if got.get(k) != v}
        return f"parameters {wrong}, the README says {params}" if wrong else None
    return check


def _exists(path: Path) -> str | None:
    return None if path.is_file() and path.stat().st_size > 0 else "missing or empty"


def _export_of_run(pass_index: int):
    """An exported drive names El Centro and the main job's pass, in the README's units."""
    def check(path: Path) -> str | None:
        text = path.read_text()
        if "# record: elcentro\n" not in text or f"# pass: {pass_index}\n" not in text:
            return "not the drive of the main job's El Centro run"
        if "# plant: paper\n" not in text or "# controller: backstepping\n" not in text:
            return "its table is not the main job's (paper, backstepping)"
        return None if "time [s],drive [mm]" in text else "not in mm"
    return check


MAIN = {"record": "elcentro", "pga_g": 0.26, "controller": "backstepping", "plant": "paper"}

#: artifact -> what the README says it holds
EXPECTED = {
    "run.h5": _holds("iterate", **MAIN, backend="sim"),
    "sine-pid.h5": _holds("sine", controller="pid", plant="paper", freq_hz=2.0,
                          amplitude_g=0.2),
    "sine-bs.h5": _holds("sine", controller="backstepping", plant="paper"),
    "sweep.h5": _holds("sweep", plant="lab-specimen-light"),
    "beat.h5": _holds("beat", plant="lab-specimen-light"),
    "play.h5": _holds("play"),
    "sine-y.h5": _holds("sine", plant="3dof-lab", axis="y", freq_hz=3.0),
    "sweep-z.h5": _holds("sweep", plant="triaxial-lab", axis="z"),
    "beat-x.h5": _holds("beat", plant="biaxial", axis="x"),
    "play-y.h5": _holds("play", plant="triaxial", axis="y"),
    "biaxial.h5": _holds("iterate-mimo", plant="biaxial"),
    "biaxial-270.h5": _holds("iterate-mimo", plant="biaxial"),
    "3dof-x.h5": _holds("iterate-mimo", plant="3dof-lab"),
    "triaxial.h5": _holds("iterate-mimo", plant="triaxial"),
    "tri-xz.h5": _holds("iterate-mimo", plant="triaxial-lab"),
    "biaxial-2.h5": _holds("iterate-mimo", plant="biaxial"),
    "mismatch.h5": _holds("iterate-mimo", plant="examples/platen/biaxial-lab-mismatch.toml"),
    "report-biaxial/report.html": _exists,
    "friction.h5": _holds("friction", plant="lab"),
    "pretest.h5": _holds("pretest", plant="paper", controller="backstepping"),
    "impedance.h5": _holds("impedance"),
    "inverse.h5": _holds("inverse"),
    "drive.h5": _holds("drive", record="elcentro"),
    "run-inverse.h5": _holds("iterate", record="elcentro", inverse="inverse.h5"),
    "rrs.csv": _exists,
    "ieee.csv": _exists,
    "motion.csv": _exists,
    "motion-run.h5": _holds("iterate", record="motion.csv", pga_g=0.817),
    "qualify-ac156/report.html": _exists,
    "elcentro.drv": _exists,
    "elcentro.csv": _export_of_run(5),
    "elcentro.mat": _exists,
    "api-run.h5": _holds("iterate", record="elcentro", pga_g=0.2, plant="lab"),
    "api-report/report.html": _exists,
    "rig.token": _exists,
    "rig-run.h5": _holds("iterate", record="elcentro", backend="rig://127.0.0.1:5020"),
    "report/report.html": _exists,
    "report/report.pdf": _exists,
    "compare/report.html": _exists,
    "report-strict/report.html": _exists,
    "paper/report.html": _exists,
    "lab-until.h5": _holds("iterate", plant="lab", pga_g=0.2),
    "lab-all.h5": _holds("iterate", plant="lab"),
    "yield.h5": _holds("iterate", plant="lab-specimen-yielding", pga_g=0.3),
}


# ---------------------------------------------------------------------------------- the walk

@dataclass
class Walk:
    """What the walk ran, skipped and found."""

    ran: list[str]
    skipped: list[tuple[str, str]]
    failures: list[str]
    checked: list[str]


def _env(bin_dir: Path) -> dict:
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
           "COLUMNS": "80", "MPLBACKEND": "Agg"}
    for inherited in ("SHAKETEST_RIG_TOKEN", "SHAKETEST_RIG_TOKEN_FILE"):
        env.pop(inherited, None)  # the README's own steps set the token
    return env


def _wait_for_port(port: int, seconds: float = 60.0) -> bool:
    import socket

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.2)
    return False


def walk(where: Path, full: bool = False) -> Walk:
    """Run the README's commands in ``where`` (a clean clone); check what they wrote."""
    readme = where / "README.md"
    bin_dir = Path(sys.executable).parent
    env = _env(bin_dir)
    _fixtures(where)
    result = Walk([], [], [], [])
    servers: list[subprocess.Popen] = []
    try:
        for command in readme_commands(readme.read_text(encoding="utf-8")):
            reason = command.skip_reason()
            if reason is None and not full and command.slow():
                reason = "slow (run with --full)"
            if reason:
                result.skipped.append((command.text.splitlines()[0], reason))
                continue
            result.ran.append(command.text.splitlines()[0])
            if command.text.startswith("export "):  # for the commands after it, as in a shell
                name, _, value = command.text.removeprefix("export ").partition("=")
                env[name.strip()] = value.strip()
                continue
            if command.python:
                argv = [sys.executable, "-c", command.text]
            elif command.text.endswith("&"):  # a server for the next commands
                server = subprocess.Popen(["bash", "-c", "exec " + command.text[:-1]],
                                          cwd=where, env=env, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True)
                servers.append(server)
                port = int(re.search(r"--port (\d+)", command.text)[1])
                if not _wait_for_port(port):
                    result.failures.append(f"`{command.text}` did not listen on {port}")
                continue
            else:
                argv = ["bash", "-c", command.text]
            done = subprocess.run(argv, cwd=where, env=env, capture_output=True, text=True,
                                  stdin=subprocess.DEVNULL)
            expected = REFUSED.get(command.text, 0)
            if done.returncode != expected and "--strict" not in command.text:
                tail = (done.stderr or done.stdout).strip().splitlines()[-1:]
                result.failures.append(f"`{command.text}` exited {done.returncode}: {tail}")
    finally:
        for server in servers:
            os.killpg(server.pid, signal.SIGTERM)
            server.wait(timeout=30)
    for name, check in EXPECTED.items():
        path = where / name
        if not path.exists():
            continue  # a step not run in this mode; a step that ran and failed is listed above
        result.checked.append(name)
        problem = check(path)
        if problem:
            result.failures.append(f"{name}: {problem}")
    return result


def fresh_clone(into: Path) -> Path:
    """A clean clone of this checkout's committed state (no artifacts, caches or venv)."""
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(ROOT), str(into)],
                   check=True)
    return into


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="every command, the slow ones too")
    parser.add_argument("--keep", type=Path, help="clone into this folder and keep it")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="readme-walk-") as tmp:
        where = fresh_clone(args.keep or Path(tmp) / "clone")
        result = walk(where, full=args.full)
    for text, why in result.skipped:
        print(f"skipped: {text}  ({why})")
    print(f"ran {len(result.ran)} commands, checked {len(result.checked)} artifacts")
    for failure in result.failures:
        print(f"FAIL: {failure}", file=sys.stderr)
    return 1 if result.failures else 0


if __name__ == "__main__":
    sys.exit(main())
