"""The sequence's bookkeeping: which steps are done, with which inputs, and whether their
artifacts are unchanged (docs/qualification-sequence.md, section 3).

``DIR/qualify.json`` holds one entry per step: the digest of its inputs (the plan's tables the
step reads and the SHA-256 of the upstream artifacts), its artifact and the artifact's SHA-256,
as campaigns verify their runs (:func:`shaketest.campaign.manifest.verified`). A step is skipped
on ``--resume`` when its entry is ``done``, its inputs digest is the same and its artifact's
digest still matches; otherwise it runs again (and so does every step after it, since their
inputs include its new digest).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from ..artifacts import file_digest
from ..errors import InputError

MANIFEST = "qualify.json"
FORMAT, VERSION = "shaketest-qualify", 1


def inputs_digest(inputs: dict) -> str:
    """SHA-256 of the inputs as canonical JSON."""
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class Steps:
    """The manifest of one output folder.

    Parameters
    ----------
    output : Path
        The sequence's folder.
    resume : bool
        Keep the steps done before (verified); without it a folder holding a manifest is
        refused, so a finished qualification is never overwritten by accident.
    """

    def __init__(self, output: Path, resume: bool):
        self.output = Path(output)
        self.path = self.output / MANIFEST
        self.ran, self.skipped = [], []
        if self.path.is_file() and not resume:
            raise InputError(f"{self.output}: holds a qualification already ({MANIFEST}); "
                             "continue it with --resume or choose another --output")
        self.data = self._load() if resume and self.path.is_file() else {
            "format": FORMAT, "version": VERSION, "steps": {}}
        self.output.mkdir(parents=True, exist_ok=True)

    def _load(self) -> dict:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"{self.path}: unreadable manifest ({exc}); move it away to "
                             "start afresh") from None
        if data.get("format") != FORMAT or data.get("version") != VERSION:
            raise InputError(f"{self.path}: not a version {VERSION} qualification manifest")
        return data

    def _write(self) -> None:
        tmp = self.path.with_name(f".{self.path.name}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps(self.data, indent=1, sort_keys=True), encoding="utf-8")
        os.replace(tmp, self.path)

    def artifact(self, name: str) -> Path:
        return self.output / self.data["steps"].get(name, {}).get("artifact", name)

    def done(self, name: str, inputs: dict) -> dict | None:
        """The step's entry if it is done with these inputs and its artifact is unchanged."""
        entry = self.data["steps"].get(name)
        if not entry or entry.get("status") != "done" or \
                entry.get("inputs") != inputs_digest(inputs):
            return None
        path = self.output / entry["artifact"]
        if not path.is_file() or file_digest(path) != entry.get("sha256"):
            return None
        self.skipped.append(name)
        return entry

    def started_with(self, name: str, inputs: dict) -> bool:
        """Whether the step was started (and not finished) with these same inputs."""
        entry = self.data["steps"].get(name)
        return bool(entry and entry.get("status") == "started"
                    and entry.get("inputs") == inputs_digest(inputs))

    def start(self, name: str, inputs: dict, artifact: str) -> Path:
        """Record that the step runs now; returns its artifact's path."""
        self.data["steps"][name] = {"status": "started", "inputs": inputs_digest(inputs),
                                    "artifact": artifact}
        self._write()
        return self.output / artifact

    def finish(self, name: str, summary: dict | None = None) -> dict:
        """Record the step done with its artifact's digest (and a JSON summary)."""
        entry = self.data["steps"][name]
        entry.update(status="done", sha256=file_digest(self.output / entry["artifact"]),
                     summary=summary or {})
        self._write()
        self.ran.append(name)
        return entry

    def digest(self, name: str) -> str:
        """The recorded SHA-256 of a finished step's artifact."""
        return self.data["steps"][name]["sha256"]
