"""The ``iterate`` artifact: written after every pass, read back to resume or report.

Layout (see docs/artifacts.md): ``reference/acceleration`` (m/s²), ``reference/displacement``
(m); ``impedance/initial/*`` and ``impedance/current/*`` (frequency, H, H_inv_raw, H_inv,
coherence, weight); ``iterations/NN/drive`` (m) and ``iterations/NN/response/<channel>``; root
attributes ``parameters``, ``source``, ``conditioning``, ``iterations`` (one entry per pass with
its metrics, ``complete``, ``frames_done``), ``final_metrics`` (the last pass's),
``best_pass``, ``verdict``, ``acceptance`` and ``noise_context`` (docs/acceptance.md). A pass
cut short is stored with ``complete = false`` and the artifact's ``status`` is ``incomplete``
with the reason.

A staged run (``--levels``, :mod:`shaketest.chain.levels`) is schema version 2: each entry of
``iterations`` also has its ``level`` (fraction), the root attribute ``levels`` lists the levels
in order (``level``, ``final``, ``passes``, ``done``, ``best_pass``, ``stop_reason``) and
``parameters["levels"]`` the staging asked for; ``best_pass`` and ``verdict`` judge the highest
level played. A run on a yielding specimen keeps the specimen as the last complete pass left
it in ``specimen_state`` (docs/theory.md §8.6), what ``--resume`` carries on from.

An interrupted run of either chain continues from its last complete pass: :func:`resume_run`
reads an ``iterate`` artifact back, :func:`resume_mimo_run` an ``iterate-mimo`` one (its
modules imported when a multi-axis run resumes).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..artifacts import Artifact, read_artifact
from ..backends.interface import REQUIRED_CHANNELS, Response
from ..defaults import BACKEND
from ..errors import ArtifactError, InputError
from ..signals.trace import Trace
from .identify import Impedance
from .impedance_artifact import (
    add_impedance_group,
    checked_matrix_impedance,
    read_frf_group,
    read_impedance_group,
)
from .iterate import IterateConfig, Iteration, IterationRun, iteration_metrics
from .stopped import finite_part

#: the reason stored while the pretest is identified but no pass has been played
NOT_STARTED = "pretest identified; no pass played yet"
#: parameters that must agree between a run and the command that resumes it
RESUME_KEYS = ("record", "pga_g", "band", "controller", "plant", "seed", "config", "levels")
#: the schema version of a staged run's artifact (:data:`shaketest.artifacts.READABLE_VERSIONS`)
STAGED_SCHEMA = 2
#: key of ``source`` holding the backend's declared acceleration noise, m/s² RMS
NOISE_KEY = "acceleration_noise_m_per_s2"


def backend_kind(spec: str) -> str:
    """``sim``, ``rig`` or ``files``: a resumed run may reach the same kind of table at
    another address (a rig restarted on another port), never another kind."""
    return spec.split(":", 1)[0] if spec else spec


def iterate_artifact(run: IterationRun, initial: Impedance, parameters: dict, source: dict,
                     conditioning: dict, reason: str | None = None,
                     previous=None) -> Artifact:
    """Snapshot of ``run``: complete when every requested pass is, else incomplete.

    A complete pass whose channels are in the artifact file ``previous`` (``Iteration.stored``,
    :mod:`shaketest.chain.iterate_stream`) is copied from there rather than from memory.
    """
    status, attrs = run_attrs(run, parameters, source, conditioning, reason)
    art = Artifact("iterate", status=status,
                   schema_version=None if run.staging is None else STAGED_SCHEMA)
    art.add_trace("reference/acceleration", run.reference)
    art.add_trace("reference/displacement", run.reference_displacement)
    add_impedance_group(art, "impedance/initial", initial)
    add_impedance_group(art, "impedance/current", run.impedance)
    for it in run.iterations:
        key = f"iterations/{it.index:02d}"
        if it.stored and it.complete and previous is not None:
            art.copies[key] = (previous, key)
            continue
        response, drive = it.response, it.drive
        if not it.complete:  # cut short: keep the finite measured samples only
            response = finite_part(response)
            drive = drive.with_data(drive.data[:response.npts])
        art.add_trace(f"{key}/drive", drive)
        for name, data in response.channels.items():
            art.add(f"{key}/response/{name}", data, response.units[name])
    art.attrs.update(attrs)
    return art


def run_attrs(run: IterationRun, parameters: dict, source: dict, conditioning: dict,
              reason: str | None = None) -> tuple[str, dict]:
    """The status and root attributes of ``run``'s artifact (see the module docstring)."""
    stop = run.stop_reason
    done = stop is not None and reason is None
    entries = [{"index": it.index, "complete": it.complete, "frames_done": it.frames_done,
                "n_frames": it.n_frames, "metrics": it.metrics.as_dict() if it.metrics else None}
               for it in run.iterations]
    for entry, it in zip(entries, run.iterations, strict=True):
        if it.correction is not None:  # written only when it ran: earlier artifacts unchanged
            entry["online_correction"] = it.correction.summary()
        if run.staging is not None:  # likewise only for a staged run (schema 2)
            entry["level"] = float(it.level)
    if run.staging is not None:
        from .levels import level_summary

    attrs = dict(parameters=parameters, source=source, conditioning=conditioning,
                 iterations=entries)
    if run.staging is not None:
        attrs["levels"] = level_summary(run)
    if run.specimen_state is not None:
        attrs["specimen_state"] = run.specimen_state
    if run.completed:
        attrs["final_metrics"] = run.completed[-1].metrics.as_dict()
        attrs.update(verdict_attrs(run))
    if stop is not None:
        attrs["stop_reason"] = stop
    if not done:
        attrs["incomplete_reason"] = reason or "interrupted"
    return ("complete" if done else "incomplete"), attrs


