"""Acceptance: metrics recomputed from the stored time series, and the response-spectrum check.

The report never trusts the numbers an artifact carries: it recomputes them from the series
stored beside them and flags any disagreement.

* iterate: :func:`shaketest.signals.metrics.compute_metrics` on ``reference/acceleration`` (and
  ``reference/displacement``) against every complete pass's ``response/acceleration`` (and
  ``response/displacement``), with the run's own PSD band ``parameters.config.band``, compared
  with the stored ``iterations[*].metrics`` and ``final_metrics``;
* sine: :func:`shaketest.chain.sine.distortion` on the stored steady-state ``window``, compared with
  the stored ``metrics``.

The qualification check compares the 5 %-damped pseudo-acceleration spectra of achieved (TRS)
and reference (RRS) motion, ``PSA(f) = (2πf)² max|u|`` (Nigam–Jennings, see
:mod:`shaketest.signals.metrics`), at the same log-spaced frequencies as the metrics' TRS/RRS
ratio: it passes when ``1 + lo <= TRS/RRS <= 1 + hi`` at every one of them (default −10 %/+30 %),
judged by the one TRS/RRS judge (:mod:`shaketest.signals.spectrum_judge`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..artifacts import Artifact
from ..defaults import (
    OOB_NOISE_FACTOR,
    OOB_REFERENCE_FRACTION,
    SPECTRUM_BAND_HZ,
    SPECTRUM_DAMPING,
    SPECTRUM_POINTS,
)
from ..defaults import SPECTRUM_TOLERANCE as DEFAULT_TOLERANCE
from ..errors import ArtifactError
from ..signals.metrics import compute_metrics, response_spectrum
from ..signals.spectrum_judge import SpectrumJudgement

#: metrics compared between stored and recomputed (fractions, g²/Hz, ratios)
ITERATE_KEYS = ("peak_error_fraction", "rms_error_fraction", "correlation",
                "psd_deviation_g2_per_hz", "displacement_peak_error_fraction",
                "trs_rrs_ratio_min", "trs_rrs_ratio_max")
#: band metrics (:mod:`shaketest.signals.band_metrics`), compared where the artifact stores them
#: (artifacts made before they existed carry none)
BAND_KEYS = ("inband_rms_error_fraction", "inband_correlation", "out_of_band_error_g",
             "out_of_band_threshold_g", "high_band_rms_g", "high_band_noise_g",
             "instantaneous_peak_error_fraction")
#: relative agreement required between stored and recomputed values
REL_TOL = 1e-6


@dataclass(frozen=True)
class Disagreement:
    """A stored metric that the stored series do not reproduce."""

    where: str
    key: str
    stored: float | None
    recomputed: float | None

    def __str__(self) -> str:
        return (f"{self.where}: {self.key} stored {self.stored!r}, recomputed from the series "
                f"{self.recomputed!r}")


@dataclass
class Recomputation:
    """Metrics recomputed from an artifact's series beside the ones it stores.

    ``final`` and ``stored_final`` are dicts with the keys of
    :meth:`shaketest.signals.metrics.Metrics.as_dict` (iterate) or
    :meth:`shaketest.chain.sine.SineResult.metrics` (sine); ``passes`` holds one recomputed dict per
    complete iterate pass, with its ``iteration`` number.
    """

    final: dict
    stored_final: dict
    passes: list = field(default_factory=list)
    disagreements: list = field(default_factory=list)
    #: the pass the report shows and judges (an iterate run's best pass; None: the last)
    best: int | None = None
    #: what the passes' metrics shared (the reference's PSD and response spectrum)
    cache: dict = field(default_factory=dict, repr=False)

    @property
    def agrees(self) -> bool:
        return not self.disagreements

    @property
    def shown(self) -> dict:
        """The metrics of the pass shown: the best pass, else the last (``final``)."""
        for p in self.passes:
            if p["iteration"] == self.best:
                return {k: v for k, v in p.items() if k != "iteration"}
        return self.final


def _close(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(float(a), float(b), rel_tol=REL_TOL, abs_tol=1e-15)


def compare(stored: dict, recomputed: dict, keys, where: str) -> list[Disagreement]:
    """Every key of ``keys`` whose stored and recomputed values differ beyond :data:`REL_TOL`
    (:data:`BAND_KEYS` only where stored)."""
    keys = tuple(keys) + tuple(k for k in BAND_KEYS if k in stored and k not in keys)
    return [Disagreement(where, k, stored.get(k), recomputed.get(k)) for k in keys
            if not _close(stored.get(k), recomputed.get(k))]


def iterate_band(art: Artifact) -> tuple[float, float]:
    """PSD band of an iterate run's metrics: ``parameters.config.band`` (or ``band``), Hz."""
    p = art.attrs.get("parameters") or {}
    band = (p.get("config") or {}).get("band") or p.get("band")
    if not band or len(band) != 2:
        raise ArtifactError(f"{art.path}: parameters.config.band is missing; re-make it with "
                            "`shaketest iterate`")
    return float(band[0]), float(band[1])


