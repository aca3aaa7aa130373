"""The qualification report: the verdict and the anomaly log first, then per axis the RRS and
its derivation, the checks with their values and thresholds, TRS against RRS with the
−10/+30 % band (1/12 and 1/6 octave), the time histories, the resonance searches before and
after the test and their shift; the table and its commissioning (docs/qualification-sequence.md,
section 4). One self-contained ``report.html`` with a PNG per figure beside it, in the report's
own style (:mod:`.style`, :mod:`.html`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..signals.units import G
from . import style
from .content import ReportContent, Section
from .tables import Table


def trs_figure(axis: str, verdict) -> style.Plot:
    """PSA (g) of the achieved table motion (TRS) against the RRS with the tolerance band, and
    their ratio."""
    c = verdict.trs
    f, rrs, trs = c.frequencies, style.to_g(c.rrs), style.to_g(c.trs)
    lo, hi = c.bounds
    fig, axes = style.new_figure(2, 1, f"Axis {axis}: test response spectrum against the "
                                 "required one", sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    a0, a1 = axes[0, 0], axes[1, 0]
    a0.fill_between(f, lo * rrs, hi * rrs, color=style.BAND, alpha=0.2,
                    label=f"{100 * (lo - 1):+.0f} / {100 * (hi - 1):+.0f} % of the RRS")
    a0.semilogx(f, rrs, color=style.REFERENCE, lw=1.3, label="RRS")
    a0.semilogx(f, trs, color=style.ACHIEVED, lw=1.1, label="TRS (table acceleration)")
    a0.set_ylim(0, 1.15 * max(hi * rrs.max(), trs.max()))
    a0.set_ylabel(f"PSA, {100 * c.damping:g} % damping (g)")
    a1.axhspan(lo, hi, color=style.BAND, alpha=0.2)
    a1.semilogx(f, c.ratio, ".-", color="tab:blue", lw=0.8, ms=3, label="TRS/RRS, 1/12 octave")
    s6 = verdict.trs_sixth
    a1.plot(s6.frequencies, s6.ratio, "s", mfc="none", color="tab:purple", ms=5,
            label="TRS/RRS, 1/6 octave")
    m = verdict.margin
    for bound in (lo * (1 + m), hi * (1 - m)):
        a1.axhline(bound, color=style.BAND, ls=":", lw=0.8)
    out = ~c.within
    if out.any():
        a1.plot(f[out], c.ratio[out], "o", color=style.OUTSIDE, label="outside tolerance")
    a1.set_ylabel("TRS/RRS")
    a1.set_xlabel("oscillator frequency (Hz)")
    style.plain_log_ticks(a1)
    a0.set_title(_trs_line(c), fontsize=9, color="darkgreen" if c.passed else "darkred")
    style.legend(a0, loc="lower center", ncols=3)
    style.legend(a1, loc="upper left")
    return style.Plot(f"trs-{axis}", (
        f"Axis {axis}: {100 * c.damping:g} %-damped pseudo-acceleration spectrum of the "
        "achieved table acceleration (TRS) against the RRS with the tolerance band, and their "
        "ratio at 1/12-octave points (dots) and 1/6-octave points (squares); the dotted lines "
        f"are the bounds less the {100 * verdict.margin:g} % margin. {_trs_line(c)}."), fig)


def resonance_figure(axis: str, verdict, pre: Path, post: Path) -> style.Plot | None:
    """|T| of the resonance searches before and after the test, with the resonances found."""
    from ..artifacts import read_artifact

    curves = []
    for label, path in (("before the test", pre), ("after the test", post)):
        art = read_artifact(path, "sweep")
        if not art.has("transmissibility/frequency"):
            return None
        curves.append((label, art.array("transmissibility/frequency"),
                       art.array("transmissibility/magnitude")))
    fig, axes = style.new_figure(1, 1, f"Axis {axis}: resonance search before and after",
                                 height=4.6)
    ax = axes[0, 0]
    lo, hi = read_artifact(pre, "sweep").attrs["parameters"]["f_start_hz"], \
        read_artifact(pre, "sweep").attrs["parameters"]["f_stop_hz"]
    for (label, f, mag), colour, ls, lw in zip(curves, ("tab:blue", "tab:red"), ("-", "--"),
                                               (2.2, 1.0), strict=True):
        keep = (f >= lo) & (f <= hi)
        ax.loglog(f[keep], mag[keep], color=colour, ls=ls, lw=lw, label=f"|T| {label}")
    for s in verdict.shifts:
        ax.axvline(s.before.frequency_hz, color="tab:blue", ls=":", lw=0.8)
        if s.after is not None:
            ax.axvline(s.after.frequency_hz, color="tab:red", ls="--", lw=0.8)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("transmissibility |specimen / table|")
    style.plain_log_ticks(ax)
    style.legend(ax, loc="upper right")
    return style.Plot(f"resonance-{axis}", (
        f"Axis {axis}: spectral transmissibility of the specimen over the table from the "
        "low-level sweeps before (blue, solid) and after (red, dashed) the test; vertical "
        "lines mark the fitted natural frequencies."), fig)


def _trs_line(c) -> str:
    lo, hi = c.bounds
    return (f"{'PASS' if c.passed else 'FAIL'}: {int(c.within.sum())} of {c.frequencies.size} "
            f"points ({100 * c.share_within:.1f} %) within {100 * (lo - 1):+.0f}/"
            f"{100 * (hi - 1):+.0f} %, needs {100 * c.required_share:g} %; TRS/RRS "
            f"{c.ratio.min():.3f}-{c.ratio.max():.3f}")


def _pf(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _trs_row(label: str, c) -> list:
    return [label, f"{100 * c.share_within:.1f} % of {c.frequencies.size} points "
            f"(TRS/RRS {c.ratio.min():.3f}-{c.ratio.max():.3f})",
            f"≥ {100 * c.required_share:g} % within {c.bounds[0]:g}-{c.bounds[1]:g}",
            _pf(c.passed)]


def _duration_rows(which: str, d) -> list:
    return [[f"{which}: total duration", f"{d.total:.1f} s", f"≥ {d.required_total:g} s",
             _pf(d.total_passed)],
            [f"{which}: strong motion (D5-95, Arias)", f"{d.d5_95:.2f} s",
             f"≥ {d.required_strong:g} s", _pf(d.strong_passed)],
            [f"{which}: bracketed duration (|a| ≥ {d.bracketed_threshold / G:g} g)",
             f"{d.bracketed:.1f} s", "reported", "—"]]


def checks_table(v) -> Table:
    """One row per check of an axis: what was measured, against what, and the result."""
    p, z, c = v.pga, v.zpa, v.trs
    rows = [_trs_row("TRS within −10/+30 % of the RRS, 1/12 octave", c),
            _trs_row("TRS within −10/+30 % of the RRS, 1/6 octave", v.trs_sixth),
            ["TRS margin inside the nearer bound", f"{100 * c.margin:.1f} % at "
             f"{c.margin_hz:.3g} Hz", f"≥ {100 * v.margin:g} % (aimed at; not a criterion)",
             "met" if v.margin_met else "short"],
            [f"ZPA: TRS at the rigid frequency {z.frequency:g} Hz", f"{z.trs / G:.3f} g = "
             f"{z.ratio:.3f} × RRS (TRS/PGA {z.rigidity:.3f})",
             f"{z.bounds[0]:g}-{z.bounds[1]:g} × {z.rrs / G:.3f} g", _pf(z.passed)],
            ["peak table acceleration", f"{p.pga / G:.3f} g",
             f"≥ {p.lower:g} × ZPA = {p.lower * p.zpa / G:.3f} g", _pf(p.passed)],
            *_duration_rows("motion", v.duration),
            *_duration_rows("table motion", v.table_duration)]
    for s in v.shifts:
        shift = "lost" if s.shift is None else f"{100 * s.shift:+.3f} %"
        rows.append([f"resonance at {s.before.frequency_hz:.3f} Hz after the test", shift,
                     f"|shift| ≤ {100 * s.threshold:g} %",
                     "possible damage" if s.damage_suspected else "PASS"])
    flags = [r[-1] not in ("PASS", "met", "—") for r in rows]
    return Table(f"Axis {v.axis}: checks", ["check", "measured", "required", "result"], rows,
                 flags, note=f"iteration passes: {v.iterations}; the strong motion is the "
                 "significant duration D5-95 of each motion itself")


def resonance_table(v, sweep: dict | None = None) -> Table:
    rows = [[f"{s.before.frequency_hz:.4f}", f"{100 * s.before.damping_ratio:.2f}",
             "—" if s.after is None else f"{s.after.frequency_hz:.4f}",
             "—" if s.after is None else f"{100 * s.after.damping_ratio:.2f}",
             "—" if s.shift is None else f"{100 * s.shift:+.3f}"] for s in v.shifts]
    return Table(f"Axis {v.axis}: resonances", ["before (Hz)", "ζ before (%)", "after (Hz)",
                                                "ζ after (%)", "shift (%)"], rows,
                 [s.damage_suspected for s in v.shifts],
                 note=("" if v.shifts else "no resonance found before the test; ") + (
                     f"closed-loop sine sweeps {sweep['from']:g}-{sweep['to']:g} Hz at "
                     f"{sweep['rate']:g} oct/min, {sweep['amplitude']:g} g, before and after "
                     "the test" if sweep else ""))


def write_qualification_report(output, summary: dict, axes: list, notes: list) -> dict:
    """Write ``report.html``, its PNGs and ``summary.json`` into ``output``; returns their
    paths. ``axes`` are the sequence's per-axis runs (verdict, rrs, files, notes)."""
    from ..synthesis.rrs import write_text_atomic
    from .build import render
    from .html import render_html
    from .qualification_parts import (
        anomaly_table,
        rrs_derivation,
        rrs_table,
        table_section,
        time_history_figure,
    )

    output = Path(output)
    sections, pngs, number = [], [], 0
    if summary.get("table"):
        sections.append(table_section(summary["table"]))
    for run in axes:
        v = run.verdict
        sec = Section(f"Axis {run.axis} — {_pf(v.passed)}",
                      lines=[_trs_line(v.trs),
                             *(f"RRS: {line}" for line in
                               rrs_derivation(summary.get("rrs", {}), run.axis, run.rrs)),
                             f"iteration: {run.stop_reason or 'stopped'}",
                             *(f"synthesis: {n}" for n in run.notes)],
                      tables=[checks_table(v), resonance_table(v, summary.get("sweep")),
                              rrs_table(run.axis, run.rrs)],
                      provenance={"rrs": run.rrs.as_dict(),
                                  "files": {k: str(p) for k, p in run.files.items()}})
        if v.damage_suspected:
            line = "resonance shift over the threshold: possible damage, inspect the specimen"
            sec.lines.append(line)
            sec.alerts.append(line)
        for plot in (trs_figure(run.axis, v),
                     time_history_figure(run.axis, run.files["iterate"]),
                     resonance_figure(run.axis, v, run.files["pre"], run.files["post"])
                     if "pre" in run.files else None):
            if plot is None:
                continue
            number += 1
            sec.figures.append(render(plot, number, output, None))
            pngs.append(str(output / f"{plot.slug}.png"))
        sections.append(sec)
    overall = Table("Verdict", ["axis", "TRS 1/12", "TRS 1/6", "ZPA", "PGA", "duration",
                                "resonances", "anomalies", "overall"],
                    [[a.axis, _pf(a.verdict.trs.passed), _pf(a.verdict.trs_sixth.passed),
                      _pf(a.verdict.zpa.passed), _pf(a.verdict.pga.passed),
                      _pf(a.verdict.duration.passed and a.verdict.table_duration.passed),
                      "possible damage" if a.verdict.damage_suspected else
                      "PASS" if "pre" in a.files else "not run",
                      str(len(a.anomalies)), _pf(a.verdict.passed)] for a in axes],
                    [not a.verdict.passed for a in axes])
    tables = [overall, anomaly_table(axes)]
    if summary.get("simultaneous"):
        tables.insert(1, simultaneous_table(summary["simultaneous"]))
    content = ReportContent(f"Seismic qualification — {summary['verdict']}",
                            [f"plan: {summary['plan']}", *_table_facts(summary), *notes],
                            tables, sections)
    html = output / "report.html"
    write_text_atomic(html, render_html(content))
    js = output / "summary.json"
    paths = {"html": str(html), "png": pngs, "json": str(js)}
    write_text_atomic(js, json.dumps({**summary, "report": paths}, indent=1,
                                     default=_plain))
    return paths