def verdict_attrs(run: IterationRun) -> dict:
    """``best_pass``, its ``verdict`` (with the warnings of criteria that worsen pass after
    pass), the ``acceptance`` specification it was judged on and the ``noise_context`` of its
    floors (docs/acceptance.md)."""
    from ..signals.criteria import best_index, resolve_spec, worsening

    done = run.judged
    verdicts = run.verdicts()
    i = best_index(verdicts, [it.metrics.bands.inband_rms_error for it in done])
    best = verdicts[i]
    best.warnings = worsening(verdicts)
    out = {"best_pass": done[i].index, "verdict": best.as_dict(),
           "acceptance": resolve_spec(run.acceptance or {}),
           "noise_context": run.noise_context.as_dict()}
    if run.measured_floor is not None:
        out["noise_floor_measured"] = run.measured_floor
    return out


def unidentified_artifact(reference: Trace, reference_displacement: Trace, parameters: dict,
                          source: dict, conditioning: dict) -> Artifact:
    """The run as it stands when its pretest stopped: the reference only (not resumable)."""
    art = Artifact("iterate", status="incomplete")
    art.add_trace("reference/acceleration", reference)
    art.add_trace("reference/displacement", reference_displacement)
    art.attrs.update(parameters=parameters, source=source, conditioning=conditioning,
                     iterations=[])
    return art


