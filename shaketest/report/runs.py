"""The artifacts a report shows, read and checked before anything is drawn or written.

Every artifact is read with :func:`shaketest.artifacts.read_artifact` (which refuses missing,
truncated, foreign and NaN-holding files) and then checked for the fields the report uses, so
a bad input is refused with one line before the output directory is touched.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..artifacts import Artifact, read_artifact
from ..errors import ArtifactError
from .axes import is_multichannel

#: kinds shown by :mod:`.other_kinds` (results, a table, figures; no PASS/FAIL of their own)
OTHER_KINDS = ("sweep", "beat", "friction", "play")
#: root attributes each kind must have, and datasets (checked before anything is drawn)
REQUIRED_OTHER = {
    "sweep": (("parameters", "fs", "metrics"), ("cycles/frequency", "cycles/amplitude",
                                                 "cycles/command_amplitude", "cycles/thd")),
    "beat": (("parameters", "fs", "metrics"), ("command/acceleration",
                                                "response/acceleration")),
    "friction": (("parameters", "fs", "model"), ("stribeck/velocity", "stribeck/force")),
    "play": (("parameters", "fs"), ("drive", "response/acceleration",
                                    "response/displacement")),
}


def describe_other(art, p: dict, ctrl: str, plant: str) -> tuple[str, str]:
    """(short label, title) of a run of one of :data:`OTHER_KINDS`."""
    if art.kind == "sweep":
        return (f"sweep · {ctrl}", f"sine sweep {p.get('f_start_hz', '?')}–"
                f"{p.get('f_stop_hz', '?')} Hz, {p.get('amplitude_g', '?')} g, "
                f"{p.get('rate_oct_per_min', '?')} oct/min — {ctrl} on {plant}")
    if art.kind == "beat":
        return (f"beat · {ctrl}", f"sine-beat {p.get('freq_hz', '?')} Hz, "
                f"{p.get('cycles', '?')} cycles × {p.get('beats', '?')}, "
                f"{p.get('amplitude_g', '?')} g — {ctrl} on {plant}")
    if art.kind == "friction":
        return f"friction · {ctrl}", f"friction identification — {ctrl} on {plant}"
    return (f"play · {ctrl}", f"drive {p.get('file', '?')} played — {ctrl} on {plant}")


#: artifact kinds the report can show, in the order their sections appear
REPORTABLE = ("iterate", "iterate-mimo", "sine", "impedance", "pretest", *OTHER_KINDS)

#: fields each kind must have: (root attributes, datasets)
REQUIRED = {
    "iterate": (("parameters", "iterations", "fs"),
                ("reference/acceleration", "reference/displacement",
                 "impedance/initial/frequency", "impedance/current/frequency")),
    "sine": (("parameters", "window", "metrics", "fs"),
             ("drive", "response/acceleration", "response/displacement")),
    "impedance": (("band",), ("frequency", "H", "coherence")),
    "pretest": (("parameters", "fs"), ("drive", "response/acceleration")),
    **REQUIRED_OTHER,
}
#: fields of the multi-channel kinds (docs/artifacts.md; :mod:`.axes`)
REQUIRED_AXES = {
    "iterate-mimo": (("dofs", "driven", "metrics", "fs"), ("reference",)),
    "impedance": (("band", "coherence_min", "condition_max"), ("frequency", "H", "coherence")),
}


@dataclass
class Run:
    """One artifact in the report.

    Parameters
    ----------
    path : Path
    art : Artifact
    label : str
        Short name, unique within the report (legend entries and table columns).
    title : str
        What the run is: record or sine, level, controller, plant.
    """

    path: Path
    art: Artifact
    label: str
    title: str
    #: the pass the report shows and judges (an iterate run's best; None: the last)
    shown_pass: int | None = None

    @property
    def kind(self) -> str:
        return self.art.kind

    @property
    def parameters(self) -> dict:
        return self.art.attrs.get("parameters") or {}

    @property
    def group(self) -> str:
        """The kind, with ``-axes`` for a multi-channel run (shown and tabulated apart); a
        multi-axis iterate run (``iterate-mimo``) is ``iterate-axes``; a run an interlock
        stopped before anything complete was measured is ``tripped``."""
        if stopped_empty(self.art):
            return "tripped"
        if not is_multichannel(self.art):
            return self.kind
        return "iterate-axes" if self.kind == "iterate-mimo" else f"{self.kind}-axes"

    @property
    def controller(self) -> str:
        p = self.parameters
        src = self.art.attrs.get("source") or {}
        return str(p.get("controller") or (src.get("provenance") or {}).get("controller")
                   or src.get("controller") or "?")


def load_run(path) -> Artifact:
    """Read one artifact the report can show.

    Raises
    ------
    ArtifactError
        Missing, corrupt, of a kind the report does not show, incomplete (except an iterate
        run with at least one complete pass) or lacking a field the report needs.
    """
    path = Path(path)
    art = read_artifact(path, allow_incomplete=True)
    if art.kind not in REPORTABLE:
        raise ArtifactError(f"{path}: is a '{art.kind}' artifact; `shaketest report` shows "
                            f"{', '.join(REPORTABLE)} artifacts")
    if stopped_empty(art):  # what tripped is the finding: nothing else to check
        return art
    attrs, datasets = (REQUIRED_AXES if is_multichannel(art) else REQUIRED)[art.kind]
    for name in attrs:
        if name not in art.attrs:
            raise ArtifactError(f"{path}: root attribute '{name}' is missing; re-make the "
                                f"{art.kind} artifact with a current shaketest")
    for key in datasets:
        art.array(key)
    if art.status != "complete":
        done = [e for e in art.attrs.get("iterations") or [] if e.get("complete")]
        done += art.attrs.get("metrics") or [] if art.kind == "iterate-mimo" else []
        if art.kind not in ("iterate", "iterate-mimo") or not done:
            reason = art.attrs.get("incomplete_reason", "interrupted")
            raise ArtifactError(f"{path}: artifact is incomplete ({reason}) and has nothing "
                                "complete to show; re-run or --resume it")
    return art


def stopped_empty(art: Artifact) -> bool:
    """An interlock stopped the run before any pass (or the test) was measured complete: the
    report shows what tripped, when and how the table came to rest (:mod:`.trips`)."""
    if art.status == "complete" or not art.attrs.get("interlock_trip"):
        return False
    if art.kind == "iterate":
        return not any(e.get("complete") for e in art.attrs.get("iterations") or [])
    return art.kind in ("sine", "pretest")


def describe(art: Artifact) -> tuple[str, str]:
    """(short label, title) of an artifact from its parameters."""
    p = art.attrs.get("parameters") or {}
    src = art.attrs.get("source") or {}
    ctrl = p.get("controller") or (src.get("provenance") or {}).get("controller", "?")
    plant = p.get("plant") or (src.get("provenance") or {}).get("plant", "?")
    if art.kind in ("iterate", "iterate-mimo"):
        pga = p.get("pga_g")
        level = f" {pga:g} g" if isinstance(pga, (int, float)) else " (record's own peak)"
        return (f"{p.get('record', '?')} · {ctrl}",
                f"{p.get('record', '?')}{level} — {ctrl} on {plant}")
    if art.kind == "sine":
        what = f"sine {_num(p.get('freq_hz'))} Hz {_num(p.get('amplitude_g'))} g"
        return f"sine · {ctrl}", f"{what} — {ctrl} on {plant}"
    if art.kind in OTHER_KINDS:
        return describe_other(art, p, ctrl, plant)
    band = art.attrs.get("band") or p.get("band") or ["?", "?"]
    name = "impedance" if art.kind == "impedance" else "pretest"
    return (f"{name} · {ctrl}",
            f"{name} {_num(band[0])}–{_num(band[1])} Hz — {ctrl} on {plant}")


def _num(x) -> str:
    """A number as compact text (``?`` when it is not one)."""
    return f"{x:g}" if isinstance(x, (int, float)) else "?"


def load_runs(paths) -> list[Run]:
    """Read every artifact (see :func:`load_run`) and give each a unique label.

    Raises
    ------
    ArtifactError
        On the first artifact that cannot be shown, or when no artifact is given.
    """
    if not paths:
        raise ArtifactError("no artifact given; pass one or more .h5 files to `shaketest "
                            "report`")
    runs = []
    for p in paths:
        art = load_run(p)
        label, title = describe(art)
        runs.append(Run(Path(p), art, label, title))
    _unique_labels(runs)
    return runs


def _unique_labels(runs: list[Run]) -> None:
    """Append the file stem to labels that would otherwise repeat."""
    seen: dict[str, int] = {}
    for r in runs:
        seen[r.label] = seen.get(r.label, 0) + 1
    for r in runs:
        if seen[r.label] > 1:
            r.label = f"{r.label} ({r.path.stem})"
    final = [r.label for r in runs]
    for i, r in enumerate(runs):
        if final.count(r.label) > 1:
            r.label = f"{r.label} #{i + 1}"
