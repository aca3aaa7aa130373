"""The ``impedance`` artifact (paper Step 2): identified from a pretest, stored, read back.

:func:`identify_pretest` reads a ``pretest`` artifact, calls
:func:`shaketest.chain.identify.identify` and builds the ``impedance`` artifact
(docs/artifacts.md); :func:`read_impedance` gives the :class:`~shaketest.chain.identify.Impedance`
back, checked. An impedance stored inside another artifact (an ``inverse`` or ``iterate``) is a
group without spectra (:func:`add_impedance_group`, :func:`read_impedance_group`).

The same kind holds a multi-channel identification (docs/artifacts.md, "multi-channel
impedance"): :func:`add_frf_group` / :func:`read_frf_group` store an
:class:`~shaketest.signals.frf.Frf` (f × outputs × inputs, with channel names) under a group of
any artifact; :func:`mimo_impedance_artifact` / :func:`read_mimo_impedance` write and read a
whole :class:`~shaketest.chain.identify.MimoImpedance`. A single-axis artifact keeps its own
layout and is read by :func:`read_mimo_impedance` as the 1×1 case, unchanged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..artifacts import KINDS, Artifact, read_artifact
from ..defaults import IDENTIFY_METHOD, IMPEDANCE_MODEL_SPLIT_HZ
from ..errors import ArtifactError, InputError, ShaketestError
from ..signals.frf import Frf
from .identify import (
    COHERENCE_MIN,
    Impedance,
    MimoImpedance,
    MimoSpectra,
    Spectra,
    SpectraConfig,
    identify,
    regularize,
)
from .provenance import artifact_table, upstream_source
from .regularize import tikhonov_inverse, tikhonov_lambda

#: how the regularisation is described in the impedance artifact
REGULARIZATION = ("H_inv = weight * H_inv_raw; weight = band taper (1 on [lo, hi], raised cosine "
                  "to 0 at lo/2 and 1.5 hi) * Tikhonov coherence weight min(1, coherence / "
                  "coherence_min), i.e. conj(H)/(|H|^2 + lambda) with lambda = |H|^2 "
                  "(coherence_min/coherence - 1)+; weight = 1 means H_inv_raw unchanged "
                  "(Eq. 32 for h1)")


def identify_pretest(path, band=None, method: str = IDENTIFY_METHOD, nperseg: int | None = None,
                     coherence_min: float = COHERENCE_MIN) -> tuple[Impedance, Artifact]:
    """Identify the impedance from a ``pretest`` artifact; return it and the new artifact.

    ``band`` defaults to the pretest's own band. On the simulator the artifact also carries
    ``model_deviation`` (:func:`model_deviation`), so the library, campaigns and the command
    line make the same artifact.
    """
    pre = read_artifact(path, "pretest")
    drive = pre.trace("drive")
    acc = pre.trace("response/acceleration")
    params = pre.attrs.get("parameters", {})
    if band is None:
        if "band" not in params:
            raise ArtifactError(f"{path}: pretest has no parameters.band; give --band LO HI")
        band = tuple(params["band"])
    elif "band" in params and not (params["band"][0] <= band[0] < band[1] <= params["band"][1]):
        raise InputError(f"--band {band[0]:g} {band[1]:g}: the pretest {path} only excited "
                         f"{params['band'][0]:g}–{params['band'][1]:g} Hz; choose a band "
                         "inside it or re-run the pretest")
    imp = identify(drive, acc, band, method, SpectraConfig(nperseg=nperseg), coherence_min)
    source = upstream_source(Path(path), pre.attrs.get("source", {}))
    art = impedance_artifact(imp, source, artifact_table(pre))
    deviation = model_deviation(imp, source["provenance"])
    if deviation:
        art.attrs["model_deviation"] = deviation
    return imp, art


def impedance_artifact(imp: Impedance, source: dict, table: dict) -> Artifact:
    """The ``impedance`` artifact of ``imp`` (frequency, H, H_inv, coherence, spectra...)."""
    if imp.spectra is None:
        raise ValueError("an impedance without spectra (merged) is not a pretest result")
    sp = imp.spectra
    o_u, i_u = sp.output_units, sp.input_units
    if (i_u, o_u) != ("m", "m/s^2"):
        raise ValueError(f"an impedance maps a drive in m to an acceleration in m/s^2, not "
                         f"{i_u} to {o_u}")
    art = Artifact("impedance")
    _add_fields(art, "", imp)
    art.add("spectra/S_ii", sp.s_ii, f"{i_u}^2/Hz")
    art.add("spectra/S_oo", sp.s_oo, f"({o_u})^2/Hz")
    art.add("spectra/S_io", sp.s_io, f"{i_u}*({o_u})/Hz")
    art.attrs.update(fs=float(imp.fs), band=list(imp.band), method=imp.method,
                     coherence_min=float(imp.coherence_min))
    art.attrs["parameters"] = dict(sp.parameters(), method=imp.method, band=list(imp.band),
                                   coherence_min=imp.coherence_min)
    art.attrs["regularization"] = REGULARIZATION
    art.attrs["source"] = source
    art.attrs["table"] = table
    art.attrs["summary"] = imp.summary()
    return art


def read_impedance(path) -> tuple[Impedance, Artifact]:
    """An :class:`Impedance` back from an ``impedance`` artifact (NaN/inf refused on read)."""
    art = read_artifact(path, "impedance")
    if "inputs" in art.attrs:
        raise ArtifactError(f"{path}: a multi-channel impedance ({len(art.attrs['inputs'])} "
                            f"inputs, {len(art.attrs.get('outputs', []))} outputs); this stage "
                            "takes a single-axis one (read it with read_mimo_impedance)")
    a = art.array
    p = art.attrs.get("parameters", {})
    try:
        fs, band = float(art.attrs["fs"]), tuple(float(b) for b in art.attrs["band"])
        method, cmin = str(art.attrs["method"]), float(art.attrs["coherence_min"])
        sp = Spectra(a("frequency"), a("spectra/S_ii"), a("spectra/S_oo"), a("spectra/S_io"),
                     fs, int(p["nperseg"]), int(p["noverlap"]), int(p["n_segments"]),
                     str(p["window"]), p["detrend"], "m", "m/s^2", bool(p["prewhiten"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{path}: impedance attribute {exc} is missing or malformed; "
                            "re-make it with `shaketest identify`") from None
    return _checked_impedance(art, "", band, method, cmin, sp, fs), art


#: datasets of an impedance stored inside another artifact (no spectra), and their units
IMPEDANCE_FIELDS = {"H": "(m/s^2)/m", "H_inv_raw": "m/(m/s^2)", "H_inv": "m/(m/s^2)",
                    "coherence": "1", "weight": "1"}


def add_impedance_group(art: Artifact, prefix: str, imp: Impedance) -> None:
    """Store ``imp`` (without its spectra) under ``prefix`` of another artifact."""
    _add_fields(art, f"{prefix}/", imp, band=list(imp.band), method=imp.method,
                coherence_min=float(imp.coherence_min), fs=float(imp.fs))


def _add_fields(art: Artifact, prefix: str, imp: Impedance, **frequency_attrs) -> None:
    """``frequency`` (Hz, carrying ``frequency_attrs``) and :data:`IMPEDANCE_FIELDS` of ``imp``
    under ``prefix`` ("" for an ``impedance`` artifact's root): what :func:`_checked_impedance`
    reads."""
    art.add(f"{prefix}frequency", imp.frequency, "Hz", **frequency_attrs)
    for name, units in IMPEDANCE_FIELDS.items():
        art.add(f"{prefix}{name}", getattr(imp, name), units)


def read_impedance_group(art: Artifact, prefix: str) -> Impedance:
    """The :class:`Impedance` stored under ``prefix`` (no spectra), checked as
    :func:`read_impedance` checks an ``impedance`` artifact."""
    ds = art.datasets.get(f"{prefix}/frequency")
    if ds is None:
        raise ArtifactError(f"{art.path}: no '{prefix}' impedance in this {art.kind} artifact; "
                            f"re-make it with `{KINDS[art.kind][1]}`")
    a = ds.attrs
    try:
        band = tuple(float(b) for b in a["band"])
        method, cmin, fs = str(a["method"]), float(a["coherence_min"]), float(a["fs"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{art.path}: '{prefix}/frequency' attribute {exc} is missing or "
                            f"malformed; re-make it with `{KINDS[art.kind][1]}`") from None
    return _checked_impedance(art, f"{prefix}/", band, method, cmin, None, fs)


def _checked_impedance(art: Artifact, prefix: str, band, method: str, cmin: float, spectra,
                       fs: float) -> Impedance:
    """The impedance datasets under ``prefix`` ("" for an ``impedance`` artifact's root) as an
    :class:`Impedance`, refused unless they are one frequency grid in the units of
    :data:`IMPEDANCE_FIELDS` and H_inv and weight are the regularised H_inv_raw's."""
    remake = f"re-make it with `{KINDS[art.kind][1]}`"
    f = art.array(f"{prefix}frequency")
    arrays = {name: art.array(f"{prefix}{name}") for name in IMPEDANCE_FIELDS}
    if f.ndim != 1 or any(v.shape != f.shape for v in arrays.values()):
        raise ArtifactError(f"{art.path}: datasets {', '.join(IMPEDANCE_FIELDS)} and frequency "
                            f"under '{prefix or '/'}' differ in shape; {remake}")
    for name, units in {"frequency": "Hz", **IMPEDANCE_FIELDS}.items():
        stored = art.datasets[f"{prefix}{name}"].units
        if stored != units:
            raise ArtifactError(f"{art.path}: dataset '{prefix}{name}' is in {stored!r}, "
                                f"expected {units!r}; {remake}")
    H_inv, w = regularize(arrays["H_inv_raw"], f, arrays["coherence"], band, cmin)
    if not (np.array_equal(H_inv, arrays["H_inv"]) and np.array_equal(w, arrays["weight"])):
        raise ArtifactError(f"{art.path}: '{prefix}H_inv' is not the regularised H_inv_raw; the "
                            f"file was edited or is corrupt, {remake}")
    return Impedance(f, arrays["H"], arrays["H_inv_raw"], arrays["H_inv"], arrays["coherence"],
                     arrays["weight"], band, method, cmin, spectra, fs)


def model_deviation(imp: Impedance, provenance: dict,
                    split_hz: float = IMPEDANCE_MODEL_SPLIT_HZ,
                    min_coherence: float = 0.0) -> dict | None:
    """Deviation of H from the simulator's friction-free analytic loop, or None off the sim.

    The model is :func:`shaketest.plant.linear.closed_loop_frf` of the same preset with friction
    disabled. Reported in band, at frequencies with coherence > ``min_coherence`` (default: all
    of them, so a friction-spoilt high band is seen): largest magnitude error
    |H/H_model| − 1 (fraction) and phase error (degrees), below and above ``split_hz`` (where
    the paper sees the friction, Figs. 10–11).
    """
    if provenance.get("backend") != "sim":
        return None
    try:
        from ..plant.linear import closed_loop_frf
        from ..plant.presets import load_preset

        plant = load_preset(provenance.get("plant_source") or provenance["plant"],
                            overrides={"friction.enabled": False})
        m = imp.in_band() & (imp.coherence > min_coherence) & (imp.frequency > 0)
        ratio = imp.H[m] / closed_loop_frf(plant, provenance["controller"], imp.frequency[m])
    except (KeyError, NotImplementedError, ValueError, ShaketestError):
        return None
    f = imp.frequency[m]
    out = {"model": f"{provenance['plant']} without friction, {provenance['controller']}",
           "n_frequencies": int(m.sum()), "min_coherence": min_coherence}
    for key, sel in (("below", f < split_hz), ("above", f >= split_hz)):
        if sel.any():
            out[f"max_magnitude_error_{key}_{split_hz:g}hz"] = float(
                np.max(np.abs(np.abs(ratio[sel]) - 1.0)))
            out[f"max_phase_error_deg_{key}_{split_hz:g}hz"] = float(
                np.degrees(np.max(np.abs(np.angle(ratio[sel])))))
    return out


#: condition numbers are stored capped here (an artifact holds only finite values)
CONDITION_CAP = 1e16

#: how the multi-channel regularisation is described in the artifact (docs/theory.md)
MATRIX_REGULARIZATION = ("H_inv = band taper * (H^H H + lambda I)^-1 H^H per frequency; "
                         "lambda = max(sigma_max^2 (coherence_min/min_o coherence_o - 1)+, "
                         "(sigma_max^2/condition_max^2 - sigma_min^2)+); lambda = 0 means "
                         "H_inv = pinv(H)")


def _units(frf: Frf) -> str:
    outs, ins = sorted(set(frf.output_units)), sorted(set(frf.input_units))
    if len(outs) == len(ins) == 1:
        return frf.units()
    return "output_units[o]/input_units[i] (per channel, see the frequency attributes)"


def _key(prefix: str, name: str) -> str:
    return f"{prefix}/{name}" if prefix else name


def add_frf_group(art: Artifact, prefix: str, frf: Frf) -> None:
    """Store ``frf`` under ``prefix``: frequency, H (f × out × in) and its coherences.

    The channel names and units are attributes of ``{prefix}/frequency`` (``prefix`` "" is
    the artifact's root).
    """
    art.add(_key(prefix, "frequency"), frf.frequency, "Hz", inputs=list(frf.inputs),
            outputs=list(frf.outputs), input_units=list(frf.input_units),
            output_units=list(frf.output_units), fs=frf.fs)
    art.add(_key(prefix, "H"), frf.H, _units(frf))
    if frf.coherence is not None:
        art.add(_key(prefix, "coherence"), frf.coherence, "1")
    if frf.ordinary is not None:
        art.add(_key(prefix, "coherence_ordinary"), frf.ordinary, "1")
    if frf.condition is not None:
        art.add(_key(prefix, "condition_number"), np.minimum(frf.condition, CONDITION_CAP), "1")


def read_frf_group(art: Artifact, prefix: str) -> Frf:
    """The :class:`Frf` stored by :func:`add_frf_group` (shapes checked by ``Frf``)."""
    ds = art.datasets.get(_key(prefix, "frequency"))
    if ds is None or "inputs" not in ds.attrs:
        raise ArtifactError(f"{art.path}: no multi-channel FRF '{prefix}' in this {art.kind} "
                            "artifact")
    a = ds.attrs

    def optional(name):
        key = _key(prefix, name)
        return art.array(key) if art.has(key) else None

    try:
        return Frf(ds.data, art.array(_key(prefix, "H")), a["inputs"], a["outputs"],
                   a["input_units"], a["output_units"], optional("coherence"),
                   optional("coherence_ordinary"), optional("condition_number"),
                   None if a.get("fs") is None else float(a["fs"]))
    except (KeyError, ValueError) as exc:
        raise ArtifactError(f"{art.path}: FRF '{prefix}' is malformed ({exc}); re-make it "
                            "with `shaketest identify`") from None


def mimo_impedance_artifact(mimp: MimoImpedance, source: dict, table: dict) -> Artifact:
    """The ``impedance`` artifact of a multi-channel identification (with its spectra)."""
    if mimp.spectra is None:
        raise ValueError("a 1x1 impedance is stored in the single-axis layout "
                         "(impedance_artifact)")
    sp, frf = mimp.spectra, mimp.frf
    art = Artifact("impedance")
    add_frf_group(art, "", frf)
    inverse_units = _units(mimp.inverse)
    art.add("H_inv", mimp.inverse.H, inverse_units)
    art.add("H_inv_raw", mimp.inverse_raw, inverse_units)
    art.add("spectra/G_xx", sp.G_xx, "input_units[a]*input_units[b]/Hz")
    art.add("spectra/G_yx", sp.G_yx, "output_units[o]*input_units[i]/Hz")
    art.add("spectra/G_yy", sp.G_yy, "output_units[a]*output_units[b]/Hz")
    art.attrs.update(fs=float(mimp.fs), band=list(mimp.band), method="h1",
                     coherence_min=float(mimp.coherence_min),
                     condition_max=float(mimp.condition_max), inputs=list(frf.inputs),
                     outputs=list(frf.outputs), input_units=list(frf.input_units),
                     output_units=list(frf.output_units))
    art.attrs["parameters"] = dict(sp.parameters(), method="h1", band=list(mimp.band),
                                   coherence_min=mimp.coherence_min,
                                   condition_max=mimp.condition_max)
    art.attrs["regularization"] = MATRIX_REGULARIZATION
    art.attrs["source"] = source
    art.attrs["table"] = table
    return art


def read_mimo_impedance(path) -> tuple[MimoImpedance, Artifact]:
    """A :class:`MimoImpedance` from any ``impedance`` artifact.

    A single-axis artifact is read by :func:`read_impedance` and returned as its 1×1 case.
    In a multi-channel one H⁺ is recomputed from H, the multiple coherence and the stored
    thresholds and must equal the stored ``H_inv`` (else the file was edited).
    """
    art = read_artifact(path, "impedance")
    if "inputs" not in art.attrs:
        imp, art = read_impedance(path)
        return MimoImpedance.from_impedance(imp), art
    frf = read_frf_group(art, "")
    try:
        band = (float(art.attrs["band"][0]), float(art.attrs["band"][1]))
        cmin, kmax = float(art.attrs["coherence_min"]), float(art.attrs["condition_max"])
        p = art.attrs["parameters"]
        sp = MimoSpectra(frf.frequency, art.array("spectra/G_xx"), art.array("spectra/G_yx"),
                         art.array("spectra/G_yy"), float(art.attrs["fs"]), int(p["nperseg"]),
                         int(p["noverlap"]), int(p["n_segments"]), str(p["window"]),
                         p["detrend"], bool(p["prewhiten"]))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ArtifactError(f"{path}: impedance attribute {exc} is missing or malformed; "
                            "re-make it with `shaketest identify`") from None
    return checked_matrix_impedance(path, frf, art.array("H_inv"), band, cmin, kmax,
                             float(art.attrs["fs"]), sp, art.array("H_inv_raw")), art


def checked_matrix_impedance(path, frf: Frf, H_inv: np.ndarray, band: tuple[float, float],
                      coherence_min: float, condition_max: float, fs: float, spectra=None,
                      inverse_raw: np.ndarray | None = None,
                      fix: str = "re-make it with `shaketest identify`") -> MimoImpedance:
    """The :class:`MimoImpedance` of a stored H and H⁺, after checking that H⁺ is the
    regularised inverse of H: λ(f) and H⁺ are recomputed from H, the multiple coherence and the
    thresholds, and must equal the stored ``H_inv`` (else the file was edited). ``inverse_raw``
    None: pinv(H), recomputed. ``fix`` ends the error message.

    Raises
    ------
    ArtifactError
        No coherence, or an H⁺ that is not the inverse of H.
    """
    if frf.coherence is None:
        raise ArtifactError(f"{path}: multi-channel impedance without 'coherence'; {fix}")
    lam = tikhonov_lambda(frf.H, frf.coherence, coherence_min, condition_max)
    expected = tikhonov_inverse(frf.H, lam, frf.frequency, band)
    if H_inv.shape != expected.shape or not np.allclose(expected, H_inv, rtol=1e-12, atol=0):
        raise ArtifactError(f"{path}: H_inv is not the regularised inverse of H; the file was "
                            f"edited or is corrupt, {fix}")
    inverse = Frf(frf.frequency, H_inv, frf.outputs, frf.inputs, frf.output_units,
                  frf.input_units, fs=frf.fs)
    raw = np.linalg.pinv(frf.H, rcond=1e-12) if inverse_raw is None else inverse_raw
    return MimoImpedance(frf, inverse, raw, lam, band, coherence_min, condition_max, fs,
                         spectra)
