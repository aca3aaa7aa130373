"""The noise floor measured: the best pass's drive played once more, with new sensor noise
(docs/acceptance.md, "The floor").

Two plays of the same drive differ only by what is not repeatable: the sensor's noise and the
motion the loop makes of it. Their difference ``d = a₁ − a₂`` has twice the variance of one
play's, so each floor is the figure of ``d/√2`` against the reference: the in-band RMS error
``rms(B(d))/√2 / rms(B(r))`` (the repeatability floor), the correlation ceiling
``1/√(1 + ε²)`` of that ε, the out-of-band error and the largest instantaneous error of
``d/√2``. A simulated table is reseeded for the replay with a seed no pass used
(``seed + iterations + 1``); a real table's noise is new at every play.
"""

from __future__ import annotations

import math

import numpy as np

from ..backends.interface import play_drive
from ..signals.band_metrics import band_limited, band_rms
from ..signals.units import G


def replay_floors(reference: np.ndarray, first: np.ndarray, second: np.ndarray, fs: float,
                  band) -> dict:
    """The measured floors (criterion name → value) of two plays of one drive (m/s²)."""
    lo, hi = float(band[0]), float(band[1])
    d = (np.asarray(first) - np.asarray(second)) / math.sqrt(2.0)
    r_in = band_rms(reference, fs, lo, hi)
    d_in = float(np.sqrt(np.mean(band_limited(d, fs, lo, hi) ** 2)))
    eps = d_in / r_in
    above = band_rms(d, fs, float(np.nextafter(hi, np.inf)), None) if hi < fs / 2 else 0.0
    return {"inband_rms_error": eps, "correlation": 1.0 / math.sqrt(1.0 + eps * eps),
            "out_of_band_error": above / G,
            "instantaneous_peak_error": float(np.max(np.abs(d)) / np.max(np.abs(reference)))}


def replay_best(test, run) -> dict:
    """Play ``run``'s best pass's drive once more on a fresh session of ``test``'s table and
    return ``{"pass", "seed", "floors"}`` (or ``{"pass", "error"}`` if playback stopped: the
    run itself is untouched)."""
    from .stopped import trip_of

    best = run.best
    backend = test.new_backend()
    seed = None
    if hasattr(backend, "seed"):
        seed = test.seed + run.config.iterations + 1
        backend.seed = seed
    try:
        with backend:
            again = play_drive(backend, best.drive)
    except Exception as exc:  # a trip or a failure: the floor is not measured, nothing lost
        trip = trip_of(exc)
        return {"pass": best.index, "error": str(exc),
                **({"interlock_trip": trip.as_dict()} if trip is not None else {})}
    floors = replay_floors(run.reference.data, best.response.channels["acceleration"],
                           again.channels["acceleration"], run.reference.fs, run.signal_band)
    return {"pass": best.index, "seed": seed, "floors": floors}
