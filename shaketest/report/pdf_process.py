"""The report's PDF written in a second process while the first draws the PNGs and the HTML.

Drawing is most of a report's time (matplotlib: each figure laid out and drawn once to Agg for
its PNG and once more to the PDF), and the two outputs need nothing of each other. On a system
that can ``fork`` (Linux, macOS), the builder forks before the first figure: the child builds
the same figures from the same plan, lays each out exactly as :func:`~.style.png_bytes` does
(the same Agg renderer finds the same positions, then the layout is frozen) and writes every
page of the PDF, as the one-process path would; the parent draws the PNGs and writes the HTML;
on two cores the report takes about the longer of the two instead of their sum. The child
reports its page counts, or its error, through a pipe; a child that fails fails the report
(nothing is published: :func:`~.build.staging`).

A process that runs other threads is not forked (a lock one of them holds would stay held in
the child), nor one on a machine with no core free: the PDF is then written in turn,
in-process.
"""

from __future__ import annotations

import threading


def can_fork() -> bool:
    """True where a forked child can write the PDF and gains time: ``fork`` exists, no other
    thread runs, and a core is free (the 1-minute load average at least one below the cores:
    on a busy machine the child's second build of the figures only costs)."""
    import multiprocessing
    import os

    cores = os.cpu_count() or 1
    try:
        free = os.getloadavg()[0] <= cores - 1
    except OSError:  # no load average on this system
        free = cores > 1
    return ("fork" in multiprocessing.get_all_start_methods()
            and threading.active_count() == 1 and cores > 1 and free)


def write_pdf(path, content, plan) -> tuple[int, int]:
    """Every page of the report's PDF at ``path``: the cover, then per section its text pages
    and its figures (from ``plan``'s factories), as :func:`~.build._write` orders them.
    Returns (pages, figure pages)."""
    from .pdf import PdfReport, cover_lines, section_lines
    from .style import freeze_layout

    pdf = PdfReport(path, content.title)
    try:
        pdf.text_pages(content.title, cover_lines(content))
        number = 0
        for section, factory in plan:
            if section.lines or section.tables or section.provenance:
                pdf.text_pages(section.heading, section_lines(section))
            for plot in factory():
                number += 1
                freeze_layout(plot.fig)
                pdf.figure_page(plot.fig, number, plot.caption)
                plot.fig.clear()
    finally:
        pdf.close()
    return pdf.pages, pdf.figure_pages


class PdfProcess:
    """:func:`write_pdf` running in a forked child; :meth:`result` waits for it."""

    def __init__(self, path, content, plan):
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        self._path = path
        self._receive, send = ctx.Pipe(duplex=False)

        def child():
            try:
                send.send(("ok", *write_pdf(path, content, plan)))
            except BaseException as exc:  # reported to the parent, which raises
                send.send(("error", f"{type(exc).__name__}: {exc}"))

        self._process = ctx.Process(target=child, name="shaketest-report-pdf", daemon=True)
        self._process.start()
        send.close()

    def result(self) -> tuple[int, int]:
        """(pages, figure pages) of the PDF the child wrote.

        Raises
        ------
        ArtifactError
            If the child failed or died (its error).
        """
        from ..errors import ArtifactError

        try:
            message = self._receive.recv()
        except EOFError:  # it died without a word (killed, out of memory)
            message = ("error", "the process writing the PDF ended without finishing")
        finally:
            self._process.join()
            self._receive.close()
        if message[0] != "ok":
            raise ArtifactError(f"{self._path}: writing the report's PDF failed "
                                f"({message[1]}); nothing was left behind")
        return message[1], message[2]

    def stop(self) -> None:
        """End the child (the report failed elsewhere)."""
        if self._process.is_alive():
            self._process.terminate()
        self._process.join()
        self._receive.close()
