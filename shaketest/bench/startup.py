"""Benchmarks of a whole command as a user runs it: warm start-up and a long record's memory.

``shaketest iterate --record elcentro`` is timed as a fresh process (imports, numba cache load,
the run, the artifact), after one untimed run so the caches are warm. The memory of a 1-hour
record is the peak resident set size (``wait4``'s ``ru_maxrss``) of ``shaketest iterate`` on
a record made by repeating El Centro, each copy tapered to rest, to one hour (a CSV with a
``time,acc_g`` header), with the pretest and one pass. The targets are at most 2 s and under
1 GB; :func:`warm_iterate_breakdown` shows why the first is not met (docs/architecture.md).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _command(*args: str) -> list[str]:
    return [sys.executable, "-m", "shaketest.cli.main", *args]


def _run(args: list[str]) -> tuple[float, float]:
    """Wall time (s) and peak RSS (MB) of one child process; raises if it fails."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args[2:])} exited {proc.returncode}: {err[-500:]}")
    return wall, usage.ru_maxrss / 1024.0  # Linux reports KiB


def warm_iterate_wall_time() -> dict:
    """Wall time of ``shaketest iterate --record elcentro`` in a new process, warm caches."""
    with tempfile.TemporaryDirectory() as tmp:
        args = _command("iterate", "--record", "elcentro", "-o", str(Path(tmp) / "run.h5"),
                        "--overwrite")
        _run(args)  # warms the numba cache and the files the imports read
        wall, _ = _run(args)
    return {"warm_cli_wall_s": wall}


#: a child process timing one import after numpy (which every command loads first)
_TIMED_IMPORT = ("import time, numpy; t = time.perf_counter(); import {module}; "
                 "print(time.perf_counter() - t)")
#: a child process timing scipy.signal as a CLI process loads it: through the CLI's import hook
#: (signals/scipy_startup.py) and the loader its modules call (signals/scipy_signal.py)
_TIMED_SCIPY_SIGNAL = ("import time, numpy; t = time.perf_counter(); "
                       "from shaketest.signals import scipy_startup; scipy_startup.install(); "
                       "from shaketest.signals.scipy_signal import load; load(); "
                       "print(time.perf_counter() - t)")


def _child_seconds(code: str) -> float:
    """What a fresh interpreter running ``code`` prints (a time in s); raises if it fails."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip())


def _interpreter_seconds() -> float:
    """Wall time of a fresh interpreter that imports numpy and exits, s (best of three)."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import numpy"], check=True)
        best = min(best, time.perf_counter() - t0)
    return best


def warm_iterate_breakdown(wall_s: float, simulated_s: float,
                           real_time_factor: float | None = None) -> dict:
    """Where the ``wall_s`` of a new ``iterate --record elcentro`` process goes, each part
    measured on its own in a fresh process with warm caches (docs/architecture.md, start-up).

    The floor no change outside the kernel can lower: the interpreter with numpy, numba with
    the compiled kernel loaded from its cache (``import shaketest.backends.sim``), and the
    ``simulated_s`` of the run at the kernel's measured real-time factor (backstepping on
    ``paper``; ``real_time_factor`` when the kernel benchmark has just measured it).
    scipy.signal's import is measured apart, as the CLI loads it (its import hook and
    ``signals/scipy_signal.load``); the rest is identification, inversion, metrics, the
    artifact and the terminal.
    """
    from .kernel import kernel_rtf

    interpreter = _interpreter_seconds()
    numba_kernel = _child_seconds(_TIMED_IMPORT.format(module="shaketest.backends.sim"))
    scipy_signal = _child_seconds(_TIMED_SCIPY_SIGNAL)
    if real_time_factor is None:
        real_time_factor = kernel_rtf("backstepping")["real_time_factor"]
    simulation = simulated_s / real_time_factor
    floor = interpreter + numba_kernel + simulation
    return {"interpreter_and_numpy_s": interpreter, "numba_and_kernel_load_s": numba_kernel,
            "simulation_s": simulation, "floor_s": floor, "scipy_signal_import_s": scipy_signal,
            "rest_s": wall_s - floor - scipy_signal}


def hour_record(path: Path, hours: float = 1.0) -> Path:
    """Write El Centro repeated to ``hours`` (each copy with 1 s cosine tapers) as CSV, in g."""
    import numpy as np

    from ..signals.records import read_record
    from ..signals.units import G

    rec = read_record("elcentro")
    m = int(round(rec.fs))
    taper = np.ones(rec.npts)
    ramp = 0.5 - 0.5 * np.cos(np.pi * (np.arange(m) + 0.5) / m)
    taper[:m], taper[-m:] = ramp, ramp[::-1]
    n = int(round(hours * 3600 * rec.fs))
    acc = np.resize(rec.data * taper, n) / G
    t = np.arange(n) / rec.fs
    np.savetxt(path, np.column_stack([t, acc]), delimiter=",", fmt=("%.6f", "%.8e"),
               header="time,acc_g", comments="")
    return path


def hour_record_memory() -> dict:
    """Peak RSS of ``shaketest iterate`` (pretest + 1 pass, PID on ``paper``) of 1 hour."""
    with tempfile.TemporaryDirectory() as tmp:
        record = hour_record(Path(tmp) / "hour.csv")
        out = Path(tmp) / "hour.h5"
        _, rss = _run(_command("iterate", "--record", str(record), "--iterations", "1",
                                  "--controller", "pid", "--plant", "paper", "-o", str(out)))
        size = out.stat().st_size / 1e6
    return {"hour_record_max_rss_mb": rss, "hour_record_artifact_mb": size}
