"""From loaded runs to report sections: analysis (recompute, check), findings, tables, figures.

Figures are produced by *factories* (callables returning :class:`~.style.Plot` lists) so the
builder can draw, save and close them one section at a time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

from ..artifacts import file_digest
from ..signals.spectrum_judge import tolerance_of_spec
from . import compare, cross_axis, other_kinds
from .acceptance import (
    Recomputation,
    SpectrumCheck,
    iterate_spectrum_check,
    out_of_band_line,
    recompute_iterate,
    recompute_sine,
)
from .axes import AxesAnalysis, analyse_axes
from .axes import impedance_summary as axes_impedance_summary
from .content import Section
from .figures_axes import axes_figures, impedance_grid_figures
from .figures_impedance import impedance_figures
from .figures_iterate import iterate_figures
from .figures_sine import sine_figures
from .runs import REPORTABLE, Run
from .tables import ITERATE_ROWS, Table, check_table, impedance_summary, impedance_table
from .tables import summary_table as metrics_table
from .tables_axes import axes_passes_table, axes_summary_table, coupling_table, frf_summary_table
from .verdicts import (
    RunVerdict,
    iterate_verdict,
    lab_scores,
    passes_verdict_table,
    report_spec,
    scores_table,
    sine_verdict,
    verdict_table,
)

#: root attributes shown as tables instead of in the provenance block
SHOWN_ELSEWHERE = {"iterations", "levels", "final_metrics", "metrics", "distortion_acceleration",
                   "distortion_displacement"}
KIND_NAMES = {"iterate": "earthquake tests", "sine": "sine tests",
              "impedance": "impedances"}
#: kinds shown together (a pretest is drawn as the impedance identified from it)
GROUP = {"pretest": "impedance"}


@dataclass
class Analysis:
    """One run with what the report computed from its series."""

    run: Run
    recomputation: Recomputation | None = None
    check: SpectrumCheck | None = None
    summary: dict = field(default_factory=dict)
    axes: AxesAnalysis | None = None
    verdict: RunVerdict | None = None
    scores: dict = field(default_factory=dict)


def analyse(run: Run, tolerance, accept: dict | None = None) -> Analysis:
    """Recompute the run's metrics, judge them (:mod:`.verdicts`) and, for iterate, check the
    response spectrum of the best pass against the verdict's own TRS/RRS bounds (the run's
    stored acceptance, ``--tolerance`` and ``--accept``: one judge, one answer)."""
    if run.group == "iterate-axes":
        spec = report_spec(run.art, tolerance, accept)
        axes = analyse_axes(run.art, tolerance_of_spec(spec))
        return Analysis(run, axes=axes, verdict=_axes_verdict(run, axes, spec))
    if run.group == "impedance-axes":
        return Analysis(run, summary=axes_impedance_summary(run.art))
    if run.group == "tripped":
        return Analysis(run)
    if run.kind == "iterate":
        rc = recompute_iterate(run.art)
        rv = iterate_verdict(run.art, rc, tolerance, accept)
        rc.best = run.shown_pass = rv.best
        check = iterate_spectrum_check(run.art, tolerance_of_spec(rv.spec), rv.best, rc.cache)
        return Analysis(run, rc, check, verdict=rv, scores=lab_scores(run.art, rc, check))
    if run.kind == "sine":
        rc = recompute_sine(run.art)
        return Analysis(run, rc, verdict=sine_verdict(run.art, rc, accept))
    if run.kind in other_kinds.KINDS:
        return Analysis(run)
    return Analysis(run, summary=impedance_summary(run))


def _axes_verdict(run: Run, axes: AxesAnalysis, spec: dict) -> RunVerdict | None:
    """The multi-axis verdict of the last complete pass, on the recomputed per-axis metrics
    (:mod:`.axes_verdict`)."""
    from .axes_verdict import mimo_verdict

    v = mimo_verdict(run.art, spec, axes.final.metrics if axes.final.iteration else None)
    return None if v is None else RunVerdict(v, [], v.iteration, None, spec)


def by_kind(analyses) -> dict:
    """Analyses grouped by kind (:data:`GROUP`), in :data:`REPORTABLE` order; multi-channel
    runs in their own group after their kind's (``iterate-axes``, ``impedance-axes``)."""
    groups: dict = {}
    for k in REPORTABLE:
        for g in (k, f"{k}-axes"):
            key = GROUP.get(g, g)
            groups.setdefault(key, []).extend(a for a in analyses if a.run.group == g)
    groups["tripped"] = [a for a in analyses if a.run.group == "tripped"]
    return {k: v for k, v in groups.items() if v}


