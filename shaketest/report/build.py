"""`build_report`: artifacts in, a self-contained HTML, a PDF and PNGs out, all or nothing.

Every artifact is read and checked before the output directory is touched. The report is then
written into a fresh temporary directory inside the output directory and moved into place
(``report.html``, ``report.pdf``, ``figures/``) only once every file is complete, so an error
at any point leaves no half-written report behind (and removes the output directory again if
this call created it).
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from .. import __version__
from ..artifacts import command_line
from ..defaults import REPORT_FORMATS as FORMATS  # every output it can write, the default
from ..errors import ArtifactError, InputError
from ..signals.spectrum_judge import check_tolerance
from .acceptance import DEFAULT_TOLERANCE
from .content import RenderedFigure, ReportContent
from .runs import load_runs
from .sections import (
    analyse,
    comparison_sections,
    run_json,
    run_plots,
    run_section,
    summary_tables,
)
from .style import png_bytes

HTML_NAME, PDF_NAME, FIGURES_DIR = "report.html", "report.pdf", "figures"


@dataclass
class ReportResult:
    """What :func:`build_report` wrote and found.

    Parameters
    ----------
    output_dir : Path
    files : list of Path
        Every file written (HTML, PDF, PNGs), at their final place.
    figures : list of str
        PNG file names, in figure order (also when PNGs were not asked for).
    pdf_pages, pdf_figure_pages : int
        Pages of the PDF in all, and those holding a figure (0 without a PDF).
    runs : list of dict
        Per artifact: kind, label, recomputed and stored metrics, agreement, PASS/FAIL.
    summary : list of Table
        The summary tables (a column per run).
    """

    output_dir: Path
    files: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    pdf_pages: int = 0
    pdf_figure_pages: int = 0
    runs: list = field(default_factory=list)
    summary: list = field(default_factory=list)
    banner: str = ""

    @property
    def agrees(self) -> bool:
        """Every stored metric was reproduced from the stored series."""
        return all(r.get("agrees", True) for r in self.runs)

    @property
    def failures(self) -> list[str]:
        """One line per finding a test engineer would not sign off: a response spectrum
        outside its tolerance band, an out-of-band error above its threshold
        (docs/acceptance.md), a stored metric that does not reproduce, an incomplete run."""
        found = []
        for run in self.runs:
            trip = run.get("trip")
            if trip:
                found.append(f"{run['label']}: stopped in the {trip['stage']}: {trip['what']}, "
                             f"{trip['when']}")
            verdict = run.get("verdict")
            if verdict and not verdict["passed"]:
                found.append(f"{run['label']}: {verdict['line']}")
            rs = run.get("response_spectrum")
            if rs and not rs["passed"] and not verdict:  # multi-axis runs
                found.append(f"{run['label']}: response spectrum FAIL")
            if not run.get("agrees", True):
                found.append(f"{run['label']}: stored metrics disagree with the stored series")
            if run["status"] != "complete" and not trip:
                found.append(f"{run['label']}: run incomplete")
        return found

    def as_dict(self) -> dict:
        return {"output_dir": str(self.output_dir), "files": [str(f) for f in self.files],
                "figures": self.figures, "pdf_pages": self.pdf_pages,
                "pdf_figure_pages": self.pdf_figure_pages, "agrees": self.agrees,
                "failures": self.failures, "banner": self.banner,
                "passed": not self.failures,
                "runs": self.runs, "tables": [t.as_dict() for t in self.summary],
                "shaketest_version": __version__}


def parse_formats(formats) -> tuple[str, ...]:
    """``"html,pdf"`` or a sequence → a tuple of known formats.

    Raises
    ------
    InputError
        Empty or unknown format, naming ``--format`` and the choices.
    """
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    items = [str(f).strip().lower() for f in items if str(f).strip()]
    bad = [f for f in items if f not in FORMATS]
    if bad or not items:
        raise InputError(f"--format {','.join(bad) or '(empty)'}: choose one or more of "
                         f"{','.join(FORMATS)}, comma-separated")
    return tuple(dict.fromkeys(items))


@contextmanager
def staging(output_dir: Path):
    """A temporary directory inside ``output_dir``; removed afterwards, also on error.

    Raises
    ------
    ArtifactError
        If ``output_dir`` cannot be created or written.
    """
    created = not output_dir.exists()
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".report-tmp-", dir=output_dir))
    except OSError as exc:
        _remove_if_created(output_dir, created)
        raise ArtifactError(f"{output_dir}: cannot write the report there "
                            f"({exc.strerror or exc}); choose a writable --output") from None
    try:
        yield tmp
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_if_created(output_dir, created)
        raise ArtifactError(f"{output_dir}: writing the report failed ({exc}); nothing was "
                            "left behind") from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_if_created(output_dir, created)
        raise
    shutil.rmtree(tmp, ignore_errors=True)


def _remove_if_created(path: Path, created: bool) -> None:
    if created:
        try:
            path.rmdir()
        except OSError:
            pass


def publish(tmp: Path, output_dir: Path, names: list[str]) -> list[Path]:
    """Move the finished ``names`` from ``tmp`` into ``output_dir`` (directories replaced)."""
    for name in names:
        src, dst = tmp / name, output_dir / name
        if src.is_dir():
            if dst.exists():
                os.replace(dst, tmp / f".old-{name}")
            os.replace(src, dst)
        else:
            os.replace(src, dst)
    files = []
    for name in names:
        dst = output_dir / name
        files += sorted(dst.iterdir()) if dst.is_dir() else [dst]
    return files


def render(plot, number: int, png_dir: Path | None, pdf) -> RenderedFigure:
    """Draw one figure to PNG bytes (and file), add its PDF page, and close it."""
    png = png_bytes(plot.fig)
    if png_dir is not None:
        (png_dir / f"{plot.slug}.png").write_bytes(png)
    if pdf is not None:
        pdf.figure_page(plot.fig, number, plot.caption)
    plot.fig.clear()
    return RenderedFigure(number, plot.slug, plot.caption, png)


def _facts(runs, tolerance) -> list[str]:
    lo, hi = tolerance
    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return [f"shaketest {__version__}; generated {now} by `{command_line()}`",
            f"{len(runs)} artifact(s): " + ", ".join(f"{r.path.name} ({r.kind})"
                                                     for r in runs),
            f"Response-spectrum tolerance {100 * lo:+.0f} %/{100 * hi:+.0f} % of the "
            "reference (5 % damping); every metric shown is recomputed from the stored "
            "series and compared with the stored value."]


def banner(analyses) -> str:
    """``PASS`` when every judged run passes and none tripped, else ``FAIL``, with counts."""
    judged = [a for a in analyses if a.verdict is not None]
    tripped = [a for a in analyses if a.run.group == "tripped"]
    failed = [a for a in judged if not a.verdict.verdict.passed]
    if not judged and not tripped:
        return ""
    if not failed and not tripped:
        return f"PASS — {len(judged)} of {len(judged)} judged run(s) pass every criterion"
    parts = [f"{len(failed)} of {len(judged)} judged run(s) fail"] if judged else []
    parts += [f"{len(tripped)} stopped by an interlock"] if tripped else []
    return "FAIL — " + ", ".join(parts)


def build_report(paths, output_dir, formats=FORMATS, tolerance=DEFAULT_TOLERANCE,
                 extra_tables=(), title: str = "shaketest report",
                 accept: dict | None = None) -> ReportResult:
    """Write the report of the artifacts ``paths`` into ``output_dir``.

    Parameters
    ----------
    paths : sequence of path-like
        ``iterate``, ``sine``, ``impedance`` or ``pretest`` artifacts.
    output_dir : path-like
        Created if missing; gets ``report.html``, ``report.pdf`` and ``figures/*.png``.
    formats : str or sequence of str
        Any of ``html``, ``pdf``, ``png``.
    tolerance : (float, float)
        Response-spectrum band as fractions of the reference, default (−0.10, +0.30).
    extra_tables : sequence of Table
        Tables shown first (e.g. the paper's numbers beside ours, by ``shaketest reproduce``).
    title : str
    accept : dict, optional
        Acceptance thresholds over each run's own (``--accept``, docs/acceptance.md).

    Raises
    ------
    ArtifactError
        An artifact that is missing, corrupt, of a kind the report cannot show or lacking a
        field; an output directory that cannot be written.
    InputError
        Bad ``formats`` or ``tolerance``.
    """
    from .pdf_process import PdfProcess, can_fork

    formats = parse_formats(formats)
    tolerance = check_tolerance(tolerance)
    runs = load_runs(paths)
    prepare = partial(_prepare, runs, tolerance, accept, extra_tables, title)
    # the PDF in a second process where one can be forked (report/pdf_process.py), started
    # before the analysis: its imports run while this process analyses
    child = PdfProcess(lambda: prepare()[1:]) if "pdf" in formats and can_fork() else None
    try:
        if child is None:
            analyses, content, plan = prepare()
        else:
            from .peaks_relay import relayed

            with relayed() as relay:
                analyses, content, plan = prepare()
            child.relay(relay.known)
        output_dir = Path(output_dir)
        result = ReportResult(output_dir, runs=[run_json(a) for a in analyses],
                              summary=content.summary, banner=content.banner)
        with staging(output_dir) as tmp:
            names = _write(tmp, content, plan, formats, result, child)
            result.files = publish(tmp, output_dir, names)
    except BaseException:
        if child is not None:
            child.stop()
        raise
    return result


def _prepare(runs, tolerance, accept, extra_tables, title):
    """(analyses, content, plan) of the report: every run analysed (recomputed and judged),
    the summary and header, and the sections with their figure factories."""
    analyses = [analyse(r, tolerance, accept) for r in runs]
    content = ReportContent(title, _facts(runs, tolerance),
                            summary_tables(analyses) + list(extra_tables), [],
                            banner=banner(analyses))
    plan = comparison_sections(analyses)
    plan += [(run_section(a, i + 1), run_plots(a, f"{i + 1:02d}-{a.run.kind}", tolerance))
             for i, a in enumerate(analyses)]
    return analyses, content, plan


def _write(tmp: Path, content: ReportContent, plan, formats, result: ReportResult, child):
    """Draw every figure, write the PDF (``child``'s, if it writes it), PNGs and HTML into
    ``tmp``; return what to publish."""
    from .html import render_html
    from .pdf import PdfReport, cover_lines, section_lines

    png_dir = tmp / FIGURES_DIR if "png" in formats else None
    if png_dir is not None:
        png_dir.mkdir()
    pdf = PdfReport(tmp / PDF_NAME, content.title) if "pdf" in formats and child is None \
        else None
    try:
        if pdf is not None:
            pdf.text_pages(content.title, cover_lines(content))
        number = 0
        for section, factory in plan:
            if pdf is not None and (section.lines or section.tables or section.provenance):
                pdf.text_pages(section.heading, section_lines(section))
            for plot in factory():
                number += 1
                section.figures.append(render(plot, number, png_dir, pdf))
            content.sections.append(section)
    finally:
        if pdf is not None:
            pdf.close()
    result.figures = [f.filename for f in content.all_figures()]
    if pdf is not None:
        result.pdf_pages, result.pdf_figure_pages = pdf.pages, pdf.figure_pages
    if child is not None:
        result.pdf_pages, result.pdf_figure_pages = child.result(tmp / PDF_NAME)
    names = []
    if "html" in formats:
        (tmp / HTML_NAME).write_text(render_html(content), encoding="utf-8")
        names.append(HTML_NAME)
    if "pdf" in formats:
        names.append(PDF_NAME)
    if png_dir is not None:
        names.append(FIGURES_DIR)
    return names
