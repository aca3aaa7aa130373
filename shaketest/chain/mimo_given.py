"""A multi-axis run from an identification made before (``iterate --plant biaxial --inverse``).

A lab identifies its table with the specimen on once and plays several records against that
identification, without shaking the specimen with a pretest before each one. The identification
is taken from an earlier ``iterate-mimo`` run (its H and the regularised H⁺ it played with,
checked as :func:`shaketest.chain.mimo_resume.stored_impedance` checks them) or from a
multi-channel ``impedance`` artifact (:func:`shaketest.chain.mimo_artifact.read_mimo_impedance`).

Where it meets the table (as :func:`shaketest.chain.provenance.require_compatible` for one
axis): another sample rate, or other DOF, is refused: the matrix inverse cannot be applied;
another table, inner loop or band is warned of: the first passes then start from a wrong
inverse, and the iteration corrects only within the band the inverse was made for.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..artifacts import file_digest, read_artifact
from ..errors import InputError, ShaketestWarning

#: the fix a refused identification names
IDENTIFY_HERE = "run without --inverse to identify this table"


def given_identification(path, info, band) -> tuple:
    """The :class:`~shaketest.chain.identify.MimoImpedance` stored in ``path`` and the
    ``source["identification"]`` entry that names it, checked against the table ``info``
    (a :class:`~shaketest.backends.multiaxis_backend.MultiAxisInfo`) and the run's ``band``.

    Raises
    ------
    InputError
        Another sample rate or other DOF than the table's.
    ArtifactError
        Not an ``iterate-mimo`` or ``impedance`` artifact, or an H⁺ that is not H's inverse.
    """
    from .mimo_artifact import read_mimo_impedance
    from .mimo_resume import stored_impedance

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
