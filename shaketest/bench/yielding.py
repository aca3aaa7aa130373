"""`shaketest bench --only yielding`: the first full-level run on yielding specimens, after
offline iteration at reduced levels (issue 25, item 5; docs/theory.md §8.6 and §9).

A case is a shipped record at :data:`~shaketest.defaults.BENCH_YIELDING_PGA_G` on the ``lab``
table carrying a yielding specimen: an SDOF or a uniform 3-storey shear building of 1–3× the
table's 100 kg, its first mode at 2–4 Hz (3-storey: 1.5–3 Hz), 2 % damped, the Bouc–Wen storeys
of the shipped presets (degradation and pinching) with the yield drift chosen so that on a
rigid base moving as the conditioned record its largest storey drift is the case's target
ductility (2–6) times the yield drift (:mod:`.yielding_design`; on the table, staged and
damaged, the ductility reached is measured, not assumed), and a declared
``storey_drift_limit`` of :data:`LIMIT_MARGIN` times that drift, at least :data:`CHECK_MARGIN`
times the equal-energy bound the check before a drive plays uses (docs/safety.md, "Storey
drift"). The test is staged as a lab stages it: the pretest,
:data:`PASSES` passes at 25 % and at 50 %, then one full-level run. The same staged state is
branched into the full-level run's variants (:data:`VARIANTS`): the drive predicted from the
lower levels (eq. 9.2, what ``iterate --levels 25%,50%,100% --final`` plays), the 50 % drive
merely scaled (ρ = 1), and, once it exists, the predicted drive with online correction
(:func:`online_config`). Each variant starts from the specimen as the 50 % passes left it.

Printed per case and variant: broadband correlation, in-band RMS error, the share of the
5 %-damped TRS/RRS points within −10/+30 % (1–20 Hz, 60 points), interlock trips, and the peak
storey drift over its declared limit; then the issue's done-when counts.

Tuning and reporting are kept apart: the level prediction's two constants
(:data:`~shaketest.defaults.LEVEL_PREDICTION_MAX_CHANGE`, ``LEVEL_RHO_SMOOTH_BINS``) were set
before any case ran and the method was looked at only on :data:`TUNE` (El Centro at 0.3 g on
the two shipped yielding presets); the report cases are drawn from :data:`REPORT_SEED` on and
were not looked at before they were reported.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from functools import partial
from pathlib import Path

import numpy as np

from ..defaults import (
    BENCH_YIELDING_CASES_SHARE,
    BENCH_YIELDING_CHECK_MARGIN,
    BENCH_YIELDING_CORRELATION,
    BENCH_YIELDING_INBAND,
    BENCH_YIELDING_LEVELS,
    BENCH_YIELDING_LIMIT_MARGIN,
    BENCH_YIELDING_PASSES,
    BENCH_YIELDING_PGA_G,
    BENCH_YIELDING_REPORT_SEED,
    BENCH_YIELDING_TRS_SHARE,
    SPECTRUM_BAND_HZ,
    SPECTRUM_DAMPING,
    SPECTRUM_POINTS,
    SPECTRUM_TOLERANCE,
)

#: first seed of the report cases' draws (seeds below it were never drawn)
REPORT_SEED = BENCH_YIELDING_REPORT_SEED
#: passes at each reduced level
PASSES = BENCH_YIELDING_PASSES
#: the reduced levels the iteration runs at
LEVELS = BENCH_YIELDING_LEVELS
#: declared storey drift limit over the design's peak drift (the target ductility's)
LIMIT_MARGIN = BENCH_YIELDING_LIMIT_MARGIN
#: and at least this over the equal-energy bound the check before a drive plays uses
#: (docs/safety.md, "Storey drift"): a lab declares what its specimen takes, and the bench
#: plays only specimens that check accepts
CHECK_MARGIN = BENCH_YIELDING_CHECK_MARGIN
#: the cases tuned on (looked at while the method was written)
TUNE = (("elcentro", "lab-specimen-yielding"), ("elcentro", "lab-specimen-3storey"))
#: the full-level run's variants: name -> (predicted from the lower levels, online correction)
VARIANTS = {"predicted": (True, False), "scaled": (False, False), "online": (True, True)}
#: the issue's bounds on the first full-level run
BOUNDS = {"correlation": BENCH_YIELDING_CORRELATION, "inband": BENCH_YIELDING_INBAND,
          "trs_share": BENCH_YIELDING_TRS_SHARE, "cases_share": BENCH_YIELDING_CASES_SHARE}

SPECIMEN = """[specimen]
model = "bouc-wen"
storeys = {storeys}
yield_drift = {yield_drift!r}
post_yield_ratio = 0.1
sharpness = 2.0
beta_fraction = 0.5
strength_degradation = 0.02
stiffness_degradation = 0.02
pinching = 0.3
pinching_rate = 0.1
pinching_level = 0.1
pinching_width = 0.2
pinching_width_growth = 0.005
pinching_lambda = 0.5
storey_drift_limit = {limit!r}

