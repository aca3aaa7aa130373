"""The ``iterate-mimo`` artifact: a multi-axis iterative test (docs/multiaxis-chain.md §5).

Datasets (n × DOF, with channel names and units, :meth:`Artifact.add_trace`): ``reference``,
``reference_displacement``; per pass ``passes/<k>/drive``, ``acceleration``, ``displacement``
and, on an over-actuated table, ``force_fight`` (N); on a table with platen sensors
``platen_sensors`` and, from a simulator, ``true_acceleration``/``true_displacement`` labelled
truth (:func:`platen_datasets`); ``baseline/...`` likewise for the
diagonal-only pass. ``impedance/...`` holds the identified H (f × out × in), its coherences and
condition number (:func:`shaketest.chain.impedance_artifact.add_frf_group`) and ``impedance/H_inv``
the regularised H⁺ (f × in × out), with the thresholds ``coherence_min`` and ``condition_max``
it was made with as root attributes. Attributes: the DOF, the driven axes, the components and
their conditioning, the declared acceleration noise per DOF (``acceleration_noise``, m/s²), the
configuration, the table's provenance and each complete pass's metrics (``metrics``, one entry
with ``index`` per pass under ``passes/``).

A run that playback stopped (a failure, an interlock trip, Ctrl-C) is ``incomplete`` with the
reason (and the trip: :func:`shaketest.chain.stopped.mark_stopped`); the pass it stopped in is
kept as far as it was measured under ``partial/`` (drive, acceleration, displacement), described
by the root attribute ``partial_pass`` (``index``, 0 for the baseline; ``compensation``;
``frames_done`` of ``n_frames``; ``samples``). It is no complete pass: it has no entry in
``metrics`` and readers of passes never see it. ``--resume`` drops it and plays it again
(:func:`shaketest.chain.iterate_artifact.resume_mimo_run`). A pass being measured is there
too, in the artifact's temporary file, frame by frame
(:class:`shaketest.chain.iterate_stream.MimoPassStream`).
"""

from __future__ import annotations

import numpy as np

from ..artifacts import Artifact, Dataset, read_artifact, trace_dataset
from .impedance_artifact import add_frf_group, read_frf_group

KIND = "iterate-mimo"
#: a platen sensor's channel in a backend's result (``sensor.<name>``)
SENSOR_PREFIX = "sensor."
#: the group of the pass playback stopped in (never under ``passes/`` or ``baseline/``)
PARTIAL = "partial"
#: the reason of a run stored between two passes
MORE_PASSES = "more passes to play"
#: the reason stored while the pretest is identified but no pass has been played
NOT_STARTED = "pretest identified; no pass played yet"


def in_progress(index: int) -> str:
    """The reason stored while pass ``index`` (0: the baseline) is being measured."""
    return "baseline pass in progress" if index == 0 else f"pass {index} in progress"


def pass_datasets(p) -> dict[str, Dataset]:
    """The datasets of a pass (a :class:`~shaketest.chain.mimo_iterate.MimoPass`, or a frame of
    one) by their name in its group: drive, acceleration, displacement, and force_fight where
    the table measures one."""
    out = {"drive": trace_dataset(p.drive), "acceleration": trace_dataset(p.acceleration),
           "displacement": trace_dataset(p.displacement)}
    if "force_fight" in p.result.names:
        out["force_fight"] = Dataset(np.asarray(p.result["force_fight"]), "N")
    out.update(platen_datasets(p.result, p.acceleration.channels))
    return out


def platen_datasets(result, dofs) -> dict[str, Dataset]:
    """On a table with platen sensors (docs/multiaxis.md §10): ``platen_sensors`` (n × sensors,
    each sensor's raw reading, its ``channels``, ``channel_units``) and, where the backend is a
    simulator, ``true_acceleration`` and ``true_displacement`` (n × DOF), the platen's true
    motion, labelled ``truth`` (for checking the sensors only; the chain never reads it)."""
    names = [n for n in result.names if n.startswith(SENSOR_PREFIX)]
    if not names:
        return {}
    out = {"platen_sensors": Dataset(
        np.column_stack([result[n] for n in names]), "per channel",
        {"channels": [n[len(SENSOR_PREFIX):] for n in names],
         "channel_units": [result.unit(n) for n in names]})}
    for quantity in ("acceleration", "displacement"):
        cols = [f"true.{d}.{quantity}" for d in dofs]
        if all(c in result.names for c in cols):
            out[f"true_{quantity}"] = Dataset(
                np.column_stack([result[c] for c in cols]), "per channel",
                {"channels": list(dofs), "channel_units": [result.unit(c) for c in cols],
                 "truth": "the simulator's true platen motion, for checking only"})
    return out


def _add_pass(art: Artifact, prefix: str, p) -> None:
    for name, ds in pass_datasets(p).items():
        art.datasets[f"{prefix}/{name}"] = ds


def mimo_iterate_artifact(run, parameters: dict, source: dict,
                          reason: str | None = None) -> Artifact:
    """The artifact of ``run`` (a :class:`~shaketest.chain.mimo_iterate.MimoRun`) so far.

    It is ``complete`` once the run has stopped iterating (``run.stop_reason``) and no
    ``reason`` is given; before that ``incomplete``, with ``reason`` or "more passes to play".
    """
    art = Artifact(KIND)
    art.attrs["fs"] = float(run.reference.fs)
    art.add_trace("reference", run.reference)
    art.add_trace("reference_displacement", run.reference_displacement)
    if run.impedance is not None:
        _add_impedance(art, run.impedance)
    if run.baseline is not None:
        _add_pass(art, "baseline", run.baseline)
    for p in run.passes:
        _add_pass(art, f"passes/{p.index}", p)
    if run.partial is not None:
        _add_pass(art, PARTIAL, run.partial)
    band = run.config.band if run.impedance is None else run.impedance.band
    art.attrs.update(
        dofs=list(run.dofs), driven=list(run.driven), parameters=parameters, source=source,
        components=run.reference.meta.get("components", {}),
        conditioning=run.reference.meta.get("conditioning", {}),
        metrics=[dict(p.metrics.as_dict(), index=p.index) for p in run.passes],
        baseline_metrics=None if run.baseline is None else run.baseline.metrics.as_dict(),
        stop_reason=run.stop_reason or "", band=list(band),
        acceleration_noise=np.broadcast_to(run.acceleration_noise, (len(run.dofs),)).tolist(),
        rotd_last_pass=run.rotd, partial_pass=_partial_entry(run.partial))
    if reason is not None or run.stop_reason is None:
        art.status = "incomplete"
        art.attrs["incomplete_reason"] = reason or MORE_PASSES
    return art


def _add_impedance(art: Artifact, mimp) -> None:
    """H with its coherences, H⁺, and the thresholds λ(f) was chosen by (to check H⁺ again)."""
    add_frf_group(art, "impedance", mimp.frf)
    art.add("impedance/H_inv", mimp.inverse.H, "input_units[i]/output_units[o]")
    art.attrs.update(coherence_min=float(mimp.coherence_min),
                     condition_max=float(mimp.condition_max))


def _partial_entry(p) -> dict | None:
    """Which pass ``partial/`` holds and how much of it: None when no pass was cut short."""
    if p is None:
        return None
    return {"index": p.index, "compensation": p.compensation, "frames_done": p.frames_done,
            "n_frames": p.n_frames, "samples": int(p.drive.npts)}


def read_mimo_iterate(path) -> Artifact:
    """The artifact, with its impedance's FRF readable (:func:`read_frf_group`)."""
    art = read_artifact(path, KIND)
    read_frf_group(art, "impedance")
    return art
