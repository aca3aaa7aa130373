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
    """A rich progress bar fed by ``play_drive``'s ``on_frame(i, n, response)`` callback.

    On stderr, and only on a terminal: stdout carries the tables and ``--json`` objects, and a
    log file should not fill with bar redraws.
    """
    from .output import err_console

    if not enabled or not err_console.is_terminal:
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}"
                  "/{task.total} frames"), TimeElapsedColumn(), transient=True,
                  console=err_console) as progress:
        task = progress.add_task(description, total=None)

        def on_frame(i, n, _response):
            progress.update(task, total=n, completed=i + 1)

        yield on_frame
