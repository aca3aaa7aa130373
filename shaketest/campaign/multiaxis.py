"""Campaign runs on a multi-axis table: the MIMO earthquake test (docs/campaigns.md, "Multi-axis
runs"; docs/multiaxis-chain.md).

An ``iterate`` run whose plant is multi-axis (:func:`shaketest.plant.multiaxis_preset.is_multiaxis`,
the decision ``shaketest iterate`` makes) runs
:func:`shaketest.chain.earthquake.run_earthquake_test` and writes an ``iterate-mimo``
artifact. Its keys ``components`` and ``axes`` are checked with the parsers of
:mod:`shaketest.chain.components`, the same ones the command line uses. An interrupted MIMO run
continues from its last complete pass
(:func:`shaketest.chain.iterate_artifact.resume_mimo_run`), as a single-axis one does.
"""

from __future__ import annotations

import dataclasses

from ..errors import ShaketestError

#: artifact kinds an ``iterate`` run may have written (single-axis, multi-axis)
ITERATE_KINDS = ("iterate", "iterate-mimo")
#: run keys that only a multi-axis plant takes
MIMO_KEYS = ("components", "axes")
#: keys that change a single-axis preset and have no meaning on a multi-axis one
SINGLE_AXIS_ONLY = ("friction_scale", "model_friction_scaled", "specimen_frequency_hz",
                    "specimen_mass_kg", "specimen_damping", "plant_overrides",
                    "specimen_yield_drift_m")


def axes_text(value) -> str | None:
    """The ``axes`` key as the command line's ``--axes`` text (``None``: every axis)."""
    return None if value in (None, "all") else ",".join(value)


def chosen_components(params: dict, record: str, dofs) -> dict[str, str]:
    """Axis -> record of a run, by :func:`shaketest.chain.components.select_components`."""
    from ..chain.components import select_components

    return select_components(record, dofs, params.get("components"),
                             axes_text(params.get("axes")))


def resolve_run(cache, params: dict, loc_of):
    """:meth:`InputCache.resolve <shaketest.campaign.inputs.InputCache.resolve>` of a run, or,
    on a multi-axis plant, its multi-axis checks; the multi-axis keys are refused elsewhere.

    Raises
    ------
    InputError
        Naming the key's line (``loc_of(key)``) of the first problem.
    """
    from ..plant.multiaxis_preset import is_multiaxis
    from .inputs import Resolved
    from .keys import run_keys

    base = cache.plant_base(params["plant"])
    if params["kind"] != "iterate" or not is_multiaxis(base):
        for key in MIMO_KEYS:
            if key in params:
                raise loc_of(key).error(
                    f"needs a multi-axis plant (biaxial, 3dof, ...), not {params['plant']}; "
                    "remove it or set plant to a multi-axis preset")
        return cache.resolve(params, loc_of)
    try:
        record, sha, _ = cache.record(params["record"])
    except ShaketestError as exc:
        raise loc_of("record").error(f"names no readable record: {exc}") from None
    inputs = resolve_multiaxis(params, base, loc_of, cache.record, run_keys())
    return Resolved(record, base, {}, {"record_sha256": sha, **inputs})


def resolve_multiaxis(params: dict, base: str, loc_of, record_of, keys: dict) -> dict:
    """Check a multi-axis run and return its input digests (records of every axis, plant).

    ``loc_of(key)`` names a key's line, ``record_of(name)`` is
    :meth:`~shaketest.campaign.inputs.InputCache.record`; ``keys`` the run keys (defaults).

    Raises
    ------
    InputError
        A single-axis plant key, a ``files:`` backend, or components/axes the table does not
        have (checked against the preset named; on a rig the run plays the table the rig
        declares).
    """
    from ..backends import parse_backend_url
    from ..plant.multiaxis_preset import load_multiaxis
    from .inputs import plant_digest

    if parse_backend_url(params["backend"], "backend").kind == "files":
        raise loc_of("backend").error("must be \"sim\" or \"rig://HOST:PORT\": a multi-axis "
                                      "plant runs on the simulator or a rig")
    for key in SINGLE_AXIS_ONLY:
        if params.get(key, keys[key].default) != keys[key].default:
            raise loc_of(key).error(f"changes a single-axis preset and cannot apply to the "
                                    f"multi-axis plant {params['plant']}; remove it")
    try:
        plant = load_multiaxis(base)
    except ShaketestError as exc:
        raise loc_of("plant").error(f"gives no valid plant: {exc}") from None
    key = "components" if params.get("components") else "axes"
    try:
        chosen = chosen_components(params, params["record"], plant.dofs)
    except ShaketestError as exc:
        raise loc_of(key).error(f"does not fit the table ({exc})") from None
    inputs, seconds = {"plant_sha256": plant_digest(plant)}, 0.0
    for axis, name in chosen.items():
        try:
            _, inputs[f"record_{axis}_sha256"], duration = record_of(name)
        except ShaketestError as exc:
            raise loc_of(key).error(f"names no readable record for axis {axis}: {exc}") from None
        seconds = max(seconds, duration)
    _check_playable(params, plant, loc_of, seconds)
    return inputs


