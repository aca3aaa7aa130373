"""The report of a resonance search, a sine-beat, a friction identification and a played drive.

Each kind gets what a lab engineer looks for first: its results as findings and a table, and
one or two figures drawn from the stored series (the sweep's per-cycle amplitude control and
distortion with the transmissibility it searched; the beats against their command; the
Stribeck curve measured and fitted; the drive played and what the table did). The numbers
shown are the ones the stage stored (docs/qualification-sweep.md,
docs/friction-identification.md); nothing here judges a PASS/FAIL, as those tests have none.
"""

from __future__ import annotations

import numpy as np

from . import style
from .runs import OTHER_KINDS as KINDS  # noqa: F401  (sections asks here)
from .runs import Run
from .style import Plot
from .tables import Table

NAMES = {"sweep": "resonance searches", "beat": "sine-beat tests",
         "friction": "friction identifications", "play": "played drives"}


# ------------------------------------------------------------------------ findings, tables

def findings(run: Run) -> list[str]:
    """One-sentence results of the run."""
    art, m = run.art, run.art.attrs.get("metrics") or {}
    if run.kind == "sweep":
        res = art.attrs.get("resonances") or []
        found = "; ".join(f"{r['frequency_hz']:.5g} Hz, damping {100 * r['damping_ratio']:.3g} %"
                          for r in res) or "none (no specimen channel, or no peak)"
        return [f"Resonances found: {found}.",
                f"Table amplitude within {m.get('amplitude_error_max_pct', float('nan')):.3g} % "
                f"of the command (RMS {m.get('amplitude_error_rms_pct', float('nan')):.3g} %) "
                f"over {m.get('cycles', '?')} cycles; THD at most "
                f"{m.get('thd_max_pct', float('nan')):.3g} %, median "
                f"{m.get('thd_median_pct', float('nan')):.3g} %."]
    if run.kind == "beat":
        beats = m.get("beats") or []
        peaks = [b["peak_error_pct"] for b in beats] or [float("nan")]
        return [f"{len(beats)} beats: fitted amplitude within "
                f"{m.get('amplitude_error_max_pct', float('nan')):.3g} % of the command, raw "
                f"peaks {min(peaks):+.3g} to {max(peaks):+.3g} % (friction spikes and noise "
                "count in a raw peak)."]
    if run.kind == "friction":
        return [f"Identified model (paste into a plant file):\n{art.attrs.get('toml', '')}"]
    acc = np.abs(art.array("response/acceleration")).max()
    disp = np.abs(art.array("response/displacement")).max()
    return [f"Played {art.array('drive').size / float(art.attrs['fs']):.3g} s "
            f"({art.attrs.get('limit_check', 'limit-checked')}); table peaks "
            f"{1e3 * disp:.3g} mm and {style.to_g(acc):.3g} g."]


def table(run: Run) -> Table | None:
    """The run's results as a table (None when its findings say it all)."""
    art = run.art
    if run.kind == "sweep":
        rows = [[f"{r['frequency_hz']:.6g}", f"{100 * r['damping_ratio']:.4g}",
                 f"{100 * r.get('damping_half_power', float('nan')):.4g}",
                 f"{r['amplification']:.4g}"] for r in art.attrs.get("resonances") or []]
        return Table("Resonances (transmissibility fit)", ["frequency (Hz)", "damping (%)",
                     "half-power damping (%)", "amplification"], rows, [False] * len(rows))
    if run.kind == "beat":
        beats = (art.attrs.get("metrics") or {}).get("beats") or []
        rows = [[str(b["beat"]), f"{b['command_peak_g']:.4f}", f"{b['peak_g']:.4f}",
                 f"{b['peak_error_pct']:+.2f}", f"{b['amplitude_g']:.4f}",
                 f"{b['amplitude_error_pct']:+.2f}",
                 "—" if b.get("specimen_peak_g") is None else f"{b['specimen_peak_g']:.4f}"]
                for b in beats]
        return Table("Beats", ["beat", "command peak (g)", "peak (g)", "peak error (%)",
                               "fitted amplitude (g)", "error (%)", "specimen peak (g)"],
                     rows, [False] * len(rows))
    if run.kind == "friction":
        model, errors = art.attrs.get("model") or {}, art.attrs.get("model_errors") or {}
        units = art.attrs.get("model_units") or {}
        rows = [[k, f"{v:.6g}", "—" if errors.get(k) is None else f"{errors[k]:.2g}",
                 units.get(k, "")] for k, v in model.items() if isinstance(v, (int, float))]
        return Table("Identified friction model", ["parameter", "value", "± 1σ", "units"],
                     rows, [False] * len(rows))
    return None


def summary(runs: list[Run]) -> Table:
    """One row per run of a kind: its label and first finding."""
    rows = [[r.label, findings(r)[0].splitlines()[0]] for r in runs]
    return Table(NAMES[runs[0].kind].capitalize(), ["run", "result"], rows, [False] * len(rows))


# ---------------------------------------------------------------------------------- figures

def figures(run: Run, prefix: str) -> list[Plot]:
    """The run's figures."""
    return {"sweep": _sweep, "beat": _beat, "friction": _friction, "play": _play}[run.kind](
        run, prefix)


