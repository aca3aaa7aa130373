"""The report as a multi-page PDF (matplotlib ``PdfPages``).

Pages, in order: a cover (header facts and the summary tables, continued over as many pages as
they need), one page per figure with its numbered caption under it, and the findings, tables
and provenance of every section as monospace text pages. Figures are vector graphics.
"""

from __future__ import annotations

import textwrap

from .. import __version__
from . import style
from .content import ReportContent, Section, provenance_text, table_lines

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


def section_lines(section: Section) -> list[str]:
    """Findings, tables and provenance of a section as text."""
    lines = [("!! " if line in section.alerts else "- ") + line for line in section.lines]
    for t in section.tables:
        lines += [""] + table_lines(t)
    if section.provenance:
        lines += ["", "Parameters and provenance:"]
        lines += provenance_text(section.provenance).splitlines()
    return lines


def caption_fits(number: int, caption: str) -> bool:
    """True when the wrapped caption fits the free bottom margin of a figure."""
    n = len(textwrap.wrap(f"Fig. {number}. {caption}", CAPTION_WRAP))
    return n * 8.5 * 1.2 / 72 + 0.02 <= style.CAPTION_INCHES
