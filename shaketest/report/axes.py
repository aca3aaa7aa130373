"""Multi-channel runs in the report: what is read from them and recomputed, per axis.

A multi-channel ``impedance`` artifact (root attribute ``inputs``, docs/artifacts.md) is read
with :func:`shaketest.chain.impedance_artifact.read_frf_group`. A multi-axis iterate run is the
``iterate-mimo`` artifact `shaketest iterate` writes on a multi-axis plant
(:mod:`shaketest.chain.mimo_iterate_artifact`); the report reads, and needs, only:

- ``reference`` (n × DOF, ``channels``, ``channel_units``); ``reference_displacement``,
  optional; root attributes ``driven`` (the DOF with a reference) and ``metrics`` (one entry
  with ``index`` per complete pass);
- ``passes/<index>/acceleration`` of every entry of ``metrics`` and ``baseline/acceleration``
  (the diagonal-only pass, shown as pass 0) when present, with the reference's channel names
  (matched by name, any column order; ``x.acceleration`` also matches ``x``); the
  ``displacement`` beside each, optional;
- ``impedance/...`` (:func:`~shaketest.chain.impedance_artifact.add_frf_group`), optional;
- ``band`` (else ``parameters.config.band``, else 0.25–20 Hz), ``conditioning.<dof>.band_hz``
  (each axis's signal band) and ``acceleration_noise`` (per DOF, m/s²), optional.

Every figure shown is recomputed here from those series: per driven axis in m/s², the metrics
of :func:`shaketest.signals.metrics.compute_metrics` with the arguments the chain used
(:func:`shaketest.chain.mimo_metrics.axis_metrics`, so they equal the stored ones) and the
response-spectrum check; for every undriven axis, the cross-axis coupling
RMS(a_undriven)/RMS(a_driven) per pass against every driven axis of the same units (also
within the band, where sensor noise outside it does not count); and, when the axes include
``x`` and ``y`` in m/s², RotD50/RotD100 of achieved and reference
(:mod:`shaketest.signals.rotd`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..artifacts import Artifact
from ..defaults import BAND_HZ
from ..defaults import SPECTRUM_BAND_HZ as SPECTRUM_BAND
from ..errors import ArtifactError
from ..signals.band_metrics import band_rms
from ..signals.frf import Frf
from ..signals.metrics import compute_metrics
from ..signals.rotd import RotDSpectrum, rotd_spectrum
from ..signals.trace import Trace
from .acceptance import ITERATE_KEYS, compare, spectrum_check

#: names of the horizontal pair RotD50/RotD100 is computed for (case-insensitive)
HORIZONTAL = ("x", "y")
ACC = "m/s^2"


def is_multichannel(art: Artifact) -> bool:
    """A multi-channel impedance (``inputs``) or a multi-axis iterate run (``iterate-mimo``)."""
    if art.kind == "impedance":
        return "inputs" in art.attrs
    return art.kind == "iterate-mimo"


def read_frf(art: Artifact, prefix: str) -> Frf:
    """The multi-channel FRF under ``prefix`` ("" for an impedance artifact's root)."""
    from ..chain.impedance_artifact import read_frf_group

    return read_frf_group(art, prefix)


def frf_groups(art: Artifact) -> list[tuple[str, Frf]]:
    """(name, FRF) of a multi-axis iterate run's stored impedance (the pretest's H1)."""
    ds = art.datasets.get("impedance/frequency")
    return [("identified", read_frf(art, "impedance"))] if ds is not None and \
        "inputs" in ds.attrs else []


def impedance_summary(art: Artifact) -> dict:
    """In-band multiple coherence, condition number and regularised share of an impedance."""
    from ..chain.regularize import tikhonov_lambda

    frf = read_frf(art, "")
    band = tuple(float(b) for b in art.attrs["band"])
    sel = frf.in_band(band) & (frf.frequency > 0)
    if not sel.any():
        raise ArtifactError(f"{art.path}: no frequency of the impedance lies in its band "
                            f"{band[0]:g}–{band[1]:g} Hz; re-make it with `shaketest identify`")
    coh = frf.coherence[sel]
    worst = np.unravel_index(int(np.argmin(coh)), coh.shape)
    lam = tikhonov_lambda(frf.H, frf.coherence, float(art.attrs["coherence_min"]),
                          float(art.attrs["condition_max"]))
    cond = frf.condition[sel] if frf.condition is not None else np.linalg.cond(frf.H[sel])
    return {"band_hz": list(band), "inputs": list(frf.inputs), "outputs": list(frf.outputs),
            "mean_coherence": float(coh.mean()), "min_coherence": float(coh.min()),
            "worst_frequency_hz": float(frf.frequency[sel][worst[0]]),
            "worst_output": frf.outputs[worst[1]],
            "max_condition_number": float(cond.max()),
            "fraction_regularized": float(np.mean(lam[sel] > 0))}


@dataclass
class AxisPass:
    """One complete pass of a multi-channel run: per-axis metrics and cross-axis coupling.

    ``metrics`` maps a driven axis (m/s²) to :meth:`~shaketest.signals.metrics.Metrics.as_dict`;
    ``coupling`` maps ``(undriven, driven)`` to RMS(a_undriven)/RMS(a_driven), and
    ``coupling_inband`` to the same ratio within the run's band (from the spectrum,
    :func:`~shaketest.signals.band_metrics.band_rms`), which leaves out the sensor noise outside
    it.
    """

    iteration: int
    metrics: dict
    coupling: dict
    coupling_inband: dict = field(default_factory=dict)


@dataclass
class AxesAnalysis:
    """What the report recomputed from a multi-channel iterate run (see the module doc)."""

    axes: tuple
    units: tuple
    driven: tuple
    band: tuple
    reference: Trace
    reference_displacement: Trace | None
    achieved: Trace
    achieved_displacement: Trace | None
    passes: list
    checks: dict = field(default_factory=dict)
    rotd_reference: RotDSpectrum | None = None
    rotd_achieved: RotDSpectrum | None = None
    disagreements: list = field(default_factory=list)

    @property
    def agrees(self) -> bool:
        """Every per-axis metric the run stores is reproduced from its stored series."""
        return not self.disagreements

    @property
    def final(self) -> AxisPass:
        return self.passes[-1]

    @property
    def passed(self) -> bool:
        """Every driven axis's response spectrum within tolerance."""
        return all(c.passed for c in self.checks.values())

    def pair(self) -> tuple[str, str] | None:
        """The names of the x and y axes when both are acceleration channels."""
        low = {a.lower(): a for a, u in zip(self.axes, self.units, strict=True) if u == ACC}
        return (low["x"], low["y"]) if all(h in low for h in HORIZONTAL) else None


def judged_band(art: Artifact) -> tuple[float, float]:
    """The band a multi-axis run is judged in (Hz): the artifact's own, else the default."""
    p = art.attrs.get("parameters") or {}
    band = art.attrs.get("band") or (p.get("config") or {}).get("band") or BAND_HZ
    return float(band[0]), float(band[1])


def _metric_options(art: Artifact, axes: tuple) -> list[dict]:
    """Per axis, the ``signal_band`` and ``acceleration_noise`` the chain's metrics used."""
    cond = art.attrs.get("conditioning") or {}
    noise = np.broadcast_to(np.asarray(art.attrs.get("acceleration_noise") or 0.0, float),
                            (len(axes),))
    out = []
    for k, axis in enumerate(axes):
        band = (cond.get(axis) or {}).get("band_hz")
        out.append({"signal_band": tuple(band) if band else None,
                    "acceleration_noise": float(noise[k])})
    return out


def _column(channels: tuple, axis: str, quantity: str) -> int | None:
    """Index of ``axis`` among ``channels``: named ``axis`` or ``axis.quantity``."""
    for name in (axis, f"{axis}.{quantity}"):
        if name in channels:
            return channels.index(name)
    return None


def matched_trace(art: Artifact, key: str, axes: tuple) -> Trace:
    """The (n × axes) trace ``key`` with its columns in the order of ``axes``, matched by
    name: a column is named as the axis (``x``) or as the axis and the dataset's quantity
    (``x.acceleration``, as the multi-axis simulator names its channels)."""
    tr = art.trace(key)
    quantity = key.rsplit("/", 1)[-1]
    cols = [_column(tr.channels, a, quantity) for a in axes]
    if None in cols:
        raise ArtifactError(f"{art.path}: dataset '{key}' has channels {list(tr.channels)}, "
                            f"the reference has {list(axes)}; re-make it with `shaketest "
                            "iterate`")
    return Trace(tr.as_2d()[:, cols], tr.fs, tuple(tr.channel_units[c] for c in cols), key,
                 channel_names=axes)


def _optional(art: Artifact, key: str, axes: tuple) -> Trace | None:
    return matched_trace(art, key, axes) if art.has(key) else None


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def _pass(ref: Trace, ref_d, acc: Trace, disp, driven, band, index, options) -> AxisPass:
    if acc.npts != ref.npts:
        raise ArtifactError(f"pass {index}: response has {acc.npts} samples, reference "
                            f"{ref.npts}; re-make the artifact with `shaketest iterate`")
    metrics, coupling = {}, {}
    units = ref.channel_units
    for k, axis in enumerate(ref.channels):
        if driven[k] and units[k] == ACC:
            dr = None if ref_d is None or disp is None else ref_d.channel(k)
            da = None if dr is None else disp.channel(k)
            metrics[axis] = compute_metrics(ref.channel(k), acc.channel(k), band, dr, da,
                                            **options[k]).as_dict()
    a = acc.as_2d()
    inband = {}
    for u, un in enumerate(ref.channels):
        for d, dn in enumerate(ref.channels):
            if not driven[u] and driven[d] and units[u] == units[d] and _rms(a[:, d]) > 0:
                coupling[(un, dn)] = _rms(a[:, u]) / _rms(a[:, d])
                inband[(un, dn)] = (band_rms(a[:, u], acc.fs, *band)
                                    / band_rms(a[:, d], acc.fs, *band))
    return AxisPass(index, metrics, coupling, inband)


def analyse_axes(art: Artifact, tolerance) -> AxesAnalysis:
    """Per-axis metrics of every complete pass, checks and RotD of the last (module doc).

    Raises
    ------
    ArtifactError
        No complete pass, a response whose channels or length differ from the reference's.
    """
    ref = art.trace("reference", "reference")
    axes, units = ref.channels, ref.channel_units
    ref_d = _optional(art, "reference_displacement", axes)
    names = art.attrs.get("driven")
    driven = tuple(a in names if names is not None else bool(np.any(ref.channel(a).data != 0))
                   for a in axes)
    band, options = judged_band(art), _metric_options(art, axes)
    passes, last = [], None
    for key, index in stored_passes(art):
        acc = matched_trace(art, f"{key}/acceleration", axes)
        disp = _optional(art, f"{key}/displacement", axes)
        passes.append(_pass(ref, ref_d, acc, disp, driven, band, index, options))
        last = (acc, disp)
    if not passes:
        raise ArtifactError(f"{art.path}: no complete iteration to show")
    out = AxesAnalysis(axes, units, driven, band, ref, ref_d, last[0], last[1], passes)
    out.disagreements = _disagreements(art, passes)
    for k, axis in enumerate(axes):
        if driven[k] and units[k] == ACC:
            out.checks[axis] = spectrum_check(ref.channel(k), last[0].channel(k), tolerance,
                                              SPECTRUM_BAND)
    pair = out.pair()
    if pair is not None:
        f = out.checks[pair[0]].frequencies if pair[0] in out.checks else None
        idx = [axes.index(p) for p in pair]
        out.rotd_reference = rotd_spectrum(_columns(ref, idx), f)
        out.rotd_achieved = rotd_spectrum(_columns(last[0], idx), f)
    return out


def _stored(art: Artifact) -> dict:
    """Pass index -> the per-axis metrics the chain stored with it (``axes`` of each entry)."""
    out = {int(m["index"]): m["axes"] for m in art.attrs.get("metrics") or [] if "axes" in m}
    base = art.attrs.get("baseline_metrics")
    if base and "axes" in base:
        out[0] = base["axes"]
    return out


def _disagreements(art: Artifact, passes: list) -> list:
    """Every stored per-axis metric that the recomputation does not reproduce
    (:func:`shaketest.report.acceptance.compare`); an axis stored but not recomputed, or the
    reverse, is one too; a pass whose entry holds no ``axes`` has nothing to compare)."""
    stored, out = _stored(art), []
    for p in passes:
        if p.iteration not in stored:
            continue
        st = stored[p.iteration]
        for axis in sorted(set(st) | set(p.metrics)):
            out += compare(st.get(axis) or {}, p.metrics.get(axis) or {}, ITERATE_KEYS,
                           f"pass {p.iteration} axis {axis}")
    return out


def stored_passes(art: Artifact) -> list[tuple[str, int]]:
    """(group, index) of the run's passes in order: ``baseline`` as 0, then every entry of
    the root attribute ``metrics``."""
    out = [("baseline", 0)] if art.has("baseline/acceleration") else []
    return out + [(f"passes/{int(m['index'])}", int(m["index"]))
                  for m in art.attrs.get("metrics") or []]


def _columns(tr: Trace, idx: list[int]) -> Trace:
    return Trace(tr.as_2d()[:, idx], tr.fs, tuple(tr.channel_units[i] for i in idx), tr.name,
                 channel_names=tuple(tr.channels[i] for i in idx))
