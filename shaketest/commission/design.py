"""Inner-loop gains designed on the fitted model, against margins (docs/commissioning.md §6).

Each controller has a family of gains ordered from the fastest to the slowest; the design is
the fastest member whose friction-free loop (plant/linear.py) meets every margin on the fitted
model and on its uncertainty corners. Where none does, the member with the best modulus margin
is reported with the part of the table nearest the frequency where the loop comes closest to −1.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..defaults import (
    COMMISSION_GAIN_MARGIN_DB,
    COMMISSION_MODULUS_MARGIN,
    COMMISSION_PHASE_MARGIN_DEG,
)
from ..plant.linear import loop_margins

#: crossover frequencies tried for PID and TVC, Hz, fastest first
CROSSOVERS_HZ = tuple(float(f) for f in np.geomspace(40.0, 1.0, 17))
#: backstepping's λ² tried, 1/s², largest first (λ² sets how hard e2 is driven: its loop's speed)
LAMBDA2 = (3e5, 2e5, 1e5, 7e4, 5e4, 3e4, 2e4, 1e4, 5e3)
#: backstepping's second tier, tried after every λ² with the data sheet's other gains
#: (docs/commissioning.md §6.4): softer c3 (1/s), c4 (1/s) and load-observer corner (Hz), each
#: (c3, c4, corner) with every λ², the largest λ² first; None keeps the data sheet's value
SOFT_C3 = (None, 100.0)
SOFT_C4 = (None, 100.0)
SOFT_LOAD_OBSERVER_HZ = (None, 10.0, 0.0)
#: the friction observers' gains μ0, μ1 divided by these, in turn, on a member that trips or
#: diverges on the twin, before the next member is tried (twin_check.py, §6.4)
OBSERVER_BACKOFF = (3.0, 10.0)
#: PID's integral per proportional gain, 1/s, and TVC's velocity and acceleration feedback per
#: displacement gain, s and s²: the paper's ratios (presets/paper.toml), kept as the gains scale
PID_KI_RATIO = 0.02
TVC_KV_RATIO = 8e-4
TVC_KA_RATIO = 8e-6


@dataclass(frozen=True)
class Margins:
    """Required margins (shaketest/defaults)."""

    modulus: float = COMMISSION_MODULUS_MARGIN
    gain_db: float = COMMISSION_GAIN_MARGIN_DB
    phase_deg: float = COMMISSION_PHASE_MARGIN_DEG

    def met(self, m: dict) -> bool:
        return (m["modulus_margin"] >= self.modulus
                and m.get("gain_margin_db", math.inf) >= self.gain_db
                and m.get("phase_margin_deg", 180.0) >= self.phase_deg)


@dataclass
class Design:
    """One controller's design: its gains, margins (worst over the corners) and verdict."""

    controller: str
    gains: object
    margins: dict
    met: bool
    limiting: str | None
    twin_check: dict | None = None   # the nonlinear run on the twin (twin_check.py)

    def as_dict(self) -> dict:
        out = {"gains": dataclasses.asdict(self.gains), "met": self.met,
               "limiting": self.limiting, **self.margins}
        if self.twin_check is not None:
            out["twin_check"] = self.twin_check
        return out


def candidates(controller: str, twin) -> list:
    """The family of ``controller``'s gains on ``twin``, fastest first; the data sheet's
    filter corners (the twin's own gains) are kept."""
    h = twin.controller_hydraulics
    per_hz = 2 * math.pi * h.piston_area / h.flow_gain  # V/m per Hz of velocity constant
    base = twin.gains[controller]
    if controller == "pid":
        return [dataclasses.replace(base, kp=f * per_hz, ki=PID_KI_RATIO * f * per_hz, kd=0.0)
                for f in CROSSOVERS_HZ]
    if controller == "tvc":
        return [dataclasses.replace(base, kd=f * per_hz, kv=TVC_KV_RATIO * f * per_hz,
                                    ka=TVC_KA_RATIO * f * per_hz, feedforward=True)
                for f in CROSSOVERS_HZ]
    sheet, *soft = backstepping_tiers(base)
    members = [(*sheet, lam) for lam in LAMBDA2]               # the data sheet's gains first
    members += [(*tier, lam) for lam in LAMBDA2 for tier in soft]  # then softer, fastest first
    light = table_share(twin)
    return [observers_at_rate(dataclasses.replace(base, c3=c3, c4=c4, load_observer=lo,
                                                  lambda2=lam), base, light)
            for c3, c4, lo, lam in members]


