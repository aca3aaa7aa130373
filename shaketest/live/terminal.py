"""The live view in a terminal, for where no browser is wanted (docs/live.md).

``shaketest watch RUN.h5 --terminal`` redraws one panel in place (rich's ``Live``): the stage
and frame, the peaks of reference, achieved acceleration, error and drive so far, the running
criteria, the passes' convergence, the interlock margins and a sweep's last transmissibility
points. A run's ``--live-terminal`` shares the terminal with the run's own lines, so its
viewer prints instead (``--append``): one line per frame, and the panel when a stage ends.
"""

from __future__ import annotations

from rich import box
from rich.console import Console, Group
from rich.table import Table
from rich.text import Text


def _peak(plots: dict, name: str) -> str:
    y = [v for v in (plots.get(name) or {}).get("y", []) if v is not None]
    return f"{max(map(abs, y)):.3g}" if y else "—"


def _pct(v) -> str:
    return "—" if v is None else f"{100 * v:.2f} %"


def headline(u: dict) -> str:
    """One line: stage, frame, peaks, verdict so far and the lowest margin."""
    f, p = u["frame"], u["plots"]
    frame = "" if f["index"] is None else f" frame {f['index'] + 1}/{f['count']}"
    low = min(u["margins"], key=lambda m: m["margin"], default=None)
    margin = "" if low is None else f" | lowest margin {low['detector']} {_pct(low['margin'])}"
    return (f"[{u['status']}] {u['stage']['label']}{frame} | peak g: ref {_peak(p, 'reference')}"
            f" ach {_peak(p, 'achieved')} err {_peak(p, 'error')} | drive {_peak(p, 'drive')} mm"
            f" | {u['verdict']}{margin}")


def panel(u: dict) -> Group:
    """Everything the page shows, as tables."""
    parts = [Text(headline(u)), Text(u["message"], style="dim")]
    if u["criteria"]:
        t = Table("criterion", "value", "threshold", "status", title="running criteria",
                  box=box.SIMPLE_HEAD, title_justify="left")
        for c in u["criteria"]:
            t.add_row(c["what"], c["value"], c["threshold"], c["verdict"],
                      style=None if c["status"] in ("PASS", "n/a") else "red")
        parts.append(t)
    if u["convergence"]:
        t = Table("pass", "in-band RMS", "RMS", "corr.", "verdict", title="convergence",
                  box=box.SIMPLE_HEAD, title_justify="left")
        for c in u["convergence"]:
            t.add_row(str(c["index"]), _pct(c["inband_rms_error"]), _pct(c["rms_error"]),
                      _pct(c["correlation"]), c["banner"])
        parts.append(t)
    if u["margins"]:
        t = Table("detector", "peak", "threshold", "margin", "lowest", title="interlock margins",
                  box=box.SIMPLE_HEAD, title_justify="left")
        for m in u["margins"]:
            t.add_row(m["detector"], f"{m['peak']:.3g} {m['units']}",
                      f"{m['threshold']:.3g} {m['units']}", _pct(m["margin"]),
                      _pct(m["lowest"]))
        parts.append(t)
    if u["transmissibility"]:
        t = Table("f (Hz)", "table/command", "specimen/table", "THD %",
                  title="transmissibility (last points)", box=box.SIMPLE_HEAD,
                  title_justify="left")
        for q in u["transmissibility"][-5:]:
            t.add_row(f"{q['f']:.3g}", "—" if q["table"] is None else f"{q['table']:.3g}",
                      "—" if q["specimen"] is None else f"{q['specimen']:.3g}",
                      f"{q['thd_pct']:.2g}")
        parts.append(t)
    return Group(*parts)


class TerminalView:
    """``publish`` for :func:`shaketest.live.watch.follow`: redraws in place, or appends."""

    def __init__(self, append: bool = False, console: Console | None = None):
        self.console = console or Console(stderr=True)
        self.append = append
        self.live = None
        self.stage = None
        self.last = None
        if not append:
            from rich.live import Live

            self.live = Live(Text("waiting for the run to start"), console=self.console,
                             auto_refresh=False)
            self.live.start()

    def __call__(self, u: dict) -> None:
        if self.live is not None:
            self.live.update(panel(u), refresh=True)
            return
        stage = (u["stage"]["label"], u["status"])
        if self.last is not None and stage != self.stage:  # a stage ended: its whole panel
            self.console.print(panel(self.last))
        self.stage, self.last = stage, u
        self.console.print(Text(headline(u)), highlight=False)

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()
        elif self.last is not None:
            self.console.print(panel(self.last))
