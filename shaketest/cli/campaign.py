"""`shaketest campaign run|summary|plan`: batch campaigns from a TOML file."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import ACCEPT, JSON, checked_output

PLAN = typer.Argument(..., help="Campaign file (TOML), see docs/campaigns.md.")
#: width of the progress bar, characters (leaves room for the counts on 80 columns)
BAR_WIDTH = 12
WORKERS = typer.Option(None, "--workers", "-j", min=1,
                       help="Local worker processes (default: one per CPU).")


def _describe(params: dict) -> str:
    if params.get("kind") == "sine":
        what = f"sine {params['freq_hz']:g} Hz {params['amplitude_g']:g} g"
    else:
        what = f"{params['record']} {params['pga_g']:g} g ×{params['iterations']}"
    plant = params["plant"]
    if params.get("friction_scale", 1.0) != 1.0:
        plant += f" friction×{params['friction_scale']:g}"
    if params.get("specimen_frequency_hz") is not None:
        plant += f" specimen {params['specimen_frequency_hz']:g} Hz"
    if params.get("specimen_mass_kg") is not None:
        plant += f" specimen {params['specimen_mass_kg']:g} kg"
    if params.get("specimen_damping") is not None:
        plant += f" specimen ζ {params['specimen_damping']:g}"
    if params.get("plant_overrides"):
        plant += " +overrides"
    return f"{what} · {params['controller']} · {plant} · {params['backend']}"


def _progress_line(p) -> str:
    return (f"{p.done + p.skipped}/{p.total} done · {p.failed} failed · {p.running} running"
            f" · {p.skipped} skipped")


def _scheduler(ctx: typer.Context, value: str | None) -> str | None:
    """``--scheduler`` checked while the command line is read, before any folder is made."""
    if value is None or ctx.resilient_parsing:
        return value
    from ..campaign.runner import check_scheduler

    return check_scheduler(value)


def _run(plan: Path, output: Path, workers: int | None, scheduler: str | None, yes: bool,
         json_out: bool, accept=None) -> None:
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from ..campaign.plan import load_campaign
    from ..campaign.runner import CampaignError, cpu_workers, run_campaign
    from ..signals.criteria import parse_accept
    from .output import console, err_console, print_json

    campaign = load_campaign(plan).with_acceptance(parse_accept(accept))
    checked_output(output, inputs={"PLAN": plan}, folder=True)
    live = err_console if json_out else console
    workers = workers or cpu_workers()
    columns = (TextColumn("{task.description}"), BarColumn(bar_width=BAR_WIDTH),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=live, transient=False) as progress:
        task = progress.add_task("starting", total=None)

        def on_progress(p):
            progress.update(task, total=p.total - p.skipped, completed=p.finished,
                            description=_progress_line(p))
            o = p.last
            if o is not None:
                mark = "[green]done[/]" if o.status == "done" else "[red]failed[/]"
                extra = f": {o.error}" if o.error else ""
                progress.console.print(f"{mark} {o.name} ({o.wall_s:.1f} s){extra}",
                                       markup=True, highlight=False)

        def confirm(spec) -> bool:
            progress.stop()
            try:
                return typer.confirm(f"next on the table: {spec.name} "
                                     f"({_describe(spec.parameters)}). Start it?")
            finally:
                progress.start()

        result = run_campaign(campaign, output, workers=workers, scheduler=scheduler,
                              confirm=None if yes else confirm, on_progress=on_progress)
    failed = result.by_status("failed")
    if json_out:
        print_json({"output": str(output), "outcomes": [o.as_dict() for o in result.outcomes],
                    "not_run": result.not_run})
    else:
        live.print(f"{len(result.by_status('done'))} ran, {len(result.by_status('skipped'))} "
                   f"already complete, {len(failed)} failed, {len(result.not_run)} not run; "
                   f"output: {output}")
    if failed:
        raise CampaignError(f"{len(failed)} of {len(campaign.runs)} runs failed (errors in "
                            f"{output}/runs/<name>.error.json); re-run the same command to "
                            "retry them")


def failing_text(row: dict) -> str:
    """The criteria a run does not meet, with their verdicts (``accept_*`` columns)."""
    bad = [k[len("accept_"):] + ("" if v == "FAIL" else f" {v}") for k, v in row.items()
           if k.startswith("accept_") and v not in ("PASS", "n/a")]
    return "; ".join(bad) or ("—" if not any(k.startswith("accept_") for k in row) else "")


def _short_controller(row: dict) -> str:
    """The controller's name, backstepping shortened so a row fits 80 columns."""
    name = str(row.get("controller", ""))
    return "backstep." if name == "backstepping" else name


