"""`shaketest bench`: speed benchmarks (real-time factors and ratios), never timed unit tests."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import typer

from ..bench.suite import SECTIONS  # light: the sections import their benchmarks when run
from ..defaults import (
    BENCH_COMMISSION_HELD_OUT_SEED,
    BENCH_COMMISSION_TABLES,
    BENCH_COMMISSION_WORKERS,
)
from .common import JSON


def _kernel_table(rows):
    from rich.table import Table

    t = Table(title="simulation kernel: paper preset, sine 2 Hz 0.2 g, 10 kHz control, one core",
              caption="real-time factor: best of the timed 20 s runs (count in brackets)")
    for col in ("controller", "real-time factor", "solve_ivp baseline", "ratio", "first call",
                "numba cache"):
        t.add_column(col, justify="right")
    for r in rows:
        cache = ("loaded, no recompile" if r["cache_misses"] == 0 and r["cache_hits"] > 0
                 else f"{r['cache_misses']} compiled")
        t.add_row(r["controller"], f"{r['real_time_factor']:.0f}× ({r['runs']})",
                  f"{r['baseline_real_time_factor']:.3f}×",
                  f"{r['speedup_vs_solve_ivp']:.0f}×", f"{r['first_call_s']:.2f} s", cache)
    return t


def _dict_table(title, d):
    from rich.table import Table

    t = Table(title=title)
    t.add_column("quantity")
    t.add_column("value", justify="right")
    for k, v in d.items():
        t.add_row(k, f"{v:.4g}" if isinstance(v, float) else str(v))
    return t


def _multiaxis_table(rows):
    from rich.table import Table

    t = Table(title="multi-axis kernel: sines on X, Y (and Z), 10 kHz control, one core",
              caption="real-time factor: best of the timed 20 s runs (bench/multiaxis.py)")
    for col in ("preset", "controller", "real-time factor", "per CPU second", "target"):
        t.add_column(col, justify="right")
    for r in rows:
        ok = "" if r["real_time_factor"] >= r["target"] else " BELOW"
        t.add_row(r["preset"], r["controller"], f"{r['real_time_factor']:.0f}×",
                  f"{r['cpu_real_time_factor']:.0f}×", f"{r['target']:.0f}×{ok}")
    return t


def _amplitude_table(result):
    from rich.table import Table

    t = Table(title="amplitude through lightly damped specimens (held-out set, guard armed)",
              caption="ratio: table fundamental / command (sweep per cycle, beat per beat, "
                      "sine steady); specimen: its peak / its limit (bench/amplitude.py)")
    for col in ("case", "specimen", "controller", "sweep max / min", "beat max / min",
                "sine", "specimen peak"):
        t.add_column(col, justify="right")
    for r in result["rows"]:
        cells = []
        for test in ("sweep", "beat", "sine"):
            d = r[test]
            cells.append("stopped/refused" if "error" in d else
                         f"{d['max_ratio']:.3f}" if test == "sine" else
                         f"{d['max_ratio']:.3f} / {d['min_ratio']:.3f}")
        peaks = [r[k]["specimen_peak"] for k in ("sweep", "beat", "sine") if "error" not in r[k]]
        t.add_row(r["case"], r.get("specimen", "—"), r["controller"], *cells,
                  f"{max(peaks):.2f}" if peaks else "—")
    return t


def _chain_table(c):
    """The ``chain`` section against the bounds of issue 26 (bench/chain.py)."""
    from rich.table import Table

    from ..bench.chain import BOUNDS

    t = Table(title="the chain beyond the kernel: El Centro 0.26 g, lab, backstepping, pretest "
                    "+ 5 passes; the default sine",
              caption=f"ratio: wall (CPU) time over the kernel's wall (CPU) time in the same run "
                      f"(median of "
                      f"{c['iterate']['runs']}, best in brackets); load average "
                      f"{c['iterate']['load_before']:.2f} before, {c['load_after']:.2f} after")
    for col in ("what", "measured", "kernel", "bound", "met"):
        t.add_column(col, justify="right")
    for key in ("iterate", "sine"):
        r = c[key]
        t.add_row(f"{key} in-process", f"{r['wall_s']:.2f} s: {r['ratio_median']:.2f}× "
                  f"({r['ratio_best']:.2f}×)", f"{r['kernel_s']:.2f} s",
                  f"≤ {BOUNDS[key]}×", "yes" if r["ratio_median"] <= BOUNDS[key] else "no")
        t.add_row(f"{key} in-process, CPU", f"{r['cpu_s']:.2f} s: {r['cpu_ratio_median']:.2f}× "
                  f"({r['cpu_ratio_best']:.2f}×)", f"{r['kernel_cpu_s']:.2f} s",
                  f"≤ {BOUNDS[key]}×", "yes" if r["cpu_ratio_median"] <= BOUNDS[key] else "no")
    for key, what in (("iterate_new_process_s", "iterate, new process (warm)"),
                      ("report_s", "report of that run, new process")):
        cpu = c.get(key.replace("_s", "_cpu_s"))
        t.add_row(what, f"{c[key]:.2f} s" + ("" if cpu is None else f" ({cpu:.2f} s CPU)"),
                  "", f"≤ {BOUNDS[key]} s", "yes" if c[key] <= BOUNDS[key] else "no")
    return t


def _yielding_tables(result):
    """Per case and variant the first full-level run's figures, then the done-when counts
    (bench/yielding.py)."""
    from rich.table import Table

    from ..bench.yielding import BOUNDS, VARIANTS

    t = Table(title=f"first full-level run on yielding specimens ({result['set']} set): "
                    "2 passes at 25 % and 50 %, then 100 % once",
              caption="corr.: broadband correlation; TRS: share of 5 %-damped TRS/RRS points "
                      "within −10/+30 %; drift: peak storey drift / declared limit; μ: "
                      "ductility reached (target)")
    for col in ("case", "mass", "f Hz", "variant", "corr.", "in-band", "TRS", "drift", "μ",
                "trips"):
        t.add_column(col, justify="right")
    for r in result["rows"]:
        head = [r["case"], f"{r['mass_ratio']:.2f}×", f"{r['frequency_hz']:.2f}"]
        if "staged_error" in r:
            t.add_row(*head, "staged", "stopped", "", "", "", "", r["staged_error"][:60])
            continue
        for name in VARIANTS:
            g = r.get(name, {})
            if "not_built" in g:
                t.add_row(*head, name, "not built yet", "", "", "", "", "")
            elif "error" in g:
                t.add_row(*head, name, "stopped", "", "", "", "", g["error"][:60])
            else:
                t.add_row(*head, name, f"{100 * g['correlation']:.2f}%",
                          f"{100 * g['inband']:.2f}%", f"{100 * g['trs_share']:.0f}%",
                          f"{g['peak_drift_m'] / r['drift_limit_m']:.2f}",
                          f"{g['ductility']:.1f} ({r['target_ductility']:.1f})", "")
            head = ["", "", ""]
    s = Table(title=f"done-when counts over {result['summary']['cases']} cases (corr. ≥ "
                    f"{100 * BOUNDS['correlation']:g} %, in-band ≤ {100 * BOUNDS['inband']:g} %,"
                    f" TRS ≥ {100 * BOUNDS['trs_share']:g} % of points)")
    for col in ("variant", "played", "stopped", "corr.", "in-band", "TRS", "all three",
                "median in-band", "largest drift / limit"):
        s.add_column(col, justify="right")
    for name in VARIANTS:
        c = result["summary"].get(name)
        if c is None:
            s.add_row(name, "not built yet", *[""] * 7)
            continue
        drift = c["largest_drift_over_limit"]
        med = c["median_inband"]
        s.add_row(name, str(c["played"]), str(c["stopped"]), str(c["correlation"]),
                  str(c["inband"]), str(c["trs"]), str(c["all_three"]),
                  "—" if med is None else f"{100 * med:.2f}%",
                  "—" if drift is None else f"{drift:.2f}")
    return t, s


def _scale_table(r):
    """The ``campaign-scale`` section (bench/campaign_scale.py)."""
    from rich.table import Table

    t = Table(title=f"1,000-run campaign (sine tests on paper), {r['workers']} workers",
              caption=f"overhead: wall × workers / runs − the run's own time; load average "
                      f"{r['load_before']:.1f} before, {r['load_after']:.1f} after")
    for col in ("engine", "runs", "failed", "runs/s", "run (mean)", "overhead per run"):
        t.add_column(col, justify="right")
    for key, what in (("local", "local pool"), ("dask", "Dask cluster, a worker killed")):
        if key in r:
            e = r[key]
            t.add_row(what, str(e["runs"]), str(e["failed"]), f"{e['runs_per_s']:.2f}",
                      f"{e['run_s_mean']:.3f} s", f"{e['overhead_per_run_s']:.3f} s")
    return t


def _scale_lines(r) -> list[str]:
    lines = [f"summary of {r[k]['rows']} {what} artifacts: peak RSS "
             f"{r[k]['peak_rss_bytes'] / 1e6:.0f} MB, {r[k]['seconds']:.1f} s (bound < 500 MB)"
             for k, what in (("summary_sine", "sine"), ("summary_quake", "earthquake"))
             if k in r]
    lines += [f"earthquake run failed: {e}" for e in r.get("quake_failed", [])]
    if "dask" in r:
        lines.append(f"killed run played again: {r['dask']['killed_run_played_again']}; "
                     "summaries local = Dask (but wall time): "
                     f"{'identical' if r['summaries_identical'] else 'DIFFERENT'}"
                     + "".join(f"\n  differs: {d}" for d in r["summary_differences"]))
    else:
        lines.append("Dask run skipped: dask.distributed is not installed")
    return lines


@contextmanager
def step_reporter(json_out: bool):
    """What ``bench`` shows while it measures, on stderr: a spinner naming the step on a
    terminal, one line per step otherwise; nothing with ``--json`` (a caller parses stdout and
    wants a quiet stderr). Yields ``run_all``'s ``on_step``."""
    from .output import err_console

    if json_out:
        yield None
    elif not err_console.is_terminal:
        yield lambda text: err_console.print(f"bench: {text} ...", highlight=False)
    else:
        with err_console.status("bench") as status:
            yield lambda text: status.update(f"bench: {text} ...")


