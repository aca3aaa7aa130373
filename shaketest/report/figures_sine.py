"""Figures of one sine test (paper Figs. 7–9), drawn from the artifact's stored series.

The ideal waveforms are the command: the drive ``y*(t) = (a/ω²) sin ωt`` (m) is the ideal
displacement and ``−ω² y*(t)`` the ideal acceleration; inside the stored steady-state
``window`` the drive's ramps are over, so these are exact sines.
"""

from __future__ import annotations

import numpy as np

from . import style
from .acceptance import Recomputation
from .runs import Run
from .style import Plot

#: harmonics shown in the spectrum figure
N_HARMONICS = 25


def sine_window(run: Run) -> tuple[int, int]:
    start, stop = (int(i) for i in run.art.attrs["window"])
    return start, stop


def ideal(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """Ideal acceleration (m/s²) and displacement (m) over the whole run."""
    drive = run.art.trace("drive")
    w = 2 * np.pi * float(run.parameters["freq_hz"])
    return -w * w * drive.data, drive.data


def waveform_figure(run: Run, rc: Recomputation, prefix: str) -> Plot:
    """Steady-state acceleration (g) and displacement (mm) against the ideal sine."""
    start, stop = sine_window(run)
    fs = float(run.art.attrs["fs"])
    t = np.arange(start, stop) / fs
    acc = run.art.array("response/acceleration")[start:stop]
    disp = run.art.array("response/displacement")[start:stop]
    ia, idisp = (x[start:stop] for x in ideal(run))
    m = rc.final
    fig, axes = style.new_figure(2, 1, f"{run.title}: steady-state waveforms", sharex=True)
    a0, a1 = axes[:, 0]
    a0.plot(t, style.to_g(ia), color=style.IDEAL, ls="--", lw=1.0, label="ideal sine")
    a0.plot(t, style.to_g(acc), color=style.ACHIEVED, lw=0.9, label=(
        f"measured (THD {style.pct(m['acc_thd_fundamental_pct'] / 100)}, peak error "
        f"{m['acc_peak_error_pct']:+.2g} %)"))
    a0.set_ylabel("table acceleration (g)")
    a1.plot(t, style.to_mm(idisp), color=style.IDEAL, ls="--", lw=1.0, label="ideal sine")
    a1.plot(t, style.to_mm(disp), color=style.ACHIEVED, lw=0.9, label=(
        f"measured (THD {style.pct(m['disp_thd_fundamental_pct'] / 100)})"))
    a1.set_ylabel("table displacement (mm)")
    a1.set_xlabel("time (s)")
    for ax in (a0, a1):
        style.legend(ax, headroom=0.3, loc="upper right", ncols=2)
    fig_no = "Fig. 9" if run.controller == "backstepping" else "Fig. 7"
    return Plot(f"{prefix}-waveforms", (
        f"{run.title}: measured table acceleration (g) and displacement (mm) over the "
        f"steady-state window ({t[0]:.2f}–{t[-1]:.2f} s, whole cycles) against the ideal "
        f"sine, as the paper's {fig_no} (PID: Fig. 7, backstepping: Fig. 9). Distortion is "
        "the RMS of the residual after a least-squares fit of the fundamental, relative to "
        "the fundamental's RMS."), fig)


def harmonic_amplitudes(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum (frequencies Hz, amplitudes in x's units) of ``x``.

    Rectangular window over the whole cycles of the steady-state window, so every harmonic
    falls on a bin: amplitude ``2 |X_k| / N`` (the mean removed first).
    """
    n = x.size
    spec = np.abs(np.fft.rfft(x - x.mean())) * 2.0 / n
    return np.fft.rfftfreq(n, 1.0 / fs), spec


def harmonic_figure(run: Run, prefix: str) -> Plot:
    """Amplitude spectrum of the steady-state acceleration (g) and displacement (mm)."""
    start, stop = sine_window(run)
    fs = float(run.art.attrs["fs"])
    f0 = float(run.parameters["freq_hz"])
    fig, axes = style.new_figure(2, 1, f"{run.title}: harmonic spectrum at steady state",
                                 sharex=True)
    for ax, key, conv, unit in ((axes[0, 0], "acceleration", style.to_g, "g"),
                                (axes[1, 0], "displacement", style.to_mm, "mm")):
        f, amp = harmonic_amplitudes(conv(run.art.array(f"response/{key}")[start:stop]), fs)
        k = np.arange(1, N_HARMONICS + 1)
        idx = np.clip(np.round(k * f0 * (stop - start) / fs).astype(int), 0, f.size - 1)
        floor = amp[idx[0]] * 1e-6
        h = np.maximum(amp[idx], floor)
        ax.vlines(f[idx], floor, h, color=style.ACHIEVED, lw=1.5)
        ax.semilogy(f[idx], h, "o", color=style.ACHIEVED, ms=4,
                    label=f"harmonic k·{f0:g} Hz (floor: 10⁻⁶ of the fundamental)")
        ax.set_ylim(floor, amp[idx[0]] * 8)
        ax.set_ylabel(f"{key} amplitude ({unit})")
        style.legend(ax, loc="upper right")
    axes[1, 0].set_xlabel("frequency (Hz)")
    return Plot(f"{prefix}-harmonics", (
        f"{run.title}: amplitude spectrum (rectangular window over whole cycles, 2|X|/N) of "
        f"the steady-state acceleration (g) and displacement (mm); dots mark the fundamental "
        f"and its first {N_HARMONICS - 1} harmonics."), fig)


def has_observers(run: Run) -> bool:
    """True when the artifact holds the backstepping observers' states."""
    return all(run.art.has(f"response/{k}") for k in ("bristle", "observer_z0",
                                                       "observer_z1"))


def observer_figure(run: Run, prefix: str) -> Plot:
    """Estimation errors z − ẑ0 and z − ẑ1 of the friction observers (µm), paper Fig. 8."""
    a = run.art.array
    z = a("response/bristle")
    fs = float(run.art.attrs["fs"])
    t = np.arange(z.size) / fs
    start, stop = sine_window(run)
    fig, axes = style.new_figure(2, 1, f"{run.title}: friction observer estimation errors",
                                 sharex=True)
    for ax, i, colour in ((axes[0, 0], 0, "tab:blue"), (axes[1, 0], 1, "tab:purple")):
        err = (z - a(f"response/observer_z{i}")) * 1e6
        peak = np.max(np.abs(err[start:stop]))
        ax.plot(t, err, color=colour, lw=0.8,
                label=f"z − ẑ{i} (steady-state peak {peak:.3g} µm)")
        ax.axvspan(t[start], t[stop - 1], color="0.85", zorder=0)
        ax.set_ylabel(f"z − ẑ{i} (µm)")
        style.legend(ax, headroom=0.3, loc="upper right")
    axes[1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title("shaded: steady-state window", fontsize=9)
    return Plot(f"{prefix}-observers", (
        f"{run.title}: estimation errors of the two LuGre friction-state observers, z − ẑ0 "
        "(stiffness term) and z − ẑ1 (damping term), in µm of bristle deflection over the "
        "whole test, as the paper's Fig. 8 (docs/theory.md §3.3.2)."), fig)


def sine_figures(run: Run, rc: Recomputation, prefix: str) -> list[Plot]:
    """All figures of one sine artifact, in report order."""
    plots = [waveform_figure(run, rc, prefix), harmonic_figure(run, prefix)]
    if has_observers(run):
        plots.append(observer_figure(run, prefix))
    return plots