def _short_variant(row: dict) -> str:
    """The plant and what the campaign changed on it, in a few characters."""
    parts = [str(row.get("plant", ""))]
    if row.get("friction_scale", 1.0) not in (1.0, None):
        parts.append(f"fr×{row['friction_scale']:g}")
    for key, fmt in (("specimen_frequency_hz", "{:g}Hz"), ("specimen_mass_kg", "{:g}kg"),
                     ("specimen_damping", "ζ{:g}")):
        if row.get(key) is not None:
            parts.append(fmt.format(row[key]))
    if row.get("plant_overrides"):
        parts.append("+edits")
    return " ".join(parts)


def summary_tables(rows: list[dict]) -> list:
    """The campaign summary for a terminal, one line per run, at 80 columns: earthquake runs
    and sine tests in a table each (the columns that kind has), runs numbered, their full
    names listed after them (every column is in summary.csv)."""
    from rich import box
    from rich.table import Table

    from ..campaign.summary import per_axis_text

    def table(title, columns):
        t = Table(title=title, box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False,
                  padding=(0, 0, 0, 0), title_justify="left")
        for i, col in enumerate(columns):
            folds = col in ("table", "not met", "per axis")  # at a space: "paper" over "fr×2"
            t.add_column(col, justify="left" if i in (1, 3, 4) else "right",
                         overflow="fold" if folds else "ellipsis", no_wrap=not folds)
        return t

    def short_pct(fraction):
        """Percent (the header says so), two decimals or two significant digits."""
        if fraction is None:
            return "—"
        value = 100 * fraction
        return f"{value:.2f}" if abs(value) >= 0.1 or value == 0 else f"{value:.2g}"

    def result(r):
        return r.get("acceptance") or "—" if r["status"] == "done" else r["status"]

    numbered = list(enumerate(rows, 1))
    quakes = [(i, r) for i, r in numbered if r.get("kind") != "sine"]
    sines = [(i, r) for i, r in numbered if r.get("kind") == "sine"]
    out = []
    if quakes:
        multiaxis = any(r.get("axes_driven") for _, r in quakes)
        judged = any(k.startswith("accept_") for _, r in quakes for k in r)
        t = table(f"earthquake runs ({len(quakes)})",
                  ["#", "record", "g", "controller", "table", "result", "PGA\n%",
                   "in-\nband %", "corr.\n%", ">band\nmg", *(["not met"] if judged else []),
                   *(["per axis"] if multiaxis else [])])
        for i, r in quakes:
            oob = r.get("out_of_band_error_g")
            t.add_row(str(i), str(r.get("record", "")), f"{r.get('pga_g', 0):g}",
                      _short_controller(r), _short_variant(r), result(r),
                      short_pct(r.get("peak_error_fraction")),
                      short_pct(r.get("inband_rms_error_fraction")),
                      short_pct(r.get("correlation")),
                      "—" if oob is None else f"{1e3 * oob:.2f}",
                      *([failing_text(r)] if judged else []),
                      *([per_axis_text(r) or "—"] if multiaxis else []))
        out.append(t)
    if sines:
        t = table(f"sine tests ({len(sines)})",
                  ["#", "sine", "g", "controller", "table", "result", "acc.\nTHD",
                   "acc. peak\nerror", "disp.\nTHD"])
        for i, r in sines:
            thd, peak = r.get("acc_thd_fundamental_pct"), r.get("acc_peak_error_pct")
            dthd = r.get("disp_thd_fundamental_pct")
            t.add_row(str(i), f"{r.get('freq_hz', 0):g} Hz", f"{r.get('amplitude_g', 0):g}",
                      _short_controller(r), _short_variant(r),
                      "done" if r["status"] == "done" else r["status"],
                      "—" if thd is None else f"{thd:.2f}%",
                      "—" if peak is None else f"{peak:+.2f}%",
                      "—" if dthd is None else f"{dthd:.2f}%")
        out.append(t)
    out.append("runs (#: artifact name in runs/, the row of summary.csv):\n" + "\n".join(
        f"{i:>3} {r['name']}" for i, r in numbered))
    return out


