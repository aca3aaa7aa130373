"""Figures of one iterate run (paper Figs. 10–15), drawn from the artifact's stored series.

Reference and achieved motion of the last complete pass (Figs. 12–13) and a zoom on the
strongest 5 s; their Welch PSDs (Figs. 14–15); the identified impedance before and after the
run (Figs. 10–11, see :mod:`.figures_impedance`); every metric against the pass number; and the
5 %-damped response spectrum with the tolerance band.
"""

from __future__ import annotations

import numpy as np

from ..chain.iterate_artifact import achieved
from ..chain.levels import reference_at
from ..signals.metrics import welch_psd
from ..signals.spectrum_judge import bounds
from . import style
from .acceptance import Recomputation, SpectrumCheck, iterate_band
from .figures_impedance import impedance_figure, iterate_impedances
from .runs import Run
from .style import Plot


def pass_text(run: Run, rc: Recomputation | None = None) -> str:
    """``best pass k of n`` for the pass shown (``iteration k of n`` when it is the last)."""
    done = [e["index"] for e in run.art.attrs["iterations"] if e.get("complete")]
    asked = (run.parameters.get("config") or {}).get("iterations", len(done))
    k = rc.best if rc is not None and rc.best is not None else done[-1]
    return f"{'best pass' if k != done[-1] else 'iteration'} {k} of {asked}"


def _time_axes(axes, t, ref, ach, ref_d, ach_d, label_ach, error: bool):
    """Acceleration (g), optionally its error (g), and displacement (mm) on ``axes[:, 0]``."""
    rows = list(axes[:, 0])
    a0, a1 = rows[0], rows[-1]

    def line(ax, y, **kw):
        ax.plot(*style.envelope(t, y), **kw)

    # the achieved trace below, the reference drawn over it thin and dark: visible where the
    # two agree to the line width, which is where a run is good
    line(a0, style.to_g(ach.data), color=style.ACHIEVED, lw=1.4, alpha=0.7, label=label_ach)
    line(a0, style.to_g(ref.data), color="black", lw=0.6, zorder=3, label="reference")
    a0.set_ylabel("acceleration (g)")
    if error:
        line(rows[1], style.to_g(ach.data - ref.data), color="tab:purple", lw=0.6,
             label="achieved − reference")
        rows[1].set_ylabel("acc. error (g)")
    line(a1, style.to_mm(ach_d.data), color=style.ACHIEVED, lw=1.4, alpha=0.7,
         label="achieved")
    line(a1, style.to_mm(ref_d.data), color="black", lw=0.6, zorder=3, label="reference")
    a1.set_ylabel("displacement (mm)")
    a1.set_xlabel("time (s)")
    for ax in rows:
        style.legend(ax, headroom=0.3, loc="upper right", ncols=2)


def _zoom_axes(a0, a1, t, ref, ach) -> None:
    """Reference over achieved acceleration (g) on ``a0``, their difference (g) on ``a1``."""
    a0.plot(*style.envelope(t, style.to_g(ach)), color=style.ACHIEVED, lw=1.4, alpha=0.7,
            label="achieved")
    a0.plot(*style.envelope(t, style.to_g(ref)), color="black", lw=0.6, zorder=3,
            label="reference")
    a1.plot(*style.envelope(t, style.to_g(ach - ref)), color="tab:purple", lw=0.6,
            label="achieved − reference")
    a0.set_ylabel("acceleration (g)")
    a1.set_ylabel("acc. error (g)")
    a1.set_xlabel("time (s)")
    a1.sharex(a0)
    style.legend(a0, headroom=0.3, loc="upper right", ncols=2)


