"""Batch campaigns: run every run of a campaign file, in parallel, resumably.

Runs execute on one of three engines:

* in this process, one after another (``workers = 1``, and always for runs on a real table:
  ``rig://`` or ``files:`` backends, each after ``confirm(run)`` returns true);
* a local process pool (:class:`concurrent.futures.ProcessPoolExecutor`, ``workers`` > 1);
* a Dask cluster (``scheduler = "tcp://HOST:PORT"``), whose workers must see the output folder
  at the same path (a shared file system) and have shaketest installed.

Only this process writes the bookkeeping: ``<output>/manifest.json`` (every finished run's
parameters, artifact SHA-256, wall and table time, host) and ``runs/<name>.error.json`` for a
failed run. A run is skipped when its manifest entry exists, the artifact's SHA-256 still
matches it and the artifact reads back complete; so re-running the same command after an
interruption runs only what is missing or failed.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ..control import law_file
from ..errors import BackendError, InputError, Interrupted, ShaketestError
from .manifest import (
    MANIFEST,
    Bookkeeper,
    read_manifest,
    utc_now,
    verified,
    write_manifest,
)
from .plan import Campaign, RunSpec
from .run import (
    RunOutcome,
    artifact_path,
    execute_run,
    read_outcome,
)

LOCK = ".campaign.lock"
#: imported once by the fork server, so pool workers start with the stages and kernel loaded
WORKER_PRELOAD = ("shaketest.campaign.threads", "shaketest.campaign.preload")
#: seconds to wait for a Dask scheduler to answer
CONNECT_TIMEOUT_S = 10
#: seconds a stopped worker has to end its run before it is signalled again
STOP_GRACE_S = 4.0
#: schemes of a Dask scheduler's address that reach another machine
SCHEDULER_SCHEMES = ("tcp", "tls")


class CampaignError(ShaketestError):
    """The campaign ran, but some of its runs failed (their errors are in ``runs/``)."""


class CampaignInterrupted(Interrupted):
    """Ctrl-C: the workers are stopped and every run that finished is in the manifest."""


@dataclass
class CampaignProgress:
    """Counts shown while a campaign runs; ``last`` is the outcome that just arrived."""

    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    running: int = 0
    last: RunOutcome | None = None

    @property
    def finished(self) -> int:
        return self.done + self.failed


@dataclass
class CampaignResult:
    """Every run's outcome, in plan order, and the runs not attempted (a declined rig run)."""

    outcomes: list = field(default_factory=list)
    not_run: list = field(default_factory=list)

    def by_status(self, status: str) -> list[str]:
        return [o.name for o in self.outcomes if o.status == status]


def _planned(previous: list, campaign: Campaign) -> list:
    """Runs planned in this folder, in order: earlier plans' runs, then this one's new runs."""
    entries = {p["name"]: p for p in previous}
    entries.update({s.name: {"name": s.name, "kind": s.kind, "parameters": s.parameters,
                             "origin": s.origin} for s in campaign.runs})
    return list(entries.values())


@contextmanager
def _locked(output: Path):
    """Refuse a second campaign writing into the same folder at the same time."""
    import fcntl

    output.mkdir(parents=True, exist_ok=True)
    with open(output / LOCK, "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"{output}: another campaign is writing here; wait for it or "
                             "choose another --output") from None
        yield


def _inline(specs: list, output: str, confirm=None) -> Iterator[tuple]:
    for spec in specs:
        if confirm is not None and not confirm(spec):
            return
        yield spec, execute_run(spec, output)


def worker_signals() -> None:
    """A pool worker's start. Ctrl-C, which a terminal sends to every process of the job, is
    the campaign's to answer: the worker ignores it. The campaign stops a worker with SIGTERM,
    which ends its run as a Ctrl-C would (playback ramped down, the artifact left incomplete or,
    if it was just completed, reported: :func:`shaketest.campaign.run.execute_run`); a second
    SIGTERM ends the process."""
    import signal

    def stop(_signum, _frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, stop)


def worker_start(law_files: tuple = ()) -> None:
    """A pool worker's start: :func:`worker_signals`, and the control laws the campaign
    loaded from users' files registered here too (its runs name them)."""
    worker_signals()
    law_file.load_files(law_files)


def _stop_workers(procs: list) -> None:
    """End the pool's worker processes now, not after their current run: SIGTERM, and after
    :data:`STOP_GRACE_S` another, then SIGKILL."""
    for signal_them in ("terminate", "terminate", "kill"):
        alive = [p for p in procs if p.is_alive()]
        for proc in alive:
            getattr(proc, signal_them)()
        for proc in alive:
            proc.join(STOP_GRACE_S / 2)


