"""The verdict of a multi-axis iterate run (``iterate-mimo``), for the report, ``--strict`` and
the campaign summary alike (docs/acceptance.md, "Multi-axis runs").

The last complete pass is judged by :func:`shaketest.signals.axes_criteria.judge_multiaxis`:
each driven axis on the earthquake criteria (its metrics, its reference and declared noise), and
the interplay. Recomputed from the stored series: each undriven translation's in-band coupling
(RMS within the run's band over the largest driven axis's, as the chain computes it) and the
correlation and coherence of every pair of driven translations. Taken as stored with the pass
(the artifact does not hold the table's limits): each held rotation's peak over its limit and
the force fight over the rated force.
"""

from __future__ import annotations

import numpy as np

from ..artifacts import Artifact
from ..defaults import SPECTRUM_BAND_HZ
from ..signals.axes_criteria import AxesInterplay, judge_multiaxis
from ..signals.band_metrics import band_rms
from ..signals.criteria import NoiseContext, Verdict
from ..signals.independence import pairs_independence

ACC = "m/s^2"


def stored_rotations(entry: dict) -> dict:
    """Held rotation -> peak over its limit, as the chain stored it with the pass (triaxial:
    roll, pitch and yaw; 3dof: yaw)."""
    out = dict(entry.get("rotation_peak_fraction_of_limit") or {})
    yaw = entry.get("yaw_peak_fraction_of_limit")
    if yaw is not None:
        out.setdefault("yaw", yaw)
    return {k: float(v) for k, v in out.items()}


def interplay(acceleration: np.ndarray, fs: float, axes, units, driven, band,
              entry: dict, independence_band=SPECTRUM_BAND_HZ) -> AxesInterplay:
    """The interplay of one pass (module doc): ``acceleration`` n × axes, ``driven`` a bool per
    axis, ``entry`` the pass's stored metrics."""
    trans = [k for k, u in enumerate(units) if u == ACC]
    on = [k for k in trans if driven[k]]
    coupling = {}
    if on:
        top = max(band_rms(acceleration[:, k], fs, *band) for k in on)
        for k in trans:
            if not driven[k] and top > 0:
                coupling[axes[k]] = band_rms(acceleration[:, k], fs, *band) / top
    pairs = pairs_independence({axes[k]: acceleration[:, k] for k in on}, fs,
                               independence_band) if len(on) >= 2 else []
    fight = entry.get("force_fight_peak_fraction_of_rated")
    return AxesInterplay(coupling, stored_rotations(entry),
                         None if fight is None else float(fight), pairs)


def contexts(art: Artifact, metrics: dict) -> dict:
    """Driven axis -> (its metrics, its NoiseContext: reference, conditioned band, noise)."""
    ref = art.trace("reference", "reference")
    cond = art.attrs.get("conditioning") or {}
    noise = np.broadcast_to(np.asarray(art.attrs.get("acceleration_noise") or 0.0, float),
                            (len(ref.channels),))
    out = {}
    for axis, m in metrics.items():
        k = ref.channels.index(axis)
        band = (cond.get(axis) or {}).get("band_hz") or list(run_band(art))
        out[axis] = (m, NoiseContext.of(ref.channel(k).data, ref.fs, tuple(band),
                                        float(noise[k])))
    return out


def run_band(art: Artifact) -> tuple[float, float]:
    """The run's band (the coupling's), Hz."""
    from .axes import judged_band

    return judged_band(art)


def mimo_verdict(art: Artifact, spec: dict, metrics: dict | None = None) -> Verdict | None:
    """The verdict of the run's last complete pass (None without one): ``metrics`` the driven
    axes' metrics (the report's recomputed ones; None: those stored with the pass)."""
    from .axes import matched_trace

    entries = art.attrs.get("metrics") or []
    if not entries:
        return None
    entry = entries[-1]
    ref = art.trace("reference", "reference")
    axes, units = ref.channels, ref.channel_units
    names = art.attrs.get("driven") or []
    driven = tuple(a in names for a in axes)
    acc = matched_trace(art, f"passes/{int(entry['index'])}/acceleration", axes)
    play = interplay(acc.as_2d(), acc.fs, axes, units, driven, run_band(art), entry)
    per_axis = metrics if metrics is not None else dict(entry.get("axes") or {})
    return judge_multiaxis(contexts(art, per_axis), play, spec, int(entry["index"]))
