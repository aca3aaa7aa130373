"""The commissioning benchmark run over many tables, and its numbers against the issue's bounds.

:func:`run` commissions and runs the held-out tables in a process pool (a table per task, each
worker a fresh process), appending each finished table's row to a JSON-lines file when one is
given, so a long run that stops keeps what it finished and a second call only runs the seeds
missing from it. :func:`summary` counts every done-when bound of docs/commissioning.md §8;
:func:`markdown` prints the per-table and the aggregate tables the README shows.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

from ..defaults import (
    BENCH_COMMISSION_REHEARSED_BOUND,
    BENCH_COMMISSION_SHARE_BOUND,
    BENCH_COMMISSION_TABLES,
)
from .commissioning import HELD_OUT_SEED, table_row
from .commissioning_cases import CONTROLLERS, RECORDS, bound_spec

#: the bounds counted over tables (share of tables or of cases; docs/commissioning.md §8)
SHARE_BOUND = BENCH_COMMISSION_SHARE_BOUND
REHEARSED_BOUND = BENCH_COMMISSION_REHEARSED_BOUND


def source_commit() -> str:
    """The git commit of the code that ran (with ``+dirty`` for uncommitted changes), or ''."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, text=True,
                              capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=here.parent,
                               text=True, capture_output=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""
    return head + ("+dirty" if dirty else "")


def _timed_row(seed: int, iterate: bool) -> dict:
    t0 = time.perf_counter()
    row = table_row(seed, iterate)
    return {**row, "wall_s": time.perf_counter() - t0, "commit": source_commit()}


def read_rows(path: Path) -> dict:
    """Rows already in a JSON-lines file, by seed (none when it does not exist)."""
    if not path.exists():
        return {}
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {r["seed"]: r for r in rows}


def run(tables: int = BENCH_COMMISSION_TABLES, first_seed: int = HELD_OUT_SEED,
        iterate: bool = True, workers: int = 1, keep: Path | None = None,
        on_table=None) -> list[dict]:
    """Commission and run the tables of seeds ``first_seed`` … ``first_seed + tables − 1``.

    Parameters
    ----------
    workers : int
        Processes running tables at once (1: in this process).
    keep : Path, optional
        JSON-lines file: rows found there are reused, each new one is appended when done.
    on_table : callable, optional
        ``on_table(row)`` after each table finishes.
    """
    seeds = list(range(first_seed, first_seed + tables))
    done = read_rows(keep) if keep else {}
    todo = [s for s in seeds if s not in done]

    def finished(row: dict) -> None:
        done[row["seed"]] = row
        if keep is not None:
            with keep.open("a") as f:
                f.write(json.dumps(row) + "\n")
        if on_table is not None:
            on_table(row)

    if workers <= 1:
        for seed in todo:
            finished(_timed_row(seed, iterate))
    elif todo:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                 max_tasks_per_child=1) as pool:
            futures = [pool.submit(_timed_row, seed, iterate) for seed in todo]
            for future in as_completed(futures):
                finished(future.result())
    return [done[s] for s in seeds]


def _cases(rows: list[dict]) -> list[tuple]:
    """(seed, record, {controller: case}) of every table × record that ran."""
    out = []
    for r in rows:
        for rec in RECORDS:
            got = {c: r.get("runs", {}).get(f"{c}/{rec}") for c in CONTROLLERS}
            if all(v is not None for v in got.values()):
                out.append((r["seed"], rec, got))
    return out


def _not_worse(case: dict) -> bool | None:
    """Backstepping's in-band error at most PID's and TVC's (None: a run failed)."""
    if any("error" in v for v in case.values()):
        return None
    bs = case["backstepping"]["inband_rms_error"]
    return all(bs <= case[c]["inband_rms_error"] for c in CONTROLLERS if c != "backstepping")


