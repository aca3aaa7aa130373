"""`shaketest qualify PLAN --output DIR`: the whole qualification sequence from one plan."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import JSON, LIVE, LIVE_PORT, LIVE_TERMINAL, checked_output, live_option


def register(app: typer.Typer) -> None:
    @app.command()
    def qualify(plan: Path = typer.Argument(..., help="Qualification plan (TOML), see "
                                            "docs/qualification-sequence.md."),
                output: Path = typer.Option(..., "--output", "-o", help="Folder for the "
                                            "artifacts, the report and the manifest."),
                resume: bool = typer.Option(False, "--resume", help="Continue a stopped "
                                            "qualification: skip the steps done with the "
                                            "same inputs."),
                live_page: bool = LIVE, live_terminal: bool = LIVE_TERMINAL,
                live_port: int = LIVE_PORT, json_out: bool = JSON):
        """Resonance search, RRS, synthesis, iteration to the TRS, resonance search, report."""
        from ..plant.multiaxis_preset import is_multiaxis
        from ..qualify.plan import read_plan
        from ..qualify.sequence import AXIS_BY_AXIS, SIMULTANEOUS, run_qualification
        from .output import console, err_console, print_json

        p = read_plan(plan)
        checked_output(output, inputs={"PLAN": plan}, folder=True, resume=resume)
        if len(p.axes) > 1 and not json_out:
            console.print(SIMULTANEOUS if is_multiaxis(p.table["plant"]) else AXIS_BY_AXIS)

        def on_step(name: str, state: str) -> None:
            if not json_out:
                err_console.print(f"{'skip' if state == 'skip' else 'run '} {name}",
                                  highlight=False)

        with live_option(output, "qualify", live_page, live_terminal, live_port, folder=True):
            result = run_qualification(p, output, resume=resume, on_step=on_step)
        summary = result.summary()
        if json_out:
            print_json(summary)
        else:
            _print(summary, console)
        if not result.passed:
            raise typer.Exit(1)


def _print(summary: dict, console) -> None:
    for axis, v in summary["axes"].items():
        t, p, d = v["trs"], v["pga"], v["duration"]
        console.print(f"axis {axis}: {'PASS' if v['passed'] else 'FAIL'} — TRS within "
                      f"-10/+30 % at {100 * t['share_within']:.1f} % of {t['points']} points "
                      f"(TRS/RRS {t['ratio_min']:.3f}-{t['ratio_max']:.3f}) after "
                      f"{v['iterations']} passes", highlight=False)
        console.print(f"  PGA {p['pga_g']:.3f} g (needs {p['required_g']:.3f} g); duration "
                      f"{d['total_s']:.1f} s, strong motion {d['strong_motion_s']:.1f} s",
                      highlight=False)
        for r in v["resonances"]:
            after = "not found" if r["after_hz"] is None else (
                f"{r['after_hz']:.3f} Hz ({r['shift_pct']:+.2f} %)")
            flag = "  POSSIBLE DAMAGE" if r["damage_suspected"] else ""
            console.print(f"  resonance {r['before_hz']:.3f} Hz before, {after} after{flag}",
                          highlight=False)
    together = summary.get("simultaneous")
    if together:
        for c in together["criteria"]:
            console.print(f"  {c['name']}: {c['value']:.4g} (<= {c['threshold']:g}) "
                          f"{c['verdict']}", highlight=False)
    console.print(f"{summary['verdict']}; report: {summary['report']['html']}",
                  highlight=False)
