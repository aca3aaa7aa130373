"""Platen sensors on a table whose actuator mounts are 5 % off the model (docs/multiaxis.md §10.4).

For each case a plant file is written from a shipped preset: one or more actuators mounted 5 %
off what the controllers' model says (a line of action turned by atan 0.05 = 2.862°, or an
attachment point 5 % further from the centre), the model keeping the preset's mounts
(``[[controller_model.actuators]]``), and the default platen-sensor layout of the table's kind.
El Centro (180/270, and UP on a triaxial table) at 0.2 g, backstepping, 5 passes. Per driven axis
it prints the stored figures (from the platen sensors) beside the same figures computed from the
simulator's true platen motion: in-band RMS error, correlation, peak error and in-band peak
error (multiaxis-chain.md §4), after pass 1 and pass 5. With ``--strokes`` also
(``--strokes-only``: only) the same case without platen sensors (the DOF read from the
strokes), which is how the mismatch went unseen; ``--seed=N`` another noise seed (default 0).

Case ``biaxial-x+`` is the one looked at while building the sensors (tuned on); every other case
was run only to report. ``python -m shaketest.bench.platen [CASE ...]`` prints the rows.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..defaults import BENCH_PLATEN_PASSES, BENCH_PLATEN_PGA_G, BENCH_PLATEN_SHIFT, SEED

#: a mount "5 % off": its line of action turned by atan(0.05), or its lever arm 5 % longer
TURN_DEG = math.degrees(math.atan(0.05))
SHIFT = BENCH_PLATEN_SHIFT
PGA_G = BENCH_PLATEN_PGA_G
PASSES = BENCH_PLATEN_PASSES

#: sensor layouts per table kind: (name, quantity, direction deg, elevation deg, x, y)
LAYOUTS = {
    "biaxial": [("ax", "acceleration", 0, 0, 0.5, 0.0), ("ay", "acceleration", 90, 0, 0.0, 0.5),
                ("dx", "displacement", 0, 0, -0.5, 0.0), ("dy", "displacement", 90, 0, 0.0, -0.5)],
    "3dof": [(f"{q[0]}{a}{k}", q, d, 0, x, y)
             for q in ("acceleration", "displacement")
             for k, (a, d, x, y) in enumerate((("x", 0, 0.0, 0.5), ("x", 0, 0.0, -0.5),
                                               ("y", 90, 0.5, 0.0), ("y", 90, -0.5, 0.0)), 1)],
    "triaxial": [(f"{q[0]}{a}{k}", q, d, e, x, y)
                 for q in ("acceleration", "displacement")
                 for k, (a, d, e, x, y) in enumerate(
                     (("x", 0, 0, 0.0, 0.5), ("x", 0, 0, 0.0, -0.5), ("y", 90, 0, 0.5, 0.0),
                      ("y", 90, 0, -0.5, 0.0), ("z", 0, 90, 0.5, 0.5), ("z", 0, 90, -0.5, 0.5),
                      ("z", 0, 90, -0.5, -0.5), ("z", 0, 90, 0.5, -0.5)), 1)],
}


@dataclass(frozen=True)
class Case:
    """A preset and its mount errors: actuator -> ("turn", ±1) | ("tilt", ±1) | ("shift", 1)."""

    name: str
    preset: str
    errors: tuple
    tuned: bool = False


CASES = (
    Case("biaxial-x+", "biaxial-lab", (("x", "turn", 1),), tuned=True),
    Case("biaxial-x-", "biaxial-lab", (("x", "turn", -1),)),
    Case("biaxial-y+", "biaxial-lab", (("y", "turn", 1),)),
    Case("biaxial-xy", "biaxial-lab", (("x", "turn", 1), ("y", "turn", -1))),
    Case("3dof-x1+", "3dof-lab", (("x1", "turn", 1),)),
    Case("3dof-y2-", "3dof-lab", (("y2", "turn", -1),)),
    Case("3dof-x-arm", "3dof-lab", (("x1", "shift", 1), ("x2", "shift", 1))),
    Case("triaxial-x1+", "triaxial-lab", (("x1", "turn", 1),)),
    Case("triaxial-y-up", "triaxial-lab", (("y", "tilt", 1),)),
    Case("triaxial-z2-tilt", "triaxial-lab", (("z2", "tilt", -1),)),
    Case("triaxial-z1-arm", "triaxial-lab", (("z1", "shift", 1),)),
)


def _mount_toml(table: str, m, spatial: bool, direction: float, elevation: float,
                position: tuple) -> str:
    text = (f"[[{table}]]\nname = \"{m.name}\"\ndirection = {direction!r}\n"
            f"position = [{position[0]!r}, {position[1]!r}]\n")
    if spatial:
        text += f"elevation = {elevation!r}\nheight = {m.height!r}\n"
    return text


def plant_toml(case: Case, sensors: bool = True) -> str:
    """The plant file of a case: the table as built, the model's mounts, the sensors."""
    from ..plant.multiaxis_preset import load_multiaxis

    p = load_multiaxis(case.preset)
    spatial = p.kind == "triaxial"
    errors = {name: (kind, sign) for name, kind, sign in case.errors}
    lines = [f"base = \"{case.preset}\"", f"description = \"{case.name}: mounts 5 % off\"", ""]
    model = []
    for m in p.mounts:
        d, e, pos = math.degrees(m.direction), math.degrees(m.elevation), m.position
        kind, sign = errors.get(m.name, (None, 0))
        if kind == "turn":
            d += sign * TURN_DEG
        elif kind == "tilt":
            e += sign * TURN_DEG
        elif kind == "shift":
            pos = (pos[0] * SHIFT, pos[1] * SHIFT)
        lines.append(_mount_toml("actuators", m, spatial, d, e, pos)
                     + f"sensor_gain = {m.sensor_gain!r}\n")
        if kind is not None:  # the model keeps the preset's mount
            model.append(_mount_toml("controller_model.actuators", m, spatial,
                                     math.degrees(m.direction), math.degrees(m.elevation),
                                     m.position))
    lines += model
    for name, quantity, d, e, x, y in (LAYOUTS[p.kind] if sensors else []):
        lines.append(f"[[platen_sensors]]\nname = \"{name}\"\nquantity = \"{quantity}\"\n"
                     f"direction = {d}\nposition = [{x}, {y}]\n"
                     + (f"elevation = {e}\n" if spatial else ""))
    return "\n".join(lines)


