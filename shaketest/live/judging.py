"""What the live view computes from the frames measured so far (docs/live.md): the running
criteria of the verdict, the interlock margins and a sweep's transmissibility.

The criteria are the one judge's (:mod:`shaketest.signals.criteria`), applied to the part of
the stage measured so far: for an iterate pass the metrics of the reference and the achieved
acceleration up to the last frame (:func:`shaketest.signals.metrics.compute_metrics`), so at
the pass's last frame they are the pass's verdict; for a sine the distortion over the part of
its steady window measured (:func:`shaketest.chain.sine.distortion`); for a sweep the largest
distortion and amplitude error of the windows at full amplitude so far.
"""

from __future__ import annotations

import numpy as np

from ..defaults import LIVE_SWEEP_WINDOWS_PER_FRAME
from ..signals.units import G


def criteria_rows(verdict) -> list[dict]:
    """The page's rows of a :class:`~shaketest.signals.criteria.Verdict`."""
    from ..signals.criteria import format_value

    return [{"name": c.name, "what": c.what, "value": format_value(c.name, c.value),
             "threshold": ("≤ " if c.direction == "max" else "≥ ")
             + format_value(c.name, c.threshold), "status": c.status, "verdict": c.text()}
            for c in verdict.criteria]


def earthquake_verdict(stage: dict, acc: np.ndarray, index: int | None):
    """The verdict of an iterate pass over its first ``acc.size`` samples (None: too short to
    judge yet)."""
    from ..errors import InputError
    from ..signals.criteria import NoiseContext, judge
    from ..signals.metrics import compute_metrics
    from ..signals.trace import Trace

    n, fs = acc.size, float(stage["fs"])
    ref = np.asarray(stage["reference"])[:n]
    band = tuple(stage["band"])
    signal_band = tuple(stage.get("signal_band") or band)
    noise = float(stage.get("acceleration_noise") or 0.0)
    try:
        m = compute_metrics(Trace(ref, fs, "m/s^2", "reference"),
                            Trace(np.asarray(acc, dtype=float), fs, "m/s^2", "achieved"),
                            band, signal_band=signal_band, acceleration_noise=noise)
        ctx = NoiseContext.of(ref, fs, signal_band, noise)
    except (InputError, ValueError):
        return None
    return judge(m.as_dict(), stage.get("acceptance"), ctx, index)


def pass_verdict(stage: dict, metrics: dict, index: int):
    """A whole pass's verdict from the metrics the run computed (its ``pass_end`` note)."""
    from ..signals.criteria import NoiseContext, judge

    fs = float(stage["fs"])
    signal_band = tuple(stage.get("signal_band") or stage["band"])
    ctx = NoiseContext.of(np.asarray(stage["reference"]), fs, signal_band,
                          float(stage.get("acceleration_noise") or 0.0))
    return judge(metrics, stage.get("acceptance"), ctx, index)


def sine_verdict(stage: dict, acc: np.ndarray):
    """The sine's verdict over the part of its steady window measured (None: not reached)."""
    from ..chain.sine import distortion
    from ..signals.criteria import judge_sine

    fs, freq = float(stage["fs"]), float(stage["freq"])
    start, stop = stage["window"]
    cycles = int((min(stop, acc.size) - start) * freq / fs)
    if cycles < 1:
        return None
    end = start + int(round(cycles * fs / freq))
    d = distortion(np.asarray(acc[start:end], dtype=float), fs, freq,
                   float(stage["amplitude"]), start / fs)
    return judge_sine({"acc_thd_fundamental_pct": 100 * d.thd_fundamental,
                       "acc_fundamental_g": d.fundamental / G,
                       "amplitude_g": float(stage["amplitude"]) / G})


