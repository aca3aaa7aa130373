"""`shaketest friction identify`: measure the table's LuGre friction parameters.

Procedure and equations: docs/friction-identification.md.
"""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults
from ..control import registry
from .common import (
    BACKEND,
    JSON,
    OVERWRITE,
    PLANT,
    SEED,
    TABLE,
    checked_output,
    controller_option,
    frame_progress,
)

#: PID by default: it needs no friction model, so it runs on a table nobody has identified yet
ID_CONTROLLER = controller_option(defaults.FRICTION_CONTROLLER, "Inner loop during the "
                                  f"test: {registry.choices_text()} (default pid: needs no "
                                  "friction model).")


def _config(levels: int, v_min: float, v_max: float | None, amplitude_um: float):
    from ..friction.drives import FrictionTestConfig

    return FrictionTestConfig(levels=levels, v_min=v_min, v_max=v_max,
                              presliding_amplitude=amplitude_um * 1e-6)


def _print_result(result, output: Path) -> None:
    from rich.table import Table

    from ..friction.artifact import summary, toml_block
    from .output import console

    s = summary(result)
    t = Table(title=f"friction identified — {s['backend']}")
    for col in ("parameter", "value", "± 1σ", "units"):
        t.add_column(col, justify="left" if col == "parameter" else "right")
    for key, units in s["units"].items():
        t.add_row(key, f"{s['model'][key]:.5g}", f"{s['errors'][key]:.2g}", units)
    console.print(t)
    console.print(f"{s['windows']} constant-velocity windows, Stribeck fit RMS residual "
                  f"{s['stribeck_rms_n']:.3g} N, force offset {s['offset_n']:+.3g} N; "
                  f"{s['duration_s']:.0f} s of table time; force = {s['force_source']}",
                  highlight=False)
    if s["note"]:
        console.print(f"note: {s['note']}", highlight=False)
    print("\n# paste into a plant file (e.g. one with base = \"lab\"):")
    print(toml_block(result))
    console.print(f"\nartifact: {output}", highlight=False)


def register(app: typer.Typer) -> None:
    friction_app = typer.Typer(help="Friction: identify the table's LuGre parameters.",
                               no_args_is_help=True)

    @friction_app.command("identify")
    def identify(plant: str = PLANT, table: str = TABLE,
                 backend: str = BACKEND, controller: str = ID_CONTROLLER,
                 seed: int = SEED,
                 output: Path = typer.Option(Path("friction.h5"), "--output", "-o",
                                             help="HDF5 friction artifact to write."),
                 levels: int = typer.Option(defaults.FRICTION_LEVELS, "--levels",
                                            help="Velocity levels, 10–20."),
                 v_min: float = typer.Option(defaults.FRICTION_V_MIN, "--v-min",
                                             help="Lowest velocity, m/s."),
                 v_max: float | None = typer.Option(None, "--v-max", help="Highest velocity, "
                                                    "m/s (default 0.8 × the table's limit)."),
                 amplitude_um: float = typer.Option(defaults.FRICTION_PRESLIDING_AMPLITUDE_UM,
                                                    "--presliding-amplitude",
                                                    help="Pre-sliding sine amplitude, µm."),
                 piston_area: float | None = typer.Option(
                     None, "--piston-area", help="A_p, m², for a table whose force comes from "
                     "its load pressure (the simulator knows its own)."),
                 overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Stribeck runs and pre-sliding sines; fit F_c, F_s, v_s, σ2, σ0, σ1; print the TOML."""
        from ..artifacts import write_artifact
        from ..backends import make_backend
        from ..friction.artifact import friction_artifact, summary
        from ..friction.identify import identify_friction
        from .output import print_json

        checked_output(output, inputs={"--plant": plant, "--table": table}, overwrite=overwrite)
        config = _config(levels, v_min, v_max, amplitude_um)
        table = make_backend(backend, plant=plant, controller=controller, seed=seed,
                             single_axis=True)
        with table, frame_progress("friction identification", not json_out) as on_frame:
            result = identify_friction(table, config, piston_area, on_frame)
        params = {"backend": backend, "plant": plant, "controller": controller, "seed": seed}
        write_artifact(output, friction_artifact(result, params, backend))
        if json_out:
            print_json({"artifact": str(output), **summary(result)})
            return
        _print_result(result, output)

    app.add_typer(friction_app, name="friction")
