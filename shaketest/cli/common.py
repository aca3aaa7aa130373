"""Options and helpers shared by the CLI commands (kept free of heavy imports)."""

from __future__ import annotations

from contextlib import contextmanager

import typer

from .. import defaults
from ..control import registry

PLANT = typer.Option(defaults.PLANT, "--plant",
                     help="Plant preset (paper, linear, lab) or TOML path.")
CONTROLLER = typer.Option(defaults.CONTROLLER, "--controller",
                          help=f"Inner loop: {registry.choices_text()}.")
BACKEND = typer.Option(defaults.BACKEND, "--backend",
                       help="sim (simulated table), rig://HOST:PORT or files:DIR.")
SEED = typer.Option(defaults.SEED, "--seed", help="Seed for sensor noise and random drives.")
JSON = typer.Option(False, "--json", help="Print one JSON object on stdout instead of tables.")


@contextmanager
def frame_progress(description: str, enabled: bool = True):
    """A rich progress bar fed by ``play_drive``'s ``on_frame(i, n, response)`` callback."""
    if not enabled:
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}"
                  "/{task.total} frames"), TimeElapsedColumn(), transient=True) as progress:
        task = progress.add_task(description, total=None)

        def on_frame(i, n, _response):
            progress.update(task, total=n, completed=i + 1)

        yield on_frame
ACCEPT = typer.Option(None, "--accept", metavar="NAME=VALUE",
                      help="Acceptance threshold over the defaults and the plant file's "
                           "[acceptance], e.g. inband_rms_error=0.02 (repeatable; names in "
                           "docs/acceptance.md).")


def verdict_table(verdict, title: str):
    """A :class:`shaketest.signals.criteria.Verdict` as a rich table, failing rows in red."""
    from rich import box
    from rich.table import Table

    from ..signals.criteria import format_value

    measured = any(c.floor_measured is not None for c in verdict.criteria)
    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 1, 0, 0),
              title_justify="left")
    cols = ("criterion", "value", "threshold", "floor") + (("measured",) if measured else ())
    for col in cols + ("verdict",):
        t.add_column(col, justify="left" if col == "criterion" else "right", no_wrap=True)
    for c in verdict.criteria:
        cells = [c.name, format_value(c.name, c.value),
                 f"{'≤' if c.direction == 'max' else '≥'} {format_value(c.name, c.threshold)}",
                 format_value(c.name, c.floor)]
        if measured:
            cells.append(format_value(c.name, c.floor_measured))
        t.add_row(*cells, c.text(), style=None if c.passed else "bold red")
    return t


def judged(plant: str, accept) -> dict:
    """The acceptance specification of a command on ``plant``: the defaults, the plant file's
    ``[acceptance]``, then ``--accept`` (docs/acceptance.md)."""
    from ..plant.presets import plant_acceptance
    from ..signals.criteria import parse_accept, resolve_spec

    return resolve_spec((plant_acceptance(plant), f"{plant}: [acceptance]"),
                        (parse_accept(accept), "--accept"))