def _figures(run, p, acceleration, displacement) -> dict:
    from ..chain.mimo_metrics import axis_metrics, inband_peak_error

    metrics = axis_metrics(run, acceleration, displacement)
    low = inband_peak_error(run, acceleration)
    return {d: {"inband_error_pct": 100 * m.bands.inband_rms_error,
                "correlation_pct": 100 * m.correlation, "peak_error_pct": 100 * m.peak_error,
                "inband_peak_error_pct": 100 * low[d]}
            for d, m in metrics.items()}


def _true_traces(run, p):
    from ..signals.trace import Trace

    out = []
    for quantity in ("acceleration", "displacement"):
        cols = [f"true.{d}.{quantity}" for d in run.dofs]
        out.append(Trace(np.column_stack([p.result[c] for c in cols]), p.acceleration.fs,
                         tuple(p.result.unit(c) for c in cols), f"true {quantity}", {},
                         tuple(run.dofs)))
    return out


def run_case(case: Case, sensors: bool = True, workdir: Path | None = None,
             seed: int = SEED) -> dict:
    """One case: stored and true figures after pass 1 and the last pass."""
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from ..chain.iterate import IterateConfig

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        plant = Path(tmp) / f"{case.name}.toml"
        plant.write_text(plant_toml(case, sensors))
        test = EarthquakeTest(pga_g=PGA_G, plant=str(plant), seed=seed,
                              config=IterateConfig(online_update=False, iterations=PASSES,
                                                       stop_on_stall=False))
        run = run_earthquake_test(test)
    row = {"case": case.name, "preset": case.preset, "tuned": case.tuned, "sensors": sensors,
           "seed": seed, "passes": {}}
    for p in (run.passes[0], run.passes[-1]):
        true_acc, true_disp = _true_traces(run, p)
        row["passes"][p.index] = {"stored": _figures(run, p, p.acceleration, p.displacement),
                                  "true": _figures(run, p, true_acc, true_disp)}
    return row


def format_row(row: dict) -> list[str]:
    """Lines: per pass and axis, stored vs true in-band error and correlation (%)."""
    out = []
    for index, fig in row["passes"].items():
        for d in fig["stored"]:
            s, t = fig["stored"][d], fig["true"][d]
            out.append(f"{row['case']:17s} {'sensors' if row['sensors'] else 'strokes':7s} "
                       f"pass {index} {d:2s} in-band {s['inband_error_pct']:6.2f} % stored / "
                       f"{t['inband_error_pct']:6.2f} % true (gap "
                       f"{abs(s['inband_error_pct'] - t['inband_error_pct']):.2f} pt); corr "
                       f"{s['correlation_pct']:7.3f} / {t['correlation_pct']:7.3f} %; peak "
                       f"{s['peak_error_pct']:5.2f} / {t['peak_error_pct']:5.2f} % (in band "
                       f"{s['inband_peak_error_pct']:5.2f} / {t['inband_peak_error_pct']:5.2f} %)"
                       f"{'  [tuned]' if row['tuned'] else ''}")
    return out


def main(argv: list[str]) -> None:
    variants = ((False,) if "--strokes-only" in argv
                else (True, False) if "--strokes" in argv else (True,))
    seed = next((int(a.split("=", 1)[1]) for a in argv if a.startswith("--seed=")), SEED)
    names = [a for a in argv if not a.startswith("--")]
    cases = [c for c in CASES if not names or c.name in names]
    for case in cases:
        for sensors in variants:
            row = run_case(case, sensors, seed=seed)
            print("\n".join(format_row(row)), flush=True)
            print("JSON " + json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
