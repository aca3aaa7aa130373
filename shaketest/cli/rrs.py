"""`shaketest rrs` (required response spectra) and `shaketest synthesize` (matching motions)."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import defaults as D
from .common import JSON, OVERWRITE, checked_output, seed_option


def register(app: typer.Typer) -> None:
    rrs_app = typer.Typer(help="Required response spectra: from a standard (AC156, IEEE 693), "
                          "or check a file.",
                          invoke_without_command=True)

    @rrs_app.callback()
    def rrs_root(
        ctx: typer.Context,
        source: Path | None = typer.Option(None, "--from", help="Read and check an RRS file "
                                           "(frequency [Hz], psa [g], '# damping:' line)."),
        output: Path | None = typer.Option(None, "--output", help="Write the checked RRS "
                                           "here (with --from)."),
        overwrite: bool = OVERWRITE,
        json_out: bool = JSON,
    ):
        """Required response spectra: `rrs ac156 ...` makes one, `rrs --from FILE` checks one."""
        if ctx.invoked_subcommand is not None:
            return
        if source is None:
            print(ctx.get_help())
            raise typer.Exit(0)
        from ..synthesis.rrs import read_rrs, write_rrs

        if output is not None:
            checked_output(output, inputs={"--from": source}, overwrite=overwrite)
        rrs = read_rrs(source)
        if output is not None:
            write_rrs(rrs, output)
        _print_rrs(rrs, output, json_out)

    @rrs_app.command("ac156")
    def ac156_cmd(
        sds: float = typer.Option(..., "--sds", help="Design spectral acceleration at short "
                                  "periods S_DS, g."),
        z_over_h: float = typer.Option(..., "--z-over-h", help="Attachment height over roof "
                                       "height, 0..1."),
        vertical: bool = typer.Option(False, "--vertical", help="The vertical RRS."),
        output: Path = typer.Option(Path("rrs.csv"), "--output", help="RRS file to write."),
        overwrite: bool = OVERWRITE,
        json_out: bool = JSON,
    ):
        """The ICC-ES AC156 RRS (5 % damping, 1.3-33 Hz) from S_DS and z/h."""
        from ..synthesis.rrs import ac156, write_rrs

        checked_output(output, overwrite=overwrite)
        rrs = ac156(sds, z_over_h, vertical)
        write_rrs(rrs, output)
        _print_rrs(rrs, output, json_out)

    @rrs_app.command("ieee693")
    def ieee693_cmd(
        level: str = typer.Option(D.IEEE693_LEVEL, "--level", help="Qualification level: "
                                  "high or moderate."),
        damping: float = typer.Option(D.IEEE693_DAMPING, "--damping", help="Damping ratio "
                                      f"(the standard's RRS is at {D.IEEE693_DAMPING:g}; "
                                      "others by its adjustment factor)."),
        vertical: bool = typer.Option(False, "--vertical", help="The vertical RRS (0.8 x)."),
        performance: bool = typer.Option(False, "--performance", help="The performance "
                                         "level (2 x the qualification level)."),
        low: float = typer.Option(D.IEEE693_LOW_HZ, "--low", help="First frequency, Hz "
                                  "(synthesis needs >= 0.5; the table's stroke decides what "
                                  "it can hold)."),
        output: Path = typer.Option(Path("rrs.csv"), "--output", help="RRS file to write."),
        overwrite: bool = OVERWRITE,
        json_out: bool = JSON,
    ):
        """The IEEE 693-2005 RRS (high or moderate level, 0.3-50 Hz) at --damping."""
        from ..synthesis.rrs import ieee693, write_rrs

        checked_output(output, overwrite=overwrite)
        rrs = ieee693(level, damping, vertical, performance, low)
        write_rrs(rrs, output)
        _print_rrs(rrs, output, json_out)

    app.add_typer(rrs_app, name="rrs")

    @app.command("synthesize")
    def synthesize_cmd(
        rrs_file: Path | None = typer.Option(None, "--rrs", help="RRS file (`shaketest "
                                             "rrs`) of a one-component motion."),
        components: str | None = typer.Option(
            None, "--components", help="Several statistically independent components at "
            "once, AXIS=RRS_FILE pairs, e.g. x=h.csv,z=v.csv: one motion file per axis "
            "(OUTPUT's name with -AXIS), each fitted to that axis of --plant, every pair "
            "checked (|correlation| <= 0.3, coherence <= 0.5)."),
        duration: float = typer.Option(D.SYNTHESIS_DURATION_S, "--duration",
                                       help="Total duration, s."),
        strong: float = typer.Option(D.SYNTHESIS_STRONG_S, "--strong", help="Strong motion "
                                     "(D5-95) the motion must reach, s."),
        seed_record: str | None = typer.Option(None, "--seed-record", help="Match this record "
                                               "(name or file) instead of random phases."),
        seed: int = seed_option("Seed of the random phases."),
        plant: str = typer.Option(D.PLANT, "--plant", help="The table the motion is fitted "
                                  "to (its stroke, limits, mass, rate): a preset or TOML."),
        output: Path = typer.Option(Path("motion.csv"), "--output",
                                    help="Motion file (time [s],acceleration [g])."),
        allow_reduced: bool = typer.Option(False, "--allow-reduced", help="Write the motion "
                                           "even if the table cannot hold the RRS (the "
                                           "low-frequency end reduced to its capacity)."),
        overwrite: bool = OVERWRITE,
        json_out: bool = JSON,
    ):
        """A spectrum-compatible motion for an RRS, fitted to the table of --plant (or, with
        --components, one independent motion per axis)."""
        from ..backends import make_backend
        from ..errors import InputError, LimitError

        if (rrs_file is None) == (components is None):
            raise InputError("synthesize: give --rrs FILE (one motion) or --components "
                             "x=h.csv,z=v.csv (one per axis), not both or neither")
        if components is not None:
            from .synthesize_axes import synthesize_axes_cmd

            synthesize_axes_cmd(components, duration, strong, seed, plant, output,
                                allow_reduced, overwrite, json_out)
            return
        from ..synthesis.rrs import read_rrs
        from ..synthesis.synthesize import synthesize, write_motion
        from .output import err_console, print_json

        checked_output(output, inputs={"--rrs": rrs_file, "--seed-record": seed_record,
                                       "--plant": plant}, overwrite=overwrite)
        rrs = read_rrs(rrs_file)
        table = make_backend("sim", plant=plant, single_axis=True).describe()
        syn = synthesize(rrs, duration, strong, seed, seed_record, limits=table.limits,
                         fs_out=table.fs, moving_mass=table.moving_mass,
                         friction_force=table.friction_force, specimen=table.specimen)
        c = syn.compliance
        if not c.passed and not allow_reduced:
            raise LimitError(_capacity_message(syn, plant, table.limits))
        write_motion(syn, output)
        if json_out:
            print_json({"output": str(output), **syn.as_dict()})
        else:
            _print_synthesis(syn, output, plant)
        if not c.passed:
            err_console.print(f"warning: {_capacity_message(syn, plant, table.limits)}",
                              highlight=False)
        if not syn.duration.passed:
            d = syn.duration
            err_console.print(f"warning: duration {d.total:g} s / strong motion {d.strong:.2f} s"
                              f" ({d.strong_measure}) is short of AC156's {d.required_total:g}"
                              f" s / {d.required_strong:g} s", highlight=False)


def _capacity_message(syn, plant: str, limits) -> str:
    c, d = syn.compliance, syn.conditioned
    lim = (f"peak {1e3 * d.pgd:.1f} mm, {d.pgv:.2f} m/s of the table's "
           f"±{1e3 * limits.stroke:g} mm, {limits.velocity:g} m/s")
    frm = (f"compliant only from {c.compliant_from:.3g} Hz" if c.compliant_from
           else "not compliant at the top of the band")
    raised = (f"; high-pass corner raised to {d.band[0]:.3g} Hz to fit the stroke"
              if d.corner_raised else "")
    return (f"the table of --plant {plant} cannot hold this RRS: TRS/RRS within "
            f"{c.bounds[0]:g}-{c.bounds[1]:g} at {100 * c.share_within:.1f} % of "
            f"{c.frequencies.size} points (needs {100 * c.required_share:g} %), {frm} "
            f"({lim}{raised}); lower the RRS, use a table with more stroke and velocity, or "
            "pass --allow-reduced to write the motion at the table's capacity")


def _print_rrs(rrs, output, json_out: bool) -> None:
    from ..signals.units import G
    from .output import console, print_json

    if json_out:
        print_json({"output": str(output) if output else None, **rrs.as_dict(),
                    "frequencies_hz": rrs.frequencies.tolist(),
                    "psa_g": (rrs.psa / G).tolist()})
        return
    lo, hi = rrs.band
    console.print(f"{rrs.source}: {rrs.frequencies.size} points {lo:g}-{hi:g} Hz, damping "
                  f"{rrs.damping:g}, peak {rrs.psa.max() / G:.3g} g"
                  + (f" -> {output}" if output else ""), highlight=False)
    if "beta" in rrs.meta:
        console.print(f"  damping factor beta {rrs.meta['beta']:.4f}, ZPA "
                      f"{rrs.meta['zpa_g']:.4g} g", highlight=False)
    if "flexible_g" in rrs.meta:
        console.print(f"  flexible level {rrs.meta['flexible_g']:.4g} g, rigid (ZPA) "
                      f"{rrs.meta['rigid_g']:.4g} g", highlight=False)


def _print_synthesis(syn, output, plant: str) -> None:
    from rich.table import Table

    from .output import console

    c, d, du = syn.compliance, syn.conditioned, syn.duration
    t = Table(title=f"spectrum-compatible motion -> {output} (table: {plant})")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    for label, value in (
        ("TRS/RRS within tolerance", f"{100 * c.share_within:.1f} % of {c.frequencies.size} "
                                     f"points {c.frequencies[0]:g}-{c.frequencies[-1]:g} Hz"),
        ("TRS/RRS min..max", f"{c.ratio.min():.3f}..{c.ratio.max():.3f}"),
        ("damping", f"{c.damping:g}"),
        ("PGA", f"{d.pga / 9.80665:.3f} g"), ("peak velocity", f"{d.pgv:.3f} m/s"),
        ("peak displacement", f"{1e3 * d.pgd:.1f} mm"),
        ("high-pass corner", f"{d.band[0]:.3g} Hz" + (" (raised)" if d.corner_raised else "")),
        ("TRS/RRS margin", f"{100 * c.margin:.1f} % inside the nearer bound at "
                           f"{c.margin_hz:.3g} Hz"),
        ("duration / strong motion", f"{du.total:g} s / {du.strong:.2f} s ({du.strong_measure})"),
        ("bracketed duration", f"{du.bracketed:.1f} s (|a| >= "
                               f"{du.bracketed_threshold / 9.80665:g} g)"),
        ("matching iterations", str(syn.iterations)),
    ):
        t.add_row(label, value)
    console.print(t)
    for note in syn.notes:
        console.print(f"  - {note}", highlight=False)
