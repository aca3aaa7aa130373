"""Impedance figures (paper Figs. 10–11): |H|, phase and coherence.

H is the forward response from the drive (displacement command, m) to the table acceleration
(m/s²), so |H| is in (m/s²)/m and rises as (2πf)² where the table follows its command. The
curves come from the stored H and coherence of an ``impedance`` artifact or of an iterate run
(``impedance/initial``, ``impedance/current``); for a ``pretest`` artifact they are identified
here from its stored drive and acceleration with :func:`shaketest.chain.identify.identify` (Eq. 32,
the pretest's own band).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import BAND_HZ
from . import style
from .runs import Run
from .style import Plot


@dataclass(frozen=True)
class Curve:
    """One impedance estimate to draw: frequency (Hz), complex H ((m/s²)/m), coherence (1)."""

    label: str
    frequency: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    colour: str | None = None
    linestyle: str = "-"


def iterate_impedances(run: Run) -> list[Curve]:
    """The pretest (initial) and end-of-run (current) impedance of an iterate run."""
    a = run.art.array
    return [Curve(f"initial (pretest), {run.controller}", a("impedance/initial/frequency"),
                  a("impedance/initial/H"), a("impedance/initial/coherence"), "tab:blue"),
            Curve(f"current (after the run), {run.controller}",
                  a("impedance/current/frequency"), a("impedance/current/H"),
                  a("impedance/current/coherence"), "tab:red", "--")]


def artifact_band(run: Run) -> tuple[float, float]:
    """Band of an impedance or pretest artifact, Hz."""
    band = run.art.attrs.get("band") or run.parameters.get("band") or BAND_HZ
    return float(band[0]), float(band[1])


def artifact_impedance(run: Run, colour: str | None = None) -> Curve:
    """The impedance of an ``impedance`` artifact (stored) or ``pretest`` (identified here)."""
    if run.kind == "impedance":
        a = run.art.array
        return Curve(run.label, a("frequency"), a("H"), a("coherence"), colour)
    from ..chain.identify import identify

    imp = identify(run.art.trace("drive"), run.art.trace("response/acceleration"),
                   artifact_band(run))
    return Curve(run.label, imp.frequency, imp.H, imp.coherence, colour)


def _phase_deg(H: np.ndarray) -> np.ndarray:
    """Unwrapped phase in degrees, shifted by whole turns so it starts in (−360°, 0°]."""
    ph = np.degrees(np.unwrap(np.angle(H)))
    return ph - 360.0 * np.ceil(ph[0] / 360.0) if ph.size else ph


def impedance_figure(curves: list[Curve], title: str, band: tuple[float, float]):
    """|H| (log-log), phase (degrees) and coherence of ``curves`` over 0.5·lo … 1.5·hi."""
    fig, axes = style.new_figure(3, 1, title, margins=style.STACKED_TITLED, sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1.2, 1]})
    a0, a1, a2 = axes[:, 0]
    lo, hi = band
    cmin = 1.0
    for i, c in enumerate(curves):
        show = (c.frequency >= 0.5 * lo) & (c.frequency <= 1.5 * hi) & (c.frequency > 0)
        f = c.frequency[show]
        colour = c.colour or style.RUN_COLOURS[i % len(style.RUN_COLOURS)]
        kw = {"color": colour, "ls": c.linestyle, "lw": 1.0, "label": c.label}
        a0.loglog(f, np.abs(c.H[show]), **kw)
        a1.semilogx(f, _phase_deg(c.H[show]), **kw)
        a2.semilogx(f, c.coherence[show], **kw)
        inband = (f >= lo) & (f <= hi)
        if inband.any():
            cmin = min(cmin, float(c.coherence[show][inband].min()))
    a0.set_ylabel("|H| ((m/s²)/m)")
    a1.set_ylabel("phase of H (°)")
    a2.set_ylabel("coherence γ²")
    a2.set_xlabel("frequency (Hz)")
    a2.set_ylim(max(0.0, cmin - 0.1 * (1 - cmin) - 0.005), 1.0 + 0.05 * (1 - cmin) + 0.001)
    for ax in axes[:, 0]:
        ax.axvline(lo, color="0.5", ls=":", lw=1)
        ax.axvline(hi, color="0.5", ls=":", lw=1)
    style.plain_log_ticks(a2)
    a0.set_title(f"dotted: identification band {lo:g}–{hi:g} Hz", fontsize=9)
    style.legend(a0, loc="upper left")
    return fig


def impedance_figures(run: Run, prefix: str) -> list[Plot]:
    """The impedance figure of one ``impedance`` or ``pretest`` artifact."""
    band = artifact_band(run)
    how = ("stored in the impedance artifact" if run.kind == "impedance" else
           "identified by this report from the pretest's stored drive and acceleration "
           "(H1, Eq. 32)")
    fig = impedance_figure([artifact_impedance(run, "tab:blue")], f"{run.title}: impedance",
                           band)
    return [Plot(f"{prefix}-impedance", (
        f"{run.title}: the table's impedance H (drive displacement to table acceleration), "
        f"{how}: magnitude, phase and coherence, as the paper's Figs. 10–11."), fig)]
