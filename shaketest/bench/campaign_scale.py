"""Benchmark: a 1,000-run campaign locally and on a real Dask cluster, and its summary's memory.

The plan (:data:`SCALE_PLAN`) is 1,000 short sine tests on ``paper`` (10 frequencies × 5
amplitudes × 2 controllers × 10 noise seeds, 4–5 s of table time each; fewer seeds for a
quicker measure): runs this short
measure what a campaign adds to each run. It runs

* on a local pool of ``workers`` processes (``campaign run --workers``);
* on a Dask cluster on this machine (:func:`shaketest.bench.dask_cluster.local_cluster`: a
  ``dask scheduler`` and ``workers`` ``dask worker`` processes), where one worker process is
  killed with SIGKILL in the middle of a run and its run is played again by a worker.

For each: runs/s, the mean time a worker spends in a run (the run's own ``wall_s``) and the
rest of the wall time per run (``overhead_per_run_s``: scheduling, the manifest, start-up).
The two summaries must be identical but for each run's wall time. The summary's peak memory
is measured in a process of its own over 1,000 sine artifacts (the plan's) and over 1,000 earthquake
artifacts (:data:`QUAKE_PLAN`'s four runs, each hard-linked 250 times under the names of a
1,000-run manifest), where reading the artifacts is what could grow.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

SCALE_PLAN = """\
[campaign]
name = "scale"

[defaults]
kind = "sine"
plant = "paper"

[matrix]
freq_hz = [2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 6.5]
amplitude_g = [0.05, 0.1, 0.15, 0.2, 0.25]
controller = ["pid", "backstepping"]
seed = {seeds}
"""
#: four short earthquake runs whose artifacts the 1,000-artifact summary reads
QUAKE_PLAN = """\
[campaign]
name = "scale-quake"

[defaults]
kind = "iterate"
iterations = 2
band = [0.5, 20.0]
pretest_duration_s = 12.0
pga_g = 0.1

