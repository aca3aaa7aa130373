"""The ``drive`` artifact (paper Step 3): the first drive d = r * h⁻¹ of a conditioned record.

The reference is a record conditioned to the table (:mod:`shaketest.chain.conditioning`); the drive
is the reference filtered by the inverse (:func:`shaketest.chain.invert.apply_inverse`), checked
against the table's limits (:mod:`shaketest.safety.limits`) before it is stored (docs/artifacts.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..artifacts import Artifact
from ..defaults import BAND_HZ, FIT_STROKE, PLANT
from ..safety.limits import Specimen, TableLimits, require_within_limits
from ..signals.trace import Trace
from ..signals.units import G
from .invert import InverseFilter, apply_inverse, pad_reference
from .provenance import artifact_table, upstream_source


@dataclass
class FirstDrive:
    """The first-frame drive d = r * h⁻¹ (Step 3), aligned sample by sample with ``reference``.

    Both traces are padded by the inverse's lead-in (``lead_in_samples`` before the reference's
    time 0) and tail, so the drive is whole; ``reference`` is zero there.
    """

    drive: Trace
    reference: Trace
    lead_in_samples: int
    conditioning: dict


def load_reference(record: str, fs: float, band, table: dict, pga_g: float | None = None,
                   units: str | None = None, dt: float | None = None,
                   accept_conditioning: bool = False) -> tuple[Trace, dict]:
    """A reference acceleration (m/s²) at ``fs`` from a record name or file.

    The record is read with :func:`shaketest.signals.records.read_record` (AT2 or two-column files)
    and conditioned with :func:`shaketest.chain.conditioning.condition` to ``band``, ``fs`` and the
    table's envelope, at ``pga_g`` (default: the record's own peak). What the stroke fit changes
    is judged (:func:`shaketest.chain.record_checks.judge_conditioning`): warned of, or refused
    beyond the tolerance unless ``accept_conditioning``.
    """
    import warnings

    from ..errors import ShaketestWarning
    from .conditioning import condition_record
    from .record_checks import judge_conditioning

    cond = condition_record(record, pga_g, band, fs, TableLimits(**table["limits"]),
                            table["moving_mass"], table["friction_force"], units=units,
                            specimen=Specimen.from_dict(table.get("specimen")), dt=dt)
    changed = judge_conditioning(cond, accept_conditioning, record)
    if changed is not None:
        warnings.warn(ShaketestWarning(changed), stacklevel=2)
    ref = cond.acceleration
    return ref.with_data(ref.data, name="reference"), cond.as_dict(accept_conditioning)


def first_drive(reference: Trace, inverse: InverseFilter, table: dict,
                conditioning: dict | None = None) -> FirstDrive:
    """d = r * h⁻¹, delay-compensated and padded (:func:`apply_inverse`), within limits.

    Raises
    ------
    LimitError
        If the drive would exceed the table's stroke, velocity, acceleration or force.
    """
    d = apply_inverse(reference, inverse, pad=True)
    ref = pad_reference(reference, inverse)
    lim = TableLimits(**table["limits"])
    require_within_limits(d, lim, table["moving_mass"], table["friction_force"],
                          what=f"first drive for {reference.meta.get('record', 'reference')}",
                          specimen=Specimen.from_dict(table.get("specimen")))
    return FirstDrive(d, ref, inverse.delay_samples, conditioning or {})


def drive_artifact(fd: FirstDrive, record: str, inverse_path, inv_art: Artifact) -> Artifact:
    """The ``drive`` artifact: ``drive`` (m) and ``reference`` (m/s²) on one time axis."""
    art = Artifact("drive")
    art.add_trace("drive", fd.drive)
    art.add_trace("reference", fd.reference)
    art.attrs["lead_in_samples"] = fd.lead_in_samples
    art.attrs["parameters"] = {"record": record, "conditioning": fd.conditioning}
    src = upstream_source(Path(inverse_path), inv_art.attrs.get("source", {}))
    src["record"] = fd.reference.meta.get("source_file", record)
    art.attrs["source"] = src
    art.attrs["table"] = artifact_table(inv_art)
    art.attrs["peaks"] = drive_peaks(fd.drive)
    return art


def drive_peaks(drive: Trace) -> dict:
    """Peak displacement (mm), velocity (m/s), acceleration (g) of a drive (central diff.)."""
    v = np.gradient(drive.data, drive.dt)
    a = np.gradient(v, drive.dt)
    return {"displacement_mm": float(np.max(np.abs(drive.data)) * 1e3),
            "velocity_m_per_s": float(np.max(np.abs(v))), "acceleration_g":
            float(np.max(np.abs(a)) / G), "duration_s": drive.duration}


def drive_stage(record: str, inverse_path, pga_g: float | None = None, units: str | None = None,
                dt: float | None = None,
                accept_conditioning: bool = False) -> tuple[FirstDrive, Artifact]:
    """Step 3 from an ``inverse`` artifact: the record conditioned to the inverse's rate, band
    and table (:func:`load_reference`), its first drive (:func:`first_drive`) and the ``drive``
    artifact (:func:`drive_artifact`), not yet written.

    Raises
    ------
    LimitError
        If the reference or the drive would exceed the table's limits.
    InputError
        If the stroke fit changes the record beyond its tolerance and ``accept_conditioning``
        is False.
    """
    from .inverse_artifact import read_inverse

    inv, inv_art = read_inverse(inverse_path)
    table = inv_art.attrs["table"]
    ref, cond = load_reference(record, inv.fs, inv.band, table, pga_g, units, dt,
                               accept_conditioning)
    fd = first_drive(ref, inv, table, cond)
    return fd, drive_artifact(fd, record, inverse_path, inv_art)


def condition_for_plant(record: Trace, pga_g: float, plant=PLANT, band=BAND_HZ,
                        fit_stroke: bool = FIT_STROKE):
    """``record`` (m/s²) conditioned for the simulated table of preset ``plant``: its drive
    rate, envelope, moving mass, friction and specimen
    (:func:`shaketest.chain.conditioning.condition`); what ``records show --pga`` reports."""
    from ..backends import make_backend
    from .conditioning import condition

    table = make_backend("sim", plant=plant, single_axis=True).describe()
    return condition(record, pga_g, band=band, fs_out=table.fs, limits=table.limits,
                     fit_stroke=fit_stroke, moving_mass=table.moving_mass,
                     friction_force=table.friction_force, specimen=table.specimen)
