"""The report's verdicts: every pass of an iterate run, every sine test, judged by the one judge
(:mod:`shaketest.signals.criteria`) on the series the report recomputed, under the
specification the run was made with (its ``acceptance`` attribute), the report's
``--tolerance`` and its ``--accept`` (in that order).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..artifacts import Artifact
from ..defaults import SPECTRUM_TOLERANCE
from ..signals.criteria import (
    NoiseContext,
    Verdict,
    best_index,
    format_value,
    judge,
    judge_sine,
    resolve_spec,
    worsening,
)
from ..signals.spectrum_judge import bounds
from .acceptance import Recomputation, declared_noise, signal_band
from .tables import Table


@dataclass
class RunVerdict:
    """The verdict of one run's best pass, beside those of all its passes."""

    verdict: Verdict
    passes: list
    best: int | None
    context: NoiseContext | None
    spec: dict


def report_spec(art: Artifact, tolerance=None, accept: dict | None = None) -> dict:
    """The run's stored ``acceptance``, the report's ``--tolerance`` (when not the default)
    and ``--accept``, over the defaults."""
    layers = [((art.attrs.get("acceptance") or {}), f"{art.path}: acceptance")]
    if tolerance is not None and tuple(tolerance) != tuple(SPECTRUM_TOLERANCE):
        layers.append((dict(zip(("trs_rrs_min", "trs_rrs_max"), bounds(tolerance),
                                strict=True)), "--tolerance"))
    layers.append((accept or {}, "--accept"))
    return resolve_spec(*layers)


def measured_floors(art: Artifact) -> dict | None:
    """Floors measured by a replay with new noise (``noise_floor_measured``), if stored."""
    stored = art.attrs.get("noise_floor_measured")
    return dict(stored.get("floors") or {}) if isinstance(stored, dict) else None


def iterate_verdict(art: Artifact, rc: Recomputation, tolerance=None,
                    accept: dict | None = None) -> RunVerdict:
    """Every recomputed pass judged; the best (:func:`~shaketest.signals.criteria.best_index`)
    carries the warnings of criteria worsening pass after pass."""
    from ..chain.levels import reference_at, top_level_passes

    spec = report_spec(art, tolerance, accept)
    judged = set(top_level_passes(art))  # a staged run is judged at its highest level
    top = next((p["iteration"] for p in reversed(rc.passes) if p["iteration"] in judged), None)
    ctx = NoiseContext.of(reference_at(art, top)[0].data, float(art.attrs["fs"]),
                          signal_band(art), declared_noise(art))
    floors = measured_floors(art)
    # the TRS against the record as given needs the record as given, which the artifact does
    # not hold: it is judged as stored
    given = {e["index"]: (e.get("metrics") or {}).get("trs_given")
             for e in art.attrs.get("iterations") or []}
    shown = [p for p in rc.passes if p["iteration"] in judged]
    passes = [judge(dict(p, trs_given=given.get(p["iteration"])), spec, ctx, p["iteration"],
                    floors) for p in shown]
    i = best_index(passes, [p.get("inband_rms_error_fraction", 0.0) for p in shown])
    best = passes[i]
    best.warnings = worsening(passes)
    return RunVerdict(best, passes, shown[i]["iteration"], ctx, spec)


def sine_verdict(art: Artifact, rc: Recomputation, accept: dict | None = None) -> RunVerdict:
    """The sine test's distortion and amplitude error judged."""
    spec = report_spec(art, None, accept)
    return RunVerdict(judge_sine(rc.final, spec), [], None, None, spec)


