"""How long a campaign will take, from a simple per-run cost model.

Each run's cost is the table time it plays divided by a real-time factor (table seconds per
wall second, end to end: simulation, conditioning, identification, metrics, artifact):

* table time: iterate, pretest duration + passes × record duration (as shipped; the
  conditioning's still padding and the ramp-downs between sessions are not counted); sine, the
  drive's length;
* real-time factor per run kind: from the runs already finished in the output folder when it is
  given and has some; otherwise measured now on one probe per kind, the campaign's shortest
  run of that kind (an iterate run with one pass) written to a temporary folder, after the
  compiled kernel is loaded. A real table runs in real time (factor 1).

The wall time is the makespan of the simulated runs spread over the workers longest first
(each run to the least-loaded worker), plus the rig runs one after another. Process start-up
and numba's cache loading (about a second per worker) are not counted, nor is the way the
real-time factor of short runs differs from that of long ones (fixed costs per run).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

from ..errors import InputError
from .plan import Campaign, RunSpec


@dataclass
class RunCost:
    """Estimated cost of one run: table time (s), real-time factor, wall time (s)."""

    name: str
    kind: str
    simulated_s: float
    real_time_factor: float
    skip: bool = False
    on_rig: bool = False

    @property
    def wall_s(self) -> float:
        return 0.0 if self.skip else self.simulated_s / self.real_time_factor


@dataclass
class Estimate:
    """The campaign's estimated wall time and what the estimate assumes."""

    runs: list
    workers: int
    wall_s: float
    basis: dict = field(default_factory=dict)
    assumptions: list = field(default_factory=list)

    @property
    def cpu_s(self) -> float:
        return sum(r.wall_s for r in self.runs)


def simulated_seconds(spec: RunSpec, cache, passes: int | None = None) -> float:
    """Table time a run plays (with ``passes`` instead of its own if given), s."""
    p = spec.parameters
    if spec.kind == "sine":
        from ..chain.sine import SineSpec, sine_drive
        from ..signals.units import G

        fs = cache.plant(spec.plant_base, spec.plant_overrides).timing.data_rate
        return sine_drive(SineSpec(p["freq_hz"], p["amplitude_g"] * G), fs)[0].duration
    n = p["iterations"] if passes is None else passes
    return p["pretest_duration_s"] + n * cache.record(p["record"])[2]


def probe_rate(spec: RunSpec, cache) -> float:
    """End-to-end real-time factor of ``spec`` (one pass if iterate), measured now.

    Raises
    ------
    InputError
        If the probe run fails: the campaign's run would fail the same way.
    """
    import tempfile

    import numpy as np

    from ..backends.sim import SimBackend
    from .run import execute_run

    if spec.kind == "iterate":
        spec = dataclasses.replace(spec, parameters={**spec.parameters, "iterations": 1})
    from ..plant.multiaxis_preset import is_multiaxis

    if not is_multiaxis(spec.plant_base):  # the MIMO chain loads its own kernels
        plant = cache.plant(spec.plant_base, spec.plant_overrides)
        SimBackend(plant, spec.parameters["controller"]).play(np.zeros(2))  # load the kernel
    with tempfile.TemporaryDirectory(prefix="shaketest-probe-") as tmp:
        t0 = time.perf_counter()
        outcome = execute_run(spec, tmp)
        wall = time.perf_counter() - t0
    if outcome.status != "done":
        raise InputError(f"{spec.origin} ({spec.name}), timed to estimate the campaign, "
                         f"failed: {outcome.error}")
    return outcome.simulated_s / wall


def manifest_rates(manifest: dict) -> dict:
    """End-to-end real-time factor per run kind from the runs already finished."""
    totals: dict = {}
    for entry in manifest.get("runs", {}).values():
        if entry.get("wall_s") and entry.get("simulated_s") and entry["parameters"].get(
                "backend") == "sim":
            sim, wall = totals.get(entry["kind"], (0.0, 0.0))
            totals[entry["kind"]] = (sim + entry["simulated_s"], wall + entry["wall_s"])
    return {kind: sim / wall for kind, (sim, wall) in totals.items() if wall > 0}


def makespan(costs: list[float], workers: int) -> float:
    """Wall time of jobs given longest first to the least-loaded of ``workers``."""
    loads = [0.0] * max(1, workers)
    for c in sorted(costs, reverse=True):
        loads[loads.index(min(loads))] += c
    return max(loads)


def estimate(campaign: Campaign, workers: int = 1, output=None) -> Estimate:
    """Estimated wall time of ``campaign`` run with ``workers`` (runs verified in ``output``
    cost nothing)."""
    from .inputs import InputCache
    from .manifest import read_manifest, verified

    manifest = read_manifest(output) if output is not None else {"runs": {}}
    cache = InputCache(campaign.path.parent)
    table_s = {s.name: simulated_seconds(s, cache) for s in campaign.runs}
    rates, measured = manifest_rates(manifest), {}
    for kind in {s.kind for s in campaign.runs if not s.on_rig} - set(rates):
        shortest = min((s for s in campaign.runs if s.kind == kind and not s.on_rig),
                       key=lambda s: simulated_seconds(s, cache, passes=1))
        measured[kind] = probe_rate(shortest, cache)
    costs = []
    for spec in campaign.runs:
        rtf = 1.0 if spec.on_rig else {**rates, **measured}[spec.kind]
        skip = output is not None and verified(spec, output, manifest)
        costs.append(RunCost(spec.name, spec.kind, table_s[spec.name], rtf, skip, spec.on_rig))
    sims = [c.wall_s for c in costs if not c.on_rig]
    wall = makespan(sims, workers) + sum(c.wall_s for c in costs if c.on_rig)
    basis = {"from finished runs": rates, "from a probe run now": measured}
    notes = ["table time: pretest + passes × record duration (padding and ramp-downs not "
             "counted), or the sine drive's length",
             "real-time factor per kind: end to end, from runs finished in --output, else "
             "timed now on the campaign's shortest run of that kind (one pass)",
             f"simulated runs spread over {workers} worker(s), longest first; rig runs in "
             "real time, one after another, confirmation time not counted",
             "process start-up and numba cache loading (about 1 s per worker) not counted"]
    return Estimate(costs, workers, wall, basis, notes)