def resume_run(path, parameters: dict) -> tuple[IterationRun, Impedance, dict]:
    """The complete passes of an earlier run, checked to be the same test.

    Returns the run (incomplete passes dropped; the stored conditioning summary in
    ``run.reference.meta["conditioning"]``), the initial impedance and the stored source.

    Raises
    ------
    InputError
        If the file is from another record, level, controller, plant or configuration.
    """
    art = read_artifact(path, "iterate", allow_incomplete=True)
    stored = dict(art.attrs.get("parameters", {}))
    if isinstance(stored.get("config"), dict):  # options added since default as before
        stored["config"] = {**IterateConfig().as_dict(), **stored["config"]}
    for key in RESUME_KEYS:
        if stored.get(key) != parameters.get(key):
            raise InputError(f"{path}: resume file has {key} = {stored.get(key)!r} but this "
                             f"command asks for {parameters.get(key)!r}; resume with the same "
                             f"options or start a new --output")
    old, new = backend_kind(stored.get("backend", "")), backend_kind(parameters["backend"])
    if old != new:
        raise InputError(f"{path}: resume file was measured on a '{old}' backend, this command "
                         f"uses '{new}'; resume on the same kind of table")
    if not art.has("impedance/initial/frequency"):
        raise InputError(f"{path}: the run stopped before its pretest was identified "
                         f"({art.attrs.get('incomplete_reason', 'interrupted')}); start it "
                         "again without --resume")
    cfg = stored["config"]
    config = IterateConfig(**{**cfg, "band": tuple(cfg["band"])})
    source = art.attrs.get("source", {})
    run = IterationRun(art.trace("reference/acceleration", "reference"),
                       art.trace("reference/displacement", "reference displacement"),
                       read_impedance_group(art, "impedance/current"), config,
                       acceleration_noise=float(source.get(NOISE_KEY, 0.0)))
    run.reference.meta["conditioning"] = art.attrs.get("conditioning", {})
    from .levels import Staging

    run.staging = Staging.of(stored.get("levels"))
    run.specimen_state = art.attrs.get("specimen_state")
    for entry in art.attrs.get("iterations", []):
        if not entry["complete"]:
            continue
        key = f"iterations/{entry['index']:02d}"
        names = [n for n in REQUIRED_CHANNELS if art.has(f"{key}/response/{n}")]
        resp = Response({n: art.array(f"{key}/response/{n}") for n in names}, run.reference.fs,
                        {n: art.datasets[f"{key}/response/{n}"].units for n in names})
        drive = art.trace(f"{key}/drive", "drive")
        level = float(entry.get("level", 1.0))
        run.iterations.append(Iteration(entry["index"], drive, resp,
                                        iteration_metrics(run, resp, level), entry["n_frames"],
                                        entry["n_frames"], stored=True, level=level))
    return run, read_impedance_group(art, "impedance/initial"), source


def achieved(art: Artifact, index: int | None = None) -> tuple[Trace, Trace]:
    """Achieved acceleration and displacement of pass ``index`` (default: the last complete)."""
    entries = [e for e in art.attrs.get("iterations", []) if e["complete"]]
    if not entries:
        raise ArtifactError(f"{art.path}: no complete iteration to show")
    entry = entries[-1] if index is None else next(
        (e for e in entries if e["index"] == index), None)
    if entry is None:
        raise ArtifactError(f"{art.path}: iteration {index} is not stored complete")
    key = f"iterations/{entry['index']:02d}/response"
    return art.trace(f"{key}/acceleration"), art.trace(f"{key}/displacement")


def stored_metrics(art: Artifact) -> list[dict]:
    """Per-pass metrics as stored (complete passes only)."""
    return [dict(e["metrics"], iteration=e["index"]) for e in art.attrs.get("iterations", [])
            if e["complete"] and e["metrics"]]


#: the fix a refused multi-axis resume names
SAME_OPTIONS = "resume with the same options or start a new --output"
#: the fix when a multi-axis file cannot be continued at all
START_AGAIN = "start it again without --resume"


@dataclass(frozen=True)
class StoredMetrics:
    """A complete pass's figures as its artifact stores them
    (:meth:`~shaketest.chain.mimo_metrics.PassMetrics.as_dict`): stored again unchanged, and
    enough of them to decide the next pass (:attr:`worst_inband_error`)."""

    stored: dict

    @property
    def worst_inband_error(self) -> float:
        """The largest in-band RMS error of the driven axes, fraction."""
        return max(a["inband_rms_error_fraction"] for a in self.stored["axes"].values())

    def as_dict(self) -> dict:
        return dict(self.stored)


