"""Per-axis figures of a multi-axis pass, and the cross-axis coupling (docs/multiaxis-chain.md §4).

- every driven axis: the single-axis :class:`~shaketest.signals.metrics.Metrics` of its
  achieved acceleration against its reference (correlation, peak, in-band RMS error, ...);
- every undriven translation: its coupling, the RMS of its measured acceleration over the RMS
  of the driven axes' (the largest of them), a fraction; and the same within the band (the
  accelerometer's white noise spreads to the Nyquist frequency, the coupling does not); on a
  simulator, also from the platen's true (noise-free) acceleration;
- every driven axis's peak error below the band's upper edge (the achieved acceleration
  low-passed there, :func:`shaketest.signals.band_metrics.band_limited`): the part of the peak
  error that the drive update can act on, beside the single-axis peak error of every sample;
- on a table with yaw: the peak |yaw| over the yaw limit and the peak force fight of the
  redundant actuators over one actuator's rated force (docs/multiaxis.md §4); on a table with
  roll and pitch (triaxial), each rotation's peak over its limit (docs/multiaxis.md §9).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import ROTD_POINTS, SPECTRUM_BAND_HZ
from ..plant.multiaxis_model import ROTATIONS
from ..signals.metrics import Metrics, compute_metrics
from ..signals.trace import Trace


@dataclass
class PassMetrics:
    """Figures of one pass (fractions). ``axes`` maps each driven DOF to its Metrics,
    ``coupling`` each undriven translation to RMS(a)/RMS(a_driven)."""

    axes: dict
    coupling: dict
    yaw_fraction: float | None = None
    force_fight_fraction: float | None = None
    inband_peak_error: dict | None = None
    coupling_inband: dict | None = None
    coupling_true: dict | None = None
    rotation_fractions: dict | None = None  # roll, pitch, yaw: peak over limit (triaxial)

    @property
    def worst_inband_error(self) -> float:
        """The largest in-band RMS error of the driven axes, fraction."""
        return max(m.bands.inband_rms_error for m in self.axes.values())

    def as_dict(self) -> dict:
        extra = ({} if self.rotation_fractions is None
                 else {"rotation_peak_fraction_of_limit": dict(self.rotation_fractions)})
        return {**extra, "axes": {d: m.as_dict() for d, m in self.axes.items()},
                "coupling_rms_fraction": dict(self.coupling),
                "yaw_peak_fraction_of_limit": self.yaw_fraction,
                "force_fight_peak_fraction_of_rated": self.force_fight_fraction,
                "inband_peak_error_fraction": dict(self.inband_peak_error or {}),
                "coupling_inband_rms_fraction": dict(self.coupling_inband or {}),
                "coupling_true_rms_fraction": dict(self.coupling_true or {})}


def axis_metrics(run, acceleration, displacement) -> dict[str, Metrics]:
    """:func:`compute_metrics` of every driven DOF (its own conditioned band as signal band)."""
    cond = run.reference.meta.get("conditioning", {})
    noise = np.broadcast_to(run.acceleration_noise, (len(run.dofs),))
    out = {}
    for dof in run.driven:
        band = cond.get(dof, {}).get("band_hz")
        out[dof] = compute_metrics(run.reference.channel(dof), acceleration.channel(dof),
                                   run.config.band, run.reference_displacement.channel(dof),
                                   displacement.channel(dof),
                                   signal_band=tuple(band) if band else None,
                                   acceleration_noise=float(noise[run.dofs.index(dof)]))
    return out


def coupling(acceleration, driven, dofs, band=None) -> dict[str, float]:
    """RMS of each undriven translation's acceleration over the largest driven one's (both
    restricted to ``band``, Hz, when given: :func:`shaketest.signals.band_metrics.band_rms`)."""
    from ..signals.band_metrics import band_rms

    def rms(d):
        x = acceleration.channel(d).data
        if band is not None:
            return band_rms(x, acceleration.fs, band[0], band[1])
        return float(np.sqrt(np.mean(x * x)))

    ref = max(rms(d) for d in driven)
    return {d: (rms(d) / ref if ref > 0 else float("nan"))
            for d in dofs if d not in driven and d not in ROTATIONS}


def inband_peak_error(run, acceleration) -> dict[str, float]:
    """|max|a_lp| − max|r|| / max|r| per driven axis, a_lp the acceleration low-passed at the
    band's upper edge."""
    from ..signals.band_metrics import band_limited

    hi = run.config.band[1]
    out = {}
    for dof in run.driven:
        r = np.max(np.abs(run.reference.channel(dof).data))
        a = band_limited(acceleration.channel(dof).data, acceleration.fs, 0.0, hi)
        out[dof] = float(abs(np.max(np.abs(a)) - r) / r)
    return out


def pass_metrics(run, acceleration, displacement, result) -> PassMetrics:
    """Every figure of one pass (``result``: the pass's MultiAxisResult)."""
    info = run.info
    yaw = fight = None
    if "yaw" in run.dofs:
        yaw = float(np.max(np.abs(displacement.channel("yaw").data))
                    / info.dof_limits["yaw"].stroke)
    rotations = None
    if "roll" in run.dofs:  # every rotation against its limit (a triaxial table)
        rotations = {d: float(np.max(np.abs(displacement.channel(d).data))
                              / info.dof_limits[d].stroke) for d in run.dofs if d in ROTATIONS}
    if "force_fight" in result.names:
        rated = min(lim.force for lim in info.actuator_limits.values())
        fight = float(np.max(np.abs(result["force_fight"])) / rated)
    true = None
    if all(f"true.{d}.acceleration" in result.names for d in run.dofs):
        true = coupling(Trace(np.column_stack([result[f"true.{d}.acceleration"]
                                               for d in run.dofs]), acceleration.fs,
                              acceleration.units, "true", channel_names=run.dofs),
                        run.driven, run.dofs)
    return PassMetrics(axis_metrics(run, acceleration, displacement),
                       coupling(acceleration, run.driven, run.dofs), yaw, fight,
                       inband_peak_error(run, acceleration),
                       coupling(acceleration, run.driven, run.dofs, run.config.band), true,
                       rotations)


def _pair(trace):
    """The (n × 2) horizontal pair X, Y of a DOF trace."""
    from ..signals.trace import Trace

    return Trace.stack([trace.channel("x"), trace.channel("y")], name=trace.name)


def rotd_ratio(reference, acceleration, frequencies=None) -> dict | None:
    """RotD50 and RotD100 of the achieved horizontal pair over the reference's (min, max over
    the spectrum band), or None unless both X and Y are present
    (:func:`shaketest.signals.rotd.rotd_spectrum`)."""
    from ..signals.rotd import rotd_spectrum

    if not {"x", "y"} <= set(reference.channels):
        return None
    f = np.geomspace(*SPECTRUM_BAND_HZ, ROTD_POINTS) if frequencies is None else frequencies
    ref = rotd_spectrum(_pair(reference), f)
    ach = rotd_spectrum(_pair(acceleration), f)
    r50, r100 = ach.rotd50 / ref.rotd50, ach.rotd100 / ref.rotd100
    return {"frequency_hz": f.tolist(), "rotd50_ratio_min": float(r50.min()),
            "rotd50_ratio_max": float(r50.max()), "rotd100_ratio_min": float(r100.min()),
            "rotd100_ratio_max": float(r100.max()),
            "reference": ref.as_dict(), "achieved": ach.as_dict()}

