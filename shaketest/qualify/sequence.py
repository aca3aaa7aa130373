"""The qualification sequence on one table (docs/qualification-sequence.md): per axis, a
resonance search, the RRS, a spectrum-compatible motion, the table iterated until its TRS
envelops the RRS, a second resonance search; then the verdict and the report.

Each step writes its artifact into the output folder and is recorded in its manifest
(:mod:`shaketest.qualify.steps`), so a run stopped anywhere continues with ``resume=True``.
On a single-axis table a triaxial plan runs axis by axis, each axis in its own sub-folder (z
with the vertical RRS); on a multi-axis table (``triaxial-lab``) every axis of the plan is
played at once through the multi-axis chain (:mod:`.multiaxis`).
"""

from __future__ import annotations

from pathlib import Path

from ..backends import make_backend
from ..errors import BackendError, LimitError
from ..plant.multiaxis_preset import is_multiaxis
from ..signals.units import G
from ..synthesis.compliance import spectrum_compliance
from ..synthesis.rrs import RRS, ac156, read_rrs, write_rrs
from ..synthesis.verdict import judge_axis
from .plan import QualifyPlan
from .result import AxisRun, Complied, QualifyResult, mark_complete, motion_durations, qualifies
from .steps import Steps

AXIS_BY_AXIS = ("axis by axis: the table is single-axis, so each axis of the plan is run in "
                "turn on it (a multi-axis table runs them at once)")
SIMULTANEOUS = ("simultaneous: every axis of the plan played at once on the multi-axis table, "
                "from statistically independent motions, through the multi-axis chain")


def _table(plan: QualifyPlan, seed_offset: int = 0, axis: str | None = None):
    """A session on the plan's table; a simulator's noise seeded ``seed + seed_offset``; with
    ``axis``, that translation of a multi-axis table (backends/axis_view.py)."""
    t = plan.table
    if axis is not None:
        return make_backend(t["backend"], plant=t["plant"], controller=t["controller"],
                            seed=t["seed"] + seed_offset, one_axis=True, axis=axis)
    return make_backend(t["backend"], plant=t["plant"], controller=t["controller"],
                        seed=t["seed"] + seed_offset, single_axis=True)


def run_qualification(plan: QualifyPlan, output, resume: bool = False,
                      on_step=None) -> QualifyResult:
    """Run (or continue) the sequence of ``plan`` into ``output`` and write the report.

    ``on_step(name, state)`` is told when a step starts (``"run"``) or is skipped
    (``"skip"``).
    """
    from ..report.qualification import write_qualification_report

    output = Path(output)
    steps = Steps(output, resume)
    told = on_step or (lambda name, state: None)
    current = []

    def note(name: str, state: str) -> None:
        current[:] = [name]
        told(name, state)

    together = None
    try:
        plan = _with_plant_digest(_with_specimen(plan, output))
        if is_multiaxis(plan.table["plant"]):
            from .multiaxis import simultaneous

            # the RRS of every axis first; the motions are made together, before anything moves
            rrs = {axis: _rrs(plan, steps, axis, note) for axis in plan.axes}

            def search(axis, which, extra):  # the resonance search, on one axis (§5)
                return _sweep(plan, steps, axis, which, extra, note, one_axis=True)

            axes, together = simultaneous(plan, steps, rrs, note, search)
        else:
            # everything that reads a file or can refuse the plan, before the table moves
            ready = {axis: _prepare(plan, steps, axis, note) for axis in plan.axes}
            axes = [_axis(plan, steps, axis, *ready[axis], note) for axis in plan.axes]
    except KeyboardInterrupt:  # outside playback (which keeps its frames itself)
        raise BackendError(_interrupted(plan, steps, current)) from None
    result = QualifyResult(plan, output, axes, steps.ran, steps.skipped, simultaneous=together)
    notes = ([SIMULTANEOUS] if together is not None else
             [AXIS_BY_AXIS] if len(axes) > 1 else [])
    result.report = write_qualification_report(output, result.summary(), axes, notes)
    return result


def _with_specimen(plan: QualifyPlan, output: Path) -> QualifyPlan:
    """The plan on ``output/plant.toml`` (its plant with the plan's specimen), if it has one;
    the specimen is kept in the table so it keys every step's inputs."""
    import dataclasses

    from ..campaign.inputs import derived_preset_text
    from ..synthesis.rrs import write_text_atomic
    from .plan import specimen_overrides

    overrides = specimen_overrides(plan.specimen)
    if not overrides:
        return plan
    path = output / "plant.toml"
    write_text_atomic(path, derived_preset_text(
        plan.table["plant"], overrides, f"the plant of {plan.path} with its [specimen]"))
    return dataclasses.replace(plan, table={**plan.table, "plant": str(path),
                                            "specimen": plan.specimen,
                                            "base_plant": plan.table["plant"]})


