"""The `shaketest` command: a thin layer that parses, calls a stage, and prints.

Each ``shaketest/cli/<name>.py`` module defines ``register(app)``; heavy imports (numba, scipy,
matplotlib, h5py) happen inside the command functions so ``shaketest --help`` stays fast.
"""

from __future__ import annotations

import importlib
import sys

import typer

from ..errors import ShaketestError

app = typer.Typer(
    name="shaketest",
    help="Earthquake tests on electro-hydraulic shaking tables (simulated or real).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

#: CLI modules, in the order their commands are listed.
COMMAND_MODULES = [
    "plant",
    "sine",
    "iterate",
    "play",
    "records",
    "identify",
    "campaign",
    "report",
    "rig",
    "bench",
]

for _name in COMMAND_MODULES:
    importlib.import_module(f"{__package__}.{_name}").register(app)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: one-line errors and non-zero exit codes for bad input."""
    try:
        code = app(args=argv, standalone_mode=False)  # a typer.Exit comes back as its code
    except ShaketestError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
    except Exception as exc:  # click usage errors and aborts
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            sys.exit(exc.exit_code)
        if isinstance(exc, click.exceptions.Exit):
            sys.exit(exc.exit_code)
        if isinstance(exc, click.exceptions.Abort):
            print("error: aborted", file=sys.stderr)
            sys.exit(130)
        raise
    if isinstance(code, int) and code:
        sys.exit(code)


if __name__ == "__main__":
    main()
