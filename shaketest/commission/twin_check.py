"""Each designed loop played on the twin before it is written (docs/commissioning.md §6.3).

Linear margins (design.py) are necessary, not sufficient: the nonlinear table (saturation,
friction, the oil column's pressure-dependent stiffness) can diverge under a loop that meets
them. The twin is the fitted table as a plant of its own (twin.py), so before a designed loop
is written it plays the pretest's random drive, at the pretest's level fitted to the envelope
(chain/pretest.py), for COMMISSION_TWIN_CHECK_S on the twin. A loop that trips or diverges
there is backed off along its design's own family (the next slower members that still meet the
margins) until one plays; if none does, the controller is marked not designed.
"""

from __future__ import annotations

import dataclasses

from ..defaults import COMMISSION_TWIN_CHECK_PLAYS, COMMISSION_TWIN_CHECK_S, SEED
from ..errors import BackendError
from .design import (
    Design,
    Margins,
    candidates,
    design_freqs,
    limiting_part,
    observer_backoffs,
    worst_margins,
)


def play_on_twin(twin, controller: str, gains, seed: int = SEED,
                 duration: float = COMMISSION_TWIN_CHECK_S) -> str | None:
    """Play the pretest's random drive on ``twin`` under ``controller`` with ``gains``.

    Returns None when the run completes, else the reason it stopped (an interlock's trip, a
    state no longer finite), as the backend gave it.
    """
    from ..backends.sim import SimBackend
    from ..chain.pretest import PretestConfig, run_pretest

    plant = dataclasses.replace(twin, gains={**twin.gains, controller: gains})
    try:
        with SimBackend(plant, controller, seed) as table:
            run_pretest(table, PretestConfig(duration=duration, seed=seed))
    except BackendError as exc:  # a trip or a diverged state; a refusal is raised
        return str(exc)
    return None


def checked_design(d: Design, twin, linear, corners: list, parts: dict | None = None,
                   margins: Margins = Margins(), seed: int = SEED,
                   duration: float = COMMISSION_TWIN_CHECK_S,
                   plays: int = COMMISSION_TWIN_CHECK_PLAYS) -> Design:
    """``d`` if it plays on ``twin``; else the fastest slower member of its family that meets
    ``margins`` on ``linear`` and ``corners`` and plays — each member tried as it is, then
    (backstepping) with its friction observers' gains backed off (design.py
    :func:`observer_backoffs`), at most ``plays`` runs in all; else ``d`` marked not met, its
    limiting part the one of ``parts`` nearest the frequency where its loop comes closest to
    −1 (design.py's rule), named as found by the run on the twin.

    ``d.twin_check`` records each member tried: its gains' label and what stopped it (None:
    it played). A design that did not meet its margins is not played (it is not written as
    designed either way).
    """
    if not d.met:
        return d
    family = candidates(d.controller, linear)
    start = next(i for i, g in enumerate(family) if g == d.gains)
    tried = []
    for member in family[start:]:
        if len(tried) >= plays:
            break
        m = d.margins if member == d.gains else worst_margins(
            [linear, *corners], d.controller, member, design_freqs(linear))
        if not margins.met(m):
            continue
        for gains in observer_backoffs(d.controller, member):  # μ0, μ1 only: same margins
            if len(tried) >= plays:
                break
            stopped = play_on_twin(twin, d.controller, gains, seed, duration)
            tried.append({"gains": label(d.controller, gains), "stopped": stopped})
            if stopped is None:
                return dataclasses.replace(d, gains=gains, margins=m,
                                           twin_check=twin_record(tried, duration))
    part = limiting_part(d.margins["modulus_margin_hz"], parts or {})
    return dataclasses.replace(d, met=False, limiting=f"{part}: trips or diverges on the twin",
                               twin_check=twin_record(tried, duration))


def label(controller: str, gains) -> str:
    """The gain that sets the member's speed (design.py's family parameter)."""
    if controller == "backstepping":
        return (f"lambda2={gains.lambda2:g} c3={gains.c3:g} c4={gains.c4:g} "
                f"load_observer={gains.load_observer:g} mu0={gains.mu0:g}")
    return f"kp={gains.kp:g}" if controller == "pid" else f"kd={gains.kd:g}"


def twin_record(tried: list, duration: float) -> dict:
    """The twin check as --json and TABLE.toml give it."""
    return {"drive": "pretest random drive at the pretest level", "duration_s": duration,
            "played": tried[-1]["stopped"] is None if tried else False,
            "backed_off": max(len(tried) - 1, 0),
            "tried": [t["gains"] for t in tried],
            "stopped": [t["stopped"] or "" for t in tried]}