[specimen.limits]
relative_displacement = {relative!r}
"""


@dataclasses.dataclass(frozen=True)
class Case:
    """One record on one drawn specimen (SI; ``ductility`` the design's target)."""

    name: str
    record: str
    storeys: int
    mass_ratio: float
    frequency: float
    ductility: float


def report_cases() -> list[Case]:
    """The 12 shipped records × an SDOF and a 3-storey specimen, drawn per case."""
    from ..signals.records import list_records

    out = []
    for i, entry in enumerate(list_records()):
        for k, storeys in enumerate((1, 3)):
            rng = np.random.default_rng(REPORT_SEED + 2 * i + k)
            f_lo, f_hi = (2.0, 4.0) if storeys == 1 else (1.5, 3.0)
            out.append(Case(f"{entry.name} {'SDOF' if storeys == 1 else '3-storey'}",
                            entry.name, storeys, float(rng.uniform(1.0, 3.0)),
                            float(rng.uniform(f_lo, f_hi)), float(rng.uniform(2.0, 6.0))))
    return out


def plant_text(case: Case, yield_drift: float, limit: float, relative: float) -> str:
    """The case's plant file: ``lab`` with the drawn specimen."""
    return (f'base = "lab"\ndescription = "bench yielding: {case.name}"\n\n[payload]\n'
            f'type = "sdof"\ntable_mass = 100.0\nspecimen_mass = {100.0 * case.mass_ratio!r}\n'
            f"specimen_frequency = {case.frequency!r}\nspecimen_damping = 0.02\n\n"
            + SPECIMEN.format(storeys=case.storeys, yield_drift=yield_drift, limit=limit,
                              relative=relative))


def design(case: Case, folder: Path) -> str:
    """Write the case's plant file with its yield drift and limit (module doc); its path."""
    from ..backends.sim import SimBackend
    from ..chain.conditioning import condition_record
    from ..plant.presets import load_preset
    from ..safety.storey_drift import predict_storey_drifts, yielding_bound
    from .yielding_design import yield_drift_for

    probe = folder / f"{case.record}-{case.storeys}-probe.toml"
    probe.write_text(plant_text(case, 0.01, 1e3, 1e3))
    info = SimBackend(str(probe)).describe()
    cond = condition_record(case.record, BENCH_YIELDING_PGA_G, SPECTRUM_BAND_HZ, info.fs,
                            info.limits, info.moving_mass, info.friction_force,
                            specimen=info.specimen)
    uy, drift = yield_drift_for(load_preset(str(probe)), cond.displacement.data,
                                cond.velocity.data, info.fs, case.ductility)
    elastic = predict_storey_drifts(cond.acceleration.data, info.fs, info.storeys).elastic
    bound = float(np.max(yielding_bound(elastic, uy, info.storeys.post_yield_ratio)))
    limit = max(LIMIT_MARGIN * drift, CHECK_MARGIN * bound)
    path = folder / f"{case.record}-{case.storeys}.toml"
    path.write_text(plant_text(case, uy, limit, 2.0 * case.storeys * limit))
    probe.unlink()
    return str(path)


def online_config(config, online: bool):
    """``config`` with online correction on or off (``IterateConfig.online_correction``, issue
    25 item 3); None for "on" when this shaketest has none yet (the variant is then not
    played). The staged levels are always played with it off: offline iteration."""
    fields = {f.name for f in dataclasses.fields(config)}
    if "online_correction" not in fields:
        return None if online else config
    return dataclasses.replace(config, online_correction="on" if online else "off")


def branch(run, predict: bool, config):
    """The staged run so far, to be continued by one full-level pass on its own copy."""
    from ..chain.levels import Staging

    out = copy.copy(run)
    out.iterations = list(run.iterations)
    out.metrics_cache = dict(run.metrics_cache)
    out.staging = Staging(LEVELS + (1.0,), final=True, predict=predict)
    out.config = config
    return out


def first_run_figures(run, plant) -> dict:
    """Correlation, in-band error, TRS share within tolerance and the peak storey drift of
    the run's last pass (the full-level run)."""
    from ..signals.metrics import response_spectrum
    from ..signals.spectrum_judge import side

    it = run.completed[-1]
    f = np.geomspace(*SPECTRUM_BAND_HZ, SPECTRUM_POINTS)
    ratio = (response_spectrum(it.response.acceleration, f, SPECTRUM_DAMPING).psa
             / response_spectrum(run.reference, f, SPECTRUM_DAMPING).psa)
    drifts = [np.max(np.abs(it.response.channels[f"specimen_drift_{i + 1}"]))
              for i in range(plant.hysteresis.storeys)]
    m = it.metrics
    out = {"correlation": float(m.correlation), "inband": float(m.bands.inband_rms_error),
           "trs_share": float(np.mean(side(ratio, SPECTRUM_TOLERANCE) == 0)),
           "peak_drift_m": float(max(drifts)),
           "ductility": float(max(drifts)) / plant.hysteresis.yield_drift}
    correction = getattr(it, "correction", None)
    if correction is not None:  # what the online correction did (its own summary)
        log = correction.summary()["frames"]
        out["online_correction"] = {
            "largest": correction.summary()["largest"],
            "updated_frames": sum(r["updated_bins"] > 0 for r in log),
            "refused": sorted({r["refused"] for r in log if r["refused"]})}
    return out


def run_case(case: Case, folder: Path, record: str | None = None, plant_path=None) -> dict:
    """Stage one case and play its full-level variants (module doc); a trip or refusal is
    kept as its message."""
    from ..chain.earthquake import EarthquakeTest, pass_backend, run_earthquake_test
    from ..chain.iterate import IterateConfig, run_iterations
    from ..chain.levels import Staging
    from ..errors import ShaketestError
    from ..plant.presets import load_preset

    t0 = time.perf_counter()
    path = plant_path or design(case, folder)
    plant = load_preset(path)
    row = {"case": case.name, "storeys": case.storeys, "mass_ratio": case.mass_ratio,
           "frequency_hz": case.frequency, "target_ductility": case.ductility,
           "yield_drift_m": plant.hysteresis.yield_drift,
           "drift_limit_m": plant.hysteresis.storey_drift_limit, "trips": []}
    test = EarthquakeTest(record=record or case.record, pga_g=BENCH_YIELDING_PGA_G, plant=path,
                          accept_conditioning=True,
                          config=online_config(IterateConfig(iterations=PASSES), False),
                          levels=Staging(LEVELS))
    try:
        staged = run_earthquake_test(test, folder / f"{Path(path).stem}.h5")
    except ShaketestError as exc:
        row.update(staged_error=str(exc), wall_s=time.perf_counter() - t0)
        row["trips"].append(f"staged: {exc}")
        return row
    row["staged_inband"] = [float(it.metrics.bands.inband_rms_error) for it in staged.completed]
    for name, (predict, online) in VARIANTS.items():
        config = online_config(staged.config, online)
        if config is None:
            row[name] = {"not_built": True}
            continue
        variant = branch(staged, predict, config)
        try:
            run_iterations(partial(pass_backend, test, variant), variant)
            row[name] = first_run_figures(variant, plant)
        except ShaketestError as exc:
            row[name] = {"error": str(exc)}
            row["trips"].append(f"{name}: {exc}")
    row["wall_s"] = time.perf_counter() - t0
    return row


def summary(rows: list[dict]) -> dict:
    """The done-when counts over the rows, per variant played."""
    out: dict = {"cases": len(rows), "trips": sum(bool(r["trips"]) for r in rows)}
    for name in VARIANTS:
        got = [r[name] for r in rows if name in r and "not_built" not in r[name]]
        if not got:
            continue
        ok = [g for g in got if "error" not in g]
        each = {"correlation": sum(g["correlation"] >= BOUNDS["correlation"] for g in ok),
                "inband": sum(g["inband"] <= BOUNDS["inband"] for g in ok),
                "trs": sum(g["trs_share"] >= BOUNDS["trs_share"] for g in ok)}
        each["all_three"] = sum(g["correlation"] >= BOUNDS["correlation"]
                                and g["inband"] <= BOUNDS["inband"]
                                and g["trs_share"] >= BOUNDS["trs_share"] for g in ok)
        each["played"] = len(ok)
        each["stopped"] = len(got) - len(ok)
        drifts = [r[name]["peak_drift_m"] / r["drift_limit_m"] for r in rows
                  if name in r and "peak_drift_m" in r[name]]
        each["largest_drift_over_limit"] = max(drifts) if drifts else None
        each["median_inband"] = float(np.median([g["inband"] for g in ok])) if ok else None
        out[name] = each
    pairs = [(r["predicted"]["inband"], r["scaled"]["inband"]) for r in rows
             if "inband" in r.get("predicted", {}) and "inband" in r.get("scaled", {})]
    if pairs:
        out["predicted_better_than_scaled"] = sum(p < s for p, s in pairs)
        out["predicted_over_scaled_median"] = float(np.median([p / s for p, s in pairs]))
    # the comparison: the same staged drive played with online correction and without
    pairs = [(r["online"]["inband"], r["predicted"]["inband"]) for r in rows
             if "inband" in r.get("online", {}) and "inband" in r.get("predicted", {})]
    if pairs:
        out["online_halves_offline"] = sum(2 * o <= p for o, p in pairs)
        out["online_over_offline_median"] = float(np.median([o / p for o, p in pairs]))
    return out


def run(which: str = "report", cases: int | None = None, on_case=None) -> dict:
    """The ``which`` set's rows (``"report"``: the first ``cases`` report cases, all by
    default; ``"tune"``: :data:`TUNE`) and their summary."""
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if which == "tune":
            from ..plant.presets import load_preset

            for record, preset in TUNE:
                pl = load_preset(preset)
                case = Case(f"{record} {preset}", record, pl.hysteresis.storeys,
                            pl.payload.specimen_mass / pl.payload.table_mass,
                            pl.payload.specimen_frequency, float("nan"))
                if on_case is not None:
                    on_case(case.name)
                rows.append(run_case(case, folder, plant_path=preset))
        else:
            for case in report_cases()[:cases]:
                if on_case is not None:
                    on_case(case.name)
                rows.append(run_case(case, folder))
    return {"set": which, "rows": rows, "summary": summary(rows)}


def markdown(rows: list[dict]) -> str:
    """The README's table: one row per case, the full-level run's in-band error and
    correlation per variant, TRS share, drift over its limit, ductility reached; then the
    done-when counts."""
    def cell(g, key, fmt):
        if "not_built" in g:
            return "not built"
        if "error" in g:
            return "stopped"
        return fmt(g[key])

    head = ("| case | mass | f₁ | μ target → reached | in-band: predicted / scaled / online | "
            "corr. predicted | TRS in tol. | drift / limit |")
    out = [head, "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "staged_error" in r:
            out.append(f"| {r['case']} | {r['mass_ratio']:.2f}× | {r['frequency_hz']:.2f} Hz | "
                       f"{r['target_ductility']:.1f} → staged run stopped | | | | |")
            continue
        p = r.get("predicted", {})
        inband = " / ".join(cell(r.get(v, {}), "inband", lambda x: f"{100 * x:.2f} %")
                            for v in VARIANTS)
        reached = cell(p, "ductility", lambda x: f"{x:.1f}")
        limit = r["drift_limit_m"]
        drift = cell(p, "peak_drift_m", lambda x, lim=limit: f"{x / lim:.2f}")
        out.append(f"| {r['case']} | {r['mass_ratio']:.2f}× | {r['frequency_hz']:.2f} Hz | "
                   f"{r['target_ductility']:.1f} → {reached} | {inband} | "
                   f"{cell(p, 'correlation', lambda x: f'{100 * x:.2f} %')} | "
                   f"{cell(p, 'trs_share', lambda x: f'{100 * x:.0f} %')} | "
                   f"{drift} |")
    s = summary(rows)
    lines = ["", f"Over {s['cases']} cases ({s['trips']} with a trip or a refusal):"]
    for name in VARIANTS:
        c = s.get(name)
        if c is None:
            lines.append(f"- {name}: not built yet")
            continue
        lines.append(f"- {name}: played {c['played']}, stopped {c['stopped']}; correlation ≥ "
                     f"{100 * BOUNDS['correlation']:g} % on {c['correlation']}, in-band ≤ "
                     f"{100 * BOUNDS['inband']:g} % on {c['inband']}, TRS ≥ "
                     f"{100 * BOUNDS['trs_share']:g} % of points on {c['trs']}, all three on "
                     f"{c['all_three']}; median in-band "
                     + ("—" if c["median_inband"] is None else f"{100 * c['median_inband']:.2f} %")
                     + "; largest drift / limit "
                     + ("—" if c["largest_drift_over_limit"] is None
                        else f"{c['largest_drift_over_limit']:.2f}"))
    if "predicted_better_than_scaled" in s:
        lines.append(f"- predicted better than scaled on {s['predicted_better_than_scaled']}, "
                     f"median ratio of their in-band errors "
                     f"{s['predicted_over_scaled_median']:.2f}")
    if "online_over_offline_median" in s:
        lines.append(f"- online correction: in-band at least 2× lower than offline on "
                     f"{s['online_halves_offline']}, median ratio online / offline "
                     f"{s['online_over_offline_median']:.2f}")
    return "\n".join(out + lines)
