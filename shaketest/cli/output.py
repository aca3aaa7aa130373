"""Shared terminal output: rich console, JSON printing, g-labelled formatting."""

from __future__ import annotations

import json
import sys

from rich.console import Console

console = Console(stderr=False)
err_console = Console(stderr=True)


def print_json(obj) -> None:
    """One JSON object on stdout (numpy scalars allowed)."""
    from ..artifacts import _json_default

    sys.stdout.write(json.dumps(obj, default=_json_default, indent=2) + "\n")
    sys.stdout.flush()
