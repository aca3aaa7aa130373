"""The console script: imports the command line, answering a Ctrl-C during that import too.

Importing :mod:`shaketest.cli.main` (typer and every command module) takes most of a second;
a Ctrl-C then would print Python's traceback instead of one line.
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> None:
    """``shaketest``: :func:`shaketest.cli.main.main`, once it is imported."""
    try:
        from .main import main as run
    except KeyboardInterrupt:
        print("error: interrupted while starting, before the command ran; nothing was "
              "written", file=sys.stderr)
        if "--json" in (sys.argv[1:] if argv is None else argv):
            print('{"error": "interrupted while starting", "exit_code": 130}')
        sys.exit(130)
    run(argv)
