"""The report's tables as plain data (title, header, rows of text), drawn by HTML, PDF and rich.

Metric values shown are always the ones recomputed from the stored series
(:mod:`.acceptance`); the per-run check tables put them beside the stored ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import style


@dataclass
class Table:
    """A table of text cells; ``flags`` marks rows to highlight (disagreement, FAIL)."""

    title: str
    header: list
    rows: list
    flags: list = field(default_factory=list)
    note: str = ""

    def as_dict(self) -> dict:
        return {"title": self.title, "header": self.header, "rows": self.rows,
                "note": self.note}


def _g3(x) -> str:
    return "—" if x is None else f"{x:.3g}"


def _f4(x) -> str:
    return "—" if x is None else f"{x:.4f}"


def _p(x) -> str:
    """A value already in percent."""
    return "—" if x is None else style.pct(x / 100)


def _mg(x) -> str:
    """An acceleration in g as milli-g text."""
    return "—" if x is None else f"{1e3 * x:.3g} mg"


def _ratio(x) -> str:
    return "—" if x is None else f"{x:.2f}"


#: (row label, key, formatter) of iterate metrics
ITERATE_ROWS = (("PGA error", "peak_error_fraction", style.pct),
                ("instantaneous peak error", "instantaneous_peak_error_fraction", style.pct),
                ("RMS error", "rms_error_fraction", style.pct),
                ("correlation", "correlation", style.corr_pct),
                ("in-band RMS error", "inband_rms_error_fraction", style.pct),
                ("in-band correlation", "inband_correlation", style.corr_pct),
                ("out-of-band error RMS", "out_of_band_error_g", _mg),
                ("out-of-band threshold", "out_of_band_threshold_g", _mg),
                ("50–500 Hz acceleration RMS", "high_band_rms_g", _mg),
                ("50–500 Hz / declared noise", "high_band_noise_ratio", _ratio),
                ("PSD deviation peak (g²/Hz)", "psd_deviation_g2_per_hz", _g3),
                ("displacement peak error", "displacement_peak_error_fraction", style.pct),
                ("TRS/RRS min", "trs_rrs_ratio_min", _f4),
                ("TRS/RRS max", "trs_rrs_ratio_max", _f4))

#: (row label, key, formatter) of sine metrics
SINE_ROWS = (("acceleration THD (re fundamental)", "acc_thd_fundamental_pct", _p),
             ("acceleration distortion (re total RMS)", "acc_thd_total_pct", _p),
             ("acceleration peak error", "acc_peak_error_pct", _p),
             ("acceleration fundamental (g)", "acc_fundamental_g", _f4),
             ("acceleration peak (g)", "acc_peak_g", _f4),
             ("displacement THD (re fundamental)", "disp_thd_fundamental_pct", _p),
             ("displacement distortion (re total RMS)", "disp_thd_total_pct", _p),
             ("displacement peak error", "disp_peak_error_pct", _p),
             ("displacement fundamental (mm)", "disp_fundamental_mm", _f4))

def summary_table(kind: str, runs, recomputations, checks=None) -> Table:
    """One metrics table for the runs of ``kind``, a column per run (recomputed values)."""
    spec = ITERATE_ROWS if kind == "iterate" else SINE_ROWS
    rows = [[label] + [fmt(rc.shown.get(key)) for rc in recomputations]
            for label, key, fmt in spec]
    flags = [False] * len(rows)
    if kind == "iterate":
        oob = [rc.shown.get("out_of_band_passed") for rc in recomputations]
        rows.append(["out-of-band check"] + [
            "—" if ok is None else "PASS" if ok else "FAIL" for ok in oob])
        flags.append(any(ok is False for ok in oob))
    if checks:
        rows.append(["response spectrum check"] + [
            f"{'PASS' if c.passed else 'FAIL'} ({c.band_text()})" for c in checks])
        flags.append(not all(c.passed for c in checks))
    rows.append(["stored metrics reproduced"] + [
        "yes" if rc.agrees else f"NO ({len(rc.disagreements)})" for rc in recomputations])
    flags.append(not all(rc.agrees for rc in recomputations))
    title = ("Earthquake tests (best pass)" if kind == "iterate"
             else "Sine tests (steady state)")
    return Table(title, ["metric"] + [r.label for r in runs], rows, flags,
                 "Values recomputed by this report from the series stored in each artifact.")


def check_table(kind: str, rc) -> Table:
    """Stored against recomputed final metrics of one run, flagging disagreements."""
    spec = ITERATE_ROWS if kind == "iterate" else SINE_ROWS
    bad = {d.key for d in rc.disagreements if d.where in ("final_metrics", "metrics")}
    rows, flags = [], []
    for label, key, fmt in spec:
        rows.append([label, fmt(rc.stored_final.get(key)), fmt(rc.final.get(key)),
                     "DISAGREES" if key in bad else "agrees"])
        flags.append(key in bad)
    other = [str(d) for d in rc.disagreements if d.where not in ("final_metrics", "metrics")]
    return Table("Stored vs recomputed metrics" + (" (last pass)" if kind == "iterate" else ""),
                 ["metric", "stored", "recomputed", ""],
                 rows, flags, "; ".join(other) if other else
                 "Every stored pass agrees with its recomputation." if kind == "iterate"
                 else "")


def impedance_table(runs) -> Table:
    """Identification summary of impedance and pretest artifacts, a column per run."""
    keys = (("band (Hz)", lambda s: "–".join(f"{b:g}" for b in s.get("band_hz", []))),
            ("mean coherence in band", lambda s: _f4(s.get("mean_coherence"))),
            ("worst coherence", lambda s: _f4(s.get("min_coherence"))),
            ("at (Hz)", lambda s: _g3(s.get("worst_frequency_hz"))),
            ("frequencies regularised", lambda s: style.pct(s.get("fraction_regularized"))))
    summaries = [impedance_summary(r) for r in runs]
    rows = [[label] + [fn(s) for s in summaries] for label, fn in keys]
    return Table("Impedance identification", ["quantity"] + [r.label for r in runs], rows,
                 [False] * len(rows))


def impedance_summary(run) -> dict:
    """Stored summary of an impedance artifact, or one identified from a pretest's series."""
    if run.kind == "impedance" and run.art.attrs.get("summary"):
        return run.art.attrs["summary"]
    from ..chain.identify import identify
    from .figures_impedance import artifact_band

    return identify(run.art.trace("drive"), run.art.trace("response/acceleration"),
                    artifact_band(run)).summary()


def levels_table(art) -> Table | None:
    """A staged run's levels (``levels``, docs/artifacts.md): one row per level, its passes,
    the best and its in-band error as stored, why the level ended; None for a run that was not
    staged."""
    levels = art.attrs.get("levels")
    if not levels:
        return None
    rows = []
    for lv in levels:
        best = lv.get("best_inband_rms_error")
        rows.append([f"{100 * lv['level']:g} %" + (" (final)" if lv.get("final") else ""),
                     ", ".join(map(str, lv.get("passes") or [])) or "—",
                     str(lv.get("best_pass", "—")),
                     "—" if best is None else f"{100 * best:.3g} %",
                     lv.get("stop_reason", "not reached")])
    return Table("Staged levels (each pass judged against the reference at its level; the "
                 "verdict judges the highest level played)",
                 ["level", "passes", "best pass", "best in-band RMS error", "ended"], rows,
                 [False] * len(rows))
