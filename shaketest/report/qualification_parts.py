"""The parts of the qualification report a test report needs besides the verdict: the RRS and
how it was derived, the table (and its commissioning, when it came from one), the time
histories with their Arias build-up, and the anomaly log (docs/qualification-sequence.md,
section 4).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..signals.units import G
from . import style
from .content import Section
from .tables import Table


def rrs_derivation(plan_rrs: dict, axis: str, rrs) -> list[str]:
    """How the RRS of ``axis`` was obtained, in words with its numbers."""
    if plan_rrs.get("standard") == "ac156":
        from ..synthesis.rrs import AC156_CORNERS, ac156_levels

        sds, zh = plan_rrs["sds"], plan_rrs["z_over_h"]
        vertical = axis == "z"
        lv = ac156_levels(sds, zh, vertical)
        f1, f2, f3 = AC156_CORNERS
        if vertical:
            levels = (f"vertical: A_FLX-V = 0.67 S_DS = {lv.flexible:.3f} g, A_RIG-V = "
                      f"0.27 S_DS = {lv.rigid:.3f} g")
        else:
            levels = (f"horizontal: A_FLX-H = S_DS (1 + 2 z/h) = {sds:g} × {1 + 2 * zh:g}, at "
                      f"most 1.6 S_DS → {lv.flexible:.3f} g; A_RIG-H = 0.4 S_DS (1 + 2 z/h), "
                      f"at most 1.2 S_DS → {lv.rigid:.3f} g")
        return [f"ICC-ES AC156 from S_DS = {sds:g} g and z/h = {zh:g}, {levels}",
                f"shape: A_FLX from {f1:g} to {f2:g} Hz, a straight line on log-log axes down "
                f"to A_RIG at {f3:g} Hz, the ZPA beyond; {100 * rrs.damping:g} % damping; "
                f"{rrs.frequencies.size} points (docs/qualification-spectra.md, section 1)"]
    return [f"from the file {plan_rrs.get('file')}: {rrs.source}, {rrs.frequencies.size} "
            f"points {rrs.band[0]:g}-{rrs.band[1]:g} Hz at {100 * rrs.damping:g} % damping, "
            "as given (checked, not derived)"]


def rrs_table(axis: str, rrs) -> Table:
    rows = [[f"{f:.4g}", f"{a / G:.4f}"] for f, a in zip(rrs.frequencies, rrs.psa,
                                                           strict=True)]
    return Table(f"Axis {axis}: required response spectrum", ["frequency (Hz)", "PSA (g)"],
                 rows, note=f"{rrs.source}; damping {rrs.damping:g}")


def commissioning_of(plant: str) -> dict | None:
    """The ``[commissioning]`` table of a plant file, if the plant came from a commissioned
    table (a preset name or a file without it: None)."""
    import tomllib

    path = Path(plant)
    if path.suffix != ".toml" or not path.is_file():
        return None
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return None
    found = doc.get("commissioning")
    return found if isinstance(found, dict) else None


def _commissioning_line(record: dict) -> str:
    """The commissioning record in one line; the whole of it goes to the provenance."""
    fit = record.get("fit") if isinstance(record.get("fit"), dict) else {}
    parts = [f"{record.get('backend', '?')} on {record.get('date', '?')}"]
    if record.get("datasheet"):
        parts.append(f"data sheet {record['datasheet']}")
    for key, label, unit in (("moving_mass_kg", "moving mass", "kg"),
                             ("valve_bandwidth_hz", "valve bandwidth", "Hz"),
                             ("oil_column_hz", "oil column", "Hz")):
        if isinstance(fit.get(key), (int, float)):
            parts.append(f"{label} {fit[key]:.4g} {unit}")
    return ", ".join(parts) + " (the whole record under provenance)"


def table_section(table: dict) -> Section:
    """The table the test ran on, and its commissioning record when it has one."""
    plant = table.get("base_plant", table.get("plant", "?"))
    lines = [f"plant: {plant} on {table.get('backend')}, {table.get('controller')} inner "
             f"loop, seed {table.get('seed')}"]
    spec = {k: v for k, v in (table.get("specimen") or {}).items() if v is not None}
    if spec:
        lines.append("specimen: " + ", ".join(f"{k} {v:g}" for k, v in spec.items()))
    record = commissioning_of(str(plant))
    lines.append("commissioning: " + (_commissioning_line(record) if record else
                                      "none recorded (the plant is not from a commissioned "
                                      "table)"))
    return Section("Table", lines=lines, provenance={"table": table,
                                                    "commissioning": record})


def time_history_figure(axis: str, iterate_path) -> style.Plot:
    """The reference (the synthesised motion as the table was driven with it) and the achieved
    table acceleration (g) against time, and their normalised Arias build-up with 5 % and 95 %
    marked (D5-95)."""
    from ..artifacts import read_artifact
    from ..chain.iterate_artifact import achieved
    from ..signals.intensity import intensity_measures
    from ..synthesis.duration import d5_95_of

    art = read_artifact(iterate_path, ("iterate", "iterate-mimo"), allow_incomplete=True)
    if art.kind == "iterate-mimo":  # every axis at once: this axis's column of the last pass
        from .axes import matched_trace

        ref = art.trace("reference", "reference")
        last = int(art.attrs["metrics"][-1]["index"])
        motion = ref.channel(axis)
        table = matched_trace(art, f"passes/{last}/acceleration", ref.channels).channel(axis)
    else:
        motion = art.trace("reference/acceleration", "reference")
        table, _ = achieved(art)
    fig, axes = style.new_figure(2, 1, f"Axis {axis}: time histories", sharex=True,
                                 gridspec_kw={"height_ratios": [3, 2]})
    a0, a1 = axes[0, 0], axes[1, 0]
    for trace, colour, label, lw in ((table, style.ACHIEVED, "table acceleration", 0.6),
                                     (motion, style.REFERENCE, "reference", 0.5)):
        t = np.arange(trace.npts) / trace.fs
        a0.plot(*style.envelope(t, style.to_g(trace.data)), color=colour, lw=lw, label=label)
        im = intensity_measures(trace)
        husid = np.cumsum(trace.data ** 2)
        a1.plot(t, husid / husid[-1], color=colour, lw=1.1,
                label=f"{label}: D5-95 {d5_95_of(trace):.2f} s "
                      f"({im.t5:.2f}-{im.t95:.2f} s)")
    for q in (0.05, 0.95):
        a1.axhline(q, color=style.IDEAL, ls=":", lw=0.8)
    a0.set_ylabel("acceleration (g)")
    a1.set_ylabel("Arias intensity / final")
    a1.set_xlabel("time (s)")
    style.legend(a0, loc="upper right")
    style.legend(a1, loc="lower right")
    return style.Plot(f"time-{axis}", (
        f"Axis {axis}: the reference (black: the synthesised motion as the chain conditioned it "
        "for the table) and the achieved table acceleration (red), and their Arias intensity "
        "built up over time, normalised; the dotted lines at 5 % and 95 % bound the "
        "significant duration D5-95 judged as the strong motion."), fig)


def anomaly_table(axes: list) -> Table:
    """Every anomaly of every axis, one row each ("none" when there is none)."""
    rows = [[a.axis, line] for a in axes for line in a.anomalies]
    return Table("Anomaly log", ["axis", "anomaly"], rows or [["—", "none"]],
                 [True] * len(rows),
                 note="failed checks and near misses a reviewer should look at; the "
                      "checks above give the values and thresholds")
