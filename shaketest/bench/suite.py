"""`shaketest bench`: every speed target, measured (never asserted by a timed unit test).

Sections: the simulation kernel against a ``solve_ivp`` baseline; the whole El Centro test
(pretest, identify, invert, 5 iterations) with a warm compile cache; the chain's cost beyond
the kernel (iterate and sine against their own kernel time, iterate and report as new
processes); the rig protocol's
overhead on loopback; a 16-run campaign with 1 and 2 workers; a 1,000-run campaign locally and on a
Dask cluster with the summary's memory; the limit check of a 1-hour drive.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

#: the benchmark's sections, in the order they run and print
SECTIONS = ("kernel", "iterate", "chain", "rig", "campaign", "campaign-scale", "limits",
            "multiaxis", "commissioning", "amplitude", "yielding", "yielding-floor")


def elcentro_wall_time() -> dict:
    """Wall time of ``shaketest iterate --record elcentro`` in-process (warm numba cache)."""
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test

    test = EarthquakeTest()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = run_earthquake_test(test, Path(tmp) / "run.h5")
        wall = time.perf_counter() - t0
    simulated = run.reference.duration * len(run.completed) + test.pretest.duration
    return {"scenario": "elcentro 0.26 g, backstepping, paper, pretest + 5 iterations",
            "wall_s": wall, "simulated_s": simulated, "target_s": 10.0,
            "final_peak_error": run.completed[-1].metrics.peak_error}


def limit_check_cost(hours: float = 1.0) -> dict:
    """Wall time of the band-limited limit check (docs/limit-check.md) of a long 1 kHz drive:
    a smooth one (settled at the coarse look) and one carrying 200 Hz content at up to 95 % of
    the acceleration limit (the blocks where it is above 91 % are looked at finely)."""
    import numpy as np

    from ..plant.paper import paper_limits, paper_moving_mass
    from ..safety.limits import AT_REST, drive_exceedances
    from ..signals.trace import Trace

    fs = 1000.0
    t = np.arange(int(hours * 3600 * fs)) / fs
    envelope = np.sin(np.pi * t / t[-1]) ** 2  # from rest to rest
    smooth = 0.02 * np.sin(2 * np.pi * 0.5 * t) * envelope
    limits = paper_limits()
    ringing = 0.95 * limits.acceleration / (2 * np.pi * 200.0) ** 2 * envelope
    out = {"drive_s": float(t.size / fs), "samples": int(t.size)}
    for name, x in (("smooth", smooth), ("near_limit_200hz", smooth + ringing
                                           * np.sin(2 * np.pi * 200.0 * t))):
        t0 = time.perf_counter()
        found = drive_exceedances(Trace(x, fs, "m", "drive"), limits, paper_moving_mass(),
                                  held=AT_REST)
        out[f"{name}_wall_s"] = time.perf_counter() - t0
        out[f"{name}_exceedances"] = len(found)
    return out


#: what each step of a section measures, as ``run_all`` announces it
STEPS = {
    "kernel": ("kernel: closed loop against solve_ivp, three controllers",),
    "iterate": ("iterate: El Centro in-process (pretest + 5 passes)",
                "iterate: the same as new processes, warm",
                "iterate: where a new process's time goes, part by part",
                "iterate: peak memory of a 1-hour record"),
    "chain": ("chain: iterate and sine against their kernel time, iterate and report as new "
              "processes",),
    "rig": ("rig: protocol overhead on loopback",),
    "campaign": ("campaign: 16 runs with 1, then 2 workers",),
    "campaign-scale": ("campaign-scale: 1,000 runs locally and on a Dask cluster, the summary's "
                       "memory",),
    "limits": ("limits: limit check of a 1-hour drive",),
    "multiaxis": ("multiaxis: the multi-axis kernels",),
    "commissioning": ("commissioning: unseen tables commissioned, then run",),
    "amplitude": ("amplitude: sine, beat and sweep through lightly damped specimens",),
    "yielding": ("yielding: staged levels and the first full-level run on yielding specimens",),
    "yielding-floor": ("yielding-floor: the first full-level run's error split into noise and "
                       "repeatable parts",),
}


def run_all(sections=SECTIONS, on_step=None, commissioning: dict | None = None,
            yielding: dict | None = None) -> dict:
    """Every benchmark section that is available, as plain dicts.

    ``on_step(text)`` is called before each measurement (a section can take minutes: the
    ``iterate`` one runs El Centro several times and a 1-hour record), with a line of
    :data:`STEPS`. ``commissioning``: keywords of
    :func:`shaketest.bench.commissioning_report.run` (tables, workers, keep); ``yielding``:
    of :func:`shaketest.bench.yielding.run` (which, cases).
    """
    say = on_step or (lambda _text: None)
    out: dict = {}
    if "kernel" in sections:
        from . import kernel

        say(STEPS["kernel"][0])
        out["kernel"] = kernel.run()
    if "iterate" in sections:
        from .startup import hour_record_memory, warm_iterate_breakdown, warm_iterate_wall_time

        steps = STEPS["iterate"]
        say(steps[0])
        inproc = elcentro_wall_time()
        say(steps[1])
        warm = warm_iterate_wall_time()
        rtf = next((r["real_time_factor"] for r in out.get("kernel", [])
                    if r["controller"] == "backstepping"), None)  # measured just before
        say(steps[2])
        parts = warm_iterate_breakdown(warm["warm_cli_wall_s"], inproc["simulated_s"], rtf)
        say(steps[3])
        out["iterate"] = {**inproc, **warm, **parts, **hour_record_memory()}
    if "chain" in sections:
        from . import chain

        say(STEPS["chain"][0])
        out["chain"] = chain.run()
    if "rig" in sections:
        from .rig import protocol_overhead

        say(STEPS["rig"][0])
        out["rig"] = protocol_overhead()
    if "campaign" in sections:
        from .campaign import campaign_speedup

        say(STEPS["campaign"][0])
        out["campaign"] = campaign_speedup()
    if "campaign-scale" in sections:
        from . import campaign_scale

        say(STEPS["campaign-scale"][0])
        out["campaign-scale"] = campaign_scale.run(on_step=say)
    if "limits" in sections:
        say(STEPS["limits"][0])
        out["limits"] = limit_check_cost()
    if "multiaxis" in sections:
        from . import multiaxis

        say(STEPS["multiaxis"][0])
        out["multiaxis"] = multiaxis.run()
    if "commissioning" in sections:
        from . import commissioning_report

        say(STEPS["commissioning"][0])
        out["commissioning"] = commissioning_report.run(**(commissioning or {}))
    if "amplitude" in sections:
        from . import amplitude

        say(STEPS["amplitude"][0])
        out["amplitude"] = amplitude.run("report", on_case=lambda name: say(
            f"amplitude: {name}"))
    if "yielding" in sections:
        from . import yielding as yielding_bench

        say(STEPS["yielding"][0])
        out["yielding"] = yielding_bench.run(**(yielding or {}), on_case=lambda name: say(
            f"yielding: {name}"))
    if "yielding-floor" in sections:
        from . import yielding_floor

        say(STEPS["yielding-floor"][0])
        out["yielding-floor"] = yielding_floor.run(
            cases=(yielding or {}).get("cases") or yielding_floor.CASES,
            on_case=lambda name: say(f"yielding-floor: {name}"))
    return out