def _sweep(run: Run, prefix: str) -> list[Plot]:
    art = run.art
    keep = ~art.array("cycles/ramp").astype(bool) if "cycles/ramp" in art.datasets else ...
    f = art.array("cycles/frequency")[keep]
    fig, axes = style.new_figure(3 if "transmissibility/frequency" in art.datasets else 2, 1,
                                 f"{run.title}", sharex=True)
    a0, a1 = axes[0, 0], axes[1, 0]
    a0.semilogx(f, style.to_g(art.array("cycles/command_amplitude")[keep]), color=style.IDEAL,
                ls="--", lw=1.0, label="command")
    a0.semilogx(f, style.to_g(art.array("cycles/amplitude")[keep]), color=style.ACHIEVED, lw=0.9,
                label="measured fundamental")
    a0.set_ylabel("table acceleration (g)")
    a1.semilogx(f, 100 * art.array("cycles/thd")[keep], color=style.ACHIEVED, lw=0.9)
    a1.set_ylabel("THD per cycle (%)")
    if "transmissibility/frequency" in art.datasets:
        ft = art.array("transmissibility/frequency")
        show = (ft >= f.min()) & (ft <= f.max())
        axes[2, 0].loglog(ft[show], art.array("transmissibility/magnitude")[show],
                          color=style.ACHIEVED, lw=0.9)
        axes[2, 0].set_ylabel("transmissibility |specimen/table|")
    axes[-1, 0].set_xlabel("frequency (Hz)")
    style.plain_log_ticks(axes[-1, 0])
    style.legend(a0, loc="lower right")
    return [Plot(f"{prefix}-sweep", (
        f"{run.title}: per cycle of the sweep (its ramps left out), the commanded and measured "
        "fundamental of the table acceleration (g) and its harmonic distortion, and the "
        "transmissibility specimen/table the resonance search fitted "
        "(docs/qualification-sweep.md)."), fig)]


def _beat(run: Run, prefix: str) -> list[Plot]:
    art = run.art
    fs = float(art.attrs["fs"])
    cmd, acc = art.array("command/acceleration"), art.array("response/acceleration")
    t = np.arange(acc.size) / fs
    specimen = "response/specimen_acceleration" in art.datasets
    fig, axes = style.new_figure(2 if specimen else 1, 1, run.title, sharex=True)
    axes[0, 0].plot(t, style.to_g(acc), color=style.ACHIEVED, lw=0.6, label="measured")
    axes[0, 0].plot(t, style.to_g(cmd), color=style.IDEAL, ls="--", lw=0.8, label="command")
    axes[0, 0].set_ylabel("table acceleration (g)")
    style.legend(axes[0, 0], headroom=0.25, loc="upper right", ncols=2)
    if specimen:
        axes[1, 0].plot(t, style.to_g(art.array("response/specimen_acceleration")),
                        color="tab:purple", lw=0.6)
        axes[1, 0].set_ylabel("specimen acceleration (g)")
    axes[-1, 0].set_xlabel("time (s)")
    return [Plot(f"{prefix}-beats", (
        f"{run.title}: the table acceleration (g) against the commanded sine-beats"
        + (", and the specimen's response" if specimen else "") + "."), fig)]


def _friction(run: Run, prefix: str) -> list[Plot]:
    art = run.art
    v, force = art.array("stribeck/velocity"), art.array("stribeck/force")
    fig, axes = style.new_figure(1, 1, run.title)
    ax = axes[0, 0]
    ax.plot(v, force, "o", color=style.ACHIEVED, ms=4, label="measured (constant velocity)")
    if "stribeck/fitted_force" in art.datasets:
        order = np.argsort(v)
        ax.plot(v[order], art.array("stribeck/fitted_force")[order], color=style.REFERENCE,
                lw=1.0, label="fitted Stribeck curve")
    ax.set_xlabel("velocity (m/s)")
    ax.set_ylabel("friction force (N)")
    style.legend(ax, loc="lower right")
    return [Plot(f"{prefix}-stribeck", (
        f"{run.title}: friction force F_f = A_p p_L − M a at each constant-velocity run, both "
        "directions, and the Stribeck curve fitted to it (docs/friction-identification.md)."),
        fig)]


def _play(run: Run, prefix: str) -> list[Plot]:
    art = run.art
    fs = float(art.attrs["fs"])
    drive, disp = art.array("drive"), art.array("response/displacement")
    t = np.arange(drive.size) / fs
    fig, axes = style.new_figure(2, 1, run.title, sharex=True)
    axes[0, 0].plot(t, style.to_mm(drive), color=style.IDEAL, ls="--", lw=0.9, label="drive")
    axes[0, 0].plot(t, style.to_mm(disp), color=style.ACHIEVED, lw=0.8, label="measured")
    axes[0, 0].set_ylabel("table displacement (mm)")
    style.legend(axes[0, 0], headroom=0.25, loc="upper right", ncols=2)
    axes[1, 0].plot(t, style.to_g(art.array("response/acceleration")), color=style.ACHIEVED,
                    lw=0.6)
    axes[1, 0].set_ylabel("table acceleration (g)")
    axes[1, 0].set_xlabel("time (s)")
    return [Plot(f"{prefix}-played", (
        f"{run.title}: the drive (displacement command, mm) and the table's measured "
        "displacement (mm) and acceleration (g)."), fig)]
