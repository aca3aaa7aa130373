"""`shaketest bench`: every speed target, measured (never asserted by a timed unit test).

Sections: the simulation kernel against a ``solve_ivp`` baseline; the whole El Centro test
(pretest, identify, invert, 5 iterations) with a warm compile cache; the rig protocol's
overhead on loopback; a 16-run campaign with 1 and 2 workers.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path


def elcentro_wall_time() -> dict:
    """Wall time of ``shaketest iterate --record elcentro`` in-process (warm numba cache)."""
    from .earthquake import EarthquakeTest, run_earthquake_test

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = run_earthquake_test(EarthquakeTest(), Path(tmp) / "run.h5")
        wall = time.perf_counter() - t0
    simulated = run.reference.duration * len(run.completed) + 60.0  # passes + pretest
    return {"scenario": "elcentro 0.26 g, backstepping, paper, pretest + 5 iterations",
            "wall_s": wall, "simulated_s": simulated, "target_s": 10.0,
            "final_peak_error": run.completed[-1].metrics.peak_error}


def run_all(sections=("kernel", "iterate", "rig", "campaign")) -> dict:
    """Every benchmark section that is available, as plain dicts."""
    out: dict = {}
    if "kernel" in sections:
        from . import bench_kernel

        out["kernel"] = bench_kernel.run()
    if "iterate" in sections:
        out["iterate"] = elcentro_wall_time()
    if "rig" in sections:
        from .backends.bench_rig import protocol_overhead

        out["rig"] = protocol_overhead()
    if "campaign" in sections:
        from .campaign.bench import campaign_speedup

        out["campaign"] = campaign_speedup()
    return out