def summary_tables(analyses) -> list[Table]:
    """The verdict first (a table per kind judged, a column per run), then one metrics table
    per kind."""
    out = []
    for group in by_kind(analyses).values():
        judged = [a for a in group if a.verdict is not None]
        if judged:
            out.append(verdict_table([a.run.label for a in judged],
                                     [a.verdict.verdict for a in judged]))
    for kind, group in by_kind(analyses).items():
        runs = [a.run for a in group]
        if kind == "iterate-axes":
            out.append(axes_summary_table(runs, [a.axes for a in group]))
        elif kind == "impedance-axes":
            out.append(frf_summary_table(runs, [a.summary for a in group]))
        elif kind in ("iterate", "sine"):
            checks = [a.check for a in group] if kind == "iterate" else None
            out.append(metrics_table(kind, runs, [a.recomputation for a in group], checks))
        elif kind == "tripped":
            out.append(trips_table(group))
        elif kind in other_kinds.KINDS:
            out.append(other_kinds.summary(runs))
        else:
            out.append(impedance_table(runs))
    return out


def trips_table(group) -> Table:
    """Runs stopped before a pass was measured: what tripped and when."""
    from .trips import trip_summary

    rows = [[a.run.label, *trip_summary(a.run.art)[:3]] for a in group]
    return Table("Stopped before a pass was measured", ["run", "stage", "what stopped it",
                                                        "when"], rows, [True] * len(rows))


def findings(a: Analysis) -> tuple[list[str], list[str]]:
    """(lines, alerts): status, PASS/FAIL and the recomputation verdict of one run."""
    art, lines, alerts = a.run.art, [], []
    if art.status != "complete":
        alerts.append(f"INCOMPLETE run ({art.attrs.get('incomplete_reason', 'interrupted')}): "
                      f"shown up to its last complete pass{_cut_short(art)}")
    if a.verdict is not None:
        v = a.verdict.verdict
        which = "the last complete" if a.axes is not None else "the best"
        where = f"pass {v.iteration} ({which}): " if v.iteration is not None else ""
        (lines if v.passed else alerts).append(f"VERDICT {where}{v.line()}")
        alerts += [f"WARNING: {w}" for w in v.warnings]
    if a.run.group == "tripped" or art.attrs.get("interlock_trip"):
        from .trips import trip_lines

        alerts += trip_lines(art)
    stop = art.attrs.get("stop_reason") or ""
    if stop and not stop.startswith("done"):
        lines.append(f"The passes stopped: {stop}.")
    if a.check is not None:
        (lines if a.check.passed else alerts).append(a.check.line())
    for axis, check in (a.axes.checks.items() if a.axes is not None else ()):
        (lines if check.passed else alerts).append(f"axis {axis}: {check.line()}")
    oob = out_of_band_line(a.recomputation.shown) if a.recomputation and a.run.kind == "iterate" \
        else None
    if oob is not None:
        (lines if a.recomputation.shown["out_of_band_passed"] else alerts).append(oob)
    if a.axes is not None and a.axes.agrees:
        lines.append(f"The stored per-axis metrics of all {len(a.axes.passes)} passes are "
                     "reproduced by recomputing them from the stored time series.")
    elif a.axes is not None:
        alerts += [f"DISAGREEMENT: {d}" for d in a.axes.disagreements]
    rc = a.recomputation
    if rc is not None and rc.agrees:
        n = f" of all {len(rc.passes)} passes" if rc.passes else ""
        lines.append(f"The stored metrics{n} are reproduced by recomputing them from the "
                     "stored time series.")
    elif rc is not None:
        alerts += [f"DISAGREEMENT: {d}" for d in rc.disagreements]
    if a.run.kind in other_kinds.KINDS:
        lines += other_kinds.findings(a.run)
    for line in cross_axis.findings(art):  # every axis of a one-axis test, multi-axis table
        (alerts if line.startswith("DISAGREEMENT") else lines).append(line)
    if a.summary:
        s = a.summary
        lines.append(f"Mean coherence in band {s['mean_coherence']:.4f}, worst "
                     f"{s['min_coherence']:.4f} at {s['worst_frequency_hz']:.3g} Hz.")
    return alerts + lines, alerts