def time_history_figures(run: Run, rc: Recomputation, prefix: str) -> list[Plot]:
    """The whole record (acceleration, its error under it, displacement) and a zoom on the
    strongest 5 s beside one on the largest instantaneous error, of the pass shown."""
    art = run.art
    ref, ref_d = reference_at(art, rc.best)  # at the pass's level in a staged run
    acc, disp = achieved(art, rc.best)
    m = rc.shown
    label = (f"achieved (PGA error {style.pct(m['peak_error_fraction'])}, "
             f"correlation {style.corr_pct(m['correlation'])})")
    start, stop = style.strongest_window(ref)
    t = ref.time
    what = pass_text(run, rc)
    fig, axes = style.new_figure(3, 1, f"{run.title} — {what}: reference vs achieved",
                                 margins=style.STACKED_TITLED, sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1, 2]})
    _time_axes(axes, t, ref, acc, ref_d, disp, label, error=True)
    for ax in axes.flat:
        ax.axvspan(t[start], t[stop - 1], color="0.88", zorder=0)
    axes[0, 0].set_title(f"shaded: strongest 5 s ({t[start]:.1f}–{t[stop - 1]:.1f} s), "
                         "zoomed in the next figure", fontsize=9)
    whole = Plot(f"{prefix}-time-histories", (
        f"{run.title}, {what}: reference (black) and achieved table acceleration (g, top), "
        "the acceleration error under it (g, middle) and the displacement (mm, bottom) over "
        "the whole record, as the paper's Figs. 12–13. Metrics recomputed from these series: "
        f"PGA error {style.pct(m['peak_error_fraction'])}, largest instantaneous error "
        f"{style.pct(m.get('instantaneous_peak_error_fraction'))} of the reference's peak, "
        f"RMS error {style.pct(m['rms_error_fraction'])}, displacement peak error "
        f"{style.pct(m['displacement_peak_error_fraction'])}."), fig)
    err = acc.data - ref.data
    k = int(np.argmax(np.abs(err)))
    half = int(round(0.5 * ref.fs))
    lo, hi = max(0, k - half), min(ref.npts, k + half)
    fig, axes = style.new_figure(2, 2, f"{run.title} — {what}: strongest 5 s and the "
                                 "largest error", margins=style.GRID_TITLED,
                                 gridspec_kw={"height_ratios": [2, 1]})
    for col, (a, b) in enumerate(((start, stop), (lo, hi))):
        _zoom_axes(axes[0, col], axes[1, col], t[a:b], ref.data[a:b], acc.data[a:b])
    axes[1, 1].axvline(t[k], color=style.OUTSIDE, lw=0.8, ls="--")
    axes[0, 1].set_title(f"±0.5 s about the largest error, {1e3 * abs(err[k]) / 9.80665:.3g}"
                         f" mg at t = {t[k]:.3f} s", fontsize=9)
    axes[0, 0].set_title(f"strongest 5 s, {t[start]:.2f}–{t[stop - 1]:.2f} s", fontsize=9)
    zoom = Plot(f"{prefix}-time-zoom", (
        f"{run.title}, {what}: left, the 5 s of the reference with the most energy (Σa², "
        f"{t[start]:.2f}–{t[stop - 1]:.2f} s); right, ±0.5 s about the largest instantaneous "
        f"error ({1e3 * abs(err[k]) / 9.80665:.3g} mg at t = {t[k]:.3f} s). Reference (black) "
        "and achieved acceleration (g) with the error (g) under them."), fig)
    return [whole, zoom]


def psd_figure(run: Run, rc: Recomputation, prefix: str) -> Plot:
    """Welch PSDs (g²/Hz) of reference and achieved acceleration and their difference."""
    art = run.art
    ref = reference_at(art, rc.best)[0]
    acc, _ = achieved(art, rc.best)
    f, pr = welch_psd(ref)
    _, pa = welch_psd(acc)
    lo, hi = iterate_band(art)
    show = (f > 0) & (f <= 1.25 * hi)
    fig, axes = style.new_figure(2, 1, f"{run.title} — {pass_text(run, rc)}: acceleration PSD",
                                 margins=style.STACKED_TITLED, sharex=True)
    a0, a1 = axes[0, 0], axes[1, 0]
    a0.semilogy(f[show], pr[show], color=style.REFERENCE, lw=1.0, label="reference")
    a0.semilogy(f[show], pa[show], color=style.ACHIEVED, lw=0.8, label="achieved")
    a0.set_ylabel("PSD (g²/Hz)")
    dev = np.abs(pa - pr)
    inband = (f >= lo) & (f <= hi)
    i = int(np.argmax(np.where(inband, dev, -1.0)))
    a1.semilogy(f[show], np.maximum(dev[show], 1e-20), color="tab:purple", lw=0.8,
                label="|PSD achieved − PSD reference|")
    a1.plot(f[i], dev[i], "o", color=style.OUTSIDE,
            label=f"peak deviation in band {dev[i]:.2g} g²/Hz at {f[i]:.2f} Hz")
    a1.set_ylabel("PSD deviation (g²/Hz)")
    a1.set_xlabel("frequency (Hz)")
    for ax in (a0, a1):
        ax.axvspan(lo, hi, color=style.BAND, alpha=0.06, zorder=0)
        style.legend(ax, loc="upper right")
    a0.set_title(f"Welch, Hann, 50 % overlap; shaded: metric band {lo:g}–{hi:g} Hz",
                 fontsize=9)
    a1.set_ylim(bottom=max(dev[inband].max() * 1e-6, 1e-16))
    return Plot(f"{prefix}-psd", (
        f"{run.title}, {pass_text(run, rc)}: PSD of reference and achieved acceleration (g²/Hz, "
        "top) and their absolute difference (bottom), as the paper's Figs. 14–15. The peak "
        f"deviation in the {lo:g}–{hi:g} Hz band is {rc.shown['psd_deviation_g2_per_hz']:.3g} "
        "g²/Hz."), fig)


