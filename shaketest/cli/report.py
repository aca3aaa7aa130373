"""`shaketest report` and `shaketest reproduce`: figures, acceptance and the paper's numbers."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults
from .common import ACCEPT, JSON, OVERWRITE, checked_output

STRICT_FAILURE_EXIT = 1  # distinct from bad input (2) and backend failure (3)
FORMAT = typer.Option(",".join(defaults.REPORT_FORMATS), "--format",
                      help="Comma-separated outputs: html (self-contained), pdf, png.")


def rich_table(table):
    """A :class:`shaketest.report.tables.Table` as a rich table (flagged rows in red)."""
    from rich.table import Table

    t = Table(title=table.title, title_justify="left")
    for i, h in enumerate(table.header):
        t.add_column(str(h), justify="left" if i == 0 else "right")
    flags = table.flags or [False] * len(table.rows)
    for row, flag in zip(table.rows, flags, strict=True):
        t.add_row(*[str(c) for c in row], style="bold red" if flag else None)
    return t


def print_summary(result, console) -> None:
    """Summary tables, PASS/FAIL and agreement lines, and where the files went."""
    if result.banner:
        colour = "green" if result.banner.startswith("PASS") else "bold red"
        console.print(f"[{colour}]{result.banner}[/]", highlight=False)
    for table in result.summary:
        console.print(rich_table(table))
    for run in result.runs:
        if run.get("trip"):
            t = run["trip"]
            console.print(f"[bold red]{run['label']}: stopped in the {t['stage']}: {t['what']}, "
                          f"{t['when']}; the table: {t['rest']}[/]", highlight=False)
        v = run.get("verdict")
        if v:
            colour = "green" if v["passed"] else "bold red"
            at = f" (pass {v['iteration']}, the best)" if v.get("iteration") else ""
            console.print(f"[{colour}]{run['label']}{at}: {v['line']}[/]", highlight=False)
            for w in v.get("warnings", []):
                console.print(f"[bold yellow]{run['label']}: warning: {w}[/]",
                              highlight=False)
        if run["status"] != "complete" and not run.get("trip"):
            console.print(f"[bold yellow]{run['label']}: INCOMPLETE run, shown up to its last "
                          "complete pass[/]", highlight=False)
        rs = run.get("response_spectrum")
        if rs:
            colour = "green" if rs["passed"] else "bold red"
            console.print(f"[{colour}]{run['label']}: {rs['line']}[/]", highlight=False)
        oob = run.get("out_of_band")
        if oob:
            colour = "green" if oob["passed"] else "bold red"
            console.print(f"[{colour}]{run['label']}: {oob['line']}[/]", highlight=False)
        for d in run.get("disagreements", []):
            console.print(f"[bold red]{run['label']}: DISAGREEMENT {d}[/]", highlight=False)
    if result.agrees:
        console.print("stored metrics reproduced from the stored series for every artifact")
    n_png = sum(1 for f in result.files if f.suffix == ".png")
    others = [str(f) for f in result.files if f.suffix != ".png"]
    console.print(f"report: {', '.join(others) or '(no html/pdf)'}"
                  + (f" and {n_png} PNGs in {result.output_dir / 'figures'}" if n_png else ""))


def register(app: typer.Typer) -> None:
    @app.command()
    def report(artifacts: list[Path] = typer.Argument(
                   ..., help="iterate, sine, impedance or pretest artifacts (.h5)."),
               output: Path = typer.Option(..., "--output", "-o",
                                           help="Directory for report.html, report.pdf, "
                                                "figures/."),
               formats: str = FORMAT,
               tolerance: tuple[float, float] = typer.Option(
                   defaults.SPECTRUM_TOLERANCE, "--tolerance",
                   help="Response-spectrum band LO HI as fractions of the reference."),
               strict: bool = typer.Option(
                   False, "--strict",
                   help="Exit 1 if a run's verdict fails (any acceptance criterion, "
                        "docs/acceptance.md), an interlock stopped it, a stored metric does "
                        "not reproduce, or a run is incomplete (for scripts and CI)."),
               accept: list[str] = ACCEPT,
               json_out: bool = JSON):
        """Report: the paper's figures, response spectra and acceptance, as HTML, PDF, PNG.

        The report is written in full either way; ``--strict`` only changes the exit code."""
        import os

        # Agg, without importing matplotlib here: the report's second process imports it
        # itself, beside this one's analysis (report/pdf_process.py)
        os.environ["MPLBACKEND"] = "Agg"
        from ..report.build import build_report
        from ..signals.criteria import parse_accept
        from .output import console, err_console, print_json

        checked_output(output, inputs={f"ARTIFACTS[{i}]": a for i, a in enumerate(artifacts)},
                       folder=True)
        result = build_report(artifacts, output, formats, tuple(tolerance),
                              accept=parse_accept(accept))
        if json_out:
            print_json(result.as_dict())
        else:
            print_summary(result, console)
        if strict and result.failures:
            err_console.print(f"report --strict: {len(result.failures)} finding(s): "
                              + "; ".join(result.failures), highlight=False)
            raise typer.Exit(STRICT_FAILURE_EXIT)

    @app.command()
    def reproduce(output: Path = typer.Option(Path("reproduce"), "--output", "-o",
                                              help="Directory for the artifacts and report."),
                  formats: str = FORMAT, overwrite: bool = OVERWRITE,
                  json_out: bool = JSON):
        """Run the paper's sine and El Centro experiments (PID, backstepping) and report."""
        import matplotlib

        matplotlib.use("Agg")
        from ..report.reproduce import ARTIFACT_NAMES, run_reproduce
        from .output import console, err_console, print_json

        checked_output(output, folder=True, fills=ARTIFACT_NAMES, overwrite=overwrite)
        live = err_console if json_out else console
        result = run_reproduce(output, formats,
                               on_step=lambda s: live.print(f"[dim]running {s} …[/]"))
        if json_out:
            print_json(result.as_dict())
            return
        print_summary(result.report, console)
        console.print(f"artifacts: {', '.join(str(p) for p in result.artifacts)}")
        console.print(f"wall time {result.seconds:.1f} s")
