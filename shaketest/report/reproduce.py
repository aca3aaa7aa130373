"""`shaketest reproduce`: the paper's two experiments on the simulated ``paper`` table.

1. Sine test, 2 Hz at 0.2 g (paper Figs. 7–9), with PID and with backstepping
   (:func:`shaketest.chain.sine.run_sine`).
2. El Centro at 0.26 g, band 0.25–20 Hz, 5 iterations (paper Figs. 10–15), with PID and with
   backstepping (:func:`shaketest.chain.earthquake.run_earthquake_test`, pretest included).

The four artifacts are written into the output directory with the report of all four
(:func:`shaketest.report.build.build_report`), which opens with a table of the paper's
published numbers (Sec. 4) beside ours. The paper does not say which distortion convention it
uses; ours is the THD relative to the fundamental (``acc_thd_fundamental_pct``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..signals.units import G
from .tables import Table

CONTROLLERS = ("pid", "backstepping")
SINE_FREQ_HZ, SINE_AMPLITUDE_G = 2.0, 0.2
RECORD, PGA_G, ITERATIONS = "elcentro", 0.26, 5
#: the artifacts written into the output folder
ARTIFACT_NAMES = tuple(f"{kind}-{ctrl}.h5" for kind in ("sine", RECORD) for ctrl in CONTROLLERS)


@dataclass(frozen=True)
class PaperRow:
    """A number the paper publishes for PID and backstepping, and where ours comes from.

    ``source`` is ``("sine", key)`` into :meth:`shaketest.chain.sine.SineResult.metrics` (already in
    percent) or ``("iterate", key)`` into :meth:`shaketest.signals.metrics.Metrics.as_dict`;
    ``scale`` converts ours to ``unit``.
    """

    quantity: str
    unit: str
    pid: float
    backstepping: float
    source: tuple
    scale: float = 1.0


PAPER_ROWS = (
    PaperRow("sine 2 Hz 0.2 g: acceleration distortion", "%", 19.0, 5.0,
             ("sine", "acc_thd_fundamental_pct")),
    PaperRow("sine 2 Hz 0.2 g: acceleration peak error", "%", 56.0, 6.0,
             ("sine", "acc_peak_error_pct")),
    PaperRow("sine 2 Hz 0.2 g: displacement distortion", "%", 4.0, 0.2,
             ("sine", "disp_thd_fundamental_pct")),
    PaperRow("El Centro 0.26 g, 5 iterations: peak error", "%", 14.0, 4.2,
             ("iterate", "peak_error_fraction"), 100.0),
    PaperRow("El Centro 0.26 g, 5 iterations: correlation", "%", 88.0, 97.0,
             ("iterate", "correlation"), 100.0),
    PaperRow("El Centro 0.26 g, 5 iterations: PSD deviation peak", "g²/Hz", 2.9e-5, 1.3e-6,
             ("iterate", "psd_deviation_g2_per_hz")),
)


@dataclass
class ReproduceResult:
    """What :func:`run_reproduce` made: artifacts, the comparison rows, the report, timing."""

    artifacts: list
    rows: list
    table: Table
    report: object
    seconds: float
    metrics: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"artifacts": [str(p) for p in self.artifacts], "paper_vs_ours": self.rows,
                "seconds": self.seconds, "report": self.report.as_dict()}


def run_sines(output_dir: Path, on_step=None) -> tuple[list[Path], dict]:
    """The 2 Hz, 0.2 g sine test with each controller; artifacts and metrics per controller."""
    from ..artifacts import write_artifact
    from ..backends import make_backend
    from ..chain.sine import SineSpec, run_sine, sine_artifact

    paths, metrics = [], {}
    for ctrl in CONTROLLERS:
        _say(on_step, f"sine {SINE_FREQ_HZ:g} Hz {SINE_AMPLITUDE_G:g} g with {ctrl}")
        spec = SineSpec(SINE_FREQ_HZ, SINE_AMPLITUDE_G * G)
        table = make_backend("sim", plant="paper", controller=ctrl, seed=0)
        with table:
            result = run_sine(table, spec)
        params = {"freq_hz": SINE_FREQ_HZ, "amplitude_g": SINE_AMPLITUDE_G,
                  "controller": ctrl, "plant": "paper", "backend": "sim", "seed": 0}
        path = output_dir / f"sine-{ctrl}.h5"
        write_artifact(path, sine_artifact(result, table.info, params))
        paths.append(path)
        metrics[ctrl] = result.metrics()
    return paths, metrics


def run_earthquakes(output_dir: Path, on_step=None) -> tuple[list[Path], dict]:
    """El Centro at 0.26 g, 5 iterations, with each controller; artifacts and final metrics."""
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from ..chain.iterate import IterateConfig

    paths, metrics = [], {}
    for ctrl in CONTROLLERS:
        _say(on_step, f"{RECORD} {PGA_G:g} g, {ITERATIONS} iterations with {ctrl}")
        test = EarthquakeTest(record=RECORD, pga_g=PGA_G, controller=ctrl, plant="paper",
                              backend="sim", seed=0,
                              config=IterateConfig(iterations=ITERATIONS))
        path = output_dir / f"{RECORD}-{ctrl}.h5"
        run = run_earthquake_test(test, path)
        paths.append(path)
        metrics[ctrl] = run.completed[-1].metrics.as_dict()
    return paths, metrics


def paper_table(metrics: dict) -> tuple[Table, list[dict]]:
    """The paper's numbers beside ours, as a report table and as JSON-ready rows."""
    rows, cells = [], []
    for r in PAPER_ROWS:
        kind, key = r.source
        ours = {c: metrics[kind][c][key] * r.scale for c in CONTROLLERS}
        rows.append({"quantity": r.quantity, "unit": r.unit, "paper_pid": r.pid,
                     "paper_backstepping": r.backstepping, "ours_pid": ours["pid"],
                     "ours_backstepping": ours["backstepping"]})
        fmt = _fmt_psd if r.unit == "g²/Hz" else _fmt_corr if "correlation" in key else _fmt_pct
        paper = _fmt_psd if r.unit == "g²/Hz" else (lambda x: f"{x:g} %")
        cells.append([r.quantity, f"{paper(r.pid)} → {paper(r.backstepping)}",
                      f"{fmt(ours['pid'])} → {fmt(ours['backstepping'])}"])
    table = Table("The paper's published numbers beside ours (PID → backstepping)",
                  ["quantity", "paper (Tang & Tian 2016)", "shaketest, simulated paper table"],
                  cells, [False] * len(cells),
                  "Paper: Sec. 4 text. Ours: the stored metrics of the artifacts in this "
                  "directory (recomputed and checked below). Distortion = THD relative to the "
                  "fundamental; peak errors are signed for the sine, unsigned for El Centro.")
    return table, rows