def _plan_table(campaign, est):
    from rich.table import Table
    from rich.text import Text

    t = Table(title=f"campaign '{campaign.name}': {len(campaign.runs)} runs")
    t.add_column("#", justify="right")
    t.add_column("run", overflow="fold")
    t.add_column("from")
    t.add_column("table s", justify="right")
    t.add_column("est. s", justify="right")
    for i, (spec, cost) in enumerate(zip(campaign.runs, est.runs, strict=True), start=1):
        t.add_row(str(i), Text(spec.name), Text(spec.origin), f"{cost.simulated_s:.0f}",
                  "done" if cost.skip else f"{cost.wall_s:.1f}")
    return t


def register(app: typer.Typer) -> None:
    sub = typer.Typer(name="campaign", no_args_is_help=True,
                      help="Batch campaigns: many runs from one TOML file, resumable, local "
                           "processes or a Dask cluster.")
    app.add_typer(sub, name="campaign")

    @sub.command("run")
    def run(plan: Path = PLAN,
            output: Path = typer.Option(..., "--output", "-o",
                                        help="Output folder (manifest.json, runs/)."),
            workers: int = WORKERS,
            scheduler: str = typer.Option(None, "--scheduler", callback=_scheduler,
                                          help="tcp://HOST:PORT of a Dask scheduler: run "
                                               "there (output folder shared by workers)."),
            yes: bool = typer.Option(False, "--yes", "-y",
                                     help="Do not ask before each run on a real table."),
            accept: list[str] = ACCEPT,
            json_out: bool = JSON):
        """Run a campaign; re-running skips runs already complete and verified."""
        _run(plan, output, workers, scheduler, yes, json_out, accept)

    @sub.command("summary")
    def summary(directory: Path = typer.Argument(..., help="Output folder of a campaign."),
                accept: list[str] = ACCEPT, json_out: bool = JSON):
        """One table of every run (CSV, HDF5, terminal) and summary figures (PNG)."""
        from ..campaign.summary import write_summary
        from ..signals.criteria import parse_accept
        from .output import console, print_json

        rows, paths = write_summary(directory, parse_accept(accept))
        if json_out:
            print_json({"rows": rows, "files": [str(p) for p in paths]})
            return
        for part in summary_tables(rows):
            console.print(part, highlight=False)
        for p in paths:
            console.print(f"wrote {p}")

    @sub.command("plan")
    def plan_(plan: Path = PLAN, workers: int = WORKERS,
              output: Path = typer.Option(None, "--output", "-o",
                                          help="Output folder: show what is already done and "
                                               "time from its finished runs."),
              json_out: bool = JSON):
        """Validate a campaign file, list its runs and estimate the time; runs nothing."""
        from ..campaign.estimate import estimate
        from ..campaign.plan import load_campaign
        from ..campaign.runner import cpu_workers
        from .output import console, print_json

        campaign = load_campaign(plan)
        est = estimate(campaign, workers or cpu_workers(), output)
        if json_out:
            print_json({"campaign": campaign.name, "file": str(plan),
                        "runs": [{"name": s.name, "origin": s.origin, "kind": s.kind,
                                  "parameters": s.parameters, "simulated_s": c.simulated_s,
                                  "estimated_s": c.wall_s, "skip": c.skip}
                                 for s, c in zip(campaign.runs, est.runs, strict=True)],
                        "workers": est.workers, "estimated_wall_s": est.wall_s,
                        "estimated_cpu_s": est.cpu_s, "real_time_factors": est.basis,
                        "assumptions": est.assumptions})
            return
        console.print(_plan_table(campaign, est))
        console.print(f"estimated wall time: {est.wall_s:.0f} s with {est.workers} worker(s) "
                      f"({est.cpu_s:.0f} s of compute)")
        for note in est.assumptions:
            console.print(f"  assumes {note}")
