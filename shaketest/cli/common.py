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

    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 1, 0, 0),
              title_justify="left")
    for col in ("criterion", "value", "threshold", "floor", "verdict"):
        t.add_column(col, justify="left" if col == "criterion" else "right", no_wrap=True)
    for c in verdict.criteria:
        style = None if c.passed else "bold red"
        t.add_row(c.name, format_value(c.name, c.value),
                  f"{'≤' if c.direction == 'max' else '≥'} {format_value(c.name, c.threshold)}",
                  format_value(c.name, c.floor), c.text(), style=style)
    return t