[matrix]
record = ["northridge-sylmar-090", "northridge-sylmar-360"]
controller = ["pid", "backstepping"]
"""
SUMMARY_ARTIFACTS = 1000
#: noise seeds of :data:`SCALE_PLAN`: 100 runs each
PLAN_SEEDS = 10
#: columns two runs of one plan may differ in: the time each run took
TIMING_COLUMNS = ("wall_s",)
#: the summary measured in a process of its own: its rows, seconds and peak RSS (bytes)
SUMMARY_PROBE = """\
import json, resource, sys, time, warnings
warnings.simplefilter("ignore")
t0 = time.perf_counter()
from shaketest.campaign.summary import write_summary
rows, _ = write_summary(sys.argv[1])
print(json.dumps({"rows": len(rows), "seconds": time.perf_counter() - t0,
                  "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def summary_cost(output) -> dict:
    """Rows, wall seconds and peak RSS of ``campaign summary`` on ``output``, measured in a
    new process (imports included)."""
    done = subprocess.run([sys.executable, "-c", SUMMARY_PROBE, str(output)],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary_without_timing(output) -> list[dict]:
    """``summary.csv`` of ``output`` as rows, without :data:`TIMING_COLUMNS`."""
    from ..campaign.summary import SUMMARY_CSV

    with open(Path(output) / SUMMARY_CSV, newline="", encoding="utf-8") as fh:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS}
                for row in csv.DictReader(fh)]


def summary_differences(a, b, most: int = 5) -> list[str]:
    """``run: column`` of the first ``most`` cells in which the summaries of ``a`` and ``b``
    differ (but for :data:`TIMING_COLUMNS`); a row count that differs is one entry."""
    rows_a, rows_b = summary_without_timing(a), summary_without_timing(b)
    if len(rows_a) != len(rows_b):
        return [f"{len(rows_a)} rows against {len(rows_b)}"]
    found = [f"{ra.get('name')}: {k}" for ra, rb in zip(rows_a, rows_b, strict=True)
             for k in sorted(set(ra) | set(rb)) if ra.get(k) != rb.get(k)]
    return found[:most]


def _engine_stats(output, wall: float, workers: int, result) -> dict:
    from ..campaign.manifest import read_manifest

    entries = list(read_manifest(output)["runs"].values())
    n = len(entries)
    in_run = sum(e["wall_s"] for e in entries) / max(n, 1)
    return {"runs": n, "failed": len(result.by_status("failed")), "wall_s": wall,
            "runs_per_s": n / wall, "run_s_mean": in_run,
            "overhead_per_run_s": workers * wall / max(n, 1) - in_run,
            "hosts": len({e["host"] for e in entries})}


def _local(campaign, output, workers: int) -> dict:
    from ..campaign.runner import run_campaign

    t0 = time.perf_counter()
    result = run_campaign(campaign, output, workers=workers)
    return _engine_stats(output, time.perf_counter() - t0, workers, result)


def _on_cluster(campaign, output, workers: int) -> dict:
    """The campaign on a local Dask cluster, one worker killed with SIGKILL mid-run."""
    from ..campaign.runner import run_campaign
    from .dask_cluster import kill_worker_mid_run, local_cluster

    box: dict = {}

    def play(address):
        try:
            box["result"] = run_campaign(campaign, output, scheduler=address)
        except BaseException as exc:  # reported below, in this thread
            box["error"] = exc

    with local_cluster(workers) as cluster:
        t0 = time.perf_counter()
        thread = threading.Thread(target=play, args=(cluster.address,), daemon=True)
        thread.start()
        killed_pid, killed_run = kill_worker_mid_run(cluster, output,
                                                     ended=lambda: not thread.is_alive())
        thread.join()
        wall = time.perf_counter() - t0
    if "error" in box:
        raise box["error"]
    stats = _engine_stats(output, wall, workers, box["result"])
    from ..campaign.manifest import read_manifest

    entry = read_manifest(output)["runs"].get(killed_run, {})
    stats.update(killed_run=killed_run, killed_run_played_again=bool(entry) and not str(
        entry.get("host", "")).endswith(f":{killed_pid}"))
    return stats


def linked_campaign(source, target, count: int) -> Path:
    """A campaign folder of ``count`` finished runs made of ``source``'s artifacts, each
    hard-linked under new names (no copies), with the manifest entries they would have."""
    from ..campaign.manifest import read_manifest, write_manifest
    from ..campaign.run import artifact_path

    m = read_manifest(source)
    names = sorted(m["runs"])
    plans = {p["name"]: p for p in m["planned"]}
    target = Path(target)
    artifact_path(target, "x").parent.mkdir(parents=True)
    runs, planned = {}, []
    for i in range(count):
        name, new = names[i % len(names)], f"{names[i % len(names)]}-{i:05d}"
        os.link(artifact_path(source, name), artifact_path(target, new))
        runs[new] = dict(m["runs"][name], name=new)
        planned.append(dict(plans[name], name=new))
    write_manifest(target, dict(m, runs=runs, planned=planned))
    return target


def scale_plan(seeds: int = PLAN_SEEDS) -> str:
    """:data:`SCALE_PLAN` with ``seeds`` noise seeds (100 runs each)."""
    return SCALE_PLAN.replace("{seeds}", str(list(range(seeds))))


def run(workers: int = 2, seeds: int = PLAN_SEEDS, on_step=None) -> dict:
    """The plan (``seeds`` × 100 runs) on both engines, the identity of their summaries and the
    summary's peak memory over :data:`SUMMARY_ARTIFACTS` sine and earthquake artifacts (the
    plan's, hard-linked under more names if it has fewer runs)."""
    from ..campaign.plan import load_campaign
    from ..campaign.runner import run_campaign
    from .dask_cluster import dask_available

    say = on_step or (lambda _text: None)
    out: dict = {"workers": workers, "cpus": len(os.sched_getaffinity(0)),
                 "load_before": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="shaketest-scale-") as tmp:
        tmp = Path(tmp)
        (tmp / "scale.toml").write_text(scale_plan(seeds), encoding="utf-8")
        campaign = load_campaign(tmp / "scale.toml")
        out["plan_runs"] = len(campaign.runs)
        say(f"campaign-scale: {len(campaign.runs)} runs on {workers} local workers")
        out["local"] = _local(campaign, tmp / "local", workers)
        if dask_available():
            say(f"campaign-scale: the same on a Dask cluster of {workers} workers, one killed")
            out["dask"] = _on_cluster(campaign, tmp / "dask", workers)
            summary_cost(tmp / "local")
            summary_cost(tmp / "dask")
            out["summary_differences"] = summary_differences(tmp / "local", tmp / "dask")
            out["summaries_identical"] = not out["summary_differences"]
        say(f"campaign-scale: the summary of {SUMMARY_ARTIFACTS} sine artifacts")
        out["summary_sine"] = summary_cost(linked_campaign(tmp / "local", tmp / "sine-links",
                                                           SUMMARY_ARTIFACTS))
        (tmp / "quake.toml").write_text(QUAKE_PLAN, encoding="utf-8")
        say("campaign-scale: four earthquake runs, then a summary of 1,000 links to them")
        quake = run_campaign(load_campaign(tmp / "quake.toml"), tmp / "quake", workers=1)
        out["quake_failed"] = [o.error for o in quake.outcomes if o.status == "failed"]
        if not out["quake_failed"]:
            linked = linked_campaign(tmp / "quake", tmp / "quake-links", SUMMARY_ARTIFACTS)
            out["summary_quake"] = summary_cost(linked)
    out["load_after"] = os.getloadavg()[0]
    return out
