"""The designed loop checked on the table against what its twin predicts (docs/commissioning.md
§6.1).

The table plays a low-level random drive (flat acceleration from 1 Hz to VERIFY_TOP_HZ, scaled
to the envelope as in §2) with the designed backstepping settings; its closed-loop frequency
response from drive to table acceleration, S_{r,a}/S_{r,r}, is compared with the twin's
analytic friction-free response (plant/linear.py) over the band where the measurement's
coherence is at least VERIFY_COHERENCE.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..backends.interface import play_drive
from ..defaults import COMMISSION_VERIFY_COHERENCE, COMMISSION_VERIFY_TOP_HZ
from ..errors import BackendError
from .probe import RAMP_S, ProbeConfig, measuring_drive

VERIFY_CONTROLLER = "backstepping"
#: top of the verification drive, Hz: the test band a table is tuned for, with room above it
VERIFY_TOP_HZ = COMMISSION_VERIFY_TOP_HZ
VERIFY_COHERENCE = COMMISSION_VERIFY_COHERENCE


def verify(open_table, twin, config: ProbeConfig = ProbeConfig()) -> dict:
    """Play the verification drive with ``twin``'s designed settings; compare with its FRF.

    Returns the median and largest relative difference |H_table/H_twin − 1| over the band, the
    band, and ``tripped`` (the interlock's message, or None: a trip is reported, not raised).
    """
    from scipy.signal import coherence, csd

    from ..plant.linear import closed_loop_frf

    table = open_table(twin, VERIFY_CONTROLLER)
    try:
        with table:
            info = table.describe()
            drive = measuring_drive(info.limits, twin.payload.total_mass, info.fs, config,
                                    VERIFY_TOP_HZ, 0.0, 2)
            response = play_drive(table, drive)
    except BackendError as exc:
        return {"tripped": str(exc), "median_difference": None, "max_difference": None,
                "band_hz": None}
    fs, skip, nper = info.fs, int(RAMP_S * info.fs), int(config.segment * info.fs)
    r = drive.data[skip:-skip]
    a = response.channels["acceleration"][skip:-skip]
    f, s_ra = csd(r, a, fs=fs, nperseg=nper)
    _, s_rr = csd(r, r, fs=fs, nperseg=nper)
    coh = coherence(r, a, fs=fs, nperseg=nper)[1]
    sel = (f >= 1.0) & (f <= VERIFY_TOP_HZ) & (coh >= VERIFY_COHERENCE)
    linear = dataclasses.replace(twin, friction=dataclasses.replace(twin.friction,
                                                                    enabled=False))
    predicted = closed_loop_frf(linear, VERIFY_CONTROLLER, f[sel])
    diff = np.abs((s_ra[sel] / s_rr[sel].real) / predicted - 1.0)
    out = {"tripped": None, "median_difference": float(np.median(diff)),
           "max_difference": float(np.max(diff)),
           "band_hz": [float(f[sel][0]), float(f[sel][-1])] if sel.any() else None}
    return {**out, **sines(open_table, twin, config.seed)}


def sines(open_table, twin, seed: int) -> dict:
    """The verification sines (§6.2, commission/verify_sine.py), their worst ratio to the
    twin's prediction and phase difference; a trip is reported, not raised."""
    from .verify_sine import verify_sines

    try:
        rows = verify_sines(open_table(twin, VERIFY_CONTROLLER), twin, VERIFY_CONTROLLER, seed)
    except BackendError as exc:
        return {"sines": None, "sines_tripped": str(exc)}
    ratios = [r["ratio_to_prediction"] for r in rows]
    bare = [r["ratio_to_frictionless_prediction"] for r in rows]
    return {"sines": rows, "sines_tripped": None,
            "sine_ratio_range": [min(ratios), max(ratios)],
            "sine_ratio_range_frictionless": [min(bare), max(bare)],
            "sine_phase_difference_max_deg": max(abs(r["phase_difference_deg"]) for r in rows)}
