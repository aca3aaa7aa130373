"""`shaketest bench --only amplitude`: sine, beat and sweep through lightly damped specimens.

Each case is a table carrying an SDOF specimen; on it a sweep from fₙ/1.5 to 1.5 fₙ at
4 oct/min, a sine-beat (10 cycles, 5 beats) and a sine, both at fₙ, each at the default level
lowered to what the table and the specimen take (:func:`shaketest.chain.amplitude.
fitted_amplitude`), with the 10 % overshoot guard armed. Printed per test: the largest and the
smallest ratio of the table's fundamental to the command (per cycle for the sweep, per beat
for the beat, the steady window for the sine), for the sweep also the smallest farther than
three half-power half-widths from fₙ, and the specimen's peak against its limit.

Tuning and reporting are kept apart (docs/qualification-sweep.md §3a): the loop was tuned on
``TUNE`` (the presets with specimens, the test tables of tests/test_fit_safe.py, and tables of
the commissioning family, :func:`shaketest.bench.commissioning.draw_table`, with seeds below
:data:`HELD_OUT_SEED`); it reports on ``REPORT``: the issue's two specimens (25 Hz / 2 % and
9.3 Hz / 1 %, looked at while tuning, so not held out) and the first family tables with a
specimen from :data:`HELD_OUT_SEED` on, not looked at before they were reported. A family table
runs the controller with the largest modulus margin on it, told the table's own valve (what a
commissioned table knows); one whose best margin is below :data:`MIN_MODULUS_MARGIN` is skipped
(the controller would need commissioning first).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..defaults import (
    BENCH_AMPLITUDE_HELD_OUT_SEED,
    BENCH_AMPLITUDE_LEVEL_G,
    BENCH_AMPLITUDE_MIN_MODULUS_MARGIN,
    BENCH_AMPLITUDE_SWEEP_RATE,
    BENCH_AMPLITUDE_TABLES,
    BENCH_AMPLITUDE_TUNING_SEEDS,
)
from ..errors import ShaketestError
from ..signals.units import G

HELD_OUT_SEED = BENCH_AMPLITUDE_HELD_OUT_SEED
TUNING_SEEDS = BENCH_AMPLITUDE_TUNING_SEEDS
MIN_MODULUS_MARGIN = BENCH_AMPLITUDE_MIN_MODULUS_MARGIN
CONTROLLERS = ("backstepping", "pid", "tvc")
SWEEP_RATE = BENCH_AMPLITUDE_SWEEP_RATE  # oct/min
LEVEL_G = BENCH_AMPLITUDE_LEVEL_G

ISSUE_A = """base = "lab"
[payload]
type = "sdof"
table_mass = 100.0
specimen_mass = 80.0
specimen_frequency = 9.3
specimen_damping = 0.01
"""
ISSUE_B = """base = "lab"
[payload]
type = "sdof"
table_mass = 50.0
specimen_mass = 100.0
specimen_frequency = 25.0
specimen_damping = 0.02
[limits]
stroke = 0.03
velocity = 0.4
acceleration = 39.2
force = 15e3
"""
SMALL = """base = "lab"
[payload]
type = "sdof"
table_mass = 60.0
specimen_mass = 40.0
specimen_frequency = 12.0
specimen_damping = 0.015
[limits]
stroke = 0.025
velocity = 0.4
acceleration = 39.2
force = 15e3
"""


def family_table(seed: int):
    """(plant, controller) of a family table with a specimen, or None (no specimen, or no
    controller with :data:`MIN_MODULUS_MARGIN` on it)."""
    from ..plant.linear import loop_margins
    from .commissioning import draw_table

    truth, _ = draw_table(seed)
    if truth.payload.type != "sdof":
        return None
    plant = dataclasses.replace(truth, model_valve=truth.valve)
    linear = dataclasses.replace(plant, friction=dataclasses.replace(plant.friction,
                                                                     enabled=False))
    f = np.geomspace(0.05, 0.5 * plant.timing.control_rate, 3000)
    margins = {c: loop_margins(linear, c, f)["modulus_margin"] for c in CONTROLLERS}
    best = max(margins, key=margins.get)
    return (plant, best) if margins[best] >= MIN_MODULUS_MARGIN else None


def cases(which: str, tables: int = BENCH_AMPLITUDE_TABLES, tmp=None) -> list[tuple]:
    """(name, plant, controller) of the ``"tune"`` or ``"report"`` set; plant files of the
    fixed cases are written to ``tmp``."""
    from pathlib import Path

    def written(name, text):
        path = Path(tmp) / f"{name}.toml"
        path.write_text(text)
        return str(path)

    if which == "tune":
        out = [("lab-specimen-light", "lab-specimen-light", "backstepping"),
               ("lab-specimen-heavy", "lab-specimen-heavy", "backstepping"),
               ("small 12 Hz 1.5 %", written("small", SMALL), "backstepping")]
        seeds = TUNING_SEEDS
    else:
        out = [("issue 25 Hz 2 %", written("issue-b", ISSUE_B), "backstepping"),
               ("issue 9.3 Hz 1 %", written("issue-a", ISSUE_A), "backstepping")]
        seeds = range(HELD_OUT_SEED, HELD_OUT_SEED + 100)
    found = 0
    for seed in seeds:
        if which == "report" and found >= tables:
            break
        table = family_table(seed)
        if table is not None:
            out.append((f"seed {seed}", table[0], table[1]))
            found += 1
    return out


def _level(drive, command, info, what) -> float:
    from ..chain.amplitude import fitted_amplitude

    return fitted_amplitude(drive, command, info, LEVEL_G * G, what)


def run_sweep_case(backend) -> dict:
    from ..sinetests.sweep import SweepSpec, fitted_spec
    from ..sinetests.sweep_result import RESONANCE_HALF_WIDTHS, run_sweep

    sp = backend.info.specimen
    spec = fitted_spec(SweepSpec(sp.frequency / 1.5, 1.5 * sp.frequency, SWEEP_RATE,
                                 LEVEL_G * G), backend.info)
    r = run_sweep(backend, spec)
    keep = ~r.cycles.ramp
    ratio = r.cycles.amplitude[keep] / r.cycles.command[keep]
    far = np.abs(r.cycles.frequency[keep] - sp.frequency) > \
        RESONANCE_HALF_WIDTHS * sp.damping * sp.frequency
    return {"amplitude_g": spec.amplitude / G, "max_ratio": float(ratio.max()),
            "min_ratio": float(ratio.min()),
            "min_ratio_off_resonance": float(ratio[far].min()) if far.any() else None,
            "specimen_peak": _specimen_peak(backend, r.response)}


def run_beat_case(backend) -> dict:
    from ..sinetests.beat import BeatSpec, beat_drive, run_beat

    f = backend.info.specimen.frequency
    probe = BeatSpec(f, LEVEL_G * G, 10, 5, max(2.0, 1.0 / f))
    bd = beat_drive(probe, backend.info.fs)
    a = _level(bd.drive, bd.command.data, backend.info, "beat")
    r = run_beat(backend, dataclasses.replace(probe, amplitude=a))
    ratio = np.array([b.amplitude for b in r.beats]) / a
    return {"amplitude_g": a / G, "max_ratio": float(ratio.max()),
            "min_ratio": float(ratio.min()), "min_ratio_after_first": float(ratio[1:].min()),
            "specimen_peak": _specimen_peak(backend, r.response)}


def run_sine_case(backend) -> dict:
    from ..chain.sine import SineSpec, fitted_spec, run_sine

    spec = fitted_spec(SineSpec(backend.info.specimen.frequency, LEVEL_G * G), backend.info)
    r = run_sine(backend, spec)
    ratio = r.acceleration.fundamental / spec.amplitude
    return {"amplitude_g": spec.amplitude / G, "max_ratio": float(ratio),
            "min_ratio": float(ratio), "specimen_peak": _specimen_peak(backend, r.response)}


def _specimen_peak(backend, response) -> float:
    """The measured specimen peak over its acceleration limit."""
    from ..safety.specimen import SpecimenLimits

    limit = (backend.info.specimen_limits or SpecimenLimits()).acceleration
    return float(np.max(np.abs(response.channels["specimen_acceleration"]))) / limit


TESTS = {"sweep": run_sweep_case, "beat": run_beat_case, "sine": run_sine_case}


def run_case(name: str, plant, controller: str) -> dict:
    """Every test of :data:`TESTS` on one table; a refusal or a stop is kept as its message."""
    from ..backends.sim import SimBackend

    row = {"case": name, "controller": controller}
    t0 = time.perf_counter()
    for test, fn in TESTS.items():
        try:
            with SimBackend(plant, controller) as backend:
                sp = backend.info.specimen
                row.setdefault("specimen", f"{sp.frequency:.3g} Hz, {100 * sp.damping:.2g} %")
                row[test] = fn(backend)
        except ShaketestError as exc:
            row[test] = {"error": str(exc)}
    row["wall_s"] = time.perf_counter() - t0
    return row


def run(which: str = "report", tables: int = BENCH_AMPLITUDE_TABLES, on_case=None) -> dict:
    """The ``which`` set's rows and their summary."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for name, plant, controller in cases(which, tables, tmp):
            if on_case is not None:
                on_case(name)
            rows.append(run_case(name, plant, controller))
    return {"set": which, "rows": rows, "summary": summary(rows)}


def summary(rows: list[dict]) -> dict:
    """Worst over the rows: largest and smallest ratio per test, the largest specimen share
    of its limit, and how many tests were stopped or refused."""
    out: dict = {"cases": len(rows)}
    for test in TESTS:
        done = [r[test] for r in rows if "error" not in r[test]]
        out[f"{test}_errors"] = len(rows) - len(done)
        if done:
            out[f"{test}_max_ratio"] = max(d["max_ratio"] for d in done)
            out[f"{test}_min_ratio"] = min(d["min_ratio"] for d in done)
            out[f"{test}_specimen_peak"] = max(d["specimen_peak"] for d in done)
    return out
