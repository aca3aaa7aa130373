"""`shaketest plant show`: a preset's parameters and derived quantities."""

from __future__ import annotations

import typer

from .. import defaults


def register(app: typer.Typer) -> None:
    plant_app = typer.Typer(help="Plant presets: show parameters and derived quantities.",
                            no_args_is_help=True)

    @plant_app.command("show")
    def show(preset: str = typer.Argument(defaults.PLANT, help="Preset name (paper, linear, "
                                          "lab) or path to a TOML file."),
             json_out: bool = typer.Option(False, "--json", help="Print JSON instead.")):
        """Print k1..k6, oil-column frequency and damping, max velocity and stall force."""
        from ..plant.presets import load_preset
        from ..plant.shear_building import specimen_table
        from .output import console, print_json

        plant = load_preset(preset)
        rows = {**plant.derived_table(), **specimen_table(plant)}
        if json_out:
            print_json({"preset": plant.name, "derived": {k: v for k, (v, _) in rows.items()}})
            return
        from rich.table import Table

        t = Table(title=f"plant preset '{plant.name}'")
        t.add_column("quantity")
        t.add_column("value", justify="right")
        t.add_column("units")
        for key, (value, units) in rows.items():
            t.add_row(key, f"{value:.4g}", units)
        console.print(t)

    app.add_typer(plant_app, name="plant")