#: (criterion or metric key, axis label, scale to display) of the convergence panels: every
#: criterion of the verdict (TRS/RRS lowest and highest on one), then the broadband RMS error
#: (judged by none; the per-pass table has every metric)
CONVERGENCE = (("correlation", "1 − in-band correlation", 1.0),
               ("inband_rms_error", "in-band RMS error (%)", 100.0),
               ("instantaneous_peak_error", "largest instantaneous error (%)", 100.0),
               ("pga_error", "PGA error (%)", 100.0),
               ("out_of_band_error", "out-of-band error (mg)", 1e3),
               ("high_band_ratio", "50–500 Hz / sensor noise", 1.0),
               ("trs_rrs", "TRS/RRS lowest and highest", 1.0),
               ("rms_error_fraction", "RMS error (%)", 100.0))


def _criterion_panel(ax, verdicts, name: str, scale: float, best) -> None:
    """Values per pass of one criterion with its threshold (dashed) and floor (dotted)."""
    x = [v.iteration for v in verdicts]
    cs = [next(c for c in v.criteria if c.name == name) for v in verdicts]
    flip = name == "correlation"

    def y(val):
        return None if val is None else scale * ((1.0 - val) if flip else val)

    ys = [y(c.value) for c in cs]
    ax.plot(x, ys, "o-", color="tab:blue", ms=4, label="value")
    bad = [(xi, yi) for xi, yi, c in zip(x, ys, cs, strict=True) if not c.passed]
    if bad:
        ax.plot(*zip(*bad, strict=True), "o", color=style.OUTSIDE, ms=6, label="failing")
    ax.axhline(y(cs[-1].threshold), color=style.OUTSIDE, ls="--", lw=1, label="threshold")
    if cs[-1].floor is not None:
        ax.axhline(y(cs[-1].floor), color="0.4", ls=":", lw=1.2, label="noise floor")
    if best in x:
        ax.plot([best], [ys[x.index(best)]], "o", mfc="none", mec="black", ms=11,
                label="best pass")
    style.log_or_linear(ax, [v for v in ys if v is not None]
                        + [y(cs[-1].threshold)] + ([y(cs[-1].floor)] if cs[-1].floor else []))


def convergence_figure(run: Run, rc: Recomputation, tolerance, prefix: str,
                       rv=None) -> Plot:
    """Every criterion (and two more metrics) against the pass number, with its threshold and
    noise floor; the best pass ringed."""
    stored = [dict(e["metrics"], iteration=e["index"]) for e in run.art.attrs["iterations"]
              if e.get("complete") and e.get("metrics")]
    fig, axes = style.new_figure(2, 4, f"{run.title}: every criterion over the passes",
                                 margins=style.GRID_LABELLED)
    for ax, (key, label, scale) in zip(axes.flat, CONVERGENCE, strict=True):
        if key == "trs_rrs":
            for k, mk in (("trs_rrs_ratio_min", "v"), ("trs_rrs_ratio_max", "^")):
                ax.plot([p["iteration"] for p in rc.passes], [p[k] for p in rc.passes],
                        mk + "-", color="tab:blue", ms=4)
            lo, hi = ((rv.spec["trs_rrs_min"], rv.spec["trs_rrs_max"]) if rv is not None
                      else bounds(tolerance))
            for yv in (lo, hi):
                ax.axhline(yv, color=style.OUTSIDE, ls="--", lw=1)
        elif rv is not None and key in {c.name for c in rv.verdict.criteria}:
            _criterion_panel(ax, rv.passes, key, scale, rv.best)
        else:
            ys = [None if p.get(key) is None else scale * p[key] for p in stored]
            ax.plot([p["iteration"] for p in stored], ys, "o-", color="tab:blue", ms=4,
                    label="stored")
            yr = [None if p.get(key) is None else scale * p[key] for p in rc.passes]
            ax.plot([p["iteration"] for p in rc.passes], yr, "x", color="black", ms=7,
                    label="recomputed")
            style.log_or_linear(ax, ys)
        ax.set_ylabel(label, fontsize=8)
        ax.set_xlabel("pass")
        ax.xaxis.get_major_locator().set_params(integer=True)
    style.legend(axes[0, 1])
    return Plot(f"{prefix}-convergence", (
        f"{run.title}: every acceptance criterion against the pass number, recomputed from the "
        "stored series: red dashed lines are the thresholds, grey dotted lines the noise "
        "floors (what the declared sensor noise alone gives), red dots failing values, the "
        "ring the best pass (the one judged and shown). The last panel is the broadband RMS "
        "error, which no criterion judges (stored: line, recomputed: crosses)."), fig)


