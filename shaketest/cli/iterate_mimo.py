"""`shaketest iterate` on a multi-axis plant: the MIMO chain (docs/multiaxis-chain.md)."""

from __future__ import annotations

from ..errors import InputError
from ..signals.units import G


def _pct(fraction: float) -> str:
    return f"{100 * fraction:.2f}%"


def _table(run, title):
    from rich import box
    from rich.table import Table

    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 1, 0, 0),
              caption="per driven axis: correlation, peak and in-band RMS error; coupling: "
                      "RMS of an undriven axis over the driven one's; pass 0: diagonal "
                      "inverse (no cross-axis compensation)", caption_justify="left")
    t.add_column("#", justify="right")
    for d in run.driven:
        for col in ("corr.", "peak", "in-band"):
            t.add_column(f"{d} {col}", justify="right", no_wrap=True)
    rotations = ("roll", "pitch", "yaw")  # held, not driven: reported against their limits
    undriven = [d for d in run.dofs if d not in run.driven and d not in rotations]
    for d in undriven:
        t.add_column(f"{d} coupling", justify="right")
        t.add_column(f"{d} in band", justify="right")
    held = [d for d in ("roll", "pitch") if d in run.dofs]
    for d in held:
        t.add_column(f"{d}/limit", justify="right")
    fight = "yaw" in run.dofs and "roll" not in run.dofs  # a triaxial table has no redundancy
    if "yaw" in run.dofs:
        t.add_column("yaw/limit", justify="right")
    if fight:
        t.add_column("fight/rated", justify="right")
    rows = ([run.baseline] if run.baseline is not None else []) + run.passes
    for p in rows:  # as stored: a resumed run's earlier passes are read back so
        m = p.metrics.as_dict()
        cells = [str(p.index)]
        for d in run.driven:
            a = m["axes"][d]
            cells += [f"{100 * a['correlation']:.3f}%", _pct(a["peak_error_fraction"]),
                      _pct(a["inband_rms_error_fraction"])]
        for d in undriven:
            cells += [_pct(m["coupling_rms_fraction"][d]),
                      _pct(m["coupling_inband_rms_fraction"][d])]
        cells += [_pct(m["rotation_peak_fraction_of_limit"][d]) for d in held]
        if "yaw" in run.dofs:
            cells.append(_pct(m["yaw_peak_fraction_of_limit"]))
        if fight:
            cells.append(_pct(m["force_fight_peak_fraction_of_rated"] or 0.0))
        t.add_row(*cells)
    return t


def iterate_mimo(*, record, components, axes, specimen, pga, band, fit_stroke, controller,
                 plant, backend, seed, config, output, resume, inverse, unsupported,
                 json_out) -> None:
    """Run (``resume``: continue that file; ``inverse``: with an earlier identification) the
    MIMO chain and print one row per pass (``unsupported``: option -> given)."""
    from ..backends import parse_backend_url
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from .output import console, err_console, print_json

    url = parse_backend_url(backend)
    if url.kind == "files":
        raise InputError(f"--backend {backend}: a multi-axis plant runs on the simulator "
                         "(--backend sim) or a rig (--backend rig://HOST:PORT)")
    if specimen and not url.simulated:
        raise InputError(f"--specimen with --backend {backend}: a rig serves its own table; "
                         "put the specimen on there")
    for option, given in unsupported.items():
        if given:
            raise InputError(f"{option} is not available on a multi-axis plant ({plant})")
    test = EarthquakeTest(record=record, pga_g=pga, plant=plant, controller=controller,
                          seed=seed, components=components, axes=axes,
                          fit_stroke=fit_stroke, config=config,
                          plant_overrides={"specimen.enabled": True} if specimen else {},
                          inverse=None if inverse is None else str(inverse),
                          backend=url.text)
    live = err_console if json_out else console

    def on_pass(run, p):
        worst = p.metrics.worst_inband_error
        live.print(f"pass {p.index} ({p.compensation}): worst in-band error {_pct(worst)}",
                   highlight=False)

    if resume is not None:
        output = resume
    run = run_earthquake_test(test, output, resume=resume is not None, on_pass=on_pass)
    rotd = run.rotd
    if json_out:
        print_json({"artifact": str(output), "record": record, "plant": plant,
                    "backend": backend,
                    "components": run.reference.meta["components"],
                    "driven": list(run.driven), "pga_g": pga, "controller": controller,
                    "baseline": None if run.baseline is None else run.baseline.metrics.as_dict(),
                    "iterations": [dict(p.metrics.as_dict(), iteration=p.index)
                                   for p in run.passes],
                    "stop_reason": run.stop_reason or "",
                    "rotd_last_pass": None if rotd is None else {
                        k: v for k, v in rotd.items() if k.startswith("rotd")}})
        return
    comps = ", ".join(f"{a}={r}" for a, r in run.reference.meta["components"].items())
    console.print(_table(run, f"{comps} at {pga:g} g — {controller} on {plant}"))
    if rotd is not None:
        console.print(f"RotD50 achieved/reference {rotd['rotd50_ratio_min']:.3f}–"
                      f"{rotd['rotd50_ratio_max']:.3f}, RotD100 {rotd['rotd100_ratio_min']:.3f}–"
                      f"{rotd['rotd100_ratio_max']:.3f} over 1–20 Hz", highlight=False)
    console.print(f"PGA per axis {pga:g} g = {pga * G:.3f} m/s²; artifact: {output}",
                  highlight=False)
