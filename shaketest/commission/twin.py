"""The fitted model as a plant of its own (the twin), and ``TABLE.toml`` written from it.

``TABLE.toml`` is a plant file (plant/presets.py reads it): its ``[hydraulics]``, ``[valve]``,
``[payload]`` and ``[sensors]`` are the fitted table, ``[controllers.*]`` the designed gains,
``[controller_model]`` what the controllers are told (the fitted model, its valve cancelled by
their lead), and ``[commissioning]`` the fit's values and standard errors, the margins and the
provenance. ``--plant TABLE.toml`` rehearses on the twin; ``--table TABLE.toml`` runs another
plant (the real table's simulator) with its controllers (plant/table.py).
"""

from __future__ import annotations

import dataclasses
import math

from ..plant.model import Payload, Valve


def twin_plant(datasheet, mech, hyd, noise: dict, name: str = "twin"):
    """The data sheet with the fitted hydraulics, valve, payload and sensor noise.

    Only what was fitted changes: A_p, V_t, K_a, the saturation, the supply, the timing and the
    limits stay the data sheet's; β_e = V_t/(4C), K_sv = K_q/K_a, K_c = K_ce (no separate
    leakage), B_p = 0 (friction's σ2 carries the viscous part).
    """
    h = datasheet.controller_hydraulics
    hydraulics = dataclasses.replace(h, bulk_modulus=h.volume / (4 * hyd.compliance.value),
                                     valve_flow_gain=hyd.flow_gain.value / h.amplifier_gain,
                                     flow_pressure_coeff=hyd.leakage, leakage=0.0,
                                     viscous_damping=0.0)
    valve = Valve("first-order" if hyd.valve_order == 1 else "second-order",
                  hyd.valve_bandwidth.value,
                  hyd.valve_damping.value if hyd.valve_damping else 1.0)
    base = datasheet.controller_payload
    if mech.specimen_mass is None:
        payload = dataclasses.replace(base, type="rigid", mass=mech.total_mass)
    else:
        payload = Payload("sdof", mech.total_mass, mech.table_mass.value,
                          mech.specimen_mass.value, mech.specimen_frequency.value,
                          mech.specimen_damping.value)
    sensors = dataclasses.replace(datasheet.controller_sensors,
                                  displacement_noise=noise["displacement"],
                                  velocity_noise=noise["velocity"],
                                  pressure_noise=noise["pressure"],
                                  acceleration_noise=noise["acceleration"])
    return dataclasses.replace(datasheet, name=name, hydraulics=hydraulics, valve=valve,
                               payload=payload, sensors=sensors,
                               friction=datasheet.controller_friction, model_hydraulics=None,
                               model_payload=None, model_sensors=None, model_friction=None,
                               model_mass=None, model_valve=valve, model_valve_lag=0.0,
                               source=name)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, int):
        return str(v)
    v = float(v)
    if not math.isfinite(v):
        return '"' + repr(v) + '"'  # TOML has inf/nan but the loader refuses them
    return repr(v)


def toml_text(doc: dict, prefix: str = "") -> str:
    """A dict of scalars, lists and nested tables as TOML (tables after their parent's keys;
    None values are left out)."""
    lines = []
    scalars = {k: v for k, v in doc.items() if not isinstance(v, dict) and v is not None}
    tables = {k: v for k, v in doc.items() if isinstance(v, dict)}
    if prefix and (scalars or not tables):
        lines.append(f"[{prefix}]")
    lines += [f"{k} = {_value(v)}" for k, v in scalars.items()]
    for k, v in tables.items():
        if lines:
            lines.append("")
        lines.append(toml_text(v, f"{prefix}.{k}" if prefix else k).rstrip("\n"))
    return "\n".join(lines) + "\n"


def plant_sections(twin) -> dict:
    """The plant-file sections of ``twin`` (its truth, controllers and controller model)."""
    asdict = dataclasses.asdict
    sections = {"hydraulics": asdict(twin.hydraulics), "valve": asdict(twin.valve),
                "friction": asdict(twin.friction), "payload": asdict(twin.payload),
                "sensors": asdict(twin.sensors), "timing": asdict(twin.timing),
                "limits": twin.limits.as_dict(),
                "interlocks": twin.interlock_thresholds.as_dict(),
                "controllers": {k: asdict(g) for k, g in twin.gains.items()}}
    sections["controller_model"] = {
        "valve_lag": 0.0, "valve": asdict(twin.valve), "hydraulics": asdict(twin.hydraulics),
        "payload": asdict(twin.payload), "sensors": asdict(twin.sensors),
        "friction": asdict(twin.friction)}
    return sections


def write_table(path, twin, description: str, commissioning: dict) -> None:
    """Write ``TABLE.toml`` atomically (a temporary file renamed over it)."""
    import os
    from pathlib import Path

    path = Path(path)
    text = ("# Written by `shaketest commission` (docs/commissioning.md): the fitted table,\n"
            "# the designed inner loops and what was measured. SI units.\n"
            + toml_text({"description": description, **plant_sections(twin),
                         "commissioning": commissioning}))
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