def _with_plant_digest(plan: QualifyPlan) -> QualifyPlan:
    """The plant's physical parameters' digest in the table, so a preset edited since a step
    ran re-runs it on ``--resume``."""
    import dataclasses

    from ..campaign.inputs import plant_digest
    from ..plant.multiaxis_preset import load_multiaxis
    from ..plant.presets import load_preset

    load = load_multiaxis if is_multiaxis(plan.table["plant"]) else load_preset
    digest = plant_digest(load(plan.table["plant"]))
    return dataclasses.replace(plan, table={**plan.table, "plant_sha256": digest})


def _interrupted(plan: QualifyPlan, steps: Steps, current: list) -> str:
    """The line a Ctrl-C outside playback ends with: where, what is kept, how to go on."""
    done = [n for n, e in steps.data["steps"].items() if e.get("status") == "done"]
    where = f" in {current[0]}" if current else ""
    kept = (f"the steps done ({', '.join(done)}) are kept in {steps.output} "
            f"({steps.path.name})" if done else f"no step had finished in {steps.output}")
    return (f"qualify: interrupted by the user{where}, with the table at rest; {kept}; "
            f"continue with `shaketest qualify {plan.path} --output {steps.output} --resume`")


def _prepare(plan: QualifyPlan, steps: Steps, axis: str, note):
    """An axis's RRS and motion, made before any step plays: a missing or bad RRS file, a
    sweep the table cannot play or an RRS the table cannot hold is refused before anything
    moves (docs/qualification-sequence.md, section 1)."""
    from ..sinetests.sweep import SweepSpec

    s = plan.sweep
    SweepSpec(s["from"], s["to"], s["rate"], s["amplitude"] * G).check(_table(plan).describe().fs)
    rrs, rrs_key = _rrs(plan, steps, axis, note)
    motion, syn = _synthesis(plan, steps, axis, rrs, rrs_key, note)
    return rrs, motion, syn


def _axis(plan: QualifyPlan, steps: Steps, axis: str, rrs: RRS, motion: str, syn: dict,
          note) -> AxisRun:
    from ..sinetests.sweep_result import read_resonances

    pre = _sweep(plan, steps, axis, "pre-sweep", {}, note)
    it = _iterate(plan, steps, axis, rrs, motion, note)
    post = _sweep(plan, steps, axis, "post-sweep", {"after": steps.digest(it)}, note)
    achieved, passes, stop = _achieved(steps.artifact(it))
    verdict = judge_axis(axis, achieved, rrs, _motion_durations(steps.artifact(motion), syn),
                         read_resonances(steps.artifact(pre)),
                         read_resonances(steps.artifact(post)),
                         plan.judge["frequency_shift"], plan.judge["share"], passes,
                         plan.judge["margin"])
    files = {k: steps.artifact(v) for k, v in
             (("pre", pre), ("post", post), ("iterate", it), ("motion", motion))}
    return AxisRun(axis, verdict, rrs, files, syn["notes"], stop, syn)


_motion_durations = motion_durations


def _sweep(plan, steps: Steps, axis: str, which: str, extra: dict, note,
           one_axis: bool = False) -> str:
    """The step ``<axis>/<which>``: the plan's sweep, on a single-axis table or (``one_axis``)
    on that axis of a multi-axis table."""
    from ..sinetests.sweep import SweepSpec
    from ..sinetests.sweep_result import sweep_stage

    name = f"{axis}/{which}"
    inputs = {"table": plan.table, "sweep": plan.sweep, **extra}
    if steps.done(name, inputs):
        note(name, "skip")
        return name
    note(name, "run")
    s = plan.sweep
    path = steps.start(name, inputs, f"{axis}/{which}.h5")
    # the search after the test is a new session: on a simulator, new sensor noise (seed + 1)
    offset = 0 if which == "pre-sweep" else 1
    params = {"f_start_hz": s["from"], "f_stop_hz": s["to"], "rate_oct_per_min": s["rate"],
              "amplitude_g": s["amplitude"], "specimen_channel": s["specimen_channel"],
              **plan.table, "seed": plan.table["seed"] + offset, "qualify": which}
    if one_axis:
        params["axis"] = axis
    with _table(plan, offset, axis if one_axis else None) as table:
        result = sweep_stage(table, SweepSpec(s["from"], s["to"], s["rate"],
                                              s["amplitude"] * G), params, path,
                             specimen_channel=s["specimen_channel"])
    steps.finish(name, result.summary())
    return name


def _rrs(plan, steps: Steps, axis: str, note) -> tuple[RRS, str]:
    from ..artifacts import file_digest

    name = f"{axis}/rrs"
    r = plan.rrs
    given = _plan_rrs(plan) if r["file"] else None  # read (and checked) before its digest
    inputs = {"rrs": r, "axis": axis,
              "file": file_digest(r["file"]) if r["file"] else None}
    if not steps.done(name, inputs):
        note(name, "run")
        rrs = (ac156(r["sds"], r["z_over_h"], vertical=axis == "z") if r["standard"]
               else given)
        write_rrs(rrs, steps.start(name, inputs, f"{axis}/rrs.csv"))
        steps.finish(name, rrs.as_dict())
    else:
        note(name, "skip")
    return read_rrs(steps.artifact(name)), name


