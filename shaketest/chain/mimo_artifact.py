"""A multi-channel ``impedance`` artifact: (f × outputs × inputs) datasets with channel names.

:func:`add_frf_group` / :func:`read_frf_group` store an :class:`~shaketest.signals.frf.Frf`
under a group of any artifact; :func:`mimo_impedance_artifact` / :func:`read_mimo_impedance`
write and read a whole :class:`~shaketest.chain.identify.MimoImpedance` as an
``impedance`` artifact (docs/artifacts.md, "multi-channel impedance"). A single-axis
``impedance`` artifact keeps its own layout and is read here as the 1×1 case, unchanged.
"""

from __future__ import annotations

import numpy as np

from ..artifacts import Artifact, read_artifact
from ..errors import ArtifactError
from ..signals.frf import Frf
from .identify import MimoImpedance, MimoSpectra
from .impedance_artifact import read_impedance
from .regularize import tikhonov_inverse, tikhonov_lambda

#: condition numbers are stored capped here (an artifact holds only finite values)
CONDITION_CAP = 1e16

#: how the multi-channel regularisation is described in the artifact (docs/theory.md)
REGULARIZATION = ("H_inv = band taper * (H^H H + lambda I)^-1 H^H per frequency; lambda = max("
                  "sigma_max^2 (coherence_min/min_o coherence_o - 1)+, (sigma_max^2/"
                  "condition_max^2 - sigma_min^2)+); lambda = 0 means H_inv = pinv(H)")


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
                         "(shaketest.chain.impedance_artifact.impedance_artifact)")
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
    art.attrs["regularization"] = REGULARIZATION
    art.attrs["source"] = source
    art.attrs["table"] = table
    return art


def read_mimo_impedance(path) -> tuple[MimoImpedance, Artifact]:
    """A :class:`MimoImpedance` from any ``impedance`` artifact.

    A single-axis artifact is read by :func:`shaketest.chain.impedance_artifact.read_impedance`
    and returned as its 1×1 case. In a multi-channel one H⁺ is recomputed from H, the multiple
    coherence and the stored thresholds and must equal the stored ``H_inv`` (else the file was
    edited).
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
    return checked_impedance(path, frf, art.array("H_inv"), band, cmin, kmax,
                             float(art.attrs["fs"]), sp, art.array("H_inv_raw")), art


def checked_impedance(path, frf: Frf, H_inv: np.ndarray, band: tuple[float, float],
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