def _fmt_pct(x: float) -> str:
    """Percent to three significant digits (one decimal from 10 % up)."""
    return f"{x:.3g} %" if abs(x) < 10 else f"{x:.1f} %"


def _fmt_corr(x: float) -> str:
    """A correlation in percent with the decimals that show its distance from 100 %."""
    from .style import corr_pct

    return corr_pct(x / 100)


def _fmt_psd(x: float) -> str:
    return f"{x:.2g} g²/Hz"


def _say(on_step, text: str) -> None:
    if on_step is not None:
        on_step(text)


def run_reproduce(output_dir, formats=("html", "pdf", "png"),
                  on_step: Callable[[str], None] | None = None) -> ReproduceResult:
    """Run both experiments with both controllers and write artifacts and report.

    Parameters
    ----------
    output_dir : path-like
        Gets ``sine-{pid,backstepping}.h5``, ``elcentro-{pid,backstepping}.h5`` and the report
        (``report.html``, ``report.pdf``, ``figures/``).
    formats : sequence of str
        Report formats (see :func:`shaketest.report.build.build_report`).
    on_step : callable, optional
        Called with a line of text before each experiment and before the report.

    Raises
    ------
    ArtifactError
        If the output directory cannot be written.
    """
    from .build import build_report, parse_formats

    formats = parse_formats(formats)
    t0 = time.perf_counter()
    out = Path(output_dir)
    sine_paths, sine_metrics = run_sines(out, on_step)
    eq_paths, eq_metrics = run_earthquakes(out, on_step)
    table, rows = paper_table({"sine": sine_metrics, "iterate": eq_metrics})
    _say(on_step, "report")
    report = build_report(eq_paths + sine_paths, out, formats, extra_tables=[table],
                          title="shaketest reproduce: Tang & Tian (2016) on the simulated "
                                "paper table")
    return ReproduceResult(eq_paths + sine_paths, rows, table, report,
                           time.perf_counter() - t0,
                           {"sine": sine_metrics, "iterate": eq_metrics})