def signal_band(art: Artifact) -> tuple[float, float]:
    """The reference's band, Hz: ``conditioning.band_hz``, else the PSD band."""
    band = (art.attrs.get("conditioning") or {}).get("band_hz")
    return (float(band[0]), float(band[1])) if band else iterate_band(art)


def declared_noise(art: Artifact) -> float:
    """The backend's declared acceleration noise stored with the run, m/s² (0: none)."""
    from ..chain.iterate_artifact import NOISE_KEY

    return float((art.attrs.get("source") or {}).get(NOISE_KEY) or 0.0)


def recompute_iterate(art: Artifact) -> Recomputation:
    """Recompute every complete pass's metrics of an iterate artifact (see module doc)."""
    from ..chain.iterate_artifact import achieved
    from ..chain.levels import reference_at

    band = iterate_band(art)
    extra = {"signal_band": signal_band(art), "acceleration_noise": declared_noise(art)}
    passes, bad = [], []
    cache: dict = {}  # the reference's PSD and response spectrum, once for every pass
    levels: dict = {}  # a staged run's other levels: their references' own
    for entry in art.attrs.get("iterations") or []:
        if not entry.get("complete"):
            continue
        acc, disp = achieved(art, entry["index"])
        ref, ref_d = reference_at(art, entry["index"])
        level = float(entry.get("level", 1.0))
        here = cache if level == 1.0 else levels.setdefault(level, {})
        m = compute_metrics(ref, acc, band, ref_d, disp, cache=here, **extra).as_dict()
        passes.append(dict(m, iteration=entry["index"]))
        bad += compare(entry.get("metrics") or {}, m, ITERATE_KEYS,
                       f"iteration {entry['index']}")
    if not passes:
        raise ArtifactError(f"{art.path}: no complete iteration to show")
    final = {k: v for k, v in passes[-1].items() if k != "iteration"}
    stored_final = art.attrs.get("final_metrics") or {}
    bad += compare(stored_final, final, ITERATE_KEYS, "final_metrics")
    return Recomputation(final, stored_final, passes, bad, cache=cache)


#: sine metrics compared (the keys of SineResult.metrics())
SINE_KEYS = ("acc_thd_fundamental_pct", "acc_thd_total_pct", "acc_peak_error_pct",
             "acc_fundamental_g", "acc_peak_g", "disp_thd_fundamental_pct",
             "disp_thd_total_pct", "disp_peak_error_pct", "disp_fundamental_mm")


def recompute_sine(art: Artifact) -> Recomputation:
    """Recompute a sine artifact's distortion from ``response/*`` over the stored window."""
    from ..backends.interface import Response
    from ..chain.sine import SineResult, SineSpec, distortion
    from ..signals.units import G

    p = art.attrs["parameters"]
    try:
        spec = SineSpec(float(p["freq_hz"]), float(p["amplitude_g"]) * G)
        start, stop = (int(i) for i in art.attrs["window"])
    except (KeyError, TypeError, ValueError):
        raise ArtifactError(f"{art.path}: parameters.freq_hz/amplitude_g or window is "
                            "malformed; re-make it with `shaketest sine`") from None
    fs = float(art.attrs["fs"])
    acc = art.array("response/acceleration")
    disp = art.array("response/displacement")
    if not 0 <= start < stop <= acc.size:
        raise ArtifactError(f"{art.path}: window [{start}, {stop}] is outside the "
                            f"{acc.size} samples; re-make it with `shaketest sine`")
    t0 = start / fs
    da = distortion(acc[start:stop], fs, spec.freq, spec.amplitude, t0)
    dd = distortion(disp[start:stop], fs, spec.freq, spec.displacement_amplitude, t0)
    resp = Response({"acceleration": acc, "displacement": disp}, fs,
                    {"acceleration": "m/s^2", "displacement": "m"})
    final = SineResult(spec, art.trace("drive"), resp, (start, stop), da, dd).metrics()
    stored = art.attrs.get("metrics") or {}
    return Recomputation(final, stored, [], compare(stored, final, SINE_KEYS, "metrics"))