def sweep_points(stage: dict, start: int, acc: np.ndarray, specimen) -> list[dict]:
    """The transmissibility found in the sweep's samples ``start``… not yet fitted (table
    acceleration ``acc`` and the specimen's, m/s²): windows of at least two cycles (at most
    :data:`~shaketest.defaults.LIVE_SWEEP_WINDOWS_PER_FRAME`), each a point: its frequency
    (Hz), the table's fundamental over the command's, the specimen's over the table's (None
    without a specimen channel), the table's distortion and whether the command was at full
    amplitude there. [] while they span under two cycles (the caller keeps them)."""
    from ..sinetests.tracking import fit_window

    n = acc.size
    phase = np.asarray(stage["phase"])[start:start + n]
    span = phase[-1] - phase[0] if n else 0.0
    windows = min(LIVE_SWEEP_WINDOWS_PER_FRAME, int(span // (4 * np.pi)))
    if windows < 1:
        return []
    freq = np.asarray(stage["frequency"])[start:start + n]
    ref = np.asarray(stage["reference"])[start:start + n]
    # window edges at equal steps of phase: each holds the same number of cycles
    edges = np.searchsorted(phase, np.linspace(phase[0], phase[-1], windows + 1))
    edges[-1] = n
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        cols = [acc[a:b], ref[a:b]] + ([] if specimen is None else [specimen[a:b]])
        fit = fit_window(np.column_stack(cols).astype(float), phase[a:b])
        mag = np.abs(fit.phasor)
        out.append({"f": float(np.mean(freq[a:b])),
                    "table": float(mag[0] / mag[1]) if mag[1] > 0 else None,
                    "specimen": None if specimen is None else float(mag[2] / mag[0]),
                    "thd_pct": float(100 * fit.thd[0]),
                    "steady": bool(np.max(np.abs(ref[a:b])) >= 0.999 * float(stage["amplitude"]))})
    return out


def sweep_verdict(points: list[dict]):
    """The sweep's criteria over the windows at full amplitude found so far (the run's own
    summary leaves the resonances out of the amplitude error; this does not yet)."""
    from ..signals.criteria import judge_sweep

    steady = [p for p in points if p["steady"] and p["table"] is not None]
    if not steady:
        return None
    return judge_sweep({"thd_max_pct": max(p["thd_pct"] for p in steady),
                        "amplitude_error_max_pct": max(100 * abs(p["table"] - 1)
                                                       for p in steady)})


class Margins:
    """The interlock detectors' margins, frame by frame: 1 − |peak| / threshold per detector
    (the fraction of the threshold left; 0 trips), on the channels a frame carries, with the
    ringing detector's filters carried from frame to frame (:mod:`shaketest.safety.interlocks`).
    """

    def __init__(self, interlocks: dict | None, fs: float, piston_area: float | None):
        from ..safety.interlocks import DETECTOR_UNITS, Interlocks

        self.il = Interlocks.from_dict(interlocks)
        self.units = DETECTOR_UNITS
        self.fs, self.area = fs, piston_area
        self.lowest: dict = {}
        self._filters = None
        if self.il is not None and self.il.high_frequency_corner < 0.5 * fs:
            from ..safety.interlocks import ringing_filter

            b, a, alpha = ringing_filter(self.il, fs)
            self._filters = (b, a, np.zeros(2), alpha, np.zeros(1))

    def _ringing(self, acc: np.ndarray) -> float:
        from scipy.signal import lfilter

        b, a, zi, alpha, zms = self._filters
        h, zi[:] = lfilter(b, a, np.nan_to_num(acc), zi=zi)
        ms, zms[:] = lfilter([alpha], [1.0, alpha - 1.0], h * h, zi=zms)
        return float(np.sqrt(np.max(ms))) if ms.size else 0.0

    def frame(self, channels: dict, drive: np.ndarray) -> list[dict]:
        """The margins of one frame (and the lowest so far in the stage)."""
        if self.il is None:
            return []
        peaks = {n: float(np.max(np.abs(channels[n]))) for n in
                 ("displacement", "velocity", "acceleration") if n in channels}
        if "pressure" in channels and self.area:
            peaks["force"] = float(np.max(np.abs(channels["pressure"]))) * self.area
        command = channels.get("reference", drive)
        peaks["tracking_error"] = float(np.max(np.abs(np.asarray(command, dtype=float)
                                                      - channels["displacement"])))
        if self._filters is not None:
            peaks["high_frequency_acceleration"] = self._ringing(channels["acceleration"])
        rows = []
        for name, peak in peaks.items():
            limit = getattr(self.il, name)
            margin = 1.0 - peak / limit
            self.lowest[name] = min(margin, self.lowest.get(name, np.inf))
            rows.append({"detector": name, "peak": peak, "threshold": limit,
                         "units": self.units[name], "margin": margin,
                         "lowest": self.lowest[name]})
        return rows
