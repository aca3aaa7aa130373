"""The ``inverse`` artifact (paper Eq. 33): the FIR inverse of an impedance, stored, read back.

:func:`invert_impedance` reads an ``impedance`` artifact and designs the inverse with
:func:`shaketest.chain.invert.design_inverse`; the artifact carries the impedance too
(docs/artifacts.md), so it is usable on its own.
"""

from __future__ import annotations

from pathlib import Path

from ..artifacts import Artifact, read_artifact
from ..errors import ArtifactError
from .impedance_artifact import add_impedance_group, read_impedance
from .inversion_quality import inversion_quality
from .invert import InverseFilter
from .provenance import artifact_table, upstream_source


def invert_impedance(path, taps: int | None = None) -> tuple[InverseFilter, dict, Artifact]:
    """Eq. 33 on an ``impedance`` artifact; return the filter, its quality and the artifact.

    Quality is measured against the identified H at the grid frequencies where the inverse is
    not regularised (weight = 1, in band).
    """
    from .inversion_quality import frequency_response
    from .invert import design_inverse

    imp, src = read_impedance(path)
    inv = design_inverse(imp, taps=taps)
    q = inversion_quality(inv, imp.frequency, imp.H, mask=imp.weight >= 1.0)
    art = Artifact("inverse")
    art.add("h_inv", inv.h_inv, inv.units)
    art.add("frequency", imp.frequency, "Hz")
    art.add("H_inv_fir", frequency_response(inv, imp.frequency), inv.units)
    art.add("quality/frequency", q.frequency, "Hz")
    art.add("quality/error", q.error, "1")
    art.attrs.update(fs=inv.fs, delay_samples=inv.delay_samples, taps=inv.taps,
                     window=inv.window, band=list(inv.band), nfft=inv.nfft)
    art.attrs["parameters"] = {"taps": inv.taps, "delay_samples": inv.delay_samples,
                               "window": inv.window, "design_nfft": inv.nfft}
    art.attrs["quality"] = q.as_dict()
    add_impedance_group(art, "impedance", imp)  # so the inverse is usable on its own
    art.attrs["source"] = upstream_source(Path(path), src.attrs.get("source", {}))
    art.attrs["table"] = artifact_table(src)
    summary = dict(imp.summary(), **{f"inverse_{k}": v for k, v in q.as_dict().items()})
    return inv, summary, art


def read_inverse(path) -> tuple[InverseFilter, Artifact]:
    """An :class:`InverseFilter` back from an ``inverse`` artifact."""
    art = read_artifact(path, "inverse")
    try:
        inv = InverseFilter(art.array("h_inv"), float(art.attrs["fs"]),
                            int(art.attrs["delay_samples"]),
                            tuple(float(b) for b in art.attrs["band"]), int(art.attrs["nfft"]),
                            str(art.attrs["window"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{path}: inverse attribute {exc} is missing or malformed; "
                            "re-make it with `shaketest invert`") from None
    if inv.h_inv.ndim != 1 or not 0 <= inv.delay_samples < inv.taps:
        raise ArtifactError(f"{path}: h_inv/delay_samples are inconsistent; re-make it with "
                            "`shaketest invert`")
    return inv, art