def summary(rows: list[dict]) -> dict:
    """Every done-when bound as counts (``X_of`` the number it is out of)."""
    fits = [r["fit_errors"] for r in rows if "fit_errors" in r]
    spec = [f for f in fits if f["specimen_present"]]
    loops = [m for r in rows for m in r.get("margins", {}).values()]
    cases = _cases(rows)
    bs = [c["backstepping"] for _, _, c in cases]
    bs_ok = [x for x in bs if "error" not in x]
    worse = [_not_worse(c) for _, _, c in cases]
    rehearsed = [x for r in rows for x in r.get("rehearsed", {}).values() if "error" not in x]
    runs = [x for r in rows for x in r.get("runs", {}).values()]
    out = {"tables": len(rows),
           "commission_failed": sum("commission_error" in r for r in rows),
           "valve_within_10pct": sum(abs(f["valve_bandwidth"]) <= 0.10 for f in fits),
           "valve_order_right": sum(f["valve_order_right"] for f in fits),
           "oil_column_within_5pct": sum(abs(f["oil_column"]) <= 0.05 for f in fits),
           "mass_within_3pct": sum(abs(f["moving_mass"]) <= 0.03 for f in fits),
           "fitted": len(fits),
           "specimens": len(spec), "specimens_found": sum(f["specimen_found"] for f in spec),
           "specimen_within_2pct": sum(abs(f.get("specimen_frequency", 1.0)) <= 0.02
                                       for f in spec),
           "tables_all_loops_met_on_truth": sum(
               bool(r.get("margins")) and all(m["met_on_truth"] for m in r["margins"].values())
               for r in rows),
           "loops": len(loops), "loops_met_on_truth": sum(m["met_on_truth"] for m in loops),
           "loops_unstable_on_truth": sum(not m["stable"] for m in loops),
           "runs": len(runs), "run_errors": sum("error" in x for x in runs),
           "runs_refused_not_designed": sum(bool(x.get("refused_not_designed")) for x in runs),
           "backstepping_cases": len(bs),
           "backstepping_cases_passed": sum(x.get("passed", False) for x in bs_ok),
           **{f"backstepping_{name}_passed": sum(name not in x["failing"] for x in bs_ok)
              for name in ("correlation", "inband_rms_error", "high_band_ratio")},
           "backstepping_trs_passed": sum(not {"trs_rrs_min", "trs_rrs_max"} & set(
               x["failing"]) for x in bs_ok),
           "backstepping_not_worse_in_band": sum(w is True for w in worse),
           "backstepping_worse_in_band": sum(w is False for w in worse),
           "rehearsed_runs": len(rehearsed),
           "rehearsed_errors": sum("error" in x for r in rows
                                   for x in r.get("rehearsed", {}).values()),
           "rehearsed_first_pass_within_3pct": sum(x["first_pass_inband"] <= REHEARSED_BOUND
                                                   for x in rehearsed)}
    return {k: int(v) for k, v in out.items()}


def _pct(x, digits: int = 1, sign: bool = True) -> str:
    if x is None:
        return "—"
    text = f"{100 * x:+.{digits}f} %" if sign else f"{100 * x:.{digits}f} %"
    return text.replace("-", "−")


def _failure(error: str) -> str:
    """A run's error in a word or two: the loop diverged, an interlock tripped, refused as not
    designed (its TABLE.toml's verdict), or refused."""
    if "not designed" in error:
        return "refused: not designed"
    if "no longer finite" in error:
        return "diverged"
    return "tripped" if "interlock tripped" in error else "refused"


def _flag(text: str, ok: bool) -> str:
    return text if ok else f"**{text}**"


def _table_cell(t: dict) -> str:
    spec = f", {t['specimen']}" if t["specimen"] else " rigid"
    return (f"{t['mass_kg']:.0f} kg{spec}, {t['valve']} valve, {t['oil_column_hz']:.0f} Hz "
            f"oil, ±{t['stroke_mm']:.0f} mm")


def _backstepping_cells(row: dict) -> list[str]:
    """Over the table's records: cases passing the whole bound, lowest correlation, worst
    in-band against its bound, highest >50 Hz ratio, TRS/RRS range, against PID and TVC."""
    cases = [(rec, c) for seed, rec, c in _cases([row])]
    bs = [c["backstepping"] for _, c in cases]
    ok = [x for x in bs if "error" not in x]
    if not ok:
        return [f"**0/{len(bs)}: {_failure(bs[0]['error'])}**" if bs else "—"] + ["—"] * 5
    worst = max(ok, key=lambda x: x["inband_rms_error"] / x["inband_bound"])
    corr = min(x["correlation"] for x in ok)
    high = max(x["high_band_ratio"] for x in ok)
    lo, hi = min(x["trs_rrs_min"] for x in ok), max(x["trs_rrs_max"] for x in ok)
    worse = [_not_worse(c) for _, c in cases]
    passed = sum(x.get("passed", False) for x in ok)
    b = bound_spec(None)
    inband, bound = worst["inband_rms_error"], worst["inband_bound"]
    return [_flag(f"{passed}/{len(bs)}", passed == len(bs)),
            _flag(_pct(corr, 2, False), corr >= b["correlation"]),
            _flag(f"{_pct(inband, 2, False)} ({_pct(bound, 2, False)})", inband <= bound),
            _flag(f"{high:.2f}", high <= b["high_band_ratio"]),
            _flag(f"{lo:.2f}–{hi:.2f}", lo >= b["trs_rrs_min"] and hi <= b["trs_rrs_max"]),
            _flag(f"{sum(w is True for w in worse)}/{len(worse)}", all(w is True for w in worse))]


