"""A campaign folder's bookkeeping: ``manifest.json`` (every finished run's parameters,
artifact SHA-256, wall, CPU and table time, host) and ``runs/<name>.error.json`` for a failed run.

Only the campaign's own process writes them (:mod:`shaketest.campaign.runner`); a run counts
as finished when its entry exists, its artifact still has the recorded SHA-256 and reads back
complete (:func:`verified`).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import time
from pathlib import Path

from ..errors import InputError, ShaketestError
from .plan import RunSpec
from .run import RunOutcome, artifact_path, error_path, outcome_path

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "shaketest-campaign-manifest"
MANIFEST_VERSION = 1
#: the manifest is written at most this often, s, and ...
MANIFEST_MIN_INTERVAL_S = 2.0
#: ... its writing takes at most this share of the campaign process's time
MANIFEST_WRITE_SHARE = 0.1


def utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def read_manifest(output) -> dict:
    """The manifest of an output folder (an empty one if there is none yet).

    Raises
    ------
    InputError
        If the file exists but is not a campaign manifest.
    """
    path = Path(output) / MANIFEST
    if not path.is_file():
        return {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "runs": {}}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: unreadable campaign manifest ({exc}); move it away to "
                         "start afresh") from None
    if data.get("format") != MANIFEST_FORMAT or data.get("version") != MANIFEST_VERSION:
        raise InputError(f"{path}: not a version {MANIFEST_VERSION} campaign manifest")
    return data


def write_manifest(output, manifest: dict) -> None:
    """Write the manifest atomically (temporary file, then rename)."""
    path = Path(output) / MANIFEST
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True), encoding="utf-8")
    os.replace(tmp, path)


def verified(spec: RunSpec, output, manifest: dict) -> bool:
    """True if the run finished before and its artifact is unchanged and complete."""
    from ..artifacts import file_digest, read_artifact

    entry = manifest["runs"].get(spec.name)
    path = artifact_path(output, spec.name)
    if not entry or not path.is_file() or file_digest(path) != entry.get("sha256"):
        return False
    from .multiaxis import ITERATE_KINDS

    try:  # its kind, version and status: the digest has vouched for its contents
        read_artifact(path, ITERATE_KINDS if spec.kind == "iterate" else spec.kind, only=())
    except ShaketestError:
        return False
    return True


def manifest_entry(spec: RunSpec, outcome: RunOutcome) -> dict:
    """The manifest's entry of a finished run."""
    return {"kind": spec.kind, "parameters": spec.parameters, "inputs": spec.inputs,
            "origin": spec.origin, "artifact": str(artifact_path(".", spec.name)),
            "sha256": outcome.sha256, "finished": utc_now(), "wall_s": outcome.wall_s,
            "simulated_s": outcome.simulated_s, "cpu_s": outcome.cpu_s, "host": outcome.host,
            "metrics": outcome.metrics}


def record_outcome(output, manifest: dict, spec: RunSpec, outcome: RunOutcome,
                   write: bool = True) -> None:
    """Bookkeeping of one outcome: manifest entry or error file. ``write`` false: the entry
    is made in ``manifest`` only, and the worker's report stays (the caller writes the
    manifest later, then removes the reports: :class:`Bookkeeper`)."""
    err = error_path(output, spec.name)
    if outcome.status == "done" and not write:
        manifest["runs"][spec.name] = manifest_entry(spec, outcome)
        err.unlink(missing_ok=True)
        return
    if outcome.status == "done":
        manifest["runs"][spec.name] = manifest_entry(spec, outcome)
        write_manifest(output, manifest)
        err.unlink(missing_ok=True)
        outcome_path(output, spec.name).unlink(missing_ok=True)  # the manifest has it now
        return
    manifest["runs"].pop(spec.name, None)
    if write:
        write_manifest(output, manifest)
    err.parent.mkdir(parents=True, exist_ok=True)
    err.write_text(json.dumps({"name": spec.name, "kind": spec.kind, "origin": spec.origin,
                               "parameters": spec.parameters, "error": outcome.error,
                               "traceback": outcome.traceback, "host": outcome.host,
                               "failed": utc_now()}, indent=1), encoding="utf-8")


class Bookkeeper:
    """Records each outcome in the manifest, and writes the manifest at most every
    :data:`MANIFEST_MIN_INTERVAL_S`, and never more than :data:`MANIFEST_WRITE_SHARE` of the
    time (a 1,000-run manifest is 3 MB of JSON, 0.2 s to write: written after every run, the
    writes would grow with the square of the runs). A run recorded but not yet written keeps
    its worker's report (``<name>.outcome.json``), from which the next campaign adopts it if
    this one is killed; :meth:`flush` writes the manifest and then removes the reports."""

    def __init__(self, output, manifest: dict):
        self.output, self.manifest = output, manifest
        self.reported: list[str] = []
        self.next_write = 0.0

    def record(self, spec: RunSpec, outcome: RunOutcome) -> None:
        record_outcome(self.output, self.manifest, spec, outcome, write=False)
        if outcome.status == "done":
            self.reported.append(spec.name)
        if time.monotonic() >= self.next_write:
            self.flush()

    def flush(self) -> None:
        t0 = time.monotonic()
        write_manifest(self.output, self.manifest)
        took = time.monotonic() - t0
        for name in self.reported:
            outcome_path(self.output, name).unlink(missing_ok=True)
        self.reported.clear()
        self.next_write = time.monotonic() + max(MANIFEST_MIN_INTERVAL_S,
                                                 took / MANIFEST_WRITE_SHARE)