def lab_scores(art: Artifact, rc: Recomputation, check) -> dict:
    """Anderson's (2004) score and the NCREE triple of the pass shown
    (:mod:`shaketest.signals.gof`), from the spectra of its response-spectrum check."""
    from ..chain.iterate_artifact import achieved
    from ..chain.levels import reference_at
    from ..signals.gof import anderson, ncree

    r = reference_at(art, rc.best)[0].data
    a = achieved(art, rc.best)[0].data
    fs = float(art.attrs["fs"])
    lo, hi = check.tolerance
    return {"pass": rc.best,
            "anderson": anderson(r, a, fs, signal_band(art), check.psa_reference,
                                 check.psa_achieved).as_dict(),
            "ncree": ncree(r, a, check.psa_reference, check.psa_achieved, (lo, hi)).as_dict()}


def scores_table(scores: dict) -> Table:
    """The scores as a table, with their references."""
    a, n = scores["anderson"], scores["ncree"]
    rows = [[f"Anderson C{i + 1}: {k.replace('_', ' ')}", f"{v:.2f}"]
            for i, (k, v) in enumerate(a["scores"].items())]
    rows += [["Anderson overall (0–10)", f"{a['overall']:.2f} ({a['rating']})"],
             ["NCREE: acceleration RMS error",
              f"{100 * n['acceleration_rms_error_fraction']:.2f} %"],
             ["NCREE: share of Sa outside tolerance",
              f"{100 * n['sa_outside_tolerance_fraction']:.1f} %"],
             ["NCREE: PGA error ratio", f"{100 * n['pga_error_ratio']:+.2f} %"]]
    return Table(f"Goodness-of-fit scores labs compare with (pass {scores['pass']})",
                 ["score", "value"], rows, [False] * len(rows),
                 f"{a['reference']}; above 8 excellent, 6–8 good, 4–6 fair, below 4 poor. "
                 f"NCREE: {n['reference']}; Sa tolerance {100 * n['tolerance'][0]:+.0f} %/"
                 f"{100 * n['tolerance'][1]:+.0f} % at the report's spectrum frequencies.")


def verdict_table(labels: list, verdicts: list) -> Table:
    """The verdict first: a row per criterion, a column per run (value, threshold, verdict),
    then the banner."""
    names = [c.name for c in verdicts[0].criteria]
    rows, flags = [], []
    for i, name in enumerate(names):
        row, bad = [name], False
        for v in verdicts:
            c = v.criteria[i] if i < len(v.criteria) and v.criteria[i].name == name else None
            if c is None:
                row.append("—")
                continue
            sign = "≤" if c.direction == "max" else "≥"
            floor = "" if c.floor is None else f", floor {format_value(name, c.floor)}"
            if c.floor_measured is not None:
                floor += f", measured {format_value(name, c.floor_measured)}"
            row.append(f"{format_value(name, c.value)} ({sign} "
                       f"{format_value(name, c.threshold)}{floor}): {c.text()}")
            bad = bad or not c.passed
        rows.append(row)
        flags.append(bad)
    rows.append(["verdict"] + [v.banner() for v in verdicts])
    flags.append(not all(v.passed for v in verdicts))
    passes = [f"pass {v.iteration}" for v in verdicts if v.iteration is not None]
    note = ("Every criterion judged on the values recomputed from the stored series"
            + (f" ({', '.join(passes)}: the best pass of each run)" if passes else "")
            + ". The floor is what the declared sensor noise alone would give; a threshold "
            "below it reads 'at the floor (×F)', F the value over the floor.")
    return Table("Verdict", ["criterion"] + list(labels), rows, flags, note)


def passes_verdict_table(rv: RunVerdict) -> Table:
    """Every criterion per pass (rows: passes), the best pass marked ``*``."""
    names = [c.name for c in rv.verdict.criteria]
    rows, flags = [], []
    for v in rv.passes:
        mark = "*" if v.iteration == rv.best else ""
        rows.append([f"{v.iteration}{mark}"] + [
            f"{format_value(c.name, c.value)}{'' if c.passed else ' ✗'}" for c in v.criteria]
            + [v.banner()])
        flags.append(False)
    return Table("Criteria per pass (recomputed; * the best pass, ✗ failing)",
                 ["pass"] + names + ["verdict"], rows, flags)