def markdown(rows: list[dict]) -> str:
    """The README's tables: one row per table, then every bound with its count."""
    head = ("| seed | table | valve fit | oil column fit | mass fit | specimen frequency | "
            "loops meeting margins on the truth | backstepping cases passing | lowest "
            "correlation | worst in-band (bound) | highest >50 Hz / noise | TRS/RRS | "
            "in band ≤ PID and TVC | El Centro first pass: plain / rehearsed |")
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for r in rows:
        t = r["truth"]
        if "commission_error" in r:
            lines.append(f"| {r['seed']} | {_table_cell(t)} | **commissioning failed: "
                         f"{r['commission_error'][:60]}** |" + " |" * 11)
            continue
        f, m = r["fit_errors"], r["margins"]
        met = sum(x["met_on_truth"] for x in m.values())
        spec = ("— " if not f["specimen_present"] else
                "**missed**" if "specimen_frequency" not in f else
                _flag(_pct(f["specimen_frequency"], 2), abs(f["specimen_frequency"]) <= 0.02))
        plain = r.get("runs", {}).get(f"backstepping/{RECORDS[0]}", {})
        reh = next(iter(r.get("rehearsed", {}).values()), {})
        first = (f"{_pct(plain.get('first_pass_inband'), 2, False)} / "
                 + (f"**{_failure(reh['error'])}**" if "error" in reh else
                    _flag(_pct(reh.get("first_pass_inband"), 2, False),
                          reh.get("first_pass_inband", 1.0) <= REHEARSED_BOUND)))
        lines.append("| " + " | ".join([
            str(r["seed"]), _table_cell(t),
            _flag(_pct(f["valve_bandwidth"], 2), abs(f["valve_bandwidth"]) <= 0.10),
            _flag(_pct(f["oil_column"], 1), abs(f["oil_column"]) <= 0.05),
            _flag(_pct(f["moving_mass"], 1), abs(f["moving_mass"]) <= 0.03), spec.strip(),
            _flag(f"{met}/{len(m)}", met == len(m)), *_backstepping_cells(r), first]) + " |")
    return "\n".join(lines) + "\n\n" + aggregate_markdown(summary(rows))


def aggregate_markdown(s: dict) -> str:
    """Each done-when bound: what it asks, what was measured, met or not."""
    n, cases = s["tables"], s["backstepping_cases"]

    def share(k, of, need=SHARE_BOUND):
        ok = of > 0 and k / of >= need
        return f"{k}/{of} ({100 * k / of:.0f} %)" if of else "—", "met" if ok else "**not met**"

    def every(k, of):
        return f"{k}/{of}", "met" if of and k == of else "**not met**"

    rows = [("commissioning never trips, never refused", *every(n - s["commission_failed"], n)),
            ("valve bandwidth within 10 %", *every(s["valve_within_10pct"], s["fitted"])),
            ("oil-column frequency within 5 %", *every(s["oil_column_within_5pct"],
                                                       s["fitted"])),
            ("moving mass within 3 %", *every(s["mass_within_3pct"], s["fitted"])),
            ("specimen frequency within 2 % (of tables with a specimen)",
             *every(s["specimen_within_2pct"], s["specimens"])),
            ("every designed loop meets its margins on the truth, ≥ 95 % of tables",
             *share(s["tables_all_loops_met_on_truth"], n)),
            ("no designed loop unstable on the truth (linear, friction-free margins)",
             *every(s["loops"] - s["loops_unstable_on_truth"], s["loops"])),
            ("every run completes: no divergence, trip or refusal (runs on the truth; "
             f"{s['runs_refused_not_designed']} refused as not designed)",
             *every(s["runs"] - s["run_errors"], s["runs"])),
            ("backstepping meets the whole bound, ≥ 95 % of table × record cases",
             *share(s["backstepping_cases_passed"], cases)),
            ("… correlation ≥ 99 %", *share(s["backstepping_correlation_passed"], cases)),
            ("… in-band ≤ max(2 %, 1.2 × noise floor)",
             *share(s["backstepping_inband_rms_error_passed"], cases)),
            ("… >50 Hz content ≤ 1.5 × noise", *share(s["backstepping_high_band_ratio_passed"],
                                                      cases)),
            ("… TRS/RRS within −10/+30 %", *share(s["backstepping_trs_passed"], cases)),
            ("backstepping never worse than PID or TVC in band",
             *every(s["backstepping_not_worse_in_band"], cases)),
            ("rehearsed first pass ≤ 3 % in band (El Centro; of the rehearsals that ran)",
             *every(s["rehearsed_first_pass_within_3pct"], s["rehearsed_runs"])),
            ("every rehearsal completes", *every(s["rehearsed_runs"],
                                                 s["rehearsed_runs"] + s["rehearsed_errors"]))]
    lines = ["| bound | measured | |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"
