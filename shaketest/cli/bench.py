"""`shaketest bench`: speed benchmarks (real-time factors and ratios), never timed unit tests."""

from __future__ import annotations

import typer

from .common import JSON


def register(app: typer.Typer) -> None:
    @app.command()
    def bench(json_out: bool = JSON):
        """Closed-loop real-time factor at 10 kHz per controller vs a solve_ivp baseline."""
        from .. import bench_kernel
        from .output import console, print_json

        rows = bench_kernel.run()
        if json_out:
            print_json({"kernel": rows})
            return
        from rich.table import Table

        t = Table(title="simulation kernel: paper preset, sine 2 Hz 0.2 g, 10 kHz control, "
                        "one core")
        for col in ("controller", "real-time factor", "solve_ivp baseline", "ratio",
                    "first call", "numba cache"):
            t.add_column(col, justify="right")
        for r in rows:
            cache = ("loaded, no recompile" if r["cache_misses"] == 0 and r["cache_hits"] > 0
                     else f"{r['cache_misses']} compiled")
            t.add_row(r["controller"], f"{r['real_time_factor']:.0f}×",
                      f"{r['baseline_real_time_factor']:.3f}×",
                      f"{r['speedup_vs_solve_ivp']:.0f}×", f"{r['first_call_s']:.2f} s", cache)
        console.print(t)