def _plan_rrs(plan: QualifyPlan) -> RRS:
    """The plan's RRS file, read and checked; a fault names the plan and its key."""
    from ..errors import InputError

    try:
        return read_rrs(plan.rrs["file"])
    except InputError as exc:
        raise InputError(f"{plan.path}: [rrs] key 'file': {exc}") from None


def _synthesis(plan, steps: Steps, axis: str, rrs: RRS, rrs_key: str, note):
    from ..synthesis.synthesize import synthesize, write_motion

    name = f"{axis}/synthesis"
    inputs = {"table": plan.table, "synthesis": plan.synthesis, "rrs": steps.digest(rrs_key)}
    entry = steps.done(name, inputs)
    if entry:
        note(name, "skip")
        return name, entry["summary"]
    note(name, "run")
    s = plan.synthesis
    info = _table(plan).describe()
    syn = synthesize(rrs, s["duration"], s["strong"], s["seed"], limits=info.limits,
                     fs_out=info.fs, moving_mass=info.moving_mass,
                     friction_force=info.friction_force, specimen=info.specimen)
    c = syn.compliance
    if not c.passed:
        raise LimitError(
            f"{plan.path}: [rrs] the table of [table] plant = {plan.table['plant']!r} cannot "
            f"hold this RRS on axis {axis}: the fitted motion's TRS is within "
            f"{c.bounds[0]:g}-{c.bounds[1]:g} of the RRS at {100 * c.share_within:.1f} % "
            f"of {c.frequencies.size} points (needs {100 * c.required_share:g} %); lower sds "
            "or use a table with more stroke and velocity (docs/qualification-spectra.md)")
    write_motion(syn, steps.start(name, inputs, f"{axis}/motion.csv"))
    d = syn.duration
    steps.finish(name, {"duration": {"total": d.total, "plateau": d.plateau,
                                     "d5_95": d.d5_95, "bracketed": d.bracketed},
                        "compliance": c.as_dict(), "notes": syn.notes,
                        "conditioned": syn.conditioned.as_dict()})
    return name, steps.data["steps"][name]["summary"]


def _iterate(plan, steps: Steps, axis: str, rrs: RRS, motion: str, note) -> str:
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from ..chain.iterate import IterateConfig
    from ..chain.pretest import PretestConfig
    from ..errors import InputError

    name = f"{axis}/iterate"
    inputs = {"table": plan.table, "iterate": plan.iterate, "judge": plan.judge,
              "motion": steps.digest(motion)}
    if steps.done(name, inputs):
        note(name, "skip")
        return name
    note(name, "run")
    resume = steps.started_with(name, inputs) and steps.artifact(name).is_file()
    path = steps.start(name, inputs, f"{axis}/iterate.h5")
    i, t = plan.iterate, plan.table
    band = tuple(i["band"])
    test = EarthquakeTest(record=str(steps.artifact(motion)), pga_g=None,
                          controller=t["controller"], plant=t["plant"], backend=t["backend"],
                          seed=t["seed"], pretest=PretestConfig(band=band),
                          config=IterateConfig(iterations=i["iterations"], band=band,
                                               until=i["until"]))

    def complied(run) -> None:
        acc = run.reference.with_data(run.completed[-1].response.channels["acceleration"])
        c = spectrum_compliance(acc, rrs, required_share=plan.judge["share"])
        if _qualifies(c, plan.judge) and run.stop_reason is None:
            raise Complied(f"qualified: TRS within {c.bounds[0]:g}-{c.bounds[1]:g} x "
                           f"RRS at {100 * c.share_within:.1f} % of {c.frequencies.size} "
                           f"points, {100 * c.margin:.1f} % inside the nearer bound, after "
                           f"pass {len(run.completed)}")

    if resume and _last_pass_complies(path, rrs, plan.judge):
        steps.finish(name)
        return name
    try:
        try:
            run_earthquake_test(test, path, resume=resume, on_iteration=complied)
        except InputError:
            if not resume:
                raise
            run_earthquake_test(test, path, resume=False, on_iteration=complied)
    except Complied as done:
        mark_complete(path, "iterate", str(done))
    steps.finish(name)
    return name


def _achieved(path):
    """The last complete pass's table acceleration (m/s²), the number of passes and why they
    stopped."""
    from ..artifacts import read_artifact
    from ..chain.iterate_artifact import achieved

    art = read_artifact(path, "iterate", allow_incomplete=True)
    passes = sum(1 for e in art.attrs.get("iterations", []) if e["complete"])
    return achieved(art)[0], passes, str(art.attrs.get("stop_reason", ""))


_qualifies = qualifies


def _last_pass_complies(path, rrs: RRS, judge: dict) -> bool:
    from ..errors import ShaketestError

    try:
        acc = _achieved(path)[0]
    except ShaketestError:
        return False
    return _qualifies(spectrum_compliance(acc, rrs, required_share=judge["share"]), judge)
