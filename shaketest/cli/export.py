"""`shaketest export`: the drive of a run, for a commercial controller (RPC III, CSV, MAT)."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults
from .common import JSON, OVERWRITE, checked_output


def register(app: typer.Typer) -> None:
    @app.command("export")
    def export(
        run: Path = typer.Argument(..., help="An iterate or iterate-mimo artifact (or a drive "
                                   "artifact, or the drive a sine, sweep, beat or play "
                                   "played: on a multi-axis table one column per DOF)."),
        fmt: str = typer.Option(..., "--format", help="rpc3 (MTS RPC III), csv or mat."),
        output: Path = typer.Option(..., "--output", "-o", help="File to write."),
        pass_index: int | None = typer.Option(None, "--pass", min=1, help="Pass to export "
                                              "(default: the run's best pass, else the last "
                                              "complete one)."),
        units: str = typer.Option(defaults.EXPORT_UNITS, "--units",
                                  help="Drive units in the file: m or mm."),
        overwrite: bool = OVERWRITE,
        json_out: bool = JSON,
    ):
        """Write the drive of the best (or a chosen) pass with its units, rate and provenance."""
        from ..chain.export import export_drive
        from .output import console, print_json

        checked_output(output, inputs={"RUN": run}, overwrite=overwrite)
        done = export_drive(run, fmt, output, pass_index, units)
        if json_out:
            print_json(done.as_dict())
            return
        which = f"pass {done.pass_index}" if done.pass_index else "drive"
        per_channel = zip(done.channels, done.peaks, done.channel_units, strict=True)
        peaks = ", ".join(f"{n} {p:.4g} {u}" for n, p, u in per_channel)
        console.print(f"{which} of {run}: {done.npts} samples at {done.fs:g} Hz, peak "
                      f"{peaks if len(done.channels) > 1 else f'{done.peak:.4g} {done.units}'}"
                      f" -> {done.path} ({done.format})")