def _pool(specs: list, output: str, workers: int) -> Iterator[tuple]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_start,
                             initargs=(law_file.loaded_files(),)) as pool:
        futures = {pool.submit(execute_run, s, output): s for s in specs}
        try:
            for fut in as_completed(futures):
                yield futures[fut], _result(fut, futures[fut])
        except BaseException:  # Ctrl-C, or the campaign closing this stream after one
            workers = list((getattr(pool, "_processes", None) or {}).values())  # no public
            pool.shutdown(wait=False, cancel_futures=True)  # handle; shutdown drops this one
            _stop_workers(workers)
            raise


def _result(fut, spec: RunSpec) -> RunOutcome:
    """A future's outcome; a worker that died is a failed run, not a dead campaign."""
    try:
        return fut.result()
    except Exception as exc:
        return RunOutcome(spec.name, "failed", error=f"worker lost: {type(exc).__name__}: "
                                                     f"{exc}")


def check_scheduler(scheduler: str) -> str:
    """``scheduler`` if it is a Dask scheduler's address ``tcp://HOST:PORT`` (or ``tls://``).

    Raises
    ------
    InputError
        Another scheme, no host, or a port that is not a TCP port.
    """
    from urllib.parse import urlsplit

    from .. import numbers

    fix = "give the scheduler's address as tcp://HOST:PORT (`dask scheduler` prints it)"
    try:
        url = urlsplit(scheduler)
        port = url.port
    except ValueError:
        raise InputError(f"--scheduler {scheduler}: not an address; {fix}") from None
    if url.scheme not in SCHEDULER_SCHEMES or not url.hostname or port is None:
        raise InputError(f"--scheduler {scheduler}: not a Dask scheduler address; {fix}")
    numbers.port(port, f"--scheduler {scheduler}: port")
    return scheduler


def connect(scheduler: str):
    """A :class:`distributed.Client` of the scheduler at ``scheduler`` (``tcp://HOST:PORT``).

    Raises
    ------
    InputError
        If dask.distributed is not installed.
    BackendError
        If no scheduler answers within :data:`CONNECT_TIMEOUT_S`, or a worker cannot load
        shaketest (:class:`shaketest.campaign.dask_worker.Preload`, registered here, imports
        the stages and loads the kernel on every worker before its first run).
    """
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install "
                         "'shaketest[dask]'") from None
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except OSError as exc:
        raise BackendError(f"--scheduler {scheduler}: no Dask scheduler answers ({exc}); "
                           "start one with `dask scheduler`") from None
    from .dask_worker import register_preload

    try:
        register_preload(client)  # each worker imports and loads the kernel once, now
    except Exception as exc:
        client.close()
        raise BackendError(f"--scheduler {scheduler}: a Dask worker could not load shaketest "
                           f"({type(exc).__name__}: {exc}); install the same shaketest on "
                           "every worker") from None
    return client


def _run_with_laws(law_files: tuple, spec: RunSpec, output: str) -> RunOutcome:
    """:func:`execute_run` on a Dask worker, the campaign's laws from files registered first."""
    law_file.load_files(law_files)
    return execute_run(spec, output)


def _dask(specs: list, output: str, client) -> Iterator[tuple]:
    import uuid

    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    laws = law_file.loaded_files()  # at the same path on every worker, as the output is
    with client:
        futures = {client.submit(_run_with_laws, laws, s, output,
                                 key=f"shaketest-{s.name}-{token}", pure=False): s
                   for s in specs}
        try:
            for fut in as_completed(futures):
                yield futures[fut], _visible(_result(fut, futures[fut]), output)
        except BaseException:
            client.cancel(list(futures))
            raise


def _visible(outcome: RunOutcome, output: str) -> RunOutcome:
    """A remote worker's artifact must be readable here, with the digest it reported."""
    from ..artifacts import file_digest

    if outcome.status != "done":
        return outcome
    path = artifact_path(output, outcome.name)
    if not path.is_file() or file_digest(path) != outcome.sha256:
        outcome.status, outcome.error = "failed", (
            f"artifact written by {outcome.host} is not visible here at {path}: the output "
            "folder must be on a file system shared by every Dask worker")
    return outcome


def _engine(sims: list, output: str, workers: int, scheduler: str | None) -> tuple:
    """(stream of (spec, outcome), how many run at once) for the simulated runs."""
    if scheduler is not None and sims:
        client = connect(scheduler)
        return _dask(sims, output, client), max(1, sum(client.nthreads().values()))
    if workers > 1 and len(sims) > 1:
        width = min(workers, len(sims))
        return _pool(sims, output, width), width
    return _inline(sims, output), 1


def cpu_workers() -> int:
    """One local worker per CPU this process may run on (the command line's default)."""
    return len(os.sched_getaffinity(0))


