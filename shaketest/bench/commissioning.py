"""`shaketest bench --only commissioning`: unseen tables, commissioned, then run.

Each table is drawn from the family of docs/commissioning.md §8 with its own seed, and its data
sheet from the same seed: the geometry exact, the bulk modulus, flow gain, weighed mass and
friction nominal, the valve a 100 Hz first order. The commissioner sees the data sheet and the
simulated table behind the Backend interface only. The method was tuned on the presets
``linear``, ``lab`` and ``lab-specimen-heavy``; the seeds reported here (HELD_OUT_SEED and up)
were not looked at before they were reported.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np

from ..defaults import BENCH_COMMISSION_TABLES
from ..plant.linear import loop_margins
from ..plant.model import Payload, Sensors, Valve
from ..plant.paper import paper_plant
from ..plant.presets import load_preset
from ..signals.units import G

#: first reported seed. Seeds 0–3 were looked at while the method was written (tuning); seeds
#: 1000–1002 were run once with an earlier version of it and so are not held out either
HELD_OUT_SEED = 2000
RECORDS = ("elcentro",)
CONTROLLERS = ("pid", "tvc", "backstepping")
PASSES = 5


def draw_table(seed: int):
    """(truth, data sheet) of one unseen table (§8's ranges)."""
    rng = np.random.default_rng(seed)
    paper, lab = paper_plant(), load_preset("lab")
    total = float(np.exp(rng.uniform(np.log(30.0), np.log(3500.0))))
    ratio = float(rng.uniform(0.0, 3.0)) if rng.uniform() < 0.5 else 0.0
    table_mass = total / (1.0 + ratio)
    area = paper.hydraulics.piston_area * total / 200.0
    f_oil = float(rng.uniform(30.0, 150.0))
    beta = paper.hydraulics.bulk_modulus * float(rng.uniform(0.7, 1.3))
    compliance = area**2 / (total * (2 * math.pi * f_oil) ** 2)
    volume = 4 * beta * compliance
    zeta_h = float(rng.uniform(0.1, 0.6))
    kce = 2 * area * zeta_h * math.sqrt(compliance / total)
    v_max = 0.66 * float(rng.uniform(0.8, 1.2))
    kq = v_max * area / paper.hydraulics.max_voltage
    h = dataclasses.replace(paper.hydraulics, bulk_modulus=beta, piston_area=area,
                            volume=volume, flow_pressure_coeff=kce, leakage=0.0,
                            valve_flow_gain=kq / paper.hydraulics.amplifier_gain)
    order = "first-order" if rng.uniform() < 0.5 else "second-order"
    valve = Valve(order, float(rng.uniform(60.0, 150.0)), float(rng.uniform(0.4, 0.8)))
    share = area / paper.hydraulics.piston_area
    fr = paper.friction
    fscale = share * float(rng.uniform(0.5, 2.0))
    friction = dataclasses.replace(fr, sigma0=fr.sigma0 * share, sigma1=fr.sigma1 * share,
                                   sigma2=fr.sigma2 * share, coulomb=fr.coulomb * fscale,
                                   static=fr.static * fscale)
    if ratio > 0.05:
        payload = Payload("sdof", total, table_mass, total - table_mass,
                          float(rng.uniform(2.0, 15.0)), float(rng.uniform(0.01, 0.05)))
    else:
        payload = Payload("rigid", total, total, 1.0, 5.0, 0.02)  # specimen fields unused
    s = lab.sensors
    sensors = Sensors(*(x * float(rng.uniform(0.5, 2.0)) for x in (
        s.displacement_noise, s.velocity_noise, s.pressure_noise, s.acceleration_noise)),
        computation_delay=False)
    stroke = float(rng.uniform(0.025, 0.15))
    limits = dataclasses.replace(paper.limits, stroke=stroke, velocity=0.9 * v_max,
                                 acceleration=6 * G, force=0.9 * area * h.supply_pressure)
    truth = dataclasses.replace(lab, name=f"unseen-{seed}", hydraulics=h, valve=valve,
                                friction=friction, payload=payload, sensors=sensors,
                                limits=limits, interlocks=None, model_friction=None,
                                model_valve_lag=0.0, model_valve=None, source="")
    weighed = total * float(rng.uniform(0.95, 1.05))
    sheet_h = dataclasses.replace(h, bulk_modulus=paper.hydraulics.bulk_modulus,
                                  flow_pressure_coeff=paper.hydraulics.flow_pressure_coeff * share,
                                  valve_flow_gain=h.valve_flow_gain * float(
                                      rng.uniform(0.8, 1.25)))
    datasheet = dataclasses.replace(
        truth, name=f"datasheet-{seed}", hydraulics=sheet_h,
        valve=Valve("first-order", 100.0, 1.0), friction=dataclasses.replace(
            friction, coulomb=fr.coulomb * share, static=fr.static * share),
        payload=Payload("rigid", weighed, weighed, 1.0, 5.0, 0.02), sensors=lab.sensors)
    return truth, datasheet


def _rel(fit: float, true: float) -> float:
    return fit / true - 1.0


def fit_errors(result, truth) -> dict:
    """Relative errors of the fit against the truth (valve, oil column, mass, specimen)."""
    d = truth.derived()
    s = result.summary()
    out = {"valve_bandwidth": _rel(s["valve"]["bandwidth_hz"], truth.valve.bandwidth),
           "valve_order_right": s["valve"]["order"] == (1 if truth.valve.model == "first-order"
                                                        else 2),
           "oil_column": _rel(s["oil_column"]["frequency_hz"], d["oil-column frequency"]),
           "moving_mass": _rel(s["moving_mass_kg"], truth.payload.total_mass),
           "specimen_found": s["specimen"] is not None,
           "specimen_present": truth.payload.type == "sdof"}
    if s["specimen"] is not None and truth.payload.type == "sdof":
        out["specimen_frequency"] = _rel(s["specimen"]["frequency_hz"],
                                         truth.payload.specimen_frequency)
    return out


def true_margins(result, truth) -> dict:
    """Margins of every designed loop on the true (friction-free) table."""
    from ..plant.table import with_controller_of

    linear = dataclasses.replace(truth, friction=dataclasses.replace(truth.friction,
                                                                     enabled=False))
    on_truth = with_controller_of(linear, result.twin)
    freqs = np.geomspace(0.05, 0.5 * truth.timing.control_rate, 4000)
    out = {}
    for name, d in result.designs.items():
        m = loop_margins(on_truth, name, freqs)
        out[name] = {"designed_met": d.met, "met_on_truth": bool(
            m["modulus_margin"] >= 0.5 and m.get("gain_margin_db", math.inf) >= 6.0
            and m.get("phase_margin_deg", 180.0) >= 30.0),
            "stable": m.get("gain_margin_db", math.inf) > 0
            and m.get("phase_margin_deg", 180.0) > 0, **m}
    return out


def run_case(truth_path: str, table_path: str, record: str, controller: str,
             out_dir: Path, seed: int, rehearse: bool = False) -> dict:
    """One record × controller on the true table with the commissioned settings (rehearsed on
    the twin first when ``rehearse``)."""
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from ..chain.iterate import IterateConfig
    from ..chain.rehearse import rehearsal_record, run_rehearsed_test
    from ..errors import ShaketestError
    from ..plant.table import join_spec

    test = EarthquakeTest(record=record, pga_g=0.15, controller=controller,
                          plant=join_spec(truth_path, table_path), seed=seed,
                          config=IterateConfig(iterations=PASSES))
    out = out_dir / f"{controller}-{record}{'-rehearsed' if rehearse else ''}.h5"
    try:
        if rehearse:
            twin_out = out.with_name(f"{out.stem}.twin.h5")
            twin_run, run = run_rehearsed_test(test, table_path, out, twin_out)
            first = run.completed[0].metrics
            return {"predicted_inband": rehearsal_record(twin_run, twin_out)[
                "predicted_inband"], "first_pass_inband": float(first.bands.inband_rms_error)}
        run = run_earthquake_test(test, out)
    except ShaketestError as exc:
        return {"error": str(exc)}
    m = run.completed[-1].metrics
    first = run.completed[0].metrics
    return {"correlation": float(m.correlation), "inband": float(m.bands.inband_rms_error),
            "first_pass_inband": float(first.bands.inband_rms_error)}


def run(tables: int = BENCH_COMMISSION_TABLES, first_seed: int = HELD_OUT_SEED,
        iterate: bool = True) -> list[dict]:
    """Commission ``tables`` unseen tables (held-out seeds) and run each."""
    from ..backends.sim import SimBackend
    from ..commission.run import commission
    from ..commission.twin import plant_sections, toml_text, write_table
    from ..errors import ShaketestError
    from ..plant.table import with_controller_of

    rows = []
    for seed in range(first_seed, first_seed + tables):
        truth, sheet = draw_table(seed)
        row = {"seed": seed, "truth": _truth_summary(truth)}
        try:
            result = commission(lambda st, c, t=truth, k=seed: SimBackend(
                with_controller_of(t, st), c, k), sheet)
        except ShaketestError as exc:  # a trip or a refusal: exactly what must not happen
            row["commission_error"] = str(exc)
            rows.append(row)
            continue
        row["fit_errors"] = fit_errors(result, truth)
        row["margins"] = true_margins(result, truth)
        if iterate:
            with tempfile.TemporaryDirectory() as tmp:
                tmp = Path(tmp)
                sections = plant_sections(truth)
                sections.pop("controller_model")
                (tmp / "truth.toml").write_text(toml_text(sections))
                write_table(tmp / "TABLE.toml", result.twin, "bench", {})
                truth_file, table_file = str(tmp / "truth.toml"), str(tmp / "TABLE.toml")
                row["runs"] = {f"{c}/{r}": run_case(truth_file, table_file, r, c, tmp, seed)
                               for c in CONTROLLERS for r in RECORDS}
                row["rehearsed"] = {f"backstepping/{r}": run_case(
                    truth_file, table_file, r, "backstepping", tmp, seed, rehearse=True)
                    for r in RECORDS}
        rows.append(row)
    return rows


def summary(rows: list[dict]) -> dict:
    """Shares over the tables: fit errors within the issue's bounds, margins on the truth."""
    fits = [r["fit_errors"] for r in rows if "fit_errors" in r]
    spec = [f for f in fits if f["specimen_present"]]
    designs = [m for r in rows for m in r.get("margins", {}).values()]
    runs = [x for r in rows for x in r.get("runs", {}).values() if "error" not in x]
    bs = [x for r in rows for k, x in r.get("runs", {}).items()
          if k.startswith("backstepping") and "error" not in x]
    rehearsed = [x for r in rows for x in r.get("rehearsed", {}).values() if "error" not in x]
    counts = {
            "tables": len(rows),
            "commission_failed": sum("commission_error" in r for r in rows),
            "valve_within_10pct": sum(abs(f["valve_bandwidth"]) <= 0.10 for f in fits),
            "oil_column_within_5pct": sum(abs(f["oil_column"]) <= 0.05 for f in fits),
            "mass_within_3pct": sum(abs(f["moving_mass"]) <= 0.03 for f in fits),
            "specimens": len(spec), "specimens_found": sum(f["specimen_found"] for f in spec),
            "specimen_within_2pct": sum(abs(f.get("specimen_frequency", 1.0)) <= 0.02
                                        for f in spec),
            "loops": len(designs), "loops_met_on_truth": sum(m["met_on_truth"] for m in designs),
            "loops_unstable_on_truth": sum(not m["stable"] for m in designs),
            "runs": len(runs), "run_errors": sum("error" in x for r in rows
                                                 for x in r.get("runs", {}).values()),
            "backstepping_corr_99_inband_2pct": sum(
                x["correlation"] >= 0.99 and x["inband"] <= 0.02 for x in bs),
            "backstepping_runs": len(bs),
            "rehearsed_runs": len(rehearsed),
            "rehearsed_first_pass_within_3pct": sum(x["first_pass_inband"] <= 0.03
                                                    for x in rehearsed)}
    return {k: int(v) for k, v in counts.items()}


def _truth_summary(truth) -> dict:
    pl = truth.payload
    return {"mass_kg": pl.total_mass, "valve": f"{truth.valve.model} "
            f"{truth.valve.bandwidth:.0f} Hz", "oil_column_hz":
            truth.derived()["oil-column frequency"], "stroke_mm": truth.limits.stroke * 1e3,
            "specimen": (f"{pl.specimen_mass:.0f} kg at {pl.specimen_frequency:.1f} Hz"
                         if pl.type == "sdof" else None)}

