"""The ``friction`` artifact, the ``[controller_model.friction]`` block and the JSON summary.

Schema: docs/artifacts.md, section ``friction``.
"""

from __future__ import annotations

import numpy as np

from ..artifacts import Artifact
from ..chain.pretest import table_attrs
from ..defaults import FRICTION_FALLBACK_SIGMA1_TIME_S
from .fit import stribeck_model
from .identify import MODEL_KEYS, FrictionResult

#: σ1 printed when the measurement cannot resolve it: a bristle time constant σ1/σ0 of 1 ms
FALLBACK_SIGMA1_TIME = FRICTION_FALLBACK_SIGMA1_TIME_S


def block_values(result: FrictionResult) -> tuple[dict, str]:
    """Values for the TOML block, and a note when σ1 had to be assumed or is uncertain."""
    values = result.model()
    p = result.presliding
    note = ""
    if values["sigma1"] <= 0.0:
        values["sigma1"] = FALLBACK_SIGMA1_TIME * values["sigma0"]
        note = (f"sigma1 not resolved ({p.values['sigma1']:.4g} +- {p.errors['sigma1']:.3g} "
                f"N s/m): assumed sigma0 x 1 ms")
    elif not p.resolved:
        note = (f"sigma1 poorly resolved (+- {p.errors['sigma1']:.3g} N s/m); use with care")
    return values, note


def toml_block(result: FrictionResult) -> str:
    """The ``[controller_model.friction]`` table to paste into a plant file (SI units)."""
    values, note = block_values(result)
    errors = result.errors()
    lines = [f"[controller_model.friction]   # identified on {result.info.name} "
             f"by shaketest friction identify", "enabled = true"]
    for key, units in MODEL_KEYS.items():
        text = f"{key} = {values[key]:.6g}"
        lines.append(f"{text:<30}# {units}, +- {errors[key]:.2g} (1 sigma)")
    if note:
        lines.append(f"# {note}")
    return "\n".join(lines)


def summary(result: FrictionResult) -> dict:
    """One JSON-able object: the identified values (SI), their errors and the fit quality."""
    values, note = block_values(result)
    s, p = result.stribeck, result.presliding
    return {"backend": result.info.name, "model": values, "errors": result.errors(),
            "units": dict(MODEL_KEYS), "offset_n": s.values["offset"],
            "offset_error_n": s.errors["offset"], "stribeck_rms_n": s.rms,
            "stribeck_reduced_chi2": s.reduced_chi2, "windows": int(np.sum(s.used)),
            "hysteresis_n_per_m": p.values["hysteresis"], "sigma1_resolved": p.resolved,
            "note": note, "force_source": result.source.describe(),
            "duration_s": result.drive.duration}


def friction_artifact(result: FrictionResult, parameters: dict,
                      backend_spec: str = "") -> Artifact:
    """Raw measurement, windows, fits and residuals of one identification (SI units)."""
    w, s, p = result.windows, result.stribeck, result.presliding
    art = Artifact("friction")
    art.add_trace("drive", result.drive)
    for name in sorted(result.response.channels):
        art.add_trace(f"response/{name}", result.response.trace(name))
    art.add("friction_force", result.force, "N", equation=result.source.describe())
    art.add("stribeck/levels", result.levels, "m/s")
    art.add("stribeck/level", w.level, "1")
    art.add("stribeck/window", np.column_stack([w.start, w.stop]).astype(np.int64), "samples",
            columns=["start", "stop"])
    art.add("stribeck/command_velocity", w.command_velocity, "m/s")
    art.add("stribeck/velocity", w.velocity, "m/s")
    art.add("stribeck/force", w.force, "N")
    art.add("stribeck/force_std", w.force_std, "N")
    art.add("stribeck/force_sem", w.force_sem, "N")
    art.add("stribeck/acceleration", w.acceleration, "m/s^2")
    art.add("stribeck/drift", w.drift, "N")
    art.add("stribeck/used", s.used.astype(np.int8), "1")
    fitted = stribeck_model(w.velocity, **s.values)
    art.add("stribeck/fitted_force", fitted, "N")
    art.add("stribeck/residual", w.force - fitted, "N")
    segs = [g for g in result.segments if g.kind == "presliding"]
    art.add("presliding/window", np.array([[g.start, g.stop] for g in segs], dtype=np.int64),
            "samples", columns=["start", "stop"])
    art.add("presliding/frequency", p.freqs, "Hz")
    art.add("presliding/displacement", np.array([h.displacement for h in result.harmonics]),
            "m", convention="phasor X: x = Re(X exp(j w t))")
    art.add("presliding/force", np.array([h.force for h in result.harmonics]), "N")
    art.add("presliding/stiffness", p.stiffness, "N/m")
    art.add("presliding/stiffness_sem", p.stiffness_sem, "N/m")
    fitted_k = (p.values["sigma0"]
                + 1j * (2 * np.pi * p.freqs * (p.values["sigma1"] + s.values["sigma2"])
                        + p.values["hysteresis"]))
    art.add("presliding/fitted_stiffness", fitted_k, "N/m")
    art.add("presliding/residual", p.stiffness - fitted_k, "N/m")
    values, note = block_values(result)
    art.attrs.update({
        "parameters": dict(result.config.as_dict(), **parameters),
        "source": {"backend": backend_spec, "backend_name": result.info.name,
                   "provenance": result.info.provenance},
        "table": table_attrs(result.info),
        "force_source": {"channel": result.source.channel,
                         "piston_area_m2": result.source.piston_area,
                         "moving_mass_kg": result.source.moving_mass,
                         "equation": result.source.describe()},
        "model": values, "model_errors": result.errors(), "model_units": dict(MODEL_KEYS),
        "model_note": note,
        "stribeck_fit": {"values": s.values, "errors": s.errors, "rms_n": s.rms,
                         "reduced_chi2": s.reduced_chi2},
        "presliding_fit": {"values": p.values, "errors": p.errors,
                           "sigma1_resolved": p.resolved},
        "toml": toml_block(result),
    })
    return art