def _cut_short(art) -> str:
    """What an interrupted multi-axis run holds of the pass it stopped in (``partial_pass``)."""
    p = art.attrs.get("partial_pass") if art.kind == "iterate-mimo" else None
    if not isinstance(p, dict):
        return ""
    return (f"; pass {p.get('index')} stopped after {p.get('frames_done')} of "
            f"{p.get('n_frames')} frames, stored under partial/ and not shown")


def passes_table(rc: Recomputation, art=None) -> Table:
    """Recomputed metrics of every complete pass (rows) of an iterate run, the best marked;
    a staged run's passes also name their level."""
    from ..chain.levels import pass_level

    staged = art is not None and bool(art.attrs.get("levels"))
    rows = [[f"{p['iteration']}{'*' if p['iteration'] == rc.best else ''}"]
            + ([f"{100 * pass_level(art, p['iteration']):g} %"] if staged else [])
            + [fmt(p.get(key)) for _, key, fmt in ITERATE_ROWS] for p in rc.passes]
    return Table("Metrics per pass (recomputed; * the best pass)",
                 ["pass"] + (["level"] if staged else []) + [r[0] for r in ITERATE_ROWS],
                 rows, [False] * len(rows))


def provenance(run: Run) -> dict:
    """File, digest and every root attribute not already shown in a table."""
    attrs = {k: v for k, v in run.art.attrs.items() if k not in SHOWN_ELSEWHERE}
    return {"file": str(run.path), "sha256": file_digest(run.path), "kind": run.kind,
            "status": run.art.status, **attrs}


def run_section(a: Analysis, number: int) -> Section:
    """The section of one run, without its figures."""
    run = a.run
    lines, alerts = findings(a)
    tables = []
    if a.axes is not None:
        tables += [t for t in (axes_passes_table(a.axes), coupling_table(a.axes)) if t]
    if a.verdict is not None and a.verdict.passes:  # the verdict itself opens the report
        tables.append(passes_verdict_table(a.verdict))
    if a.scores:
        tables.append(scores_table(a.scores))
    if a.recomputation is not None:
        tables.append(check_table(run.kind, a.recomputation))
        if run.kind == "iterate":
            from .tables import levels_table

            tables += [t for t in (levels_table(run.art),) if t is not None]
            tables.append(passes_table(a.recomputation, run.art))
    if run.kind in other_kinds.KINDS and other_kinds.table(run) is not None:
        tables.append(other_kinds.table(run))
    if cross_axis.table(run.art) is not None:
        tables.append(cross_axis.table(run.art))
    return Section(f"{number}. {run.title} ({run.path.name})", lines, alerts, tables,
                   provenance=provenance(run))


def run_plots(a: Analysis, prefix: str, tolerance):
    """A factory of the run's figures."""
    run = a.run
    if a.axes is not None:
        return partial(axes_figures, run, a.axes, prefix)
    if run.group == "impedance-axes":
        return partial(impedance_grid_figures, run, prefix)
    if run.group == "tripped":
        from .trips import trip_figures

        return partial(trip_figures, run, prefix)
    if run.kind == "iterate":
        return partial(_with_trip, partial(iterate_figures, run, a.recomputation, a.check,
                                           tolerance, prefix, a.verdict), run, prefix)
    if run.kind == "sine":
        return partial(_with_axes, partial(sine_figures, run, a.recomputation, prefix), run,
                       prefix)
    if run.kind in other_kinds.KINDS:
        return partial(_with_axes, partial(other_kinds.figures, run, prefix), run, prefix)
    return partial(impedance_figures, run, prefix)


def _with_axes(figures, run: Run, prefix: str):
    """``figures()``, then every translation's acceleration on a multi-axis table."""
    return figures() + cross_axis.figures(run, prefix)


def _with_trip(figures, run: Run, prefix: str):
    """``figures()``, then the ramp-down after an interlock trip if the run had one."""
    from .trips import trip_figures

    return figures() + (trip_figures(run, prefix) if run.art.attrs.get("interlock_trip")
                        else [])


def _comparison_factory(kind: str, group):
    """A factory of the comparison figures of ``group`` (analyses of one kind)."""
    runs = [a.run for a in group]
    rcs = [a.recomputation for a in group]
    if kind == "iterate":
        checks = [a.check for a in group]
        return partial(compare.compare_iterate, runs, rcs, checks)
    if kind == "sine":
        return partial(compare.compare_sine, runs, rcs)
    return partial(compare.compare_impedances, runs)


