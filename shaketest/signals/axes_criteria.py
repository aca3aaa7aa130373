"""The verdict of a multi-axis run: every driven axis judged as a single-axis run, and the
axes' interplay (docs/acceptance.md, "Multi-axis runs").

One judge for the report (and ``--strict``) and the campaign summary: :func:`judge_multiaxis`.
Each driven axis's metrics go through :func:`shaketest.signals.criteria.judge` with that
axis's reference and declared noise (criteria named ``correlation(x)``, ...); then the
interplay, each criterion of :data:`~shaketest.signals.criteria.MULTIAXIS` once per axis or
pair it concerns:

- ``coupling(y)``: an undriven translation's in-band RMS over the largest driven one's;
- ``rotation(pitch)``: the peak of a held rotation over its limit;
- ``force_fight``: the peak force the redundant actuators spend against each other over one
  actuator's rated force (tables with more actuators than DOF);
- ``axes_correlation(x-z)``, ``axes_coherence(x-z)``: |ρ| and the mean coherence of two
  driven translations' achieved accelerations (:mod:`shaketest.signals.independence`).

A figure the run has no means to give (no undriven axis, no rotation, no redundant actuator,
one driven axis) is not a criterion of it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from .criteria import (
    MULTIAXIS,
    CriterionResult,
    NoiseContext,
    Verdict,
    judge,
    multiaxis_defaults,
    resolve_spec,
)


@dataclass
class AxesInterplay:
    """What a multi-axis pass did between its axes (fractions; module doc).

    Parameters
    ----------
    coupling : dict
        Undriven translation -> in-band RMS over the largest driven one's.
    rotations : dict
        Held rotation -> peak over its limit.
    force_fight : float or None
        Peak force fight over one actuator's rated force (None: no redundant actuator).
    pairs : list of PairIndependence
        Every pair of driven translations, from the achieved accelerations.
    """

    coupling: dict = field(default_factory=dict)
    rotations: dict = field(default_factory=dict)
    force_fight: float | None = None
    pairs: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"coupling_inband_rms_fraction": dict(self.coupling),
                "rotation_peak_fraction_of_limit": dict(self.rotations),
                "force_fight_peak_fraction_of_rated": self.force_fight,
                "independence": [p.as_dict() for p in self.pairs]}


def _what(name: str) -> tuple[str, str]:
    row = next(r for r in MULTIAXIS if r[0] == name)
    return row[1], row[2]


def _result(name: str, key: str | None, value, spec: dict, what: str | None = None):
    direction, default_what = _what(name)
    label = f"{name}({key})" if key else name
    return CriterionResult(label, what or default_what, direction,
                           None if value is None else float(value), spec[name])


def judge_interplay(interplay: AxesInterplay, spec: dict | None = None) -> list:
    """The interplay's criteria (module doc) under ``spec`` (None: the defaults)."""
    spec = {**multiaxis_defaults(), **resolve_spec(spec or {})}
    out = [_result("coupling", axis, v, spec) for axis, v in sorted(interplay.coupling.items())]
    out += [_result("rotation", axis, v, spec) for axis, v in interplay.rotations.items()]
    if interplay.force_fight is not None:
        out.append(_result("force_fight", None, interplay.force_fight, spec))
    for p in interplay.pairs:
        out.append(_result("axes_correlation", p.name, abs(p.correlation), spec,
                           f"|correlation| of achieved {p.axes[0]} and {p.axes[1]} "
                           f"(ρ = {p.correlation:+.3f})"))
        out.append(_result("axes_coherence", p.name, p.coherence, spec,
                           f"mean coherence of achieved {p.axes[0]} and {p.axes[1]}, "
                           f"{p.band_hz[0]:g}–{p.band_hz[1]:g} Hz"))
    return out


def judge_multiaxis(axes: dict, interplay: AxesInterplay, spec: dict | None = None,
                    iteration: int | None = None) -> Verdict:
    """The verdict of one multi-axis pass.

    Parameters
    ----------
    axes : dict
        Driven axis -> (metrics dict of :meth:`~shaketest.signals.metrics.Metrics.as_dict`,
        :class:`NoiseContext` of that axis's reference and noise).
    interplay : AxesInterplay
    spec : dict or None
        :func:`~shaketest.signals.criteria.resolve_spec` output (None: the defaults).
    """
    spec = resolve_spec(spec or {})
    out = []
    for axis, (metrics, context) in axes.items():
        for c in judge(metrics, spec, context).criteria:
            out.append(dataclasses.replace(c, name=f"{c.name}({axis})",
                                           what=f"{c.what}, axis {axis}"))
    return Verdict(out + judge_interplay(interplay, spec), iteration)


__all__ = ["AxesInterplay", "NoiseContext", "judge_interplay", "judge_multiaxis"]
