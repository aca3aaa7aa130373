"""`shaketest sine`: steady-state sine test and its waveform distortion."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults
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


def register(app: typer.Typer) -> None:
    @app.command()
    def sine(ctx: typer.Context,
             freq: float = typer.Option(defaults.SINE_FREQ_HZ, "--freq", help="Frequency, Hz."),
             amplitude: float = typer.Option(defaults.SINE_AMPLITUDE_G, "--amplitude",
                                             help="Table acceleration amplitude, g (not "
                                                  "given: the default, lowered to what the "
                                                  "table and its specimen can take)."),
             controller: str = CONTROLLER, plant: str = PLANT, table: str = TABLE,
             axis: str = AXIS, allow_undesigned: bool = ALLOW_UNDESIGNED,
             backend: str = BACKEND,
             seed: int = SEED,
             output: Path = typer.Option(Path("sine.h5"), "--output", "-o",
                                         help="HDF5 artifact to write."),
             accept: list[str] = ACCEPT,
             live_page: bool = LIVE, live_terminal: bool = LIVE_TERMINAL,
             live_port: int = LIVE_PORT,
             overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Sine test: acceleration and displacement distortion at steady state (paper Fig. 7/9)."""
        from ..chain.sine import SineSpec, fitted_spec, sine_stage
        from ..signals.criteria import judge_sine
        from ..signals.units import G
        from .output import console, print_json

        refuse_not_designed(plant, controller, allow_undesigned)
        checked_output(output, inputs={"--plant": plant, "--table": table}, overwrite=overwrite)
        spec = SineSpec(freq=freq, amplitude=amplitude * G)
        acceptance = judged(plant, accept)  # a bad threshold is refused before playing
        params = {"freq_hz": freq, "amplitude_g": amplitude, "controller": controller,
                  "plant": plant, "backend": backend, "seed": seed}
        table = one_axis_table(backend, plant, controller, seed, axis, params)
        with live_option(output, "sine", live_page, live_terminal, live_port), table, \
                frame_progress(f"sine {freq:g} Hz", not (json_out or live_terminal)) as on_frame:
            spec = default_level_fitted(ctx, spec, fitted_spec, table.info, params)
            amplitude = params["amplitude_g"]
            result = sine_stage(table, spec, params, output, on_frame)
        m = result.metrics()
        verdict = judge_sine(m, acceptance)
        if json_out:
            print_json({"artifact": str(output), "backend": table.info.name, **m,
                        "passed": verdict.passed, "verdict": verdict.as_dict(),
                        **({} if result.cross_axis is None
                           else {"cross_axis": result.cross_axis})})
            return
        from rich.table import Table

        t = Table(title=f"sine {freq:g} Hz, {amplitude:g} g — {table.info.name}")
        t.add_column("quantity")
        t.add_column("value", justify="right")
        rows = [("acceleration distortion, THD re fundamental",
                 f"{m['acc_thd_fundamental_pct']:.2f} %"),
                ("acceleration distortion, re total RMS", f"{m['acc_thd_total_pct']:.2f} %"),
                ("acceleration peak relative error", f"{m['acc_peak_error_pct']:+.2f} %"),
                ("acceleration fundamental / peak", f"{m['acc_fundamental_g']:.4f} g / "
                                                    f"{m['acc_peak_g']:.4f} g"),
                ("displacement distortion, THD re fundamental",
                 f"{m['disp_thd_fundamental_pct']:.2f} %"),
                ("displacement distortion, re total RMS", f"{m['disp_thd_total_pct']:.2f} %"),
                ("displacement fundamental", f"{m['disp_fundamental_mm']:.3f} mm")]
        for row in rows:
            t.add_row(*row)
        console.print(t)
        from ..chain.cross_axis import coupling_lines

        for line in coupling_lines(result.cross_axis):
            console.print(line, highlight=False)
        colour = "green" if verdict.passed else "bold red"
        console.print(f"[{colour}]{verdict.line()}[/]", highlight=False)
        console.print(f"artifact: {output}")