def comparison_sections(analyses) -> list:
    """(Section, factory) for every kind with two or more runs."""
    out = []
    for kind, group in by_kind(analyses).items():
        if len(group) < 2 or kind.endswith("-axes") or kind == "tripped" \
                or kind in other_kinds.KINDS:  # a section each
            continue
        labels = ", ".join(a.run.label for a in group)
        out.append((Section(f"Comparison of {KIND_NAMES[kind]}: {labels}"),
                    _comparison_factory(kind, group)))
    return out


def run_json(a: Analysis) -> dict:
    """What ``--json`` prints for one run."""
    run, rc = a.run, a.recomputation
    out = {"artifact": str(run.path), "kind": run.kind, "label": run.label,
           "title": run.title, "status": run.art.status}
    if rc is not None:
        out.update(metrics=rc.final, stored_metrics=rc.stored_final, agrees=rc.agrees,
                   disagreements=[str(d) for d in rc.disagreements])
        if rc.passes:
            out["passes"] = rc.passes
    if run.kind == "iterate" and rc is not None and "out_of_band_passed" in rc.shown:
        out["out_of_band"] = {"passed": rc.shown["out_of_band_passed"],
                              "line": out_of_band_line(rc.shown)}
    if a.verdict is not None:
        out["verdict"] = a.verdict.verdict.as_dict()
        out["passed"] = a.verdict.verdict.passed
        if a.verdict.passes:
            out["best_pass"] = a.verdict.best
            out["best_metrics"] = rc.shown
            out["pass_verdicts"] = [v.as_dict() for v in a.verdict.passes]
        if a.verdict.context is not None:
            out["noise_context"] = a.verdict.context.as_dict()
    if a.scores:
        out["scores"] = a.scores
    if a.run.group == "tripped" or a.run.art.attrs.get("interlock_trip"):
        from .trips import trip_json

        out["trip"] = trip_json(a.run.art)
    if a.check is not None:
        out["response_spectrum"] = {"passed": a.check.passed, "line": a.check.line(),
                                    "tolerance": list(a.check.tolerance),
                                    "frequencies_hz": a.check.frequencies.tolist(),
                                    "trs_rrs": a.check.ratio.tolist()}
    if a.summary:
        out["summary"] = a.summary
    if a.axes is not None:
        out.update(axes_json(a.axes))
    if cross_axis.stored(run.art) is not None:  # every axis of a one-axis test (§11)
        bad = cross_axis.disagreements(run.art)
        out["cross_axis"] = {**cross_axis.stored(run.art), "agrees": not bad,
                             "disagreements": bad}
        out["agrees"] = out.get("agrees", True) and not bad
        out["disagreements"] = out.get("disagreements", []) + bad
    return out


def axes_json(x: AxesAnalysis) -> dict:
    """The per-axis part of ``--json`` for a multi-channel iterate run."""
    out = {"axes": list(x.axes), "driven": list(x.driven), "agrees": x.agrees,
           "disagreements": [str(d) for d in x.disagreements],
           "metrics": {k: v for k, v in x.final.metrics.items()},
           "passes": [{"iteration": p.iteration, "metrics": p.metrics,
                       "coupling": {"/".join(k): v for k, v in p.coupling.items()},
                       "coupling_inband": {"/".join(k): v
                                           for k, v in p.coupling_inband.items()}}
                      for p in x.passes]}
    if x.checks:
        out["response_spectrum"] = {"passed": x.passed, "line": "; ".join(
            f"axis {a}: {c.line()}" for a, c in x.checks.items()), "per_axis": {
            a: {"passed": c.passed, "line": c.line(), "trs_rrs": c.ratio.tolist()}
            for a, c in x.checks.items()}, "frequencies_hz":
            next(iter(x.checks.values())).frequencies.tolist()}
    if x.rotd_reference is not None:
        out["rotd"] = {"components": list(x.rotd_reference.components),
                       "frequencies_hz": x.rotd_reference.frequencies.tolist(),
                       **{f"{w}_{k}_m_per_s2": getattr(s, k).tolist()
                          for w, s in (("reference", x.rotd_reference),
                                       ("achieved", x.rotd_achieved))
                          for k in ("rotd50", "rotd100")}}
    return out
