"""The report as a multi-page PDF (matplotlib ``PdfPages``).

Pages, in order: a cover (header facts and the summary tables, continued over as many pages as
they need), one page per figure with its numbered caption under it, and the findings, tables
of every section as monospace text pages, each artifact's provenance in a few lines (the full
parameters and source are in the HTML). Figures are vector graphics.
"""

from __future__ import annotations

import textwrap

from .. import __version__
from . import style
from .content import ReportContent, Section, table_lines
from .tables import Table

#: A4 landscape, inches
PAGE = (11.69, 8.27)
TEXT_SIZE = 7.5
LINES_PER_PAGE = 58
WRAP = 170
CAPTION_WRAP = 150


class PdfReport:
    """A PDF being written, one page at a time.

    Parameters
    ----------
    path : path-like
        Where to write (the builder's temporary directory).
    title : str
        Document title (PDF metadata and cover).
    """

    def __init__(self, path, title: str):
        from matplotlib.backends.backend_pdf import PdfPages

        self.pdf = PdfPages(path, metadata={"Title": title,
                                            "Creator": f"shaketest {__version__}"})
        self.pages = 0
        self.figure_pages = 0

    def figure_page(self, fig, number: int, caption: str) -> None:
        """Write ``fig`` as one page with ``Fig. N. caption`` in its bottom margin."""
        text = textwrap.fill(f"Fig. {number}. {caption}", CAPTION_WRAP)
        fig.text(0.015, 0.01, text, ha="left", va="bottom", fontsize=8.5)
        self.pdf.savefig(fig)
        self.pages += 1
        self.figure_pages += 1

    def text_pages(self, title: str, lines: list[str]) -> None:
        """Monospace ``lines`` under ``title``, over as many pages as they need."""
        from matplotlib.figure import Figure

        wrapped = []
        for line in lines:
            wrapped += textwrap.wrap(line, WRAP, subsequent_indent="    ",
                                     replace_whitespace=False, drop_whitespace=False) or [""]
        chunks = [wrapped[i:i + LINES_PER_PAGE]
                  for i in range(0, len(wrapped), LINES_PER_PAGE)] or [[]]
        for k, chunk in enumerate(chunks):
            fig = Figure(figsize=PAGE)
            head = title if k == 0 else f"{title} (continued)"
            fig.text(0.04, 0.95, head, fontsize=13, fontweight="bold", va="top")
            fig.text(0.04, 0.90, "\n".join(chunk), family="monospace", fontsize=TEXT_SIZE,
                     va="top", linespacing=1.25)
            fig.text(0.96, 0.02, f"shaketest {__version__}", fontsize=7, ha="right",
                     color="0.5")
            self.pdf.savefig(fig)
            self.pages += 1

    def close(self) -> None:
        self.pdf.close()


def cover_lines(content: ReportContent) -> list[str]:
    """The PASS/FAIL banner and the summary tables (the verdict first), then the header facts,
    as text."""
    lines = [f"VERDICT: {content.banner}", ""] if content.banner else []
    for t in content.summary:
        lines += table_lines(t) + [""]
    return lines + list(content.facts)


def fitted(table: Table, width: int = WRAP) -> Table:
    """``table``, or its transpose (a column per row) when its lines would not fit ``width``.

    The per-pass metrics of an earthquake run have a column per metric; wrapped at the page's
    width every row broke over several lines. Transposed, the metrics are rows and the passes
    columns, which fits.
    """
    lines = table_lines(table)[1:-1] if table.note else table_lines(table)[1:]
    if max(len(line) for line in lines) <= width or not table.rows:
        return table  # the title and the note wrap as text
    head = [f"{table.header[0]} {row[0]}" for row in table.rows]
    rows = [[name] + [row[j] for row in table.rows] for j, name in enumerate(table.header)
            if j > 0]
    return Table(table.title, [""] + head, rows, [False] * len(rows), table.note)


def provenance_summary(provenance: dict) -> list[str]:
    """The provenance's plain values, one line each; its nested parameters and source (pages
    of JSON) are in the HTML report only."""
    lines = []
    for key, value in provenance.items():
        if isinstance(value, (dict, list, tuple)):
            continue
        text = f"{key}: {value}"
        lines.append(text if len(text) <= WRAP else text[:WRAP - 1] + "…")
    nested = [k for k, v in provenance.items() if isinstance(v, (dict, list, tuple))]
    if nested:
        lines.append(f"(in report.html, under 'Parameters and provenance': {', '.join(nested)})")
    return lines


def section_lines(section: Section) -> list[str]:
    """Findings, tables and a short provenance of a section as text."""
    lines = [("!! " if line in section.alerts else "- ") + line for line in section.lines]
    for t in section.tables:
        lines += [""]
        for line in table_lines(fitted(t)):
            lines += textwrap.wrap(line, WRAP) if len(line) > WRAP else [line]
    if section.provenance:
        lines += ["", "Provenance:"]
        lines += provenance_summary(section.provenance)
    return lines


def caption_fits(number: int, caption: str) -> bool:
    """True when the wrapped caption fits the free bottom margin of a figure."""
    n = len(textwrap.wrap(f"Fig. {number}. {caption}", CAPTION_WRAP))
    return n * 8.5 * 1.2 / 72 + 0.02 <= style.CAPTION_INCHES
