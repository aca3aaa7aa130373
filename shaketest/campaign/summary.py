"""One table of a campaign: a row per run with its parameters and its best pass's metrics.

Rows come from the output folder alone: the manifest (planned runs, finished runs with their
artifact SHA-256), the artifacts (final metrics, read back and checked), and the error files
of failed runs. An earthquake run's ``acceptance`` is its verdict (PASS, FAIL or "FAIL, at the
floor"), and ``accept_<criterion>`` each criterion's, all from the one judge
(:func:`shaketest.signals.criteria.judge`, docs/acceptance.md) on the best pass. A
run's ``status`` is ``done`` (artifact verified), ``changed`` (the artifact
is missing or no longer matches its recorded SHA-256), ``failed`` or ``pending``.

The table is written as CSV, as a ``campaign-summary`` HDF5 artifact (one dataset per column
under ``columns/``; numeric columns with gaps have a boolean ``missing/<column>``, true where
the run has no value and the stored number is 0), and shown in the terminal; figures of the
final peak error against PGA per controller (and of sine distortion against frequency) are
written as PNG.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .manifest import read_manifest
from .run import artifact_path, error_path

SUMMARY_CSV = "summary.csv"
SUMMARY_H5 = "summary.h5"
PEAK_ERROR_PNG = "summary-peak-error-vs-pga.png"
SINE_PNG = "summary-sine-distortion.png"
#: markers of the records (or sine amplitudes) in the figures; colours are the controllers'
MARKERS = ("o", "s", "^", "D", "v", "P", "X")
FIRST = ("name", "kind", "status", "acceptance")
LAST = ("wall_s", "simulated_s", "error")
#: units of columns whose name does not end in a unit suffix
UNITS = {"correlation": "1", "psd_deviation_g2_per_hz": "g^2/Hz", "damping_ratio": "1",
         "friction_scale": "1", "beta": "1", "seed": "1", "iterations": "1",
         "frame_seconds": "s", "splice_seconds": "s", "specimen_mass_kg": "kg",
         "specimen_damping": "1", "specimen_yield_drift_m": "m"}
#: the datasets a row needs (the rest is attributes): a summary reads one series of each
#: artifact, not its tens of MB of series, whose digest it has checked against the manifest
READ = ("reference/acceleration",)
SUFFIX_UNITS = (("_pct", "%"), ("_fraction", "1"), ("_g", "g"), ("_hz", "Hz"), ("_s", "s"),
                ("_mm", "mm"), ("ratio_min", "1"), ("ratio_max", "1"))


def column_units(name: str, values: list) -> str:
    """Units of a column: from :data:`UNITS`, its suffix, ``"1"`` for numbers, ``"-"`` for
    text."""
    if name in UNITS:
        return UNITS[name]
    for suffix, units in SUFFIX_UNITS:
        if name.endswith(suffix):
            return units
    numeric = all(isinstance(v, (int, float)) for v in values if v is not None)
    return "1" if numeric else "-"


def _flat(prefix: str, d: dict) -> dict:
    out = {}
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, list) and len(value) == 2 and name.endswith("_hz"):
            out[name.replace("_hz", "_lo_hz")], out[name.replace("_hz", "_hi_hz")] = value
        elif key == "axes" and isinstance(value, list):
            out[name] = ",".join(value)
        elif key == "band":
            out["band_lo_hz"], out["band_hi_hz"] = value
        elif isinstance(value, dict):
            out[name] = json.dumps(value, sort_keys=True) if value else ""
        else:
            out[name] = value
    return out


def _artifact_metrics(path: Path, kind: str, accept: dict | None = None) -> dict:
    """Metrics of a run's artifact (an iterate run's best pass, with its verdict); of a
    multi-axis run its per-axis figures (:func:`shaketest.campaign.multiaxis.flat_metrics`) and
    ``acceptance``."""
    from ..artifacts import read_artifact
    from ..report.verdicts import report_spec
    from .multiaxis import ITERATE_KINDS, flat_metrics

    art = read_artifact(path, ITERATE_KINDS if kind == "iterate" else kind, only=READ)
    if art.kind == "iterate-mimo":
        last = (art.attrs.get("metrics") or [{}])[-1]
        if "index" in last:  # the verdict judges the last pass against the reference
            art = read_artifact(path, "iterate-mimo", only=mimo_verdict_datasets(last))
        return dict(flat_metrics(last), axes_driven=",".join(art.attrs.get("driven", [])),
                    **mimo_verdict_columns(art, report_spec(art, None, accept)))
    if kind == "iterate":
        return iterate_verdict_columns(art, accept)
    return dict(art.attrs.get("metrics") or {})


def mimo_verdict_datasets(last: dict) -> tuple[str, ...]:
    """The datasets :func:`mimo_verdict_columns` reads of a multi-axis run whose last complete
    pass has the stored metrics ``last``."""
    return ("reference", f"passes/{int(last['index'])}/acceleration")


def iterate_verdict_columns(art, accept: dict | None = None) -> dict:
    """The best pass's stored metrics, ``best_pass``, ``acceptance`` (the verdict's banner) and
    an ``accept_<criterion>`` column per criterion, judged under the run's stored
    specification with ``accept`` over it."""
    from ..report.verdicts import measured_floors, report_spec
    from ..signals.criteria import NoiseContext, best_index, judge

    entries = [e for e in art.attrs.get("iterations") or [] if e.get("complete")
               and e.get("metrics")]
    if not entries:
        return {}
    spec = report_spec(art, None, accept)
    band = (art.attrs.get("conditioning") or {}).get("band_hz") or \
        (art.attrs.get("parameters") or {}).get("band")
    from ..chain.iterate_artifact import NOISE_KEY

    noise = float((art.attrs.get("source") or {}).get(NOISE_KEY) or 0.0)
    ctx = NoiseContext.of(art.array("reference/acceleration"), float(art.attrs["fs"]), band,
                          noise)
    floors = measured_floors(art)
    verdicts = [judge(e["metrics"], spec, ctx, e["index"], floors) for e in entries]
    i = best_index(verdicts, [e["metrics"].get("inband_rms_error_fraction", 0.0)
                              for e in entries])  # as the run and the report choose it
    v = verdicts[i]
    out = dict(entries[i]["metrics"], best_pass=entries[i]["index"], acceptance=v.banner())
    for c in v.criteria:
        out[f"accept_{c.name}"] = c.text()
    return out


def mimo_verdict_columns(art, spec: dict) -> dict:
    """``acceptance`` (the banner) and an ``accept_<criterion>`` column per criterion of a
    multi-axis run's last complete pass, judged by the report's judge
    (:func:`shaketest.report.axes_verdict.mimo_verdict`) under ``spec`` (the run's acceptance
    with the summary's ``--accept`` over it); ``acceptance`` ``""`` without a complete pass."""
    from ..report.axes_verdict import mimo_verdict

    v = mimo_verdict(art, spec)
    if v is None:
        return {"acceptance": ""}
    return {"acceptance": v.banner(), **{f"accept_{c.name}": c.text() for c in v.criteria}}


def _row(output: Path, name: str, plan: dict, entry: dict | None,
         accept: dict | None = None) -> dict:
    from ..artifacts import file_digest
    from ..errors import ShaketestError

    row = {"name": name, "kind": plan.get("kind", ""), **_flat("", plan.get("parameters", {}))}
    path, err = artifact_path(output, name), error_path(output, name)
    if entry is not None:
        row["wall_s"], row["simulated_s"] = entry.get("wall_s"), entry.get("simulated_s")
        ok = path.is_file() and file_digest(path) == entry.get("sha256")
        try:
            metrics = _artifact_metrics(path, row["kind"], accept) if ok else {}
        except ShaketestError as exc:
            ok, row["error"] = False, str(exc)
            metrics = {}
        row["status"] = "done" if ok else "changed"
        row.update(_flat("", metrics))
    elif err.is_file():
        failure = json.loads(err.read_text(encoding="utf-8"))
        row["status"], row["error"] = "failed", failure.get("error", "")
    else:
        row["status"] = "pending"
    return row


def acceptance(metrics: dict, spec: dict | None = None) -> str:
    """``PASS`` or ``FAIL`` of a multi-axis run's axis: the out-of-band check
    (:func:`shaketest.signals.band_metrics.out_of_band_threshold`) and the stored extremes of
    TRS/RRS within the bounds of ``spec`` (``trs_rrs_min``/``max``; None: the defaults, −10/+30 %),
    judged by the one TRS/RRS judge (:func:`shaketest.signals.spectrum_judge.extremes_comply`);
    ``""`` for an artifact made before the out-of-band check existed. (A single-axis run is
    judged on every criterion, :func:`iterate_verdict_columns`.)
    """
    from ..signals.criteria import resolve_spec
    from ..signals.spectrum_judge import extremes_comply, tolerance_of_spec

    if "out_of_band_passed" not in metrics:
        return ""
    spectrum = extremes_comply(metrics["trs_rrs_ratio_min"], metrics["trs_rrs_ratio_max"],
                               tolerance_of_spec(resolve_spec(spec or {})))
    return "PASS" if metrics["out_of_band_passed"] and spectrum else "FAIL"


def per_axis_text(row: dict) -> str:
    """A multi-axis row's figures in one string, e.g. ``x 99.12%/4.1%; y coupling 2.3%``
    (driven axis: correlation/peak error; undriven: coupling); ``""`` for a single-axis row."""
    parts = []
    for dof in filter(None, str(row.get("axes_driven", "")).split(",")):
        corr, peak = row.get(f"{dof}_correlation"), row.get(f"{dof}_peak_error_fraction")
        if corr is not None and peak is not None:
            parts.append(f"{dof} {100 * corr:.2f}%/{100 * peak:.1f}%")
    for key in sorted(k for k in row if k.endswith("_coupling_rms_fraction")):
        parts.append(f"{key.split('_')[0]} coupling {100 * row[key]:.1f}%")
    return "; ".join(parts)


def summary_rows(output, accept: dict | None = None) -> list[dict]:
    """A row per run planned in ``output`` (in plan order), with parameters and metrics.

    Raises
    ------
    InputError
        If ``output`` holds no campaign manifest.
    """
    from ..errors import InputError

    output = Path(output)
    if not (output / "manifest.json").is_file():
        raise InputError(f"{output}: no manifest.json here; give the --output folder of "
                         "`shaketest campaign run`")
    manifest = read_manifest(output)
    plans = {p["name"]: p for p in manifest.get("planned", [])}
    for name, entry in manifest["runs"].items():
        plans.setdefault(name, {"kind": entry["kind"], "parameters": entry["parameters"]})
    return [_row(output, name, plan, manifest["runs"].get(name), accept)
            for name, plan in plans.items()]


def columns(rows: list[dict]) -> list[str]:
    """Column order: name, kind, status, parameters and metrics in first-seen order, then
    bookkeeping."""
    from .keys import run_keys

    present = {k for row in rows for k in row}
    seen = list(FIRST)
    for key in run_keys():
        names = ("band_lo_hz", "band_hi_hz") if key == "band" else (key,)
        seen += [k for k in names if k in present and k not in seen]
    for row in rows:
        seen += [k for k in row if k not in seen and k not in LAST]
    return seen + [c for c in LAST if any(c in r for r in rows)]


def write_csv(rows: list[dict], path) -> Path:
    cols = columns(rows)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({c: "" if row.get(c) is None else row.get(c) for c in cols})
    return Path(path)


def summary_artifact(rows: list[dict], output: Path):
    """The ``campaign-summary`` artifact: one dataset per column, missing-value masks."""
    import numpy as np

    from ..artifacts import Artifact, file_digest

    art = Artifact("campaign-summary", attrs={
        "parameters": {"output": str(output)}, "columns": columns(rows),
        "source": {"manifest": str(output / "manifest.json"),
                   "file_digest": file_digest(output / "manifest.json")}})
    for col in columns(rows):
        values = [r.get(col) for r in rows]
        units = column_units(col, values)
        if units == "-":
            # UTF-8 bytes: a verdict reads "at the floor (×1.06)"
            art.add(f"columns/{col}", np.array(["" if v is None else str(v).encode()
                                                for v in values], dtype=bytes), units)
            continue
        missing = np.array([v is None for v in values])
        data = np.array([0.0 if v is None else float(v) for v in values])
        art.add(f"columns/{col}", data, units)
        if missing.any():
            art.add(f"missing/{col}", missing, "1")
    return art


def variant(row: dict) -> str:
    """The table a row ran on: the plant and what the campaign changed on it."""
    parts = [str(row.get("plant", ""))]
    if row.get("friction_scale", 1.0) != 1.0:
        parts.append(f"friction ×{row['friction_scale']:g}")
    if row.get("specimen_frequency_hz") is not None:
        parts.append(f"specimen {row['specimen_frequency_hz']:g} Hz")
    if row.get("specimen_mass_kg") is not None:
        parts.append(f"specimen {row['specimen_mass_kg']:g} kg")
    if row.get("specimen_damping") is not None:
        parts.append(f"specimen ζ {row['specimen_damping']:g}")
    if row.get("plant_overrides"):
        parts.append(row["plant_overrides"])
    return ", ".join(parts)


def _grouped(rows: list[dict], panel_key, line_key) -> dict:
    out: dict = {}
    for row in rows:
        out.setdefault(panel_key(row), {}).setdefault(line_key(row), []).append(row)
    return out


def _lines_figure(groups: dict, x: str, y: str, xlabel: str, ylabel: str, title: str,
                  colour_of, marker_of) -> object:
    from ..report.style import legend, new_figure

    fig, axes = new_figure(1, len(groups), title=title, sharey=True)
    for ax, (panel, lines) in zip(axes.flat, groups.items(), strict=True):
        for label, members in lines.items():
            members = sorted(members, key=lambda r: r[x])
            ax.plot([r[x] for r in members], [r[y] for r in members],
                    marker=marker_of(members[0]), color=colour_of(members[0]), label=label)
        ax.set_title(panel, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        legend(ax)
    return fig


def figures(rows: list[dict], output: Path) -> list[Path]:
    """PNG figures of the finished runs: final peak error vs PGA, sine THD vs frequency."""
    from ..report.style import DPI, RUN_COLOURS

    done = [r for r in rows if r["status"] == "done"]
    controllers = sorted({r.get("controller", "") for r in done})

    others = sorted({str(r.get("record", r.get("amplitude_g"))) for r in done})

    def colour(row):
        return RUN_COLOURS[controllers.index(row.get("controller", "")) % len(RUN_COLOURS)]

    def marker(row):
        key = str(row.get("record", row.get("amplitude_g")))
        return MARKERS[others.index(key) % len(MARKERS)]

    written = []
    quake = [dict(r, peak_error_pct=100 * r["peak_error_fraction"]) for r in done
             if r["kind"] == "iterate" and "peak_error_fraction" in r]
    if quake:
        groups = _grouped(quake, variant, lambda r: f"{r['controller']} — {r['record']}")
        fig = _lines_figure(groups, "pga_g", "peak_error_pct", "target PGA, g",
                            "final peak error, %", "Final peak acceleration error vs PGA",
                            colour, marker)
        written.append(_save(fig, output / PEAK_ERROR_PNG, DPI))
    sine = [r for r in done if r["kind"] == "sine" and "acc_thd_fundamental_pct" in r]
    if sine:
        groups = _grouped(sine, variant,
                          lambda r: f"{r['controller']} — {r['amplitude_g']:g} g")
        fig = _lines_figure(groups, "freq_hz", "acc_thd_fundamental_pct", "frequency, Hz",
                            "acceleration THD re fundamental, %",
                            "Sine-test acceleration distortion vs frequency", colour, marker)
        written.append(_save(fig, output / SINE_PNG, DPI))
    return written


def _save(fig, path: Path, dpi: int) -> Path:
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path


def write_summary(output, accept: dict | None = None) -> tuple[list[dict], list[Path]]:
    """Rows of the campaign in ``output``, written as CSV, HDF5 and PNG figures there;
    ``accept`` thresholds over each run's own (``--accept``)."""
    from ..artifacts import write_artifact

    output = Path(output)
    rows = summary_rows(output, accept)
    paths = [write_csv(rows, output / SUMMARY_CSV),
             write_artifact(output / SUMMARY_H5, summary_artifact(rows, output),
                            command=f"shaketest campaign summary {output}")]
    return rows, paths + figures(rows, output)
