"""The acceptance specification and its one judge (docs/acceptance.md, "The acceptance
specification").

Every earthquake run, sine test and sweep is judged here and nowhere else: ``iterate``'s text
and ``--json``, ``report`` (and ``--strict``) and the campaign summary all call :func:`judge`
(or :func:`judge_sine`, :func:`judge_sweep`) and show its :class:`Verdict`. ``passed`` means
every criterion holds.

A criterion that noise limits carries its **floor**: the value the declared sensor noise alone
would give on this table and record (:class:`NoiseContext`). A failing criterion whose
threshold is stricter than its floor reads "at the floor (×F)" instead of a bare FAIL, F the
value over the floor (1: the noise's own value); the threshold stays what it is and the
criterion still fails: no table can meet it with this sensor.

Inputs are the metric dicts of :meth:`shaketest.signals.metrics.Metrics.as_dict` (accelerations
in g, errors as fractions); the noise and the reference in SI (m/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..defaults import (
    ACCEPT_AXES_COHERENCE,
    ACCEPT_AXES_CORRELATION,
    ACCEPT_CORRELATION,
    ACCEPT_COUPLING,
    ACCEPT_FORCE_FIGHT,
    ACCEPT_HIGH_BAND_RATIO,
    ACCEPT_INBAND_RMS_ERROR,
    ACCEPT_INSTANTANEOUS_PEAK_ERROR,
    ACCEPT_PGA_ERROR,
    ACCEPT_ROTATION,
    ACCEPT_SINE_AMPLITUDE_ERROR_PCT,
    ACCEPT_SINE_DISTORTION_PCT,
    OOB_NOISE_FACTOR,
    OOB_REFERENCE_FRACTION,
    SPECTRUM_TOLERANCE,
    WORSENING_FRACTION,
    WORSENING_PASSES,
)
from ..errors import InputError
from .noise_floor import NoiseContext
from .spectrum_judge import bounds
from .units import G

__all__ = ["NoiseContext", "Verdict", "CriterionResult", "judge", "judge_sine", "judge_sweep",
           "resolve_spec", "parse_accept", "worsening", "best_index", "format_value"]

#: (name, metric key, "max" (value <= threshold) or "min" (value >= threshold), what it is,
#: default threshold, source) of an earthquake run's criteria, in the order they are shown
EARTHQUAKE = (
    ("correlation", "inband_correlation", "min", "in-band correlation",
     ACCEPT_CORRELATION, "lab practice"),
    ("inband_rms_error", "inband_rms_error_fraction", "max", "in-band RMS error",
     ACCEPT_INBAND_RMS_ERROR, "lab practice"),
    ("instantaneous_peak_error", "instantaneous_peak_error_fraction", "max",
     "largest instantaneous error / reference peak", ACCEPT_INSTANTANEOUS_PEAK_ERROR,
     "lab practice"),
    ("pga_error", "peak_error_fraction", "max", "PGA error", ACCEPT_PGA_ERROR,
     "lab practice"),
    ("out_of_band_error", "out_of_band_error_g", "max", "out-of-band error RMS (g)", None,
     "max(3 σ, 2 % of reference RMS), docs/acceptance.md"),
    ("high_band_ratio", "high_band_noise_ratio", "max", "50–500 Hz content / sensor noise",
     ACCEPT_HIGH_BAND_RATIO, "lab practice"),
    ("trs_rrs_min", "trs_rrs_ratio_min", "min", "TRS/RRS, lowest", bounds(SPECTRUM_TOLERANCE)[0],
     "−10 %/+30 %, the usual qualification band"),
    ("trs_rrs_max", "trs_rrs_ratio_max", "max", "TRS/RRS, highest", bounds(SPECTRUM_TOLERANCE)[1],
     "−10 %/+30 %, the usual qualification band"),
    # when the stroke fit changed the record: the TRS against the record as given, judged
    # against the TRS/RRS thresholds (n/a when the record was played as given)
    ("trs_given_min", "trs_given.ratio_min", "min", "TRS / record as given, lowest", None,
     "as trs_rrs_min"),
    ("trs_given_max", "trs_given.ratio_max", "max", "TRS / record as given, highest", None,
     "as trs_rrs_max"),
)
#: (name, direction, what, default, source) of the criteria of a multi-axis run's interplay
#: (:mod:`shaketest.signals.axes_criteria`), one result per axis or pair (``coupling(y)``)
MULTIAXIS = (
    ("coupling", "max", "in-band RMS of an undriven translation / the largest driven one's",
     ACCEPT_COUPLING, "lab practice"),
    ("rotation", "max", "peak of a held rotation / its limit", ACCEPT_ROTATION, "lab practice"),
    ("force_fight", "max", "peak force fight / rated force of one actuator", ACCEPT_FORCE_FIGHT,
     "lab practice"),
    ("axes_correlation", "max", "|correlation| of two achieved axes", ACCEPT_AXES_CORRELATION,
     "IEEE 344 / AC156 practice: independent components"),
    ("axes_coherence", "max", "mean coherence of two achieved axes", ACCEPT_AXES_COHERENCE,
     "IEEE 344 / AC156 practice: independent components"),
)
#: settings of the out-of-band threshold, settable like the thresholds
OOB_SETTINGS = {"out_of_band_noise_factor": OOB_NOISE_FACTOR,
                "out_of_band_reference_fraction": OOB_REFERENCE_FRACTION}
#: (name, metric key, direction, what, default, source) of a sine test's and a sweep's
SINE = (("sine_distortion_pct", "acc_thd_fundamental_pct", "max",
         "acceleration distortion re fundamental (%)", ACCEPT_SINE_DISTORTION_PCT,
         "IEC 60068-2-6"),
        ("sine_amplitude_error_pct", "amplitude_error_pct", "max",
         "fundamental amplitude error (%)", ACCEPT_SINE_AMPLITUDE_ERROR_PCT, "IEC 60068-2-6"))
SWEEP = (("sine_distortion_pct", "thd_max_pct", "max", "largest distortion (%)",
          ACCEPT_SINE_DISTORTION_PCT, "IEC 60068-2-6"),
         ("sine_amplitude_error_pct", "amplitude_error_max_pct", "max",
          "largest amplitude error outside resonances (%)", ACCEPT_SINE_AMPLITUDE_ERROR_PCT,
          "IEC 60068-2-6"))


def default_spec() -> dict:
    """Every settable name with its default (out-of-band threshold: its two settings)."""
    spec = {name: thr for name, _, _, _, thr, _ in EARTHQUAKE + SINE if thr is not None}
    return {**spec, **OOB_SETTINGS}


def multiaxis_defaults() -> dict:
    """The multi-axis criteria's names with their defaults: settable everywhere, but kept
    out of :func:`resolve_spec`'s result unless a layer sets them, so a single-axis run stores
    the specification it always did."""
    return {name: thr for name, _, _, thr, _ in MULTIAXIS}


def resolve_spec(*layers, where: str = "[acceptance]") -> dict:
    """The defaults overlaid with each of ``layers`` (dicts, later ones win), every name and
    value checked.

    Parameters
    ----------
    layers : dict or (dict, str)
        A table, or a table and where it came from (named in errors).

    Raises
    ------
    InputError
        An unknown name or a value that is not a finite number, naming where it came from.
    """
    spec = default_spec()
    known = {**spec, **multiaxis_defaults()}
    for layer in layers:
        table, source = layer if isinstance(layer, tuple) else (layer, where)
        for name, value in (table or {}).items():
            if name not in known:
                raise InputError(f"{source}: unknown acceptance criterion '{name}' (known: "
                                 f"{', '.join(known)})")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value >= 0):
                raise InputError(f"{source}: acceptance '{name}' = {value!r} must be a "
                                 "number >= 0")
            spec[name] = float(value)
    return spec


def parse_accept(items, where: str = "--accept") -> dict:
    """``["inband_rms_error=0.02", ...]`` as a table for :func:`resolve_spec`.

    Raises
    ------
    InputError
        An item that is not ``NAME=NUMBER``.
    """
    out = {}
    for item in items or ():
        name, sep, value = str(item).partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise InputError(f"{where} {item!r}: give NAME=VALUE, e.g. {where} "
                             "inband_rms_error=0.02")
    resolve_spec((out, where))
    return out


@dataclass(frozen=True)
class CriterionResult:
    """One criterion judged: its value against its threshold, beside its floor."""

    name: str
    what: str
    direction: str
    value: float | None
    threshold: float
    floor: float | None = None
    floor_measured: float | None = None

    @property
    def passed(self) -> bool:
        """Holds; a criterion without a value (none declared to measure it) is not judged."""
        if self.value is None:
            return True
        if self.direction == "max":
            return self.value <= self.threshold
        return self.value >= self.threshold

    @property
    def below_floor(self) -> bool:
        """The threshold is stricter than what noise alone allows (measured floor first)."""
        floor = self.floor_measured if self.floor_measured is not None else self.floor
        if floor is None:
            return False
        return self.threshold < floor if self.direction == "max" else self.threshold > floor

    @property
    def factor(self) -> float | None:
        """The value over its floor (for a ``min`` criterion its shortfall from 1 over the
        floor's): 1 at the floor, 3 three times the noise's own."""
        floor = self.floor_measured if self.floor_measured is not None else self.floor
        if floor is None or self.value is None:
            return None
        if self.direction == "max":
            return self.value / floor if floor > 0 else None
        return (1.0 - self.value) / (1.0 - floor) if floor < 1 else None

    @property
    def status(self) -> str:
        """``PASS``, ``FAIL``, ``AT FLOOR`` (failing with the threshold below the floor) or
        ``n/a``."""
        if self.value is None:
            return "n/a"
        if self.passed:
            return "PASS"
        return "AT FLOOR" if self.below_floor and self.factor is not None else "FAIL"

    def text(self) -> str:
        """``PASS``, ``FAIL``, ``n/a`` or ``at the floor (×1.06)``."""
        if self.status == "AT FLOOR":
            return f"at the floor (×{self.factor:.2f})"
        return self.status

    def as_dict(self) -> dict:
        return {"name": self.name, "value": self.value, "threshold": self.threshold,
                "floor": self.floor, "floor_measured": self.floor_measured,
                "passed": self.passed, "status": self.status, "verdict": self.text(),
                "direction": self.direction, "what": self.what, "factor": self.factor}


@dataclass
class Verdict:
    """Every criterion of one run (one pass) judged; ``passed`` when each holds."""

    criteria: list
    iteration: int | None = None
    warnings: list = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.criteria)

    @property
    def failing(self) -> list:
        return [c for c in self.criteria if not c.passed]

    def banner(self) -> str:
        """``PASS`` or ``FAIL`` (``FAIL, at the floor`` when only floor-limited ones fail)."""
        if self.passed:
            return "PASS"
        if all(c.status == "AT FLOOR" for c in self.failing):
            return "FAIL, at the floor"
        return "FAIL"

    def line(self) -> str:
        """One line: ``FAIL: in-band RMS error 3.2 % > 3 % (at the floor (×1.06)); ...``."""
        if self.passed:
            na = sum(c.value is None for c in self.criteria)
            return (f"PASS: all {len(self.criteria) - na} criteria judged hold"
                    + (f" ({na} not judged: no value, e.g. no sensor noise declared)"
                       if na else ""))
        parts = [f"{c.name} {_fmt(c.name, c.value)} "
                 f"{'>' if c.direction == 'max' else '<'} {_fmt(c.name, c.threshold)}"
                 + (f" ({c.text()})" if c.status == "AT FLOOR" else "") for c in self.failing]
        return f"{self.banner()}: " + "; ".join(parts)

    def as_dict(self) -> dict:
        return {"passed": self.passed, "banner": self.banner(), "iteration": self.iteration,
                "criteria": [c.as_dict() for c in self.criteria], "warnings": self.warnings,
                "line": self.line()}


def _fmt(name: str, value) -> str:
    """A criterion's value as text in its natural unit."""
    if value is None:
        return "—"
    name = name.split("(")[0]  # a multi-axis run's per-axis or per-pair name: correlation(x)
    if name in ("coupling", "rotation", "force_fight"):
        return f"{100 * value:.3g} %"
    if name in ("correlation",):
        return f"{100 * value:.3f} %"
    if name.endswith("_pct"):
        return f"{value:.3g} %"
    if name in ("inband_rms_error", "instantaneous_peak_error", "pga_error"):
        return f"{100 * value:.3g} %" if 100 * value < 9.95 else f"{100 * value:.2f} %"
    if name == "out_of_band_error":
        return f"{1e3 * value:.3g} mg"
    return f"{value:.3g}"


def format_value(name: str, value) -> str:
    """:func:`_fmt` for the report's tables."""
    return _fmt(name, value)


def judge(metrics: dict, spec: dict | None, context: NoiseContext,
          iteration: int | None = None, measured_floors: dict | None = None) -> Verdict:
    """The verdict of an earthquake run's metrics (one pass) under ``spec``.

    Parameters
    ----------
    metrics : dict
        :meth:`~shaketest.signals.metrics.Metrics.as_dict` of the pass.
    spec : dict or None
        :func:`resolve_spec` output (None: the defaults).
    context : NoiseContext
        The reference and declared noise of the run.
    iteration : int, optional
        The pass judged (shown).
    measured_floors : dict, optional
        Floors measured by a replay (criterion name → value), shown beside the computed ones
        and used for "at the floor" when given.
    """
    spec = resolve_spec(spec or {})
    floors = context.floors()
    measured = measured_floors or {}
    out = []
    for name, key, direction, what, _, _ in EARTHQUAKE:
        if name == "out_of_band_error":
            threshold = context.out_of_band_threshold(spec) / G
        elif name.startswith("trs_given"):
            threshold = spec[name.replace("trs_given", "trs_rrs")]
        else:
            threshold = spec[name]
        value = _lookup(metrics, key)
        out.append(CriterionResult(name, what, direction,
                                   None if value is None else float(value), threshold,
                                   floors.get(name), measured.get(name)))
    return Verdict(out, iteration)


def _lookup(metrics: dict, key: str):
    """``metrics[key]``, ``a.b`` reading a nested dict (None when absent)."""
    value = metrics
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return value


def judge_sine(metrics: dict, spec: dict | None = None) -> Verdict:
    """The verdict of a sine test's metrics (:meth:`shaketest.chain.sine.SineResult.metrics`):
    distortion and the fundamental's amplitude error against the demanded amplitude."""
    spec = resolve_spec(spec or {})
    m = dict(metrics)
    if m.get("acc_fundamental_g") is not None and m.get("amplitude_g"):
        m["amplitude_error_pct"] = 100 * abs(m["acc_fundamental_g"] / m["amplitude_g"] - 1)
    return Verdict([CriterionResult(name, what, d, _num(m.get(key)), spec[name])
                    for name, key, d, what, _, _ in SINE])


def judge_sweep(summary: dict, spec: dict | None = None) -> Verdict:
    """The verdict of a sweep's summary (:meth:`shaketest.sinetests.sweep_result
    .SweepResult.summary`): largest distortion and amplitude error outside the resonances."""
    spec = resolve_spec(spec or {})
    return Verdict([CriterionResult(name, what, d, _num(summary.get(key)), spec[name])
                    for name, key, d, what, _, _ in SWEEP])


def _num(x):
    return None if x is None else float(x)


def worsening(verdicts: list[Verdict]) -> list[str]:
    """Warnings for every criterion that worsened in each of the last
    :data:`~shaketest.defaults.WORSENING_PASSES` passes, by at least
    :data:`~shaketest.defaults.WORSENING_FRACTION` in all (``verdicts`` in pass order)."""
    k = WORSENING_PASSES
    if len(verdicts) < k + 1:
        return []
    out = []
    for i, c in enumerate(verdicts[-1].criteria):
        vals = [v.criteria[i].value for v in verdicts[-(k + 1):]]
        if any(x is None for x in vals):
            continue
        sign = 1.0 if c.direction == "max" else -1.0
        steps = [sign * (b - a) for a, b in zip(vals, vals[1:], strict=False)]
        badness = [sign * x if c.direction == "max" else 1.0 - x for x in vals]
        total = (badness[-1] - badness[0]) / abs(badness[0]) if badness[0] else 0.0
        if all(s > 0 for s in steps) and total >= WORSENING_FRACTION:
            first = verdicts[-(k + 1)].iteration
            out.append(f"{c.name} worsened in each of the last {k} passes: "
                       f"{_fmt(c.name, vals[0])} (pass {first}) → "
                       f"{_fmt(c.name, vals[-1])} (pass {verdicts[-1].iteration})")
    return out


def best_index(verdicts: list[Verdict], inband_errors: list[float]) -> int:
    """Position of the best pass: the fewest failing criteria, then the lowest in-band RMS
    error (what the drive update minimises), then the earliest."""
    keys = [(len(v.failing), e, i) for i, (v, e) in enumerate(zip(verdicts, inband_errors,
                                                                  strict=True))]
    return min(keys)[2]
