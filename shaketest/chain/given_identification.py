"""The identification a run starts from when it is given instead of a pretest (``--inverse``).

:func:`initial_impedance` for a one-axis run (an ``impedance`` or ``inverse`` artifact, or a
fresh pretest), :func:`given_identification` for a run on more axes (a lab identifies its table
with the specimen on once and plays several records against it, without shaking the specimen
with a pretest before each one). :func:`shaketest.chain.earthquake.run_earthquake_test` calls
them.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..artifacts import file_digest, read_artifact
from ..errors import ArtifactError, InputError, ShaketestWarning


def initial_impedance(test, info=None, on_frame=None):
    """The impedance the first frame uses: from ``test.inverse`` (checked against the table
    ``info`` declares: :func:`shaketest.chain.provenance.require_compatible`) or a fresh pretest."""
    from .identify import identify
    from .impedance_artifact import read_impedance, read_impedance_group
    from .pretest import run_pretest
    from .provenance import require_compatible

    if test.inverse is not None:
        inv = read_artifact(test.inverse, ("inverse", "impedance"))
        if info is not None:
            require_compatible(inv, info)
        if inv.kind == "impedance":
            return read_impedance(test.inverse)[0], {"impedance": str(test.inverse),
                                                     "file_digest": file_digest(test.inverse)}
        src = inv.attrs.get("source", {})
        if inv.has("impedance/frequency"):  # inverses carry their impedance
            return read_impedance_group(inv, "impedance"), {
                "inverse": str(test.inverse), "file_digest": file_digest(test.inverse),
                "impedance": src.get("input", "")}
        path = src.get("input")  # an inverse made before they did: its impedance file
        if path and not Path(path).is_file():  # recorded relative to where it was made
            path = str(Path(test.inverse).parent / Path(path).name)
        if not path or not Path(path).is_file() or file_digest(path) != src.get("file_digest"):
            raise ArtifactError(f"{test.inverse}: the impedance it was made from ({path}) is "
                                "missing or changed; re-make the inverse with `shaketest "
                                "invert` (it then carries its impedance)")
        return read_impedance(path)[0], {"inverse": str(test.inverse), "impedance": path,
                                         "file_digest": src.get("file_digest")}
    backend = test.new_backend()
    with backend:
        pt = run_pretest(backend, test.pretest, on_frame)
    imp = identify(pt.drive, pt.response.acceleration, test.config.band)
    return imp, {"pretest": "run in-line", "levels": pt.levels, **imp.summary()}


#: the fix a refused multi-axis identification names
IDENTIFY_HERE = "run without --inverse to identify this table"


def given_identification(path, info, band) -> tuple:
    """A multi-axis run's identification made before (``iterate --plant biaxial --inverse``):
    the :class:`~shaketest.chain.identify.MimoImpedance` stored in ``path`` and the
    ``source["identification"]`` entry that names it, checked against the table ``info``
    (a :class:`~shaketest.backends.multiaxis_backend.MultiAxisInfo`) and the run's ``band``.

    It is an earlier ``iterate-mimo`` run's H and the H⁺ it played (checked as
    :func:`shaketest.chain.iterate_artifact.stored_impedance` checks them) or a multi-channel
    ``impedance`` artifact (:func:`shaketest.chain.impedance_artifact.read_mimo_impedance`).
    Another sample rate or other DOF is refused (the matrix inverse cannot be applied);
    another table, inner loop or band is warned of (the first passes then start from a wrong
    inverse, and the iteration corrects only within the band the inverse was made for), as
    :func:`shaketest.chain.provenance.require_compatible` does for one axis.

    Raises
    ------
    InputError
        Another sample rate or other DOF than the table's.
    ArtifactError
        Not an ``iterate-mimo`` or ``impedance`` artifact, or an H⁺ that is not H's inverse.
    """
    from .impedance_artifact import read_mimo_impedance
    from .iterate_artifact import stored_impedance

    art = read_artifact(path, ("iterate-mimo", "impedance"), allow_incomplete=True)
    if art.kind == "iterate-mimo":
        mimp = stored_impedance(path, art)
        made_on = (art.attrs.get("source") or {}).get("backend_name", "")
    else:
        mimp, art = read_mimo_impedance(path)
        made_on = (art.attrs.get("table") or {}).get("name", "")
    _require_same_axes(path, mimp, info)
    _warn_if_other(path, made_on, mimp.band, info, band)
    return mimp, {"inverse": str(path), "kind": art.kind, "file_digest": file_digest(path),
                  "identified_on": made_on,
                  "identification": (art.attrs.get("source") or {}).get("identification")}


def _require_same_axes(path, mimp, info) -> None:
    if not np.isclose(mimp.fs, info.fs):
        raise InputError(f"{path}: identified at {mimp.fs:g} Hz but {info.name} runs at "
                         f"{info.fs:g} Hz; {IDENTIFY_HERE}")
    dofs = tuple(info.dofs)
    if tuple(mimp.frf.outputs) != dofs or tuple(mimp.frf.inputs) != dofs:
        raise InputError(f"{path}: identified for DOF {', '.join(mimp.frf.inputs)} but "
                         f"{info.name} has {', '.join(dofs)}; {IDENTIFY_HERE}")


def _warn_if_other(path, made_on: str, inverse_band, info, band) -> None:
    other = []
    if made_on and made_on != info.name:
        other.append(f"identified on {made_on!r}, not {info.name!r}")
    if not np.allclose(inverse_band, band):
        other.append(f"its inverse covers {inverse_band[0]:g}-{inverse_band[1]:g} Hz, this run "
                     f"{band[0]:g}-{band[1]:g} Hz")
    if other:
        warnings.warn(ShaketestWarning(
            f"{path}: {'; '.join(other)}; the first passes start from a wrong inverse "
            f"({IDENTIFY_HERE})"), stacklevel=3)