def _check_playable(params: dict, plant, loc_of, record_seconds: float) -> None:
    """The pretest and frame checks of :func:`shaketest.campaign.inputs.check_playable` at the
    multi-axis table's rate."""
    import numpy as np

    from ..backends.multiaxis_backend import MultiAxisSimBackend
    from ..chain.pretest import check_config
    from ..signals.trace import Trace

    fs = MultiAxisSimBackend(plant, params["controller"], params["seed"]).info.fs
    test = mimo_test(params, params["plant"], params["record"])
    try:
        check_config(test.pretest, fs)
    except ShaketestError as exc:
        raise loc_of("pretest_duration_s").error(f"does not fit the band: {exc}") from None
    try:
        test.config.check(Trace(np.zeros(int(record_seconds * fs)), fs, "m/s^2"))
    except ShaketestError as exc:
        raise loc_of("frame_seconds").error(f"does not fit the record: {exc}") from None


def mimo_test(params: dict, plant: str, record: str):
    """The :class:`~shaketest.chain.earthquake.EarthquakeTest` of a campaign run."""
    from ..chain.earthquake import EarthquakeTest
    from .inputs import iterate_test

    single = iterate_test(params, plant=plant, record=record)
    # the MIMO chain has no on-line update (shaketest iterate turns it off there alike)
    config = dataclasses.replace(single.config, online_update=False)
    return EarthquakeTest(record=record, pga_g=params["pga_g"], plant=plant,
                          controller=params["controller"], seed=params["seed"],
                          components=params.get("components"),
                          axes=axes_text(params.get("axes")),
                          fit_stroke=params["fit_stroke"], config=config,
                          pretest=single.pretest, backend=params["backend"])


def flat_metrics(metrics: dict) -> dict:
    """Summary metrics of one pass's ``PassMetrics.as_dict()``: per driven axis its correlation,
    peak and in-band RMS error (``x_correlation``, ``x_peak_error_fraction``, ...), per undriven
    translation its coupling (``y_coupling_rms_fraction``), fractions."""
    out = {}
    for dof, m in metrics.get("axes", {}).items():
        out[f"{dof}_correlation"] = m["correlation"]
        out[f"{dof}_peak_error_fraction"] = m["peak_error_fraction"]
        if "inband_rms_error_fraction" in m:
            out[f"{dof}_inband_rms_error_fraction"] = m["inband_rms_error_fraction"]
    for dof, value in metrics.get("coupling_rms_fraction", {}).items():
        out[f"{dof}_coupling_rms_fraction"] = value
    return out


def run_mimo(spec, plant: str, path, resume: bool = False) -> tuple[dict, float]:
    """Run one multi-axis campaign run; (summary metrics, table time in s).

    ``resume``: continue the interrupted ``iterate-mimo`` artifact at ``path`` from its last
    complete pass; one that cannot be (another test, a run stopped before its identification)
    is started again.
    """
    from ..chain.earthquake import run_earthquake_test
    from ..errors import InputError

    test = mimo_test(spec.parameters, plant, spec.record)
    try:
        run = run_earthquake_test(test, path, resume=resume)
    except InputError:
        if not resume:
            raise
        run = run_earthquake_test(test, path, resume=False)
    passes = ([run.baseline] if run.baseline is not None else []) + run.passes
    played = test.pretest.duration + sum(p.drive.duration for p in passes)
    return flat_metrics(run.passes[-1].metrics.as_dict()), played


def axis_metrics(metrics: dict) -> dict[str, dict]:
    """Driven axis -> its single-axis metrics dict (for a per-axis PASS/FAIL)."""
    return dict(metrics.get("axes", {}))
