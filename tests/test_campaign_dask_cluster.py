"""A campaign on a real Dask cluster: `dask scheduler` and two `dask worker` processes started
here on loopback (free ports), a worker killed with SIGKILL in the middle of a run, and the
summary identical to a local run of the same plan. Everything started is stopped at the end.
"""

import csv
import os
import subprocess
import sys

import pytest

from shaketest.bench.dask_cluster import dask_available, kill_worker_mid_run, local_cluster
from shaketest.campaign.manifest import read_manifest
from shaketest.campaign.plan import load_campaign
from shaketest.campaign.run import artifact_path
from shaketest.campaign.runner import run_campaign
from shaketest.campaign.summary import SUMMARY_CSV, write_summary

pytestmark = pytest.mark.skipif(not dask_available(), reason="dask.distributed is not "
                                "installed (pip install 'shaketest[dask]'): no cluster to test")

#: four short earthquake runs of three passes (long enough to be killed in the middle of one)
PLAN = """\
[campaign]
name = "cluster"

[defaults]
kind = "iterate"
iterations = 3
band = [0.5, 20.0]
pretest_duration_s = 12.0
pga_g = 0.1

[matrix]
record = ["northridge-sylmar-090", "northridge-sylmar-360"]
controller = ["pid", "backstepping"]
"""
#: columns that differ between two runs of the same plan: how long each took
TIMING = ("wall_s",)


def _csv_without_timing(folder):
    with open(folder / SUMMARY_CSV, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def test_cluster_campaign_survives_a_killed_worker_and_matches_local(tmp_path):
    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN, encoding="utf-8")
    campaign = load_campaign(plan)
    local = run_campaign(campaign, tmp_path / "local", workers=1)
    assert [o.status for o in local.outcomes] == ["done"] * 4

    out = tmp_path / "cluster"
    with local_cluster(workers=2) as cluster:
        with open(tmp_path / "campaign.log", "wb") as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", "shaketest.cli.main", "campaign", "run", str(plan),
                 "--output", str(out), "--scheduler", cluster.address],
                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                env={**os.environ, "PYTHONWARNINGS": "ignore"})
            try:
                pid, killed_run = kill_worker_mid_run(
                    cluster, out, ended=lambda: proc.poll() is not None, snapshot=True)
                rc = proc.wait(timeout=1800)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        text = (tmp_path / "campaign.log").read_text(encoding="utf-8", errors="replace")
        assert rc == 0, text

    manifest = read_manifest(out)["runs"]
    assert sorted(manifest) == sorted(s.name for s in campaign.runs)
    # the killed run was played again to its end by another worker process
    assert not manifest[killed_run]["host"].endswith(f":{pid}")
    assert artifact_path(out, killed_run).is_file()
    hosts = {e["host"] for e in manifest.values()}
    assert not any(h.endswith(f":{os.getpid()}") for h in hosts)  # run by the workers

    write_summary(tmp_path / "local")
    write_summary(out)
    ours, theirs = _csv_without_timing(out), _csv_without_timing(tmp_path / "local")
    assert len(ours) == 4 and ours == theirs
    assert all(r["status"] == "done" for r in ours)
