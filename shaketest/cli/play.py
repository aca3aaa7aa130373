"""`shaketest play`: play a prepared drive (CSV, drive or iterate artifact) after its check."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import (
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
    frame_progress,
    live_option,
    one_axis_table,
    refuse_not_designed,
)


def register(app: typer.Typer) -> None:
    @app.command()
    def play(file: Path = typer.Argument(..., help="Drive: CSV (time_s,displacement_m or one "
                                         "column) or a drive / iterate artifact."),
             units: str = typer.Option(None, "--units",
                                       help="Displacement unit of a CSV that states none: "
                                       "m, mm or cm."),
             rate: float = typer.Option(None, "--rate",
                                        help="Sample rate, Hz, of a CSV without a time column."),
             backend: str = BACKEND, plant: str = PLANT, table: str = TABLE,
             controller: str = CONTROLLER, allow_undesigned: bool = ALLOW_UNDESIGNED,
             seed: int = SEED, axis: str = AXIS,
             output: Path = typer.Option(Path("play.h5"), "--output", "-o",
                                         help="HDF5 artifact to write."),
             live_page: bool = LIVE, live_terminal: bool = LIVE_TERMINAL,
             live_port: int = LIVE_PORT,
             overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Play a prepared drive after checking it against the table's limits
        (docs/limit-check.md); a drive over them is refused and nothing moves."""
        from ..artifacts import write_artifact
        from ..chain.play import load_drive
        from ..chain.play import play as play_prepared
        from .output import console, print_json

        refuse_not_designed(plant, controller, allow_undesigned)
        checked_output(output, inputs={"FILE": file, "--plant": plant, "--table": table},
                       overwrite=overwrite)
        prepared = load_drive(file, units, rate)
        params = {"file": str(file), "units": units, "rate_hz": rate, "backend": backend,
                  "plant": plant, "controller": controller, "seed": seed}
        table = one_axis_table(backend, plant, controller, seed, axis, params)
        with live_option(output, "play", live_page, live_terminal, live_port), \
                frame_progress(f"play {file.name}", not (json_out or live_terminal)) as on_frame:
            art, error = play_prepared(prepared, table, params, on_frame, output)
        write_artifact(output, art)
        if error is not None:
            from ..chain.stopped import stop_error

            raise stop_error(error, output)
        drive = prepared.drive
        summary = {"artifact": str(output), "backend": table.info.name, "fs_hz": drive.fs,
                   "samples": drive.npts, "duration_s": drive.duration,
                   "drive_peak_mm": float(abs(drive.data).max() * 1e3)}
        if "cross_axis" in art.attrs:
            summary["cross_axis"] = art.attrs["cross_axis"]
        if json_out:
            print_json(summary)
            return
        console.print(f"played {drive.npts} samples ({drive.duration:.3f} s at {drive.fs:g} Hz, "
                      f"peak {summary['drive_peak_mm']:.3f} mm) on {table.info.name}")
        from ..chain.cross_axis import coupling_lines

        for line in coupling_lines(summary.get("cross_axis")):
            console.print(line, highlight=False)
        console.print(f"artifact: {output}")