def resume_mimo_run(path, test, info) -> tuple:
    """The multi-axis run (a :class:`~shaketest.chain.mimo_iterate.MimoRun`) stored in ``path``
    up to its last complete pass, and its ``source`` (docs/multiaxis-chain.md §5).

    The reference, the identification (H with its coherences, and H⁺ checked to be the
    regularised inverse of H), the complete passes and the diagonal baseline are read back,
    each with the metrics it was stored with; the pass playback stopped in (``partial/``) is
    dropped and played again. Passes are seeded by their number, so the resumed run ends with
    the artifact an uninterrupted one writes. Before anything is read the file is checked to
    be the same test (:func:`check_same_test`).

    ``test`` is the :class:`~shaketest.chain.earthquake.EarthquakeTest` of the command
    that resumes, ``info`` its table's :class:`~shaketest.backends.multiaxis_backend.MultiAxisInfo`.

    Raises
    ------
    InputError
        A file from another test (:func:`check_same_test`), or a run that stopped before its
        pretest was identified.
    ArtifactError
        A file that is not an ``iterate-mimo`` artifact, is corrupt, or whose H⁺ is not the
        inverse of its H.
    """
    from .mimo_iterate import MimoRun
    from .mimo_iterate_artifact import KIND

    art = read_artifact(path, KIND, allow_incomplete=True)
    check_same_test(path, art, test.parameters(), info)
    ref = art.trace("reference", "reference")
    meta = {"components": art.attrs.get("components", {}),
            "conditioning": art.attrs.get("conditioning", {})}
    run = MimoRun(ref.with_data(ref.data, meta=meta),
                  art.trace("reference_displacement", "reference displacement"),
                  stored_impedance(path, art), test.config, tuple(art.attrs["driven"]), info,
                  np.asarray(art.attrs["acceleration_noise"], dtype=float))
    if art.has("baseline/acceleration"):
        run.baseline = stored_pass(art, "baseline", 0, "diagonal", art.attrs["baseline_metrics"])
    entries = art.attrs.get("metrics") or []
    if [e["index"] for e in entries] != list(range(1, len(entries) + 1)):
        raise ArtifactError(f"{path}: stored passes {[e['index'] for e in entries]} are not "
                            f"1, 2, ...; the file was edited, {START_AGAIN}")
    for e in entries:
        metrics = {k: v for k, v in e.items() if k != "index"}
        run.passes.append(stored_pass(art, f"passes/{e['index']}", e["index"], "matrix", metrics))
    run.rotd = art.attrs.get("rotd_last_pass")
    return run, art.attrs.get("source", {})


def _normal(value):
    """``value`` as it reads back from an artifact attribute (tuples become lists)."""
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def _differences(stored: dict, asked: dict, prefix: str = ""):
    """(dotted key, stored, asked) of every value that differs, one level into dicts."""
    for key in sorted(set(stored) | set(asked)):
        old, new = stored.get(key), asked.get(key)
        if isinstance(old, dict) and isinstance(new, dict) and not prefix:
            yield from _differences(old, new, f"{key}.")
        elif old != new:
            yield f"{prefix}{key}", old, new


#: provenance keys that differ between two sessions on the same table: where its preset file
#: lies (an installation moves it), the rig's session id (new at every handshake)
SESSION_KEYS = ("plant_source", "rig_session")


def _table(provenance) -> dict | None:
    """The table's provenance but what differs between sessions on it (:data:`SESSION_KEYS`)."""
    if not isinstance(provenance, dict):
        return provenance
    return {k: v for k, v in provenance.items() if k not in SESSION_KEYS}