def table_share(twin) -> float:
    """m_t / m_c: the mass that moves rigidly with the piston over the controller's mass (the
    weighed total), at most 1; 1 on a rigid payload. Above a specimen's frequency the table
    moves m_c/m_t times as much per unit force as the controller's one-mass model expects."""
    pl = twin.payload
    if pl.type != "sdof":
        return 1.0
    return min(1.0, pl.table_mass / twin.controller_mass)


def backstepping_tiers(base) -> list:
    """(c3, c4, load-observer corner) of each tier, the data sheet's first."""
    tiers = [(base.c3 if c3 is None else c3, base.c4 if c4 is None else c4,
              base.load_observer if lo is None else lo)
             for c3 in SOFT_C3 for c4 in SOFT_C4 for lo in SOFT_LOAD_OBSERVER_HZ]
    return list(dict.fromkeys(tiers))  # the sheet's own values may repeat a soft one


def observers_at_rate(gains, sheet, table_share: float = 1.0):
    """``gains`` with the friction observers' μ0, μ1 lowered in proportion to λ² below the
    data sheet's λ² and to ``table_share`` (m_t/m_c, :func:`table_share`), never raised: the
    observer loop's rate μ0 γ0 |∂φ1/∂v| / λ² (docs/control-design.md §5), times the table's
    lightness above its specimen m_c/m_t, stays at most the data sheet's on a rigid table
    (docs/commissioning.md §6.4)."""
    scale = min(1.0, gains.lambda2 / sheet.lambda2) * min(1.0, table_share)
    return dataclasses.replace(gains, mu0=sheet.mu0 * scale, mu1=sheet.mu1 * scale)


def observer_backoffs(controller: str, gains) -> list:
    """``gains`` and, for backstepping, the same member with its friction observers' gains
    divided by each of OBSERVER_BACKOFF: what the twin check tries in turn."""
    if controller != "backstepping":
        return [gains]
    return [gains] + [dataclasses.replace(gains, mu0=gains.mu0 / k, mu1=gains.mu1 / k)
                      for k in OBSERVER_BACKOFF]


def worst_margins(plants, controller: str, gains, freqs) -> dict:
    """Margins of ``gains`` on each plant; the worst of each figure."""
    worst = None
    for p in plants:
        p = dataclasses.replace(p, gains={**p.gains, controller: gains})
        m = loop_margins(p, controller, freqs)
        if worst is None:
            worst = dict(m)
            continue
        for key, better in (("modulus_margin", min), ("gain_margin_db", min),
                            ("phase_margin_deg", min)):
            if key in m:
                worst[key] = better(worst.get(key, m[key]), m[key])
                if worst[key] == m[key] and key == "modulus_margin":
                    worst["modulus_margin_hz"] = m["modulus_margin_hz"]
    return worst


def limiting_part(hz: float, parts: dict) -> str:
    """The table's part whose frequency is nearest ``hz`` (log distance): valve, oil column,
    specimen; or the crossover when none is within a factor 1.5."""
    near = {name: abs(math.log(hz / f)) for name, f in parts.items() if f}
    name = min(near, key=near.get) if near else None
    return name if name is not None and near[name] < math.log(1.5) else "crossover"


def design_freqs(twin) -> np.ndarray:
    """The frequencies, Hz, the margins are computed over."""
    return np.geomspace(0.05, 0.5 * twin.timing.control_rate, 4000)


def design(controller: str, twin, corners: list, parts: dict,
           margins: Margins = Margins()) -> Design:
    """The fastest member of the family meeting ``margins`` on ``twin`` and ``corners``."""
    freqs = design_freqs(twin)
    best = None
    for gains in candidates(controller, twin):
        m = worst_margins([twin, *corners], controller, gains, freqs)
        if margins.met(m):
            return Design(controller, gains, m, True, None)
        if best is None or m["modulus_margin"] > best[1]["modulus_margin"]:
            best = (gains, m)
    gains, m = best
    return Design(controller, gains, m, False, limiting_part(m["modulus_margin_hz"], parts))