def simultaneous_table(together: dict) -> Table:
    """The axes played at once: every criterion of their interplay (docs/acceptance.md,
    "Multi-axis runs"), and the independence of the motions as synthesised."""
    from ..signals.criteria import format_value

    rows = [[c["name"], c["what"], format_value(c["name"], c["value"]),
             f"≤ {format_value(c['name'], c['threshold'])}", c["verdict"]]
            for c in together["criteria"]]
    motions = (together.get("motions_independence") or {}).get("pairs") or []
    note = "; ".join(f"motions {'/'.join(p['axes'])} as synthesised: correlation "
                     f"{p['correlation']:+.3f}, coherence {p['coherence_mean']:.3f}"
                     for p in motions)
    return Table(f"Axes {', '.join(together['axes'])} at once: their interplay (last pass)",
                 ["criterion", "what", "value", "threshold", "verdict"], rows,
                 [c["verdict"] != "PASS" for c in together["criteria"]], note=note)


def _table_facts(summary: dict) -> list[str]:
    t = summary.get("table")
    if not t:
        return []
    return [f"table: {t['plant']} on {t['backend']}, {t['controller']} inner loop, seed "
            f"{t['seed']}"]


def _plain(x):
    if isinstance(x, np.generic):
        return x.item()
    return str(x)
