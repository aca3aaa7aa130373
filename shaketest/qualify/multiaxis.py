"""The qualification sequence with every axis at once, on a multi-axis table
(docs/qualification-sequence.md §5).

After the RRS of every axis (:mod:`.sequence`): one statistically independent motion per axis
(:func:`shaketest.synthesis.synthesize_axes.synthesize_components`, each fitted to its axis
of the table; the step ``synthesis`` writes ``<axis>/motion.csv`` and ``synthesis.json``), then
one multi-axis earthquake test with those motions as its components through the multi-axis
chain (:func:`shaketest.chain.earthquake.run_earthquake_test`; the step ``iterate``
writes ``iterate.h5``), its passes stopped as soon as every axis's TRS qualifies. Each axis is
judged as on a single-axis table (:func:`shaketest.synthesis.verdict.judge_axis`), and the
axes' interplay on the last pass by the multi-axis judge
(:func:`shaketest.signals.axes_criteria.judge_interplay`: coupling of the axes not tested,
rotations, force fight, and the correlation and coherence of the achieved axes over the RRS's
band). The resonance search, before and after, is the plan's sweep on the plan's first
horizontal axis alone (the others held at zero, :mod:`shaketest.backends.axis_view`), judged
as on a single-axis table; every other axis says in its anomalies that it was not searched.
"""

from __future__ import annotations

import json

from ..artifacts import file_digest
from ..errors import LimitError
from ..synthesis.compliance import spectrum_compliance
from ..synthesis.verdict import judge_axis
from .plan import QualifyPlan
from .result import AxisRun, Complied, mark_complete, motion_durations, qualifies
from .steps import Steps

NO_SWEEP = ("no resonance search on this axis: the sweep before and after the test is "
            "played on axis {search} alone, the others held at zero")
SYNTHESIS, ITERATE = "synthesis", "iterate"


def search_axis(axes) -> str:
    """The axis the resonance search is played on: the plan's first horizontal one, else its
    first."""
    return next((a for a in axes if a in ("x", "y")), axes[0])


def simultaneous(plan: QualifyPlan, steps: Steps, rrs: dict, note,
                 search=None) -> tuple[list, dict]:
    """Every axis of ``plan`` at once (module doc); ``rrs`` axis -> (RRS, its step);
    ``search(axis, which, extra)`` plays the resonance search ``which`` (``pre-sweep``,
    ``post-sweep``) on one axis and returns its step (None: no search). Returns the per-axis
    runs and the simultaneous part of the result (``axes``, ``criteria``, ``motions``,
    ``achieved``)."""
    from ..artifacts import read_artifact
    from ..report.axes_verdict import run_band
    from ..signals.axes_criteria import judge_interplay
    from ..signals.criteria import resolve_spec
    from ..sinetests.sweep_result import read_resonances

    syn = _synthesis(plan, steps, rrs, note)
    searched = search_axis(list(rrs)) if search is not None else None
    pre = search(searched, "pre-sweep", {}) if search is not None else None
    path = steps.artifact(_iterate(plan, steps, rrs, syn, note))
    post = (search(searched, "post-sweep", {"after": steps.digest(ITERATE)})
            if search is not None else None)
    sweeps = {} if pre is None else {"pre": steps.artifact(pre), "post": steps.artifact(post)}
    art = read_artifact(path, "iterate-mimo", allow_incomplete=True)
    entry, acc = _last_pass(art)
    stop = str(art.attrs.get("stop_reason", ""))
    runs = []
    for axis, (r, _) in rrs.items():
        comp = syn["components"][axis]
        motion = steps.output / comp["file"]
        here = axis == searched
        before, after = ((read_resonances(sweeps["pre"]), read_resonances(sweeps["post"]))
                         if here else ([], []))
        verdict = judge_axis(axis, acc.channel(axis), r, motion_durations(motion, comp),
                             before, after, plan.judge["frequency_shift"],
                             plan.judge["share"], len(art.attrs["metrics"]),
                             plan.judge["margin"])
        files = {"iterate": path, "motion": motion, **(sweeps if here else {})}
        runs.append(AxisRun(axis, verdict, r, files, comp["notes"], stop, comp,
                            [] if here else [NO_SWEEP.format(search=searched)]))
    play = _interplay(acc, art.attrs["driven"], run_band(art), entry, rrs)
    return runs, {"axes": list(rrs), "criteria": judge_interplay(play, resolve_spec()),
                  "motions": syn["independence"],
                  "achieved": [p.as_dict() for p in play.pairs]}


def _interplay(acc, driven, band, entry: dict, rrs: dict):
    """The interplay of a pass (n × DOF acceleration, its stored metrics), the achieved axes'
    coherence over the band every RRS covers."""
    from ..report.axes_verdict import interplay
    from ..synthesis.synthesize_axes import judged_band

    dofs = acc.channels
    return interplay(acc.as_2d(), acc.fs, dofs, acc.channel_units,
                     tuple(d in driven for d in dofs), band, entry,
                     judged_band({a: r for a, (r, _) in rrs.items()}))


def _last_pass(art):
    """The last complete pass's stored metrics and table acceleration (n × DOF)."""
    from ..report.axes import matched_trace

    entry = art.attrs["metrics"][-1]
    axes = art.trace("reference").channels
    return entry, matched_trace(art, f"passes/{int(entry['index'])}/acceleration", axes)


