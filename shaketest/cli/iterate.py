"""`shaketest iterate`: the earthquake test on the table, with iterative drive correction."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults
from ..signals.units import G
from .common import (
    ACCEPT,
    ALLOW_UNDESIGNED,
    BACKEND,
    CONTROLLER,
    JSON,
    LIVE,
    LIVE_PORT,
    LIVE_TERMINAL,
    OVERWRITE,
    PLANT,
    SEED,
    TABLE,
    checked_output,
    dt_option,
    given,
    live_option,
    refuse_not_designed,
    verdict_table,
)


def _pct(fraction: float) -> str:
    """Percent with two decimals, or two significant digits below 0.1 % (never "0.00 %")."""
    value = 100 * fraction
    return f"{value:.2f}%" if abs(value) >= 0.1 or value == 0 else f"{value:.2g}%"


def _judged(judgement) -> str:
    """The conditioning's verdict, for the reference line ("" when nothing changed)."""
    if not judgement:
        return ""
    tol = f"{100 * judgement['spectrum_tolerance_fraction']:g} %"
    if judgement["within_tolerance"]:
        return f", within the {tol} tolerance"
    return f", beyond the {tol} tolerance (accepted with --accept-conditioning)"


def _summary_table(run, title, best=None):
    """One row per pass, narrow enough for 80 columns (the report has every metric); the best
    pass is marked ``*``."""
    from rich import box
    from rich.table import Table

    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 1, 0, 0),
              caption="errors (%): PGA, RMS, in-band RMS; disp: displacement peak\n"
                      ">band: out-of-band RMS error (mg); * the best pass",
              caption_justify="left")
    staged = run.staging is not None
    for col in ("#", "level") if staged else ("#",):
        t.add_column(col, justify="right", no_wrap=True)
    psd = not staged  # a staged run shows its level instead (the report has the PSD)
    for col in ("PGA", "RMS", "corr.", "in-band", ">band mg") + ("PSD g²/Hz",) * psd + (
            "TRS/RRS", "disp"):
        t.add_column(col, justify="right", no_wrap=True)
    for it in run.completed:
        m, b = it.metrics, it.metrics.bands
        oob = f"{1e3 * b.out_of_band_error / G:.2f}{'' if b.out_of_band_passed else ' FAIL'}"
        mark = "*" if best is not None and it.index == best else ""
        level = (f"{100 * it.level:g}%",) if staged else ()
        t.add_row(f"{it.index}{mark}", *level, _pct(m.peak_error), _pct(m.rms_error),
                  f"{100 * m.correlation:.4f}%", _pct(b.inband_rms_error), oob,
                  *(f"{m.psd_deviation:.1e}",) * psd, f"{m.trs_rrs_min:.2f}–{m.trs_rrs_max:.2f}",
                  _pct(m.displacement_peak_error or 0.0))
    return t


class stage_labeller:  # noqa: N801  (used as a function)
    """What the progress bar names while frames play: the pretest's, then each pass's.

    The pretest and the passes report their frames through one ``on_frame(i, n)``; a new
    sequence starts at frame 0. ``done`` lists the passes completed so far; a resumed run
    (``first`` None) does not know its pass numbers here and says "pass".
    """

    def __init__(self, pretest: bool, done: list, first: int | None = 1):
        self.pretest, self.done, self.first, self.sequences = pretest, done, first, 0

    def __call__(self, i: int, n: int) -> str:
        if i == 0:
            self.sequences += 1
        if self.pretest and self.sequences <= 1 and not self.done:
            return "pretest (white noise)"
        return "pass" if self.first is None else f"pass {self.first + len(self.done)}"


def _rehearsal(twin_run, run, twin_output) -> dict:
    from ..chain.rehearse import rehearsal_record

    return {**rehearsal_record(twin_run, twin_output),
            "first_pass_inband": run.completed[0].metrics.bands.inband_rms_error}


