"""Side-by-side figures of several runs of one kind (e.g. PID and backstepping of one record).

Every run keeps its own time axis and sample rate; where the runs share a reference (the same
record, level and conditioning) it is drawn once, otherwise each run's reference is drawn in the
run's colour, dashed.
"""

from __future__ import annotations

import numpy as np

from ..chain.iterate_artifact import achieved
from ..signals.metrics import welch_psd
from . import style
from .acceptance import iterate_band
from .figures_impedance import Curve, artifact_band, artifact_impedance, impedance_figure
from .figures_sine import harmonic_amplitudes, ideal, sine_window
from .style import Plot


def _colour(i: int) -> str:
    return style.RUN_COLOURS[i % len(style.RUN_COLOURS)]


def _shared_reference(runs, key: str) -> bool:
    first = runs[0].art.array(key)
    return all(np.array_equal(r.art.array(key), first) for r in runs[1:])


def _names(runs) -> str:
    return ", ".join(r.label for r in runs)


def compare_time(runs) -> Plot:
    """Reference and every run's achieved motion over the first run's strongest 5 s."""
    ref0 = runs[0].art.trace("reference/acceleration")
    start, stop = style.strongest_window(ref0)
    shared = _shared_reference(runs, "reference/acceleration")
    fig, axes = style.new_figure(2, 1, "Comparison: achieved motion, strongest 5 s",
                                 sharex=True)
    for row, key, conv in ((0, "acceleration", style.to_g), (1, "displacement", style.to_mm)):
        ax = axes[row, 0]
        for i, r in enumerate(runs):
            ref = r.art.array(f"reference/{key}")
            fs = float(r.art.attrs["fs"])
            stop_i = min(stop, ref.size)
            t = np.arange(start, stop_i) / fs
            if i == 0 or not shared:
                ax.plot(t, conv(ref[start:stop_i]), color=style.REFERENCE if shared
                        else _colour(i), ls="-" if shared else "--", lw=1.1,
                        label="reference" if shared else f"reference, {r.label}")
            ach = achieved(r.art, _best(r))[0 if key == "acceleration" else 1].data
            ax.plot(t, conv(ach[start:stop_i]), color=_colour(i), lw=0.8, alpha=0.9,
                    label=f"achieved, {r.label}")
        ax.set_ylabel(f"{key} ({'g' if row == 0 else 'mm'})")
        style.legend(ax, headroom=0.35, loc="upper right", ncols=3)
    axes[1, 0].set_xlabel("time (s)")
    return Plot("00-compare-time", (
        f"Achieved table acceleration (g) and displacement (mm) of {_names(runs)} in their "
        "best pass, over the strongest 5 s of the first run's reference."), fig)


def _best(run) -> int | None:
    """The pass the report shows of ``run`` (its best, set by the analysis), else the last."""
    return getattr(run, "shown_pass", None)


def compare_psd(runs) -> Plot:
    """Reference PSD and every run's achieved PSD, g²/Hz."""
    shared = _shared_reference(runs, "reference/acceleration")
    hi = max(iterate_band(r.art)[1] for r in runs)
    fig, axes = style.new_figure(1, 1, "Comparison: acceleration PSD", height=5.2)
    ax = axes[0, 0]
    for i, r in enumerate(runs):
        if i == 0 or not shared:
            f, p = welch_psd(r.art.trace("reference/acceleration"))
            show = (f > 0) & (f <= 1.25 * hi)
            ax.semilogy(f[show], p[show], color=style.REFERENCE if shared else _colour(i),
                        ls="-" if shared else "--", lw=1.2,
                        label="reference" if shared else f"reference, {r.label}")
        f, p = welch_psd(achieved(r.art, _best(r))[0])
        show = (f > 0) & (f <= 1.25 * hi)
        ax.semilogy(f[show], p[show], color=_colour(i), lw=0.9,
                    label=f"achieved, {r.label}")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("PSD (g²/Hz)")
    style.legend(ax, loc="upper right")
    return Plot("00-compare-psd", (
        f"Welch PSD (g²/Hz) of the reference and of the achieved acceleration of "
        f"{_names(runs)}, best pass (the paper's Figs. 14 and 15 on one axis)."), fig)


def legend_verdict(check, recomputation) -> str:
    """A run's verdict for a legend: the spectrum check and the out-of-band check together.

    A run whose spectrum is within tolerance but whose out-of-band error is over its threshold
    FAILs (docs/acceptance.md); the legend says which check failed.
    """
    failed = [] if check.passed else ["spectrum"]
    if recomputation.final.get("out_of_band_passed") is False:
        failed.append("out of band")
    return "PASS" if not failed else f"FAIL ({', '.join(failed)})"


def compare_spectrum(runs, checks, recomputations) -> Plot:
    """TRS/RRS of every run with the tolerance band, labelled with each run's verdict."""
    fig, axes = style.new_figure(1, 1, "Comparison: response spectrum ratio TRS/RRS",
                                 height=5.2)
    ax = axes[0, 0]
    lo, hi = checks[0].tolerance
    ax.axhspan(1 + lo, 1 + hi, color=style.BAND, alpha=0.2,
               label=f"tolerance {checks[0].band_text()}")
    for i, (r, c, rc) in enumerate(zip(runs, checks, recomputations, strict=True)):
        ax.semilogx(c.frequencies, c.ratio, ".-", color=_colour(i), lw=0.9, ms=3,
                    label=f"{r.label}: {legend_verdict(c, rc)}")
    ax.set_xlabel("oscillator frequency (Hz)")
    ax.set_ylabel(f"TRS/RRS, {100 * checks[0].damping:g} % damping")
    style.plain_log_ticks(ax)
    style.legend(ax, loc="upper left")
    return Plot("00-compare-response-spectrum", (
        f"Ratio of the achieved to the reference {100 * checks[0].damping:g} %-damped "
        f"response spectrum of {_names(runs)}, with the tolerance band."), fig)


