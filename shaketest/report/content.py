"""What a report contains, independent of how it is written (HTML, PDF, terminal, JSON)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from .tables import Table


@dataclass
class RenderedFigure:
    """A figure after drawing: its number, PNG file stem, caption and PNG bytes."""

    number: int
    slug: str
    caption: str
    png: bytes

    @property
    def filename(self) -> str:
        return f"{self.slug}.png"


@dataclass
class Section:
    """A part of the report: a heading, lines of text, tables, figures, and provenance.

    ``lines`` are one-sentence findings (PASS/FAIL, disagreements); ``alerts`` the subset to
    highlight. ``provenance`` holds the artifact's parameters and source as JSON-ready data.
    """

    heading: str
    lines: list = field(default_factory=list)
    alerts: list = field(default_factory=list)
    tables: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    provenance: dict = field(default_factory=dict)


@dataclass
class ReportContent:
    """The whole report: header facts, summary tables, then sections in order."""

    title: str
    facts: list
    summary: list
    sections: list
    #: the one-line PASS/FAIL of the whole report (empty: nothing judged)
    banner: str = ""

    def all_figures(self) -> list[RenderedFigure]:
        return [f for s in self.sections for f in s.figures]

    def all_tables(self) -> list[Table]:
        return self.summary + [t for s in self.sections for t in s.tables]


def provenance_text(provenance, indent: int = 0) -> str:
    """Indented JSON of a section's provenance, lists of plain values kept on one line.

    Keys keep their order; values JSON cannot hold are written as text.
    """
    pad = "  " * indent

    def scalar(x):
        return json.dumps(x, default=str, ensure_ascii=False)

    if isinstance(provenance, dict) and provenance:
        items = [f"{pad}  {scalar(str(k))}: {provenance_text(v, indent + 1)}"
                 for k, v in provenance.items()]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(provenance, (list, tuple)) and any(isinstance(x, (dict, list, tuple))
                                                     for x in provenance):
        items = [f"{pad}  {provenance_text(v, indent + 1)}" for v in provenance]
        return "[\n" + ",\n".join(items) + f"\n{pad}]"
    return scalar(provenance)


def table_lines(table: Table) -> list[str]:
    """A table as aligned monospace lines (for the PDF and plain text)."""
    cells = [table.header] + table.rows
    widths = [max(len(str(row[i])) for row in cells) for i in range(len(table.header))]

    def line(row):
        return "  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()

    out = [table.title, line(table.header), "  ".join("─" * w for w in widths)]
    out += [line(r) + ("   ◀" if f else "") for r, f in
            zip(table.rows, table.flags or [False] * len(table.rows), strict=True)]
    if table.note:
        out.append(table.note)
    return out
