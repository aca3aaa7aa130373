"""What the chain costs beyond the simulation: ``iterate`` and ``sine`` against their own kernel
time, the same ``iterate`` as a new process, and ``report`` of it (the ``chain`` section).

The kernel time is measured in the same run it is compared with: every call of
``plant.kernel.run_frame`` is timed while the stage runs, so a slow spell of a shared machine
slows both sides of the ratio alike. The scenario is El Centro at 0.26 g, backstepping on
``lab`` (sensor noise, a 100 Hz valve, the controller's friction model 20 % off), the pretest
and 5 passes; and the default sine (2 Hz, 0.2 g, backstepping on ``paper``). Each is run once
untimed first (numba's cache, the files the imports read), then timed ``repeats`` times; the
median and the best ratio are kept, with the load average before and after.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

#: the El Centro scenario of the bounds (issue 26): its command line, without the output
ITERATE_ARGS = ("iterate", "--record", "elcentro", "--plant", "lab", "--controller",
                "backstepping", "--pga", "0.26", "--iterations", "5")
REPEATS = 3
#: the bounds of issue 26: wall over kernel time in-process, seconds as new processes
BOUNDS = {"iterate": 1.5, "sine": 1.5, "iterate_new_process_s": 3.5, "report_s": 2.0}


@contextmanager
def kernel_clock():
    """Time every call of the single-axis kernel while the block runs; yields a two-element
    list: the wall seconds spent in it so far, and the CPU seconds of the thread running it
    (the kernel runs in the caller's thread, so that is the kernel's own CPU time)."""
    from ..plant import kernel

    run_frame = kernel.run_frame
    spent = [0.0, 0.0]

    def timed(*args):
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            return run_frame(*args)
        finally:
            spent[0] += time.perf_counter() - t0
            spent[1] += time.thread_time() - c0

    kernel.run_frame = timed
    try:
        yield spent
    finally:
        kernel.run_frame = run_frame


def _ratios(run_once, repeats: int) -> dict:
    """Run ``run_once()`` once untimed, then ``repeats`` times with the kernel timed.

    Besides the wall-time ratio, the CPU-time ratio: the process's CPU time during the run
    (every thread: the simulator's noise thread is the chain's work too) over the kernel
    thread's CPU time in ``run_frame``. A busy machine stretches both wall times by its
    waits, but a CPU time only by what sharing a core costs, so on a shared machine the CPU
    ratio is the steadier of the two.
    """
    run_once()
    walls, kernels, cpus, kernel_cpus = [], [], [], []
    load = os.getloadavg()[0]
    for _ in range(repeats):
        with kernel_clock() as spent:
            t0, c0 = time.perf_counter(), time.process_time()
            run_once()
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        kernels.append(spent[0])
        kernel_cpus.append(spent[1])
    ratios = [w / k for w, k in zip(walls, kernels, strict=True)]
    cpu_ratios = [c / k for c, k in zip(cpus, kernel_cpus, strict=True)]
    best = min(range(repeats), key=ratios.__getitem__)
    return {"wall_s": statistics.median(walls), "kernel_s": statistics.median(kernels),
            "ratio_median": statistics.median(ratios), "ratio_best": ratios[best],
            "best_wall_s": walls[best], "best_kernel_s": kernels[best], "runs": repeats,
            "cpu_s": statistics.median(cpus), "kernel_cpu_s": statistics.median(kernel_cpus),
            "cpu_ratio_median": statistics.median(cpu_ratios),
            "cpu_ratio_best": min(cpu_ratios),
            "load_before": load, "load_after": os.getloadavg()[0]}


def iterate_in_process(repeats: int = REPEATS) -> dict:
    """El Centro (lab, backstepping, 0.26 g, pretest + 5 passes) in-process against its kernel
    time: the whole :func:`~shaketest.chain.earthquake.run_earthquake_test`, artifact included."""
    import warnings

    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from ..chain.iterate import IterateConfig

    # the command line's scenario: El Centro at its default 0.26 g (ITERATE_ARGS)
    test = EarthquakeTest(record="elcentro", plant="lab", controller="backstepping",
                          config=IterateConfig(iterations=5))

    with tempfile.TemporaryDirectory() as tmp:  # made and removed outside the timed runs
        def once():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                (Path(tmp) / "run.h5").unlink(missing_ok=True)
                run_earthquake_test(test, Path(tmp) / "run.h5")

        return _ratios(once, repeats)


def sine_in_process(repeats: int = 2 * REPEATS) -> dict:
    """The default sine (2 Hz, 0.2 g, backstepping on ``paper``) in-process against its kernel
    time: the backend made, the sine played and judged, its artifact written."""
    from ..backends import make_backend
    from ..chain.sine import SineSpec, sine_stage
    from ..defaults import SINE_AMPLITUDE_G, SINE_FREQ_HZ
    from ..signals.units import G

    spec = SineSpec(SINE_FREQ_HZ, SINE_AMPLITUDE_G * G)

    with tempfile.TemporaryDirectory() as tmp:  # made and removed outside the timed runs
        def once():
            table = make_backend("sim", plant="paper", controller="backstepping")
            with table:
                sine_stage(table, spec, {}, Path(tmp) / "sine.h5")

        return _ratios(once, repeats)


def _timed_child(args: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system, its children included), s, of one child
    process; raises if it fails. CPU time shows what a run costs on a machine too busy for
    its wall time to mean much."""
    import resource
    import subprocess

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args[2:])} exited {proc.returncode}: "
                           f"{proc.stderr.decode(errors='replace')[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def new_processes(repeats: int = 2) -> dict:
    """``shaketest iterate`` of the scenario, then ``shaketest report`` of its artifact, each as
    a new process with warm caches (one untimed run first), best of ``repeats`` (wall time,
    and the CPU time of that run)."""
    from .startup import _command

    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        run = str(Path(tmp) / "run.h5")
        iterate = _command(*ITERATE_ARGS, "-o", run, "--overwrite")
        iterates = [_timed_child(iterate) for _ in range(repeats + 1)][1:]
        report = _command("report", run, "-o", str(Path(tmp) / "report"))
        reports = []
        for i in range(repeats + 1):
            timed = _timed_child(report)
            if i:
                reports.append(timed)
            _remove_tree(Path(tmp) / "report")
    (it_wall, it_cpu), (rep_wall, rep_cpu) = min(iterates), min(reports)
    return {"iterate_new_process_s": it_wall, "iterate_new_process_cpu_s": it_cpu,
            "report_s": rep_wall, "report_cpu_s": rep_cpu,
            "load_before": load, "load_after": os.getloadavg()[0]}


def _remove_tree(path: Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)


def run() -> dict:
    """The ``chain`` section: in-process ratios, then the new processes."""
    return {"iterate": iterate_in_process(), "sine": sine_in_process(), **new_processes()}