def _synthesis(plan: QualifyPlan, steps: Steps, rrs: dict, note) -> dict:
    """The step ``synthesis``: the motions, independent, fitted to the table; refused before
    anything moves when the table cannot hold an RRS or the motions are not independent."""
    from ..synthesis.rrs import write_text_atomic
    from ..synthesis.synthesize import write_motion
    from ..synthesis.synthesize_axes import axis_tables, synthesize_components

    inputs = {"table": plan.table, "synthesis": plan.synthesis,
              "rrs": {a: steps.digest(key) for a, (_, key) in rrs.items()}}
    entry = steps.done(SYNTHESIS, inputs)
    if entry and all(file_digest(steps.output / c["file"]) == c["sha256"]
                     for c in entry["summary"]["components"].values()):
        note(SYNTHESIS, "skip")
        return entry["summary"]
    note(SYNTHESIS, "run")
    s, t = plan.synthesis, plan.table
    result = synthesize_components({a: r for a, (r, _) in rrs.items()},
                                   axis_tables(t["plant"], list(rrs), t["controller"]),
                                   s["duration"], s["strong"], s["seed"])
    for axis, one in result.components.items():
        c = one.compliance
        if not c.passed:
            raise LimitError(
                f"{plan.path}: [rrs] the table of [table] plant = {t['plant']!r} cannot hold "
                f"this RRS on axis {axis}: the fitted motion's TRS is within "
                f"{c.bounds[0]:g}-{c.bounds[1]:g} of the RRS at {100 * c.share_within:.1f} % "
                f"of {c.frequencies.size} points (needs {100 * c.required_share:g} %); lower "
                "sds or use a table with more stroke and velocity")
    if not result.independent:
        raise LimitError(f"{plan.path}: [synthesis] the motions are not statistically "
                         f"independent after {max(result.draws.values())} draws: "
                         f"{'; '.join(result.lines())}; change seed")
    path = steps.start(SYNTHESIS, inputs, "synthesis.json")
    components = {}
    for axis, one in result.components.items():
        file = steps.output / axis / "motion.csv"
        file.parent.mkdir(parents=True, exist_ok=True)
        write_motion(one, file, [f"axis {axis} of {', '.join(result.components)}, seeds "
                                 f"{result.seeds}", *result.lines()])
        d = one.duration
        components[axis] = {"file": f"{axis}/motion.csv", "sha256": file_digest(file),
                            "seed": one.seed, "notes": one.notes,
                            "duration": {"total": d.total, "plateau": d.plateau,
                                         "d5_95": d.d5_95, "bracketed": d.bracketed},
                            "compliance": one.compliance.as_dict(),
                            "conditioned": one.conditioned.as_dict()}
    summary = {"components": components, "draws": result.draws,
               "independence": result.as_dict()["independence"]}
    write_text_atomic(path, json.dumps(summary, indent=1, sort_keys=True, default=float))
    steps.finish(SYNTHESIS, summary)
    return summary


def _iterate(plan: QualifyPlan, steps: Steps, rrs: dict, syn: dict, note) -> str:
    """The step ``iterate``: one multi-axis test of the motions, stopped once every axis
    qualifies (or by the chain's own rules)."""
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from ..chain.iterate import IterateConfig
    from ..chain.pretest import PretestConfig
    from ..errors import InputError

    inputs = {"table": plan.table, "iterate": plan.iterate, "judge": plan.judge,
              "motions": {a: c["sha256"] for a, c in syn["components"].items()}}
    if steps.done(ITERATE, inputs):
        note(ITERATE, "skip")
        return ITERATE
    note(ITERATE, "run")
    resume = steps.started_with(ITERATE, inputs) and steps.artifact(ITERATE).is_file()
    path = steps.start(ITERATE, inputs, "iterate.h5")
    i, t = plan.iterate, plan.table
    band = tuple(i["band"])
    files = {a: str(steps.output / c["file"]) for a, c in syn["components"].items()}
    test = EarthquakeTest(
        record=next(iter(files.values())), pga_g=None, plant=t["plant"],
        controller=t["controller"], seed=t["seed"], baseline=False,
        components=",".join(f"{a}={f}" for a, f in files.items()),
        pretest=PretestConfig(band=band),
        config=IterateConfig(iterations=i["iterations"], band=band, until=i["until"],
                             online_update=False))

    def complied(run, p) -> None:
        from ..signals.axes_criteria import judge_interplay
        from ..signals.criteria import resolve_spec

        found = [spectrum_compliance(p.acceleration.channel(a), rrs[a][0],
                                     required_share=plan.judge["share"]) for a in files]
        together = judge_interplay(_interplay(p.acceleration, run.driven, band,
                                              p.metrics.as_dict(), rrs), resolve_spec())
        if all(qualifies(c, plan.judge) for c in found) and all(c.passed for c in together) \
                and run.stop_reason is None:
            raise Complied(f"qualified: every axis's TRS within {found[0].bounds[0]:g}-"
                           f"{found[0].bounds[1]:g} x RRS, the nearest "
                           f"{100 * min(c.margin for c in found):.1f} % inside its bound, "
                           f"and the axes' interplay within its bounds, after pass "
                           f"{len(run.passes)}")

    try:
        try:
            run_earthquake_test(test, path, resume=resume, on_pass=complied)
        except InputError:
            if not resume:
                raise
            run_earthquake_test(test, path, resume=False, on_pass=complied)
    except Complied as done:
        mark_complete(path, "iterate-mimo", str(done))
    steps.finish(ITERATE)
    return ITERATE