def check_same_test(path, art: Artifact, parameters: dict, info) -> None:
    """Refuse to continue ``art`` with a command for another test or table.

    Options the stored configuration or pretest predate are taken at their defaults. The
    table is its provenance (backend, plant, actuator, controller, seed, control rate) and DOF.

    Raises
    ------
    InputError
        Naming the file, the first key that differs, both values and the fix; or the run
        stopped before its pretest was identified.
    """
    from .pretest import PretestConfig

    stored = _normal(art.attrs.get("parameters") or {})
    for key, cls in (("config", IterateConfig), ("pretest", PretestConfig)):
        if isinstance(stored.get(key), dict):
            stored[key] = {**_normal(cls().as_dict()), **stored[key]}
    table = {"backend": BACKEND, **stored,  # a simulated run stores no backend
             "table": _table((art.attrs.get("source") or {}).get("backend")),
             "dofs": art.attrs.get("dofs")}
    asked = _normal({"backend": BACKEND, **parameters, "table": _table(info.provenance),
                     "dofs": list(info.dofs)})
    for key, old, new in _differences(table, asked):
        raise InputError(f"{path}: resume file has {key} = {old!r} but this command asks for "
                         f"{new!r}; {SAME_OPTIONS}")
    if not art.has("impedance/frequency"):
        reason = art.attrs.get("incomplete_reason", "interrupted")
        raise InputError(f"{path}: the run stopped before its pretest was identified "
                         f"({reason}); {START_AGAIN}")


def stored_impedance(path, art: Artifact):
    """The run's :class:`~shaketest.chain.identify.MimoImpedance`, H⁺ checked against H
    (:func:`~shaketest.chain.impedance_artifact.checked_matrix_impedance`)."""
    frf = read_frf_group(art, "impedance")
    try:
        band = (float(art.attrs["band"][0]), float(art.attrs["band"][1]))
        cmin, kmax = float(art.attrs["coherence_min"]), float(art.attrs["condition_max"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{path}: root attribute {exc} is missing or malformed (written "
                         f"before multi-axis runs could be resumed?); {START_AGAIN}") from None
    return checked_matrix_impedance(path, frf, art.array("impedance/H_inv"), band, cmin,
                                    kmax, float(art.attrs["fs"]), fix=START_AGAIN)


def stored_pass(art: Artifact, key: str, index: int, compensation: str,
                metrics: dict):
    """A complete pass read back: its series, its force fight if stored, its stored metrics."""
    from ..backends.multiaxis_sim import MultiAxisResult
    from .mimo_iterate import MimoPass

    fs = float(art.attrs["fs"])
    columns, names, units = [], [], []
    if art.has(f"{key}/force_fight"):
        columns.append(art.array(f"{key}/force_fight")[:, None])
        names.append("force_fight")
        units.append(art.datasets[f"{key}/force_fight"].units)
    for stored, prefix, suffix in platen_channels(art, key):  # the platen sensors', the truth
        ds = art.datasets[stored]
        columns.append(ds.data)
        names += [f"{prefix}{c}{suffix}" for c in ds.attrs["channels"]]
        units += list(ds.attrs["channel_units"])
    result = MultiAxisResult(np.column_stack(columns) if columns else np.zeros((0, 0)),
                             tuple(names), tuple(units), fs)
    return MimoPass(index, compensation, art.trace(f"{key}/drive", "drive"),
                    art.trace(f"{key}/acceleration", "acceleration"),
                    art.trace(f"{key}/displacement", "displacement"), result,
                    StoredMetrics(metrics))


def platen_channels(art: Artifact, key: str) -> list[tuple[str, str, str]]:
    """The stored platen-sensor datasets of a pass, each with the prefix and suffix that make
    its channels the result's names again (``sensor.ax``, ``true.x.acceleration``)."""
    out = []
    if art.has(f"{key}/platen_sensors"):
        out.append((f"{key}/platen_sensors", "sensor.", ""))
    for quantity in ("acceleration", "displacement"):
        if art.has(f"{key}/true_{quantity}"):
            out.append((f"{key}/true_{quantity}", "true.", f".{quantity}"))
    return out