def register(app: typer.Typer) -> None:
    @app.command()
    def iterate(ctx: typer.Context,
                record: str = typer.Option(defaults.RECORD, "--record",
                                           help="Record name (see `shaketest records list`) "
                                                "or a record file (AT2, COSMOS, K-NET, "
                                                "text/CSV)."),
                units: str = typer.Option(None, "--units", help="Acceleration units of a "
                                          "record file that does not state them: g, m/s^2, "
                                          "cm/s^2."),
                dt: float = dt_option("Sample interval, s, of a one-column record "
                                           "file."),
                pga: float = typer.Option(defaults.PGA_G, "--pga",
                                          help="Target peak acceleration, g."),
                band: tuple[float, float] = typer.Option(defaults.BAND_HZ, "--band",
                                                         help="Pass band LO HI, Hz."),
                fit_stroke: bool = typer.Option(defaults.FIT_STROKE,
                                                "--fit-stroke/--no-fit-stroke",
                                                help="Raise the high-pass corner to fit the "
                                                     "stroke (default) or refuse."),
                accept_conditioning: bool = typer.Option(
                    False, "--accept-conditioning", help="Play the record even if fitting the "
                    "stroke changes its response spectrum by more than "
                    f"{100 * defaults.CONDITIONING_SPECTRUM_TOLERANCE:g} % (its TRS is then "
                    "also judged against the record as given)."),
                controller: str = CONTROLLER, plant: str = PLANT, table: str = TABLE,
                allow_undesigned: bool = ALLOW_UNDESIGNED,
                backend: str = BACKEND,
                seed: int = SEED,
                iterations: int = typer.Option(defaults.ITERATIONS, "--iterations",
                                               help="Most passes (at each level with "
                                                    "--levels)."),
                levels: str = typer.Option(None, "--levels", metavar="A%,B%,...",
                                           help="Staged levels, rising, e.g. 25%,50%,100%: "
                                                "the passes at each level, the next level's "
                                                "first drive predicted from the ones below "
                                                "(docs/theory.md §9)."),
                final: bool = typer.Option(False, "--final", help="With --levels ending at "
                                           "100%: play the 100 % level once, after the "
                                           "staged levels."),
                until: float = typer.Option(None, "--until", metavar="TOL",
                                            help="Stop once the in-band RMS error is at most "
                                                 "TOL %."),
                stop_on_stall: bool = typer.Option(defaults.STOP_ON_STALL,
                                                   "--stop-on-stall/--no-stop-on-stall",
                                                   help="Stop (with a warning) when a pass no "
                                                        "longer improves the in-band error."),
                frame: float = typer.Option(defaults.FRAME_S, "--frame", help="Frame length, s."),
                beta: float = typer.Option(defaults.BETA, "--beta", help="Drive-correction gain."),
                online: bool = typer.Option(defaults.ONLINE_UPDATE,
                                            "--online-update/--no-online-update",
                                            help="Re-identify H⁻¹ after every frame."),
                correction: str = typer.Option(
                    defaults.ONLINE_CORRECTION, "--online-correction",
                    metavar="|".join(defaults.ONLINE_CORRECTION_MODES),
                    help="Correct the drive still to play from the frames just measured "
                         "(docs/theory.md §6.2): auto = on for a yielding specimen."),
                inverse: Path = typer.Option(None, "--inverse",
                                             help="Inverse or impedance artifact to start "
                                                  "from (default: run the pretest chain); on "
                                                  "a multi-axis plant an earlier iterate run "
                                                  "or impedance."),
                output: Path = typer.Option(Path("run.h5"), "--output", "-o"),
                resume: Path = typer.Option(None, "--resume",
                                            help="Continue this interrupted run."),
                components: str = typer.Option(None, "--components", help="Multi-axis "
                                               "plant: record per axis, e.g. "
                                               "x=elcentro-270,y=elcentro."),
                axes: str = typer.Option(None, "--axes", help="Multi-axis plant: drive only "
                                         "these axes (e.g. x), zero reference on the others."),
                specimen: bool = typer.Option(False, "--specimen", help="Multi-axis plant: "
                                              "put the preset's rotated 2-DOF specimen on."),
                accept: list[str] = ACCEPT,
                measure_floor: bool = typer.Option(
                    False, "--measure-floor", help="After the passes, play the best pass's "
                    "drive once more with new sensor noise to measure the noise floor."),
                rehearse: bool = typer.Option(False, "--rehearse", help="With --table: run "
                                              "the test on the table's twin first, then "
                                              "start the table from the twin's drive "
                                              "(the twin's run in OUTPUT.twin.h5)."),
                live_page: bool = LIVE, live_terminal: bool = LIVE_TERMINAL,
                live_port: int = LIVE_PORT,
                overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Reproduce a record on the table: pretest → identify → invert → iterate (Steps 1–8)."""
        from ..chain.earthquake import EarthquakeTest, run_earthquake_test
        from ..chain.iterate import IterateConfig
        from ..chain.levels import parse_levels
        from ..plant.multiaxis_preset import is_multiaxis
        from ..signals.criteria import parse_accept
        from .output import console, err_console, print_json

        accepted = parse_accept(accept)
        staging = parse_levels(levels, final)
        refuse_not_designed(plant, controller, allow_undesigned)

        target = resume if resume is not None else output
        checked_output(target, inputs={"--record": record, "--inverse": inverse,
                                       "--plant": plant, "--table": table},
                       overwrite=overwrite,
                       resume=resume is not None)
        multiaxis = is_multiaxis(plant)
        cfg = IterateConfig(iterations=iterations, frame_seconds=frame, beta=beta,
                            online_update=online and not multiaxis, band=tuple(band),
                            online_correction=correction,
                            until=None if until is None else until / 100,
                            stop_on_stall=stop_on_stall)
        if multiaxis:
            from .iterate_mimo import iterate_mimo

            return iterate_mimo(record=record, components=components, axes=axes,
                                specimen=specimen, pga=pga, band=tuple(band),
                                fit_stroke=fit_stroke, controller=controller, plant=plant,
                                backend=backend, seed=seed, config=cfg, output=output,
                                resume=resume, inverse=inverse,
                                unsupported={"--units": units, "--dt": dt,
                                             "--accept-conditioning": accept_conditioning,
                                             "--accept": accept,
                                             "--measure-floor": measure_floor,
                                             "--levels": levels,
                                             "--live": live_page or live_terminal,
                                             # the MIMO chain keeps the pretest's
                                             # inverse (docs/multiaxis-chain.md §2)
                                             "--online-update": online and given(ctx,
                                                                                 "online")},
                                json_out=json_out)
        if components or axes or specimen:
            from ..errors import InputError

            raise InputError(f"--components, --axes and --specimen need a multi-axis plant "
                             f"(biaxial, 3dof, ...), not {plant}")
        if staging is not None and (rehearse or measure_floor):
            from ..errors import InputError

            raise InputError("--levels cannot be combined with --rehearse or --measure-floor "
                             "(yet); run the staged test without them")
        if rehearse and (table is None or resume is not None):
            from ..errors import InputError

            raise InputError("--rehearse needs --table TABLE.toml (the twin) and cannot "
                             "--resume")
        twin_output = target.with_name(f"{target.stem}.twin{target.suffix}")
        if rehearse:
            checked_output(twin_output, overwrite=overwrite)
        test = EarthquakeTest(record=record, pga_g=pga, fit_stroke=fit_stroke,
                              controller=controller, plant=plant, backend=backend, seed=seed,
                              config=cfg, inverse=None if inverse is None else str(inverse),
                              units=units, dt=dt, accept_conditioning=accept_conditioning,
                              acceptance=accepted, measure_floor=measure_floor,
                              levels=staging)
        if iterations > defaults.MANY_PASSES:
            err_console.print(f"warning: --iterations {iterations}: every pass plays the whole "
                              f"record on the table and is stored in {target}; "
                              + ("passes stop once they no longer improve"
                                 if stop_on_stall else "--no-stop-on-stall plays them all"),
                              highlight=False)
        live = err_console if json_out else console

        def on_iteration(run):
            last = run.completed[-1]
            m = last.metrics
            of = (f" at {100 * last.level:g} %" if run.staging is not None
                  else f"/{iterations}")
            live.print(f"pass {last.index}{of}: error peak "
                       f"{_pct(m.peak_error)}, RMS {_pct(m.rms_error)}, in-band "
                       f"{_pct(m.bands.inband_rms_error)}; corr. "
                       f"{100 * m.correlation:.4f}%", highlight=False)

        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        done: list = []
        stage = stage_labeller(pretest=inverse is None and resume is None, done=done,
                               first=None if resume is not None else 1)
        with Progress(TextColumn("{task.description}"), BarColumn(),
                      TextColumn("{task.fields[frames]}"), TimeElapsedColumn(),
                      console=err_console, transient=True,
                      disable=json_out or live_terminal or not err_console.is_terminal
                      ) as progress, live_option(target, "iterate", live_page, live_terminal,
                                                 live_port):
            task = progress.add_task(stage(-1, 0), total=None, frames="")

            def on_frame(i, n, _resp):
                progress.update(task, total=n, completed=i + 1, description=stage(i, n),
                                frames=f"{i + 1}/{n} frames")

            def on_pass(run):
                done.append(run.completed[-1].index)
                progress.reset(task, frames="")
                on_iteration(run)

            if rehearse:
                from ..chain.rehearse import run_rehearsed_test

                twin_run, run = run_rehearsed_test(test, table, target, twin_output,
                                                   on_iteration=on_pass, on_frame=on_frame)
            else:
                run = run_earthquake_test(test, target, resume=resume is not None,
                                          on_iteration=on_pass, on_frame=on_frame)
        from ..chain.iterate_artifact import verdict_attrs

        judged = verdict_attrs(run)
        verdict, best = judged["verdict"], judged["best_pass"]
        final = run.completed[-1].metrics
        stop = run.stop_reason or ""
        if stop.startswith("stalled"):
            err_console.print(f"[bold yellow]warning: {stop}[/]", highlight=False)
        for w in verdict["warnings"]:
            err_console.print(f"[bold yellow]warning: {w}[/]", highlight=False)
        if json_out:
            print_json({"artifact": str(target), "record": record, "pga_g": pga,
                        "controller": controller, "plant": plant,
                        "iterations": [dict(it.metrics.as_dict(), iteration=it.index,
                                            **({"level": it.level} if run.staging else {}))
                                       for it in run.completed],
                        "final": final.as_dict(), "best_pass": best,
                        "best": next(it for it in run.completed
                                     if it.index == best).metrics.as_dict(),
                        "stop_reason": stop, "passed": verdict["passed"], "verdict": verdict,
                        "acceptance": judged["acceptance"],
                        "noise_floor_measured": judged.get("noise_floor_measured"),
                        "conditioning": run.reference.meta.get("conditioning", {}),
                        **({"rehearsal": _rehearsal(twin_run, run, twin_output)}
                           if rehearse else {})})
            return
        cond = run.reference.meta.get("conditioning", {})
        if cond:
            raised = " (raised to fit the table)" if cond["corner_raised"] else ""
            console.print(f"reference: {cond['band_hz'][0]:.3g}–{cond['band_hz'][1]:.3g} Hz"
                          f"{raised}, PGA {cond['pga_g']:.3f} g, PGV {cond['pgv_m_per_s']:.3f} "
                          f"m/s, PGD {cond['pgd_mm']:.1f} mm, response spectrum 1–20 Hz "
                          f"changed by {100 * cond['spectrum_change_fraction']:.1f} %"
                          + _judged(cond.get("judgement")))
        console.print(_summary_table(run, f"{record} at {pga:g} g — {controller} on {plant}",
                                     best))
        from ..signals.criteria import judge, resolve_spec

        if final.trs_given is not None:  # judged as the verdict judges it: under the spec
            from ..signals.spectrum_judge import bounds, extremes_comply, tolerance_of_spec

            tol = tolerance_of_spec(resolve_spec(judged["acceptance"]))
            lo, hi = bounds(tol)
            console.print(f"TRS against the record as given: {final.trs_given[0]:.2f}–"
                          f"{final.trs_given[1]:.2f} (accepted {lo:.2f}–{hi:.2f}): "
                          + ("PASS" if extremes_comply(*final.trs_given, tol)
                             else "[bold red]FAIL[/]"), highlight=False)

        v = judge(next(it for it in run.completed if it.index == best).metrics.as_dict(),
                  judged["acceptance"], run.noise_context, best,
                  (run.measured_floor or {}).get("floors"))
        console.print(verdict_table(v, f"verdict of the best pass ({best})"))
        colour = "green" if v.passed else "bold red"
        console.print(f"[{colour}]{v.line()}[/]", highlight=False)
        if stop and not stop.startswith("done"):
            console.print(stop, highlight=False)
        if rehearse:
            r = _rehearsal(twin_run, run, twin_output)
            console.print(f"rehearsed on the twin ({r['twin_artifact']}): first pass in-band "
                          f"predicted {_pct(r['predicted_inband'])}, on the table "
                          f"{_pct(r['first_pass_inband'])}", highlight=False)
        console.print(f"artifact: {target}")
