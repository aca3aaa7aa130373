"""`shaketest records list|show`: the shipped accelerograms and what conditioning does to them."""

from __future__ import annotations

import re

import typer

from .. import defaults
from .common import dt_option


def _short_event(event: str) -> str:
    """``Imperial Valley-02, 1940-05-19 (RSN6)`` -> ``Imperial Valley 1940``: fits 80 columns."""
    name, _, rest = event.partition(",")
    name = re.sub(r"-\d+$", "", name.strip())
    year = rest.strip()[:4]
    return f"{name} {year}" if year.isdigit() else name


def register(app: typer.Typer) -> None:
    records_app = typer.Typer(help="Ground-motion records: list the library, summarise and "
                              "condition one.", no_args_is_help=True)

    @records_app.command("list")
    def list_(json_out: bool = typer.Option(False, "--json", help="Print JSON instead.")):
        """List the shipped records (name, component, event, station, dt, npts, PGA)."""
        from ..signals.records import list_records
        from .output import console, print_json

        entries = list_records()
        if json_out:
            print_json({"records": [{**vars(e), "duration_s": e.duration} for e in entries]})
            return
        from rich import box
        from rich.table import Table

        t = Table(title="shipped records (PEER NGA-West2 AT2, see records/README.md)",
                  box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True)
        for col, justify in (("name", "left"), ("comp.", "left"), ("dt s", "right"),
                             ("dur. s", "right"), ("PGA g", "right"), ("event", "left")):
            t.add_column(col, justify=justify, no_wrap=col != "event")
        for e in entries:
            t.add_row(e.name, e.component, f"{e.dt:g}", f"{e.duration:.1f}", f"{e.pga_g:.3f}",
                      _short_event(e.event))
        console.print(t)

    @records_app.command("show")
    def show(
        record: str = typer.Argument(..., help="Record name (see `records list`) or file path."),
        pga: float | None = typer.Option(None, "--pga", help="Condition to this peak "
                                         "acceleration, g, and report the drive."),
        band: tuple[float, float] = typer.Option(defaults.BAND_HZ, "--band",
                                                 help="Pass band LO HI, Hz."),
        fit_stroke: bool = typer.Option(defaults.FIT_STROKE, "--fit-stroke/--no-fit-stroke",
                                        help="Raise the high-pass corner until the drive fits "
                                        "the stroke (default), or refuse."),
        units: str | None = typer.Option(None, "--units", help="Units of a file that does not "
                                         "state them: g, m/s^2, cm/s^2."),
        dt: float | None = dt_option("Sample interval, s, of a one-column file."),
        plant: str = typer.Option(defaults.PLANT, "--plant", help="The table the drive is "
                                  "fitted to (its stroke, limits, mass): a preset or a TOML "
                                  "file."),
        json_out: bool = typer.Option(False, "--json", help="Print JSON instead."),
    ):
        """PGA, PGV, PGD, duration, Arias intensity, D5-95; with --pga, the drive conditioned
        for the table of --plant."""
        from ..signals.intensity import intensity_measures
        from ..signals.records import read_record
        from .output import console, print_json

        acc = read_record(record, units=units, dt=dt)
        im = intensity_measures(acc)
        cond = None
        if pga is not None:
            from ..chain.drive import condition_for_plant

            cond = condition_for_plant(acc, pga, plant, band, fit_stroke)
        info = {k: acc.meta.get(k) for k in ("name", "source_file", "component", "format",
                                               "original_dt", "original_npts",
                                               "original_units")}
        if json_out:
            print_json({"record": info, "intensity": im.as_dict(),
                        "conditioned": cond.as_dict() if cond else None})
            return
        console.print(_summary_table(info, im))
        if cond is not None:
            console.print(_conditioned_table(cond))
            for note in cond.notes:
                console.print(f"  - {note}")

    app.add_typer(records_app, name="records")


def _summary_table(info: dict, im):
    from rich.table import Table

    t = Table(title=f"record '{info['name']}' ({info['component'] or 'component ?'}, "
              f"{info['original_npts']} samples at {info['original_dt']:g} s)")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("units")
    d = im.as_dict()
    for label, key, fmt, u in (("PGA", "pga_g", ".4f", "g"), ("PGV", "pgv_m_per_s", ".4f", "m/s"),
                               ("PGD", "pgd_mm", ".1f", "mm"), ("duration", "duration_s", ".2f",
                                                                 "s"),
                               ("Arias intensity", "arias_intensity_m_per_s", ".4f", "m/s"),
                               ("significant duration D5-95", "significant_duration_5_95_s",
                                ".2f", "s")):
        t.add_row(label, format(d[key], fmt), u)
    t.caption = (f"PGV, PGD: record integrated as given; D5-95 from t5 = {im.t5:.2f} s to "
                 f"t95 = {im.t95:.2f} s")
    return t


def _conditioned_table(c):
    from rich.table import Table

    d = c.as_dict()
    t = Table(title="conditioned drive")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("units")
    lo, hi = c.band
    corner = f"{lo:.3g}" + (f" (raised from {c.band_requested[0]:g})" if c.corner_raised else "")
    for label, value, u in (
        ("high-pass corner used", corner, "Hz"), ("low-pass corner", f"{hi:g}", "Hz"),
        ("PGA", f"{d['pga_g']:.4f}", "g"), ("peak velocity", f"{c.pgv:.4f}", "m/s"),
        ("peak displacement", f"{d['pgd_mm']:.1f}", "mm"),
        ("duration", f"{d['duration_s']:.2f}", "s"), ("rate", f"{d['fs_hz']:g}", "Hz"),
        ("PSA ratio 1-20 Hz (5 %), min..max",
         f"{c.spectrum_ratio_min:.3f}..{c.spectrum_ratio_max:.3f}", "-"),
        ("response-spectrum change 1-20 Hz", f"{100 * c.spectrum_change:.1f}", "%"),
        ("change within tolerance", ("yes" if c.within_tolerance
                                     else "no: needs --accept-conditioning"),
         f"{100 * defaults.CONDITIONING_SPECTRUM_TOLERANCE:g} %"),
    ):
        t.add_row(label, value, u)
    return t