#: TRS against RRS within a tolerance band: the one judge
#: (:class:`shaketest.signals.spectrum_judge.SpectrumJudgement`), every point required
SpectrumCheck = SpectrumJudgement


def spectrum_check(reference, achieved, tolerance=DEFAULT_TOLERANCE, band=SPECTRUM_BAND_HZ,
                   damping: float = SPECTRUM_DAMPING, n: int = SPECTRUM_POINTS) -> SpectrumCheck:
    """Response spectra of ``achieved`` and ``reference`` (Traces, m/s²) over ``band``.

    ``n`` log-spaced frequencies, the grid of :func:`shaketest.signals.metrics.spectrum_ratio`, so
    the extremes of the ratio are the stored ``trs_rrs_ratio_min``/``max``. ``tolerance``
    (fractions, below and above) is taken as given: the report checks ``--tolerance`` once
    (:func:`check_tolerance`), and a specification's ``trs_rrs_min``/``max`` may lie anywhere
    :func:`shaketest.signals.criteria.resolve_spec` accepts.
    """
    f = np.geomspace(band[0], band[1], n)
    rr = response_spectrum(reference, f, damping).psa
    ra = response_spectrum(achieved, f, damping).psa
    return SpectrumCheck(f, ra, rr, damping, tuple(float(x) for x in tolerance))


def iterate_spectrum_check(art: Artifact, tolerance=DEFAULT_TOLERANCE,
                           index: int | None = None, cache: dict | None = None) -> SpectrumCheck:
    """:func:`spectrum_check` of an iterate run's pass ``index`` (default: the last complete),
    in its metrics' band; the reference's spectrum is taken from ``cache`` (the
    :func:`recompute_iterate` metrics' own) when it holds it at these frequencies."""
    from ..chain.iterate_artifact import achieved
    from ..chain.levels import pass_level, reference_at

    fm = art.attrs.get("final_metrics") or {}
    band = tuple(fm.get("spectrum_band_hz") or SPECTRUM_BAND_HZ)
    damping = float(fm.get("damping_ratio", SPECTRUM_DAMPING))
    acc, _ = achieved(art, index)
    f = np.geomspace(band[0], band[1], SPECTRUM_POINTS)
    cached = cache or {}
    if (pass_level(art, index) == 1.0 and cached.get("key", (None,) * 4)[2:] == (band, damping)
            and np.array_equal(cached.get("spectrum_frequencies"), f)):
        return SpectrumCheck(f, response_spectrum(acc, f, damping).psa, cached["psa"], damping,
                             tuple(float(x) for x in tolerance))
    return spectrum_check(reference_at(art, index)[0], acc, tolerance, band, damping)


def out_of_band_line(metrics: dict) -> str | None:
    """PASS/FAIL sentence of the out-of-band check of recomputed iterate ``metrics`` (None for
    metrics without it). The threshold is
    :func:`shaketest.signals.band_metrics.out_of_band_threshold`.
    """

    if "out_of_band_passed" not in metrics:
        return None
    hi = metrics["inband_band_hz"][1]
    err, thr = 1e3 * metrics["out_of_band_error_g"], 1e3 * metrics["out_of_band_threshold_g"]
    verdict = "PASS" if metrics["out_of_band_passed"] else "FAIL"
    noise = metrics.get("acceleration_noise_g") or 0.0
    ref = f"{100 * OOB_REFERENCE_FRACTION:g} % of reference RMS"
    basis = (f"max({OOB_NOISE_FACTOR:g} × declared noise {1e3 * noise:.2g} mg, {ref})" if noise
             else f"{ref}; no sensor noise declared")
    return (f"{verdict}: out-of-band error (> {hi:g} Hz) {err:.3g} mg RMS "
            f"{'<=' if metrics['out_of_band_passed'] else '>'} {thr:.3g} mg [{basis}]")
