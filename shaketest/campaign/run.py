"""One campaign run, as a worker executes it: pure function of the run and the output folder.

:func:`execute_run` is what the process pool or the Dask workers call. It never raises for a
failed run: the error comes back in the :class:`RunOutcome`, and the campaign records it. It
writes only the run's own files under ``<output>/runs/``: the artifact ``<name>.h5``, when the
plant differs from its preset ``<name>.plant.toml``, and once the artifact is complete its report
``<name>.outcome.json`` (what the campaign records in its manifest). A Ctrl-C is not a failed
run: it is raised again, to stop the campaign.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import in_cause_chain
from .plan import RunSpec

RUNS_DIR = "runs"


@dataclass
class RunOutcome:
    """How one run ended.

    Parameters
    ----------
    name : str
    status : {"done", "failed", "skipped"}
        ``skipped``: its artifact was already complete and verified.
    wall_s : float
        Wall time of the run, s.
    cpu_s : float
        CPU time of the process that ran it, over the run, s (on a loaded machine the wall
        time says little of a run's cost; this does).
    simulated_s : float
        Table time played (pretest and every pass, or the sine), s.
    sha256 : str or None
        Digest of the artifact as written.
    error : str or None
        ``ExceptionType: message`` of a failed run.
    traceback : str or None
    host : str
        ``hostname:pid`` of the process that ran it.
    metrics : dict
        Final metrics (iterate: last pass; sine: distortion figures).
    """

    name: str
    status: str
    wall_s: float = 0.0
    simulated_s: float = 0.0
    sha256: str | None = None
    error: str | None = None
    traceback: str | None = None
    host: str = ""
    metrics: dict = field(default_factory=dict)
    cpu_s: float = 0.0

    def as_dict(self) -> dict:
        return asdict(self)


def artifact_path(output, name: str) -> Path:
    return Path(output) / RUNS_DIR / f"{name}.h5"


def outcome_path(output, name: str) -> Path:
    """The worker's report of a finished run, for the campaign to record if the answer itself
    never reached it (the campaign was interrupted, or the worker stopped, in between)."""
    return Path(output) / RUNS_DIR / f"{name}.outcome.json"


def write_outcome(output, outcome: RunOutcome) -> None:
    """:func:`outcome_path` written atomically (temporary file, then rename)."""
    import json

    path = outcome_path(output, outcome.name)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(outcome.as_dict()), encoding="utf-8")
    os.replace(tmp, path)


def read_outcome(output, name: str) -> RunOutcome | None:
    """The report :func:`write_outcome` left for run ``name``, or None."""
    import json

    try:
        data = json.loads(outcome_path(output, name).read_text(encoding="utf-8"))
        return RunOutcome(**data)
    except (OSError, ValueError, TypeError):
        return None


def _interrupt_behind(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was caused by, a Ctrl-C (playback turns one into an error)."""
    return in_cause_chain(exc, KeyboardInterrupt) is not None


def error_path(output, name: str) -> Path:
    return Path(output) / RUNS_DIR / f"{name}.error.json"


def plant_path(output, name: str) -> Path:
    return Path(output) / RUNS_DIR / f"{name}.plant.toml"


def run_plant(spec: RunSpec, output) -> str:
    """The plant the run uses: its preset, or a derived preset written next to the artifact."""
    if not spec.plant_overrides:
        return spec.plant_base
    from .inputs import derived_preset_text

    path = plant_path(output, spec.name)
    text = derived_preset_text(spec.plant_base, spec.plant_overrides,
                               f"plant of campaign run {spec.name} (made by shaketest campaign)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return str(path.resolve())


def _run_sine(spec: RunSpec, plant: str, path: Path) -> tuple[dict, float]:
    from ..artifacts import write_artifact
    from ..backends import make_backend
    from ..chain.sine import SineSpec, run_sine, sine_artifact
    from ..signals.units import G

    p = spec.parameters
    table = make_backend(p["backend"], plant=plant, controller=p["controller"], seed=p["seed"],
                         single_axis=True)
    with table:
        result = run_sine(table, SineSpec(p["freq_hz"], p["amplitude_g"] * G))
    params = {**p, "plant_file": plant, "campaign_run": spec.name}
    write_artifact(path, sine_artifact(result, table.info, params),
                   command=f"shaketest campaign run ({spec.name})")
    return result.metrics(), result.drive.duration


def _resumable(path: Path, kind: str = "iterate") -> bool:
    """True if ``path`` is an interrupted ``kind`` artifact that can be continued."""
    from ..artifacts import read_artifact
    from ..errors import ShaketestError

    try:
        return read_artifact(path, kind, allow_incomplete=True).status != "complete"
    except ShaketestError:
        return False


def _run_iterate(spec: RunSpec, plant: str, path: Path) -> tuple[dict, float]:
    from ..chain.earthquake import run_earthquake_test
    from ..errors import InputError
    from ..plant.multiaxis_preset import is_multiaxis
    from .inputs import iterate_test
    from .multiaxis import run_mimo

    if is_multiaxis(plant):  # resumed from its last complete pass, as below
        return run_mimo(spec, plant, path, _resumable(path, "iterate-mimo"))
    test = iterate_test(spec.parameters, plant=plant, record=spec.record,
                        acceptance=spec.acceptance)
    resume = _resumable(path)
    try:
        run = run_earthquake_test(test, path, resume=resume)
    except InputError:  # not the same test, or stopped before its pretest: start again
        if not resume:
            raise
        run = run_earthquake_test(test, path, resume=False)
    played = test.pretest.duration + sum(it.drive.duration for it in run.completed)
    return run.completed[-1].metrics.as_dict(), played


def _report_if_complete(spec: RunSpec, output, started: float, host: str) -> None:
    """A run stopped just after its artifact was completed (a Ctrl-C or the campaign stopping
    its workers): report it, so the campaign records it instead of running it again."""
    from ..artifacts import file_digest, read_artifact
    from ..errors import ShaketestError
    from .multiaxis import ITERATE_KINDS

    path = artifact_path(output, spec.name)
    try:
        if path.stat().st_mtime < started:
            return
        art = read_artifact(path, ITERATE_KINDS if spec.kind == "iterate" else spec.kind)
    except (OSError, ShaketestError):
        return  # not written by this run, or not complete: it runs again
    metrics = art.attrs.get("final_metrics") or art.attrs.get("metrics") or {}
    write_outcome(output, RunOutcome(spec.name, "done", 0.0, 0.0, file_digest(path),
                                     host=host, metrics=dict(metrics)))


def execute_run(spec: RunSpec, output: str) -> RunOutcome:
    """Run one campaign run and write its artifact; errors are returned, not raised.

    Parameters
    ----------
    spec : RunSpec
    output : str
        Campaign output folder (must be the same path on every worker).
    """
    t0, started, c0 = time.perf_counter(), time.time(), time.process_time()
    host = f"{socket.gethostname()}:{os.getpid()}"
    path = artifact_path(output, spec.name)
    try:
        plant = run_plant(spec, output)
        runner = _run_sine if spec.kind == "sine" else _run_iterate
        metrics, played = runner(spec, plant, path)
        from ..artifacts import file_digest

        outcome = RunOutcome(spec.name, "done", time.perf_counter() - t0, played,
                             file_digest(path), host=host, metrics=metrics,
                             cpu_s=time.process_time() - c0)
        write_outcome(output, outcome)
        return outcome
    except KeyboardInterrupt:
        _report_if_complete(spec, output, started, host)
        raise
    except Exception as exc:  # a failed run is recorded, never stops the campaign
        if _interrupt_behind(exc):  # ... but a Ctrl-C stops it, not the run
            _report_if_complete(spec, output, started, host)
            raise KeyboardInterrupt from exc
        return RunOutcome(spec.name, "failed", time.perf_counter() - t0,
                          error=f"{type(exc).__name__}: {exc}",
                          traceback=traceback.format_exc(), host=host)
