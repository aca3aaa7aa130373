"""The commissioning benchmark as files and a campaign plan (docs/commissioning.md §8).

:func:`write_family` writes, for each held-out seed, the unseen table's truth (``truth-S.toml``,
the simulator's plant) and its data sheet (``datasheet-S.toml``, what the lab knows), a script
that commissions each with ``shaketest commission`` (``TABLE-S.toml``), and ``campaign.toml``:
one ``[[matrix]]`` per table running every record × controller on the truth with the
commissioned settings, as the benchmark does, judged by the issue's fixed bounds in
``[acceptance]`` (the in-band bound's noise-floor part is the benchmark's own; the campaign
summary marks a run that fails only at its floor ``AT FLOOR``).
"""

from __future__ import annotations

from pathlib import Path

from .commissioning import HELD_OUT_SEED, draw_table
from .commissioning_cases import (
    CONTROLLERS,
    HIGH_BAND_BOUND,
    INBAND_BOUND,
    PASSES,
    PGA_G,
    RECORDS,
    bound_spec,
)

SCRIPT = "commission.sh"
PLAN = "campaign.toml"


def _plant_text(plant) -> str:
    """A plant file of ``plant`` as the benchmark builds it: its sections, no controller
    model (what its controllers know is then its own sections, as in the benchmark)."""
    from ..commission.twin import plant_sections, toml_text

    sections = plant_sections(plant)
    sections.pop("controller_model")
    return f"# {plant.name}: drawn by shaketest.bench.commissioning.draw_table\n" + toml_text(
        sections)


def _list(values) -> str:
    return "[" + ", ".join(f'"{v}"' for v in values) + "]"


def plan_text(seeds) -> str:
    """``campaign.toml`` for the tables of ``seeds`` (paths relative to the plan)."""
    spec = bound_spec(None)
    lines = ["# The commissioning benchmark's held-out tables as a campaign (docs/commissioning.md"
             " §8).", f"# First: sh {SCRIPT}   (writes TABLE-S.toml for each table)", "",
             "[campaign]", 'name = "commissioning-bench"',
             f'description = "unseen tables {seeds[0]}-{seeds[-1]}, commissioned; '
             f'{len(RECORDS)} records x {len(CONTROLLERS)} controllers each"', "",
             "[defaults]", 'kind = "iterate"', f"pga_g = {PGA_G}", f"iterations = {PASSES}",
             "", "[acceptance]", f"correlation = {spec['correlation']}",
             f"inband_rms_error = {INBAND_BOUND}", f"high_band_ratio = {HIGH_BAND_BOUND}"]
    for seed in seeds:
        lines += ["", "[[matrix]]", f'plant = ["truth-{seed}.toml"]',
                  f'table = ["TABLE-{seed}.toml"]', f"seed = [{seed}]",
                  f"record = {_list(RECORDS)}", f"controller = {_list(CONTROLLERS)}"]
    return "\n".join(lines) + "\n"


def write_family(folder: Path, tables: int, first_seed: int = HELD_OUT_SEED) -> list[Path]:
    """Write the truth and data sheet of each table, the commissioning script and the plan
    into ``folder`` (made if missing); the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    seeds = list(range(first_seed, first_seed + tables))
    written, script = [], ["#!/bin/sh", "# Commission each unseen table from its data sheet "
                           "(docs/commissioning.md §8)", "set -e", 'cd "$(dirname "$0")"']
    for seed in seeds:
        truth, sheet = draw_table(seed)
        for name, plant in ((f"truth-{seed}.toml", truth), (f"datasheet-{seed}.toml", sheet)):
            (folder / name).write_text(_plant_text(plant))
            written.append(folder / name)
        script.append(f"shaketest commission --plant truth-{seed}.toml --datasheet "
                      f"datasheet-{seed}.toml --seed {seed} -o TABLE-{seed}.toml --overwrite")
    (folder / SCRIPT).write_text("\n".join(script) + "\n")
    (folder / PLAN).write_text(plan_text(seeds))
    return [*written, folder / SCRIPT, folder / PLAN]
