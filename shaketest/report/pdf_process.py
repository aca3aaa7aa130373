"""The report's PDF written in a second process while the first draws the PNGs and the HTML.

Drawing is most of a report's time (matplotlib: each figure drawn once to Agg for its PNG and
once more to the PDF), and the two outputs need nothing of each other. On a system that can
``fork`` (Linux, macOS), the builder forks as soon as the artifacts are read and checked: the
child imports matplotlib's PDF backend while the parent analyses the runs, then analyses them
itself (the same ``prepare``), builds the same figures at the positions the PNG has (fixed,
or frozen as :func:`~.style.png_bytes` finds them: :func:`~.style.freeze_layout`) and writes
every page of the PDF, as the one-process path would, into memory; the parent draws the PNGs,
writes the HTML and then the PDF's bytes. The response spectra's compiled loop, the one part
of the analysis that costs more to start than to run, the child takes from the parent
(:mod:`.peaks_relay`). On two cores the report takes about the longer of the two outputs
instead of their sum. The child reports its PDF and page counts, or its error, through a
pipe; a child that fails fails the report (nothing is published: :func:`~.build.staging`).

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


def write_pdf(target, content, plan) -> tuple[int, int]:
    """Every page of the report's PDF into ``target`` (a path or a binary file): the cover,
    then per section its text pages and its figures (from ``plan``'s factories), as
    :func:`~.build._write` orders them. Returns (pages, figure pages)."""
    from .pdf import PdfReport, cover_lines, section_lines
    from .style import freeze_layout

    pdf = PdfReport(target, content.title)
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
    """A forked child that runs ``prepare()`` (the report's content and figure plan, as the
    parent makes them) and writes their PDF; :meth:`relay` gives it the parent's response
    spectra, :meth:`result` waits for it and writes its PDF."""

    def __init__(self, prepare):
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        self._receive, send = ctx.Pipe(duplex=False)
        peaks_in, self._peaks = ctx.Pipe(duplex=False)

        def child():
            try:
                send.send(("ok", *_child_pdf(prepare, peaks_in)))
            except BaseException as exc:  # reported to the parent, which raises
                send.send(("error", f"{type(exc).__name__}: {exc}"))

        self._process = ctx.Process(target=child, name="shaketest-report-pdf", daemon=True)
        self._process.start()
        send.close()
        peaks_in.close()
        #: response-spectrum peaks the child computed itself, and those it was sent
        #: (:mod:`.peaks_relay`; it computes none where the parent sent them all)
        self.child_computed: int | None = None
        self.child_received: int | None = None

    def relay(self, peaks: dict) -> None:
        """Send the parent's response-spectrum peaks (:class:`~.peaks_relay.Relay` ``known``)
        to the child."""
        try:
            self._peaks.send(peaks)
        except OSError:  # the child is gone: result() reports why
            pass
        self._peaks.close()

    def result(self, path) -> tuple[int, int]:
        """Write the child's PDF at ``path``; (pages, figure pages).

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
            self._peaks.close()
        if message[0] != "ok":
            raise ArtifactError(f"{path}: writing the report's PDF failed "
                                f"({message[1]}); nothing was left behind")
        _, data, pages, figure_pages, self.child_computed, self.child_received = message
        path.write_bytes(data)
        return pages, figure_pages

    def stop(self) -> None:
        """End the child (the report failed elsewhere)."""
        if self._process.is_alive():
            self._process.terminate()
        self._process.join()
        self._receive.close()
        self._peaks.close()


def _child_pdf(prepare, peaks_in) -> tuple:
    """In the child: the PDF's bytes, its page counts, and the response-spectrum peaks it
    computed itself and was sent."""
    import io
    import warnings

    import matplotlib.backends.backend_pdf  # noqa: F401  (while the parent analyses)

    from .peaks_relay import relayed

    warnings.simplefilter("ignore")  # the parent's analysis warns of the same things
    with relayed(peaks_in) as relay:
        content, plan = prepare()
    buffer = io.BytesIO()
    pages, figure_pages = write_pdf(buffer, content, plan)
    return (buffer.getvalue(), pages, figure_pages, relay.computed,
            len(relay.known) - relay.computed)