def spectrum_figure(run: Run, check: SpectrumCheck, prefix: str,
                    rc: Recomputation | None = None) -> Plot:
    """5 %-damped PSA (g) of achieved vs reference with the tolerance band, and the ratio."""
    f = check.frequencies
    rr, ra = style.to_g(check.psa_reference), style.to_g(check.psa_achieved)
    lo, hi = check.tolerance
    fig, axes = style.new_figure(2, 1, f"{run.title} — {pass_text(run, rc)}: response spectrum",
                                 margins=style.STACKED_TITLED, sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    a0, a1 = axes[0, 0], axes[1, 0]
    a0.fill_between(f, rr * (1 + lo), rr * (1 + hi), color=style.BAND, alpha=0.2,
                    label=f"tolerance {check.band_text()} of the reference")
    a0.semilogx(f, rr, color=style.REFERENCE, lw=1.2, label="reference (RRS)")
    a0.semilogx(f, ra, color=style.ACHIEVED, lw=1.0, label="achieved (TRS)")
    a0.set_ylim(0, 1.15 * max(rr.max() * (1 + hi), ra.max()))
    a0.set_ylabel(f"PSA, {100 * check.damping:g} % damping (g)")
    a1.axhspan(1 + lo, 1 + hi, color=style.BAND, alpha=0.2)
    a1.semilogx(f, check.ratio, ".-", color="tab:blue", lw=0.8, ms=3, label="TRS/RRS")
    out = check.side != 0
    if out.any():
        a1.plot(f[out], check.ratio[out], "o", color=style.OUTSIDE, label="outside tolerance")
    a1.set_ylabel("TRS/RRS")
    a1.set_xlabel("oscillator frequency (Hz)")
    style.plain_log_ticks(a1)
    verdict = "PASS" if check.passed else "FAIL"
    line = check.line()
    a0.set_title(line if len(line) < 120 else line[:117] + "…", fontsize=9,
                 color="darkgreen" if check.passed else "darkred")
    style.legend(a0, loc="lower center", ncols=3)
    style.legend(a1, loc="upper left")
    return Plot(f"{prefix}-response-spectrum", (
        f"{run.title}, {pass_text(run, rc)}: {100 * check.damping:g} %-damped pseudo-acceleration "
        "response spectra (g) of achieved (TRS) and reference (RRS) motion with the tolerance "
        f"band, and their ratio. {verdict}: {check.line().split(': ', 1)[1]}."), fig)


def iterate_figures(run: Run, rc: Recomputation, check: SpectrumCheck, tolerance,
                    prefix: str, rv=None) -> list[Plot]:
    """All figures of one iterate run, in report order."""
    curves = iterate_impedances(run)
    band = run.art.datasets["impedance/initial/frequency"].attrs.get("band")
    imp = impedance_figure(curves, f"{run.title}: identified impedance, initial and current",
                           tuple(band) if band else iterate_band(run.art))
    return [*time_history_figures(run, rc, prefix), psd_figure(run, rc, prefix),
            Plot(f"{prefix}-impedance", (
                f"{run.title}: the table's impedance H (drive displacement to table "
                "acceleration) identified by the pretest (initial) and as updated frame by "
                "frame during the run (current): magnitude, phase and coherence, as the "
                "paper's Figs. 10–11."), imp),
            convergence_figure(run, rc, tolerance, prefix, rv),
            spectrum_figure(run, check, prefix, rc)]
