"""Continue an interrupted multi-axis run from its last complete pass (docs/multiaxis-chain.md §5).

:func:`resume_mimo_run` reads an ``iterate-mimo`` artifact back into a
:class:`~shaketest.chain.mimo_iterate.MimoRun`: the reference, the identification (H with its
coherences, and H⁺ checked to be the regularised inverse of H, as
:func:`shaketest.chain.impedance_artifact.read_mimo_impedance` checks an impedance file), the
complete passes and the diagonal baseline, each with the metrics it was stored with. The pass
playback stopped in (``partial/``) is dropped: the run plays it again. Passes are seeded by
their number (:func:`shaketest.chain.mimo_earthquake.run_mimo_earthquake_test`), so the resumed
run ends with the artifact an uninterrupted one writes.

Before anything is read into the run, the file is checked to be the same test: every parameter
(record, level, plant, controller, seed, components, axes, configuration, pretest), the table's
provenance and its DOF; a mismatch is refused in one line naming the file, the key and the fix.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..artifacts import Artifact, read_artifact
from ..backends.multiaxis_sim import MultiAxisResult
from ..errors import ArtifactError, InputError
from .impedance_artifact import checked_matrix_impedance, read_frf_group
from .iterate import IterateConfig
from .mimo_iterate import MimoPass, MimoRun
from .mimo_iterate_artifact import KIND
from .pretest import PretestConfig

#: the fix a refused resume names
SAME_OPTIONS = "resume with the same options or start a new --output"
#: the fix when the file cannot be continued at all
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


def resume_mimo_run(path, test, info) -> tuple[MimoRun, dict]:
    """The run stored in ``path`` up to its last complete pass, and its ``source``.

    ``test`` is the :class:`~shaketest.chain.mimo_earthquake.MimoEarthquakeTest` of the command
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


def _table(provenance) -> dict | None:
    """The table's provenance but where its preset file lies (an installation moves it)."""
    if not isinstance(provenance, dict):
        return provenance
    return {k: v for k, v in provenance.items() if k != "plant_source"}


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
    stored = _normal(art.attrs.get("parameters") or {})
    for key, cls in (("config", IterateConfig), ("pretest", PretestConfig)):
        if isinstance(stored.get(key), dict):
            stored[key] = {**_normal(cls().as_dict()), **stored[key]}
    table = {**stored, "table": _table((art.attrs.get("source") or {}).get("backend")),
             "dofs": art.attrs.get("dofs")}
    asked = _normal({**parameters, "table": _table(info.provenance), "dofs": list(info.dofs)})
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
                metrics: dict) -> MimoPass:
    """A complete pass read back: its series, its force fight if stored, its stored metrics."""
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
