"""`shaketest watch RUN`: the live view of a run started with --live, here or elsewhere."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults, numbers
from .common import checked


def register(app: typer.Typer) -> None:
    @app.command()
    def watch(run: Path = typer.Argument(..., help="The run's artifact (RUN.h5), output "
                                         "folder (qualify) or side channel (RUN.h5.live)."),
              port: int = typer.Option(defaults.LIVE_PORT, "--port", help="Port of the page "
                                       "on 127.0.0.1 (0: any free port).",
                                       callback=checked(numbers.port)),
              terminal: bool = typer.Option(False, "--terminal", help="Draw the view in this "
                                            "terminal instead of serving a page."),
              exit_after: float = typer.Option(None, "--exit-after", metavar="S",
                                               help="Exit S seconds after the run ends "
                                                    "(default: keep following)."),
              append: bool = typer.Option(False, "--append", hidden=True),
              listen_fd: int = typer.Option(None, "--listen-fd", hidden=True)):
        """Follow a running test: reference and achieved acceleration, error, drive, the
        running criteria, convergence, interlock margins, a sweep's transmissibility."""
        from ..live.watch import resolve_channel, watch_page, watch_terminal
        from .output import err_console

        channel = resolve_channel(run)
        if terminal:
            return watch_terminal(channel, exit_after, append)
        def say(line: str) -> None:
            if listen_fd is None:  # a run's --live has said where its page is
                err_console.print(line, highlight=False, soft_wrap=True)

        watch_page(channel, port, listen_fd, exit_after, say=say)
