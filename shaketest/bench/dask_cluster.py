"""A real Dask cluster on this machine: a ``dask scheduler`` and ``dask worker`` processes.

For the campaign-scale benchmark and its test: the same programs a cluster runs
(docs/campaigns.md, "On a cluster"), each a process of its own on loopback, not Dask's
in-process ``LocalCluster``. The scheduler picks a free port itself (``--port 0``) and
writes its address to a scheduler file; every worker is one nanny with one single-threaded
worker process, so a killed worker process is restarted by its nanny and its run is given
to a worker again, as on a cluster. Everything started is stopped when the context ends
(SIGTERM to each process group, SIGKILL after a grace) and its folder removed. Deadlines are
generous and every wait polls: the machine may be loaded.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ..defaults import RIG_HOST

#: the cluster's processes listen on loopback only, as the rig's test server does
LOOPBACK = RIG_HOST
#: seconds to wait for the scheduler's address, the workers to join, or a process to end
START_DEADLINE_S = 180.0
STOP_GRACE_S = 10.0
POLL_S = 0.05


class ClusterError(RuntimeError):
    """The cluster's processes did not start or join within :data:`START_DEADLINE_S`."""


@dataclass
class Cluster:
    """A running cluster: its scheduler's address, its processes, a folder for its logs."""

    address: str
    folder: Path
    processes: list = field(default_factory=list)

    def client(self):
        from distributed import Client

        return Client(self.address, timeout=START_DEADLINE_S)

    def worker_pids(self, client) -> dict[str, int]:
        """Worker address -> pid of the worker process (not its nanny)."""
        return client.run(os.getpid)


def dask_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def _start(argv: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as fh:
        return subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)


def _wait_for(test, what: str, procs: list, deadline_s: float = START_DEADLINE_S):
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        value = test()
        if value:
            return value
        dead = [p for p in procs if p.poll() is not None]
        if dead:
            raise ClusterError(f"{what}: process {dead[0].args[:4]} exited with "
                               f"{dead[0].returncode}")
        time.sleep(POLL_S)
    raise ClusterError(f"{what}: not within {deadline_s:.0f} s")


def _address(scheduler_file: Path):
    try:
        return json.loads(scheduler_file.read_text(encoding="utf-8"))["address"]
    except (OSError, ValueError, KeyError):
        return None


def stop(processes: list) -> None:
    """End each process group: SIGTERM, then SIGKILL what is left after the grace."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in processes if p.poll() is None]
        for proc in alive:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + STOP_GRACE_S
        for proc in alive:
            try:
                proc.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


@contextmanager
def local_cluster(workers: int = 2):
    """A scheduler and ``workers`` worker processes (one thread each) on 127.0.0.1."""
    folder = Path(tempfile.mkdtemp(prefix="shaketest-dask-"))
    dask = [sys.executable, "-m", "dask"]
    scheduler_file = folder / "scheduler.json"
    procs = [_start(dask + ["scheduler", "--host", LOOPBACK, "--port", "0",
                            "--no-dashboard", "--scheduler-file", str(scheduler_file)],
                    folder / "scheduler.log")]
    try:
        address = _wait_for(lambda: _address(scheduler_file), "dask scheduler", procs)
        for i in range(workers):
            procs.append(_start(dask + ["worker", address, "--host", LOOPBACK,
                                        "--nworkers", "1", "--nthreads", "1",
                                        "--no-dashboard", "--name", f"worker-{i}",
                                        "--local-directory", str(folder / f"w{i}")],
                                folder / f"worker-{i}.log"))
        cluster = Cluster(address, folder, procs)
        with cluster.client() as client:
            _wait_for(lambda: len(cluster.worker_pids(client)) >= workers, "dask workers",
                      procs)
        yield cluster
    finally:
        stop(procs)
        shutil.rmtree(folder, ignore_errors=True)


#: a campaign's Dask task key: ``shaketest-<run name>-<8 hex digits of the campaign's token>``
KEY_PREFIX, TOKEN_CHARS = "shaketest-", 8


def executing(dask_worker) -> list[str]:
    """Keys of the tasks a worker is executing now (for ``client.run``)."""
    return [str(ts.key) for ts in dask_worker.state.executing]


def _runs_in_progress(client, output: Path, snapshot: bool) -> list[tuple[str, str]]:
    """(worker address, run name) of each run a worker is executing whose outcome is not
    written yet; with ``snapshot``, only those whose artifact has its first snapshot (an
    earthquake run's pretest or a later pass), so that the run is continued from it."""
    from ..campaign.run import artifact_path, outcome_path

    found = []
    for addr, keys in client.run(executing).items():
        for key in keys:
            if not key.startswith(KEY_PREFIX):
                continue
            name = key[len(KEY_PREFIX):-(TOKEN_CHARS + 1)]
            if outcome_path(output, name).exists():
                continue
            if not snapshot or artifact_path(output, name).is_file():
                found.append((addr, name))
    return found


def kill_worker_mid_run(cluster: Cluster, output, deadline_s: float = START_DEADLINE_S,
                        ended=None, snapshot: bool = False) -> tuple[int, str]:
    """SIGKILL the worker process playing a run of the campaign writing into ``output``;
    (its pid, the run's name). A kill that came after the run had finished (its outcome
    written by that pid) does not count, and another running run is chosen. ``ended``: a
    callable, true once the campaign has ended (which stops the wait); ``snapshot``: see
    :func:`_runs_in_progress`."""
    from ..campaign.run import read_outcome

    output = Path(output)
    end = time.monotonic() + deadline_s
    with cluster.client() as client:
        while time.monotonic() < end:
            pids = cluster.worker_pids(client)
            for addr, name in _runs_in_progress(client, output, snapshot):
                pid = pids.get(addr)
                if pid is None:
                    continue
                os.kill(pid, signal.SIGKILL)
                done = read_outcome(output, name)
                if done is None or not done.host.endswith(f":{pid}"):
                    return pid, name
            if ended is not None and ended():
                raise ClusterError("the campaign ended before a run was seen in progress")
            time.sleep(POLL_S)
    raise ClusterError(f"no run of {output} was seen in progress within {deadline_s:.0f} s")
