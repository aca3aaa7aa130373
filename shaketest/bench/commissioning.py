"""`shaketest bench --only commissioning`: unseen tables, commissioned, then run.

Each table is drawn from the family of docs/commissioning.md §8 with its own seed, and its data
sheet from the same seed: the geometry exact, the bulk modulus, flow gain, weighed mass and
friction nominal, the valve a 100 Hz first order. The commissioner sees the data sheet and the
simulated table behind the Backend interface only. The method was tuned on the presets
``linear``, ``lab`` and ``lab-specimen-heavy`` and on seeds 0–3 (1000–1002 were run with an
earlier version); the seeds reported (HELD_OUT_SEED and up) were not tuned on.
:func:`table_row` is one table: commissioned, then every record × controller of
:mod:`.commissioning_cases` run on it; :mod:`.commissioning_report` runs many.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np

from ..defaults import BENCH_COMMISSION_HELD_OUT_SEED
from ..plant.linear import loop_margins
from ..plant.model import Payload, Sensors, Valve
from ..plant.paper import paper_plant
from ..plant.presets import load_preset
from ..signals.units import G

#: first reported seed (its docstring in shaketest/defaults says which seeds were looked at)
HELD_OUT_SEED = BENCH_COMMISSION_HELD_OUT_SEED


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
    return {**out, **friction_errors(s["friction"], truth)}


def friction_errors(fitted: dict, truth) -> dict:
    """The identified friction against the truth: F_c, F_s, v_s, and the viscous part (σ2 plus
    the hydraulics' B_p, which the identification cannot tell apart)."""
    fr = truth.friction
    return {"friction_identified": fitted["source"] == "identified",
            "friction_coulomb": _rel(fitted["coulomb_n"], fr.coulomb),
            "friction_static": _rel(fitted["static_n"], fr.static),
            "friction_stribeck_velocity": _rel(fitted["stribeck_velocity_m_s"],
                                               fr.stribeck_velocity),
            "friction_viscous": _rel(fitted["sigma2_n_s_m"],
                                     fr.sigma2 + truth.hydraulics.viscous_damping)}


def verification_row(result) -> dict | None:
    """The commissioning's own verification (docs/commissioning.md §6.1–6.2): the closed-loop
    FRF's median difference from the twin's and the sines' ratio to the twin's prediction."""
    v = result.verification
    if v is None:
        return None
    keys = ("tripped", "median_difference", "max_difference", "sines_tripped",
            "sine_ratio_range", "sine_ratio_range_frictionless",
            "sine_phase_difference_max_deg")
    return {k: v.get(k) for k in keys}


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
        out[name] = {"designed_met": d.met, "limiting": d.limiting,
                     "twin_check": d.twin_check, "met_on_truth": bool(
            m["modulus_margin"] >= 0.5 and m.get("gain_margin_db", math.inf) >= 6.0
            and m.get("phase_margin_deg", 180.0) >= 30.0),
            "stable": m.get("gain_margin_db", math.inf) > 0
            and m.get("phase_margin_deg", 180.0) > 0, **m}
    return out


def table_row(seed: int, iterate: bool = True) -> dict:
    """Commission the unseen table of ``seed`` from its data sheet, then (``iterate``) run
    every record × controller on it with the designed settings, and backstepping on El Centro
    once more rehearsed on the twin."""
    from ..backends.sim import SimBackend
    from ..commission.run import commission
    from ..commission.twin import plant_sections, toml_text, write_table
    from ..errors import ShaketestError
    from ..plant.table import with_controller_of
    from .commissioning_cases import CONTROLLERS, RECORDS, run_case

    truth, sheet = draw_table(seed)
    row = {"seed": seed, "truth": _truth_summary(truth)}
    try:
        result = commission(lambda st, c: SimBackend(with_controller_of(truth, st), c, seed),
                            sheet)
    except ShaketestError as exc:  # a trip or a refusal: exactly what must not happen
        row["commission_error"] = str(exc)
        return row
    row["fit_errors"] = fit_errors(result, truth)
    row["margins"] = true_margins(result, truth)
    row["verification"] = verification_row(result)
    if not iterate:
        return row
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sections = plant_sections(truth)
        sections.pop("controller_model")
        (tmp / "truth.toml").write_text(toml_text(sections))
        write_table(tmp / "TABLE.toml", result.twin, "bench", {})
        truth_file, table_file = str(tmp / "truth.toml"), str(tmp / "TABLE.toml")
        row["runs"] = {f"{c}/{r}": run_case(truth_file, table_file, r, c, tmp, seed)
                       for r in RECORDS for c in CONTROLLERS}
        row["rehearsed"] = {f"backstepping/{r}": run_case(
            truth_file, table_file, r, "backstepping", tmp, seed, rehearse=True)
            for r in RECORDS[:1]}
    return row


def _truth_summary(truth) -> dict:
    pl = truth.payload
    return {"mass_kg": pl.total_mass, "valve": f"{truth.valve.model} "
            f"{truth.valve.bandwidth:.0f} Hz", "oil_column_hz":
            truth.derived()["oil-column frequency"], "stroke_mm": truth.limits.stroke * 1e3,
            "specimen": (f"{pl.specimen_mass:.0f} kg at {pl.specimen_frequency:.1f} Hz"
                         if pl.type == "sdof" else None)}

