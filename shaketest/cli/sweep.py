"""`shaketest sweep` (closed-loop sine sweep, resonance search) and `shaketest beat` (sine-beat)."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults as D
from .common import (
    ACCEPT,
    ALLOW_UNDESIGNED,
    AXIS,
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
    default_level_fitted,
    frame_progress,
    judged,
    live_option,
    one_axis_table,
    refuse_not_designed,
)

SPECIMEN = typer.Option(None, "--specimen-channel",
                        help="Measured specimen acceleration channel (default: the "
                             "simulator's specimen_acceleration when the plant has one).")


def register(app: typer.Typer) -> None:
    @app.command()
    def sweep(ctx: typer.Context,
              f_start: float = typer.Option(D.SWEEP_FROM_HZ, "--from",
                                            help="Start frequency, Hz."),
              f_stop: float = typer.Option(D.SWEEP_TO_HZ, "--to", help="End frequency, Hz."),
              rate: float = typer.Option(D.SWEEP_RATE_OCT_PER_MIN, "--rate",
                                         help="Sweep rate, octaves/minute."),
              amplitude: float = typer.Option(D.SWEEP_AMPLITUDE_G, "--amplitude",
                                              help="Table acceleration amplitude, g (not "
                                                   f"given: {D.SWEEP_AMPLITUDE_G:g}, lowered "
                                                   "to what the table and its specimen can "
                                                   "take)."),
              specimen_channel: str = SPECIMEN, controller: str = CONTROLLER,
              plant: str = PLANT, table: str = TABLE, backend: str = BACKEND, seed: int = SEED,
              axis: str = AXIS, allow_undesigned: bool = ALLOW_UNDESIGNED,
              output: Path = typer.Option(Path("sweep.h5"), "--output", "-o",
                                          help="HDF5 artifact to write."),
              accept: list[str] = ACCEPT,
              live_page: bool = LIVE, live_terminal: bool = LIVE_TERMINAL,
              live_port: int = LIVE_PORT,
              overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Closed-loop log sine sweep: amplitude held per cycle, distortion, resonances."""
        from ..signals.criteria import judge_sweep
        from ..signals.units import G
        from ..sinetests.sweep import SweepSpec, fitted_spec
        from ..sinetests.sweep_result import sweep_stage
        from .output import console, print_json

        acceptance = judged(plant, accept)  # a bad threshold is refused before playing
        refuse_not_designed(plant, controller, allow_undesigned)
        checked_output(output, inputs={"--plant": plant, "--table": table}, overwrite=overwrite)
        spec = SweepSpec(f_start, f_stop, rate, amplitude * G)
        params = {"f_start_hz": f_start, "f_stop_hz": f_stop, "rate_oct_per_min": rate,
                  "amplitude_g": amplitude, "specimen_channel": specimen_channel,
                  "controller": controller, "plant": plant, "backend": backend, "seed": seed}
        table = one_axis_table(backend, plant, controller, seed, axis, params)
        with live_option(output, "sweep", live_page, live_terminal, live_port), table, \
                frame_progress(f"sweep {f_start:g}-{f_stop:g} Hz",
                               not (json_out or live_terminal)) as on_frame:
            spec = default_level_fitted(ctx, spec, fitted_spec, table.info, params)
            amplitude = params["amplitude_g"]
            result = sweep_stage(table, spec, params, output,
                                 specimen_channel=specimen_channel, on_frame=on_frame)
        summary = result.summary()
        verdict = judge_sweep(summary, acceptance)
        if json_out:
            print_json({**summary, "artifact": str(output), "backend": table.info.name,
                        "passed": verdict.passed, "verdict": verdict.as_dict()})
            return
        m = result.metrics()
        console.print(f"sweep {f_start:g}-{f_stop:g} Hz at {rate:g} oct/min, {amplitude:g} g "
                      f"— {table.info.name}: {m['cycles']} cycles, {m['duration_s']:.1f} s")
        out = m["amplitude_error_max_pct"]
        console.print(f"amplitude error: max {out:.2f} % outside resonances, "
                      f"{m['amplitude_error_max_all_pct']:.2f} % overall (RMS "
                      f"{m['amplitude_error_rms_pct']:.2f} %)" if out is not None else
                      f"amplitude error: max {m['amplitude_error_max_all_pct']:.2f} %")
        console.print(f"harmonic distortion (2-5): median {m['thd_median_pct']:.2f} %, "
                      f"max {m['thd_max_pct']:.2f} %")
        from ..chain.cross_axis import coupling_lines

        for line in coupling_lines(result.cross_axis):
            row = result.cross_axis["axes"][line.split(" ", 1)[0]]
            most = row.get("cycle_fundamental_ratio_max")
            console.print(line + ("" if most is None else
                                  f"; per cycle at most {100 * most:.3g} % (at "
                                  f"{row['cycle_fundamental_ratio_max_hz']:.3g} Hz)"),
                          highlight=False)
        colour = "green" if verdict.passed else "bold red"
        console.print(f"[{colour}]{verdict.line()}[/]", highlight=False)
        from rich.table import Table

        t = Table(title="per third of an octave")
        for col in ("frequency", "amplitude error", "THD (2-5)", "|T| tracked"):
            t.add_column(col, justify="right")
        for row in result.octave_rows():
            tr = row.get("transmissibility")
            t.add_row(f"{row['frequency_hz']:.2f} Hz", f"{row['amplitude_error_pct']:+.2f} %",
                      f"{row['thd_pct']:.2f} %", "—" if tr is None else f"{tr:.2f}")
        console.print(t)
        if result.specimen_channel is None:
            console.print("no specimen channel: no resonance search (--specimen-channel)")
        for r in result.resonances:
            hp = ("" if r.damping_half_power is None
                  else f", half-power {100 * r.damping_half_power:.2f} %")
            console.print(f"resonance {r.frequency_hz:.3f} Hz, damping {100 * r.damping_ratio:.2f} "
                          f"%{hp}, amplification {r.amplification:.2f} "
                          f"(tracked peak {r.peak_amplification:.2f} at "
                          f"{r.peak_frequency_hz:.3f} Hz)")
        if result.specimen_channel is not None and not result.resonances:
            console.print(f"no resonance in {result.specimen_channel}")
        console.print(f"artifact: {output}")

    @app.command()
    def beat(freq: float = typer.Option(..., "--freq", help="Beat frequency, Hz."),
             cycles: int = typer.Option(D.BEAT_CYCLES, "--cycles", help="Cycles per beat."),
             beats: int = typer.Option(D.BEAT_COUNT, "--beats", help="Number of beats."),
             amplitude: float = typer.Option(..., "--amplitude",
                                             help="Peak of the beat envelope, g."),
             pause: float = typer.Option(D.BEAT_PAUSE_S, "--pause",
                                         help="Pause after each beat, s."),
             specimen_channel: str = SPECIMEN, controller: str = CONTROLLER,
             plant: str = PLANT, table: str = TABLE, backend: str = BACKEND, seed: int = SEED,
             axis: str = AXIS, allow_undesigned: bool = ALLOW_UNDESIGNED,
             output: Path = typer.Option(Path("beat.h5"), "--output", "-o",
                                         help="HDF5 artifact to write."),
             live_page: bool = LIVE, live_terminal: bool = LIVE_TERMINAL,
             live_port: int = LIVE_PORT,
             overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Sine-beat test (IEEE 693): beats of a sine under a half-sine envelope."""
        from ..signals.units import G
        from ..sinetests.beat import BeatSpec, beat_stage
        from .output import console, print_json

        refuse_not_designed(plant, controller, allow_undesigned)
        checked_output(output, inputs={"--plant": plant, "--table": table}, overwrite=overwrite)
        spec = BeatSpec(freq, amplitude * G, cycles, beats, pause)
        params = {"freq_hz": freq, "cycles": cycles, "beats": beats, "amplitude_g": amplitude,
                  "pause_s": pause, "specimen_channel": specimen_channel,
                  "controller": controller, "plant": plant, "backend": backend, "seed": seed}
        table = one_axis_table(backend, plant, controller, seed, axis, params)
        with live_option(output, "beat", live_page, live_terminal, live_port), table, \
                frame_progress(f"beat {freq:g} Hz", not (json_out or live_terminal)) as on_frame:
            result = beat_stage(table, spec, params, output, specimen_channel, on_frame)
        m = result.metrics()
        if json_out:
            print_json({**m, "artifact": str(output), "backend": table.info.name,
                        **({} if result.cross_axis is None
                           else {"cross_axis": result.cross_axis})})
            return
        from rich.table import Table

        t = Table(title=f"sine-beat {freq:g} Hz, {cycles} cycles × {beats}, {amplitude:g} g "
                        f"— {table.info.name}")
        for col in ("beat", "command peak", "peak", "peak error", "fitted amplitude",
                    "specimen peak"):
            t.add_column(col, justify="right")
        for b in m["beats"]:
            sp = b.get("specimen_peak_g")
            t.add_row(str(b["beat"]), f"{b['command_peak_g']:.4f} g", f"{b['peak_g']:.4f} g",
                      f"{b['peak_error_pct']:+.2f} %",
                      f"{b['amplitude_g']:.4f} g ({b['amplitude_error_pct']:+.2f} %)",
                      "—" if sp is None else f"{sp:.4f} g")
        console.print(t)
        from ..chain.cross_axis import coupling_lines

        for line in coupling_lines(result.cross_axis):
            console.print(line, highlight=False)
        console.print(f"artifact: {output}")