#: (key, label, scale) of the comparison convergence panels
PANELS = (("peak_error_fraction", "peak error (%)", 100.0),
          ("rms_error_fraction", "RMS error (%)", 100.0),
          ("correlation", "1 − correlation", -1.0),
          ("psd_deviation_g2_per_hz", "PSD deviation (g²/Hz)", 1.0))


def compare_convergence(runs, recomputations) -> Plot:
    """Peak error, RMS error, 1 − correlation and PSD deviation per pass, every run."""
    fig, axes = style.new_figure(2, 2, "Comparison: convergence over the passes")
    for ax, (key, label, scale) in zip(axes.flat, PANELS, strict=True):
        allv = []
        for i, (r, rc) in enumerate(zip(runs, recomputations, strict=True)):
            x = [p["iteration"] for p in rc.passes]
            y = [1 - p[key] if scale < 0 else scale * p[key] for p in rc.passes]
            allv += y
            ax.plot(x, y, "o-", color=_colour(i), label=r.label)
        style.log_or_linear(ax, allv)
        ax.set_ylabel(label)
        ax.set_xlabel("iteration")
        ax.xaxis.get_major_locator().set_params(integer=True)
    style.legend(axes[0, 0])
    return Plot("00-compare-convergence", (
        f"Metrics recomputed from the stored series against the pass number for "
        f"{_names(runs)}."), fig)


def compare_impedance_iterate(runs) -> Plot:
    """The pretest impedance of every iterate run (the paper's Figs. 10 and 11 together)."""
    curves = [Curve(f"{r.label}", r.art.array("impedance/initial/frequency"),
                    r.art.array("impedance/initial/H"),
                    r.art.array("impedance/initial/coherence"), _colour(i))
              for i, r in enumerate(runs)]
    fig = impedance_figure(curves, "Comparison: impedance identified by the pretest",
                           iterate_band(runs[0].art))
    return Plot("00-compare-impedance", (
        f"Impedance H (drive displacement to table acceleration) identified by each run's "
        f"pretest, {_names(runs)}: magnitude, phase and coherence (the paper's Figs. 10 and "
        "11 on one axis)."), fig)


def compare_iterate(runs, recomputations, checks) -> list[Plot]:
    """All comparison figures of two or more iterate runs."""
    return [compare_time(runs), compare_psd(runs), compare_spectrum(runs, checks, recomputations),
            compare_convergence(runs, recomputations), compare_impedance_iterate(runs)]


def compare_sine(runs, recomputations) -> list[Plot]:
    """Steady-state acceleration and its harmonics for two or more sine runs."""
    fig, axes = style.new_figure(2, 1, "Comparison: sine tests at steady state")
    a0, a1 = axes[:, 0]
    start, stop = sine_window(runs[0])
    fs0 = float(runs[0].art.attrs["fs"])
    a0.plot(np.arange(start, stop) / fs0, style.to_g(ideal(runs[0])[0][start:stop]),
            color=style.IDEAL, ls="--", lw=1.0, label=f"ideal sine ({runs[0].label})")
    n = len(runs)
    for i, (r, rc) in enumerate(zip(runs, recomputations, strict=True)):
        s, e = sine_window(r)
        fs = float(r.art.attrs["fs"])
        acc = r.art.array("response/acceleration")[s:e]
        thd = style.pct(rc.final["acc_thd_fundamental_pct"] / 100)
        a0.plot(np.arange(s, e) / fs, style.to_g(acc), color=_colour(i), lw=0.9,
                label=f"{r.label} (THD {thd})")
        f, amp = harmonic_amplitudes(style.to_g(acc), fs)
        f0 = float(r.parameters["freq_hz"])
        k = np.arange(1, 26)
        idx = np.clip(np.round(k * f0 * (e - s) / fs).astype(int), 0, f.size - 1)
        floor = amp[idx[0]] * 1e-6
        offset = (i - (n - 1) / 2) * 0.25 * f0
        a1.vlines(f[idx] + offset, floor, np.maximum(amp[idx], floor), color=_colour(i),
                  lw=1.5)
        a1.semilogy(f[idx] + offset, np.maximum(amp[idx], floor), "o", color=_colour(i),
                    ms=4, label=r.label)
        a1.set_ylim(bottom=floor)
    a0.set_xlabel("time (s)")
    a0.set_ylabel("table acceleration (g)")
    a1.set_xlabel("frequency (Hz; runs side by side at each harmonic)")
    a1.set_ylabel("acceleration amplitude (g)")
    style.legend(a0, headroom=0.35, loc="upper right", ncols=3)
    style.legend(a1, loc="upper right")
    return [Plot("00-compare-sine", (
        f"Steady-state table acceleration (g) of {_names(runs)} against the ideal sine (top) "
        "and the amplitudes of its fundamental and harmonics (bottom), as the paper's "
        "Figs. 7 and 9 side by side."), fig)]


def compare_impedances(runs) -> list[Plot]:
    """|H|, phase and coherence of two or more impedance or pretest artifacts."""
    curves = [artifact_impedance(r, _colour(i)) for i, r in enumerate(runs)]
    fig = impedance_figure(curves, "Comparison: identified impedance", artifact_band(runs[0]))
    return [Plot("00-compare-impedances", (
        f"Impedance H of {_names(runs)}: magnitude, phase and coherence (the paper's "
        "Figs. 10 and 11 on one axis)."), fig)]