def run_campaign(campaign: Campaign, output, workers: int = 1, scheduler: str | None = None,
                 confirm: Callable[[RunSpec], bool] | None = None,
                 on_progress: Callable[[CampaignProgress], None] | None = None
                 ) -> CampaignResult:
    """Run every run of ``campaign`` not yet complete and verified in ``output``.

    Parameters
    ----------
    campaign : Campaign
        From :func:`shaketest.campaign.plan.load_campaign` (already validated).
    output : path-like
        Output folder: ``manifest.json`` and ``runs/<name>.h5`` (plus ``.plant.toml``,
        ``.error.json``).
    workers : int
        1: one after another in this process; more: a local process pool of that size.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler: run the simulated runs there instead.
    confirm : callable, optional
        Asked before each run on a real table; returning false stops the rig runs.
    on_progress : callable, optional
        Called with a :class:`CampaignProgress` at the start and after every run.
    """
    output = Path(output)
    if scheduler is not None:
        check_scheduler(scheduler)
    if output.exists() and not output.is_dir():
        raise InputError(f"--output {output}: is a file; a campaign writes a folder "
                         "(manifest.json, runs/): name a new or existing folder")
    with _locked(output):
        manifest = read_manifest(output)
        manifest["campaign"] = {"file": str(campaign.path.resolve()), "name": campaign.name,
                                "file_sha256": campaign.file_sha256, "updated": utc_now()}
        manifest["planned"] = _planned(manifest.get("planned", []), campaign)
        write_manifest(output, manifest)
        return _execute(campaign, str(output), manifest, workers, scheduler, confirm,
                        on_progress)


def _adopt_reports(campaign, output, keeper: Bookkeeper, unverified=None) -> set:
    """Record every run whose worker reported it finished (``<name>.outcome.json``, with the
    digest of the artifact still there) but whose answer never reached the manifest; the
    names of those recorded. ``unverified``: the runs not verified already (default: all
    not :func:`verified` now)."""
    from ..artifacts import file_digest

    manifest = keeper.manifest
    if unverified is None:
        unverified = [s for s in campaign.runs if not verified(s, output, manifest)]
    adopted = set()
    for spec in unverified:
        outcome = read_outcome(output, spec.name)
        path = artifact_path(output, spec.name)
        if (outcome is None or outcome.status != "done" or not path.is_file()
                or file_digest(path) != outcome.sha256):
            continue
        keeper.record(spec, outcome)
        if verified(spec, output, manifest):
            adopted.add(spec.name)
    return adopted


def _interrupted(campaign, output, keeper, streams) -> CampaignInterrupted:
    """Stop the workers, record what finished, and say so."""
    for stream in streams:
        stream.close()  # a pool's workers are terminated (see _pool)
    _adopt_reports(campaign, output, keeper)
    keeper.flush()
    done = sum(verified(s, output, keeper.manifest) for s in campaign.runs)
    left = len(campaign.runs) - done
    return CampaignInterrupted(
        f"campaign interrupted: the workers are stopped; {done} of {len(campaign.runs)} runs "
        f"are complete and recorded in {Path(output) / MANIFEST}; run the same command again "
        f"to run the other {left} (it skips the complete ones)")


def _execute(campaign, output, manifest, workers, scheduler, confirm, on_progress):
    keeper = Bookkeeper(output, manifest)
    unverified = [s for s in campaign.runs if not verified(s, output, manifest)]
    adopted = _adopt_reports(campaign, output, keeper, unverified)  # finished before a stop
    todo = [s for s in unverified if s.name not in adopted]
    pending = {s.name for s in todo}
    outcomes = {s.name: RunOutcome(s.name, "skipped") for s in campaign.runs
                if s.name not in pending}
    progress = CampaignProgress(len(campaign.runs), skipped=len(outcomes))
    sims, rigs = [s for s in todo if not s.on_rig], [s for s in todo if s.on_rig]
    engine, width = _engine(sims, output, workers, scheduler)
    phases = [(engine, width, len(sims)), (_inline(rigs, output, confirm), 1, len(rigs))]
    progress.running = min(width, len(sims)) if sims else min(1, len(rigs))
    try:
        _notify(on_progress, progress)
        for stream, width, count in phases:
            left = count
            for spec, outcome in stream:
                keeper.record(spec, outcome)
                outcomes[spec.name] = outcome
                left -= 1
                progress.done += outcome.status == "done"
                progress.failed += outcome.status == "failed"
                progress.running, progress.last = min(width, left), outcome
                _notify(on_progress, progress)
    except KeyboardInterrupt:
        raise _interrupted(campaign, output, keeper, [s for s, _, _ in phases]) from None
    finally:
        keeper.flush()
    return CampaignResult([outcomes[s.name] for s in campaign.runs if s.name in outcomes],
                          [s.name for s in campaign.runs if s.name not in outcomes])


def _notify(callback, progress: CampaignProgress) -> None:
    if callback is not None:
        callback(progress)
