"""Readers of ground-motion record files, chosen by the file's structure.

Each module has ``NAME``, ``sniff(path, lines) -> bool`` and ``parse(path, lines, units, dt) ->
Parsed``; :func:`reader_for` returns the first whose structure matches, in :data:`READERS`
order, the generic text/CSV reader last.
"""

from __future__ import annotations

from pathlib import Path

from . import at2, columns, cosmos, csmip, knet
from .common import UNIT_CHOICES, UNIT_FACTORS, Parsed, unit_factor

READERS = (cosmos, knet, at2, csmip, columns)

__all__ = ["READERS", "UNIT_CHOICES", "UNIT_FACTORS", "Parsed", "reader_for", "unit_factor"]


def reader_for(path: Path, lines: list[str]):
    """The reader module whose structure ``lines`` have."""
    return next(r for r in READERS if r.sniff(path, lines))