def register(app: typer.Typer) -> None:
    @app.command()
    def bench(only: list[str] = typer.Option(None, "--only",
                                             help=f"Sections to run: {', '.join(SECTIONS)}."),
              tables: int = typer.Option(BENCH_COMMISSION_TABLES, "--tables", min=1,
                                         help="commissioning: tables to run (seeds "
                                         "--first-seed up)."),
              first_seed: int = typer.Option(BENCH_COMMISSION_HELD_OUT_SEED, "--first-seed",
                                             min=0, help="commissioning: the first table's "
                                             "seed (the held-out set's, shaketest/defaults)."),
              workers: int = typer.Option(BENCH_COMMISSION_WORKERS, "--workers", min=1,
                                          help="commissioning: tables run at once."),
              keep: Path = typer.Option(None, "--keep", help="commissioning: JSON-lines file "
                                        "of finished tables, reused and appended to."),
              write_campaign: Path = typer.Option(
                  None, "--write-campaign", help="commissioning: write the --tables held-out "
                  "tables' truth and data-sheet files, a commissioning script and a campaign "
                  "plan into this folder, and run nothing."),
              cases: int = typer.Option(None, "--cases", min=1, help="yielding: the first "
                                        "CASES report cases only (default all 24; "
                                        "yielding-floor: default 4)."),
              json_out: bool = JSON):
        """Real-time factors, El Centro wall time, rig overhead, campaign speed-up, limit check,
        unseen tables commissioned."""
        from ..bench import suite as benchmarks
        from .output import console, print_json

        if write_campaign is not None:
            from ..bench.commissioning_campaign import PLAN, SCRIPT, write_family

            written = write_family(write_campaign, tables, first_seed)
            console.print(f"wrote {len(written)} files to {write_campaign}; then:\n"
                          f"  sh {write_campaign / SCRIPT}\n"
                          f"  shaketest campaign run {write_campaign / PLAN} --output "
                          f"{write_campaign / 'runs'} --workers 2\n"
                          f"  shaketest campaign summary {write_campaign / 'runs'}",
                          highlight=False)
            return

        chosen = tuple(only) if only else SECTIONS
        unknown = set(chosen) - set(SECTIONS)
        if unknown:
            raise typer.BadParameter(f"unknown section {sorted(unknown)[0]!r}; choose from "
                                     f"{', '.join(SECTIONS)}", param_hint="--only")
        with step_reporter(json_out) as on_step:
            results = benchmarks.run_all(chosen, on_step=on_step, commissioning={
                "tables": tables, "first_seed": first_seed, "workers": workers,
                "keep": keep}, yielding={"cases": cases})
        if json_out:
            print_json(results)
            return
        if "kernel" in results:
            console.print(_kernel_table(results["kernel"]))
        titles = {"iterate": "shaketest iterate --record elcentro (warm cache)",
                  "rig": "rig protocol on loopback", "campaign": "16-run simulated campaign",
                  "limits": "limit check of a 1-hour drive at 1 kHz"}
        for key, title in titles.items():
            if key in results:
                console.print(_dict_table(title, results[key]))
        if "chain" in results:
            console.print(_chain_table(results["chain"]))
        if "campaign-scale" in results:
            console.print(_scale_table(results["campaign-scale"]))
            for line in _scale_lines(results["campaign-scale"]):
                console.print(line, highlight=False)
        if "multiaxis" in results:
            console.print(_multiaxis_table(results["multiaxis"]))
        if "commissioning" in results:
            from ..bench.commissioning_report import markdown, summary

            rows = results["commissioning"]
            console.print(_dict_table("commissioning unseen tables (held-out seeds)",
                                      summary(rows)))
            commits = sorted({r.get("commit", "") for r in rows})
            console.print(f"README table (seeds {rows[0]['seed']}–{rows[-1]['seed']}, "
                          f"commit {', '.join(commits)}):", highlight=False)
            console.print(markdown(rows), markup=False, highlight=False, soft_wrap=True)
        if "amplitude" in results:
            console.print(_amplitude_table(results["amplitude"]))
        if "yielding" in results:
            y = results["yielding"]
            for table in _yielding_tables(y):
                console.print(table)
            sm = y["summary"]
            if "predicted_better_than_scaled" in sm:
                console.print(f"predicted drive better than the scaled one on "
                              f"{sm['predicted_better_than_scaled']} of the cases (median "
                              f"in-band ratio {sm['predicted_over_scaled_median']:.2f}); "
                              f"cases with a trip: {sm['trips']}", highlight=False)
            from ..bench.yielding import markdown

            console.print("README table:", highlight=False)
            console.print(markdown(y["rows"]), markup=False, highlight=False, soft_wrap=True)
        if "yielding-floor" in results:
            from ..bench.yielding_floor import markdown as floor_markdown

            console.print("first full-level run's in-band error, split (bench/yielding_floor.py):",
                          highlight=False)
            console.print(floor_markdown(results["yielding-floor"]), markup=False,
                          highlight=False, soft_wrap=True)
