"""`shaketest commission`: measure an unknown table, fit it, design its loops (TABLE.toml).

Method and equations: docs/commissioning.md.
"""

from __future__ import annotations

from pathlib import Path

import typer

from .common import BACKEND, JSON, OVERWRITE, PLANT, SEED, checked_output


def register(app: typer.Typer) -> None:
    @app.command()
    def commission(plant: str = PLANT, backend: str = BACKEND, seed: int = SEED,
                   datasheet: str = typer.Option(None, "--datasheet", help="Plant file of what "
                                                 "the lab knows (default: what the controllers "
                                                 "of --plant know, its [controller_model])."),
                   output: Path = typer.Option(Path("TABLE.toml"), "--output", "-o"),
                   rig_controller: str = typer.Option(
                       None, "--rig-controller", help="On a rig that takes settings over the "
                       "protocol: the controller whose designed settings are sent at the end "
                       "(default: the one the rig ran when the commissioning began)."),
                   overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Commission a table: first contact, measure, fit, design gains, write TABLE.toml."""
        from ..backends.url import parse_backend_url
        from ..commission.run import commission as run
        from ..commission.run import provenance, table_opener
        from ..commission.twin import write_table
        from ..errors import InputError
        from ..plant.presets import load_preset
        from ..plant.table import knowledge_of
        from .output import console, print_json

        if output.suffix != ".toml":
            raise InputError(f"--output {output}: a table file ends in .toml")
        checked_output(output, inputs={"--plant": plant, "--datasheet": datasheet},
                       overwrite=overwrite)
        sim = parse_backend_url(backend).kind == "sim"
        if not sim and datasheet is None:
            raise InputError(f"--backend {backend}: give the table's --datasheet (a plant "
                             f"file of its nominal hydraulics, mass and limits)")
        truth = load_preset(plant) if sim else None
        ds = load_preset(datasheet) if datasheet else knowledge_of(truth)
        outcomes: list = []
        result = run(table_opener(backend, truth, seed, None if sim else outcomes), ds)
        prov = provenance(result, datasheet or "")
        summary = result.summary(str(output))
        if not sim:  # the rig's own controller closes the loop: its designed settings
            final = _set_designed(backend, result, outcomes, rig_controller)
            rig = {f"session_{i + 1}": o.as_dict() for i, o in enumerate(outcomes)}
            if final is not None:
                rig["designed"] = final.as_dict()
            prov["rig_settings"] = summary["rig_settings"] = rig
        write_table(output, result.twin, f"commissioned from {result.info.name}", prov)
        if json_out:
            print_json(summary)
            return
        _print(console, summary, sim)



def _set_designed(backend: str, result, outcomes: list, controller: str | None):
    """Send the designed settings of ``controller`` (default: the one the rig ran first) to
    a rig that takes them; None when its design does not meet the margins (nothing sent)."""
    from ..backends import make_backend
    from ..commission.rig_settings import SettingsOutcome, set_on_rig
    from ..errors import InputError
    from ..plant.settings import ControllerSettings

    first = outcomes[0] if outcomes else None
    name = controller or (first.active_before if first and first.active_before else None)
    if name is None:  # the rig takes no settings: the operator sets them all (printed)
        return None
    if name not in result.designs:
        raise InputError(f"--rig-controller {name}: designed are "
                         f"{', '.join(result.designs)}")
    if not result.designs[name].met:
        return SettingsOutcome(name, "", "not sent", "its design does not meet the margins")
    return set_on_rig(make_backend(backend), ControllerSettings.of(result.twin, name))


def _print(console, s: dict, sim: bool) -> None:
    v, o = s["valve"], s["oil_column"]
    console.print(f"valve: order {v['order']}, {v['bandwidth_hz']:.1f} Hz"
                  + (f", ζ {v['damping']:.2f}" if v["damping"] else ""), highlight=False)
    console.print(f"oil column: {o['frequency_hz']:.1f} Hz, ζ {o['damping']:.2f}; moving "
                  f"mass {s['moving_mass_kg']:.1f} kg", highlight=False)
    sp = s["specimen"]
    console.print("specimen: " + (f"{sp['mass_kg']:.1f} kg at {sp['frequency_hz']:.2f} Hz, ζ "
                                  f"{sp['damping']:.3f}" if sp else "none found"),
                  highlight=False)
    fr = s["friction"]
    console.print(f"friction ({fr['source']}): F_c {fr['coulomb_n']:.4g} N, F_s "
                  f"{fr['static_n']:.4g} N, v_s {fr['stribeck_velocity_m_s']:.3g} m/s, σ2 "
                  f"{fr['sigma2_n_s_m']:.3g} N·s/m, σ0 {fr['sigma0_n_m']:.3g} N/m, σ1 "
                  f"{fr['sigma1_n_s_m']:.3g} N·s/m", highlight=False)
    for name, d in s["margins"].items():
        verdict = "meets the margins" if d["met"] else f"does not (limited by {d['limiting']})"
        tc = d.get("twin_check")
        if tc and tc["played"]:
            verdict += (", plays on the twin" if not tc["backed_off"] else
                        f", plays on the twin after {tc['backed_off']} step(s) back")
        gains = ", ".join(f"{k} = {val:g}" for k, val in d["gains"].items()
                          if not isinstance(val, bool))
        console.print(f"{name}: modulus {d['modulus_margin']:.2f}, gain "
                      f"{d.get('gain_margin_db', float('inf')):.1f} dB, phase "
                      f"{d.get('phase_margin_deg', 180.0):.0f}° — {verdict}", highlight=False)
        if not sim:  # the rig's own controller closes the loop: the operator sets these
            sent = s.get("rig_settings", {}).get("designed", {})
            if sent.get("controller") == name and sent.get("status") == "in effect":
                console.print(f"  sent to the rig, in effect (settings {sent['id']}): {gains}",
                              highlight=False)
            else:
                console.print(f"  set the rig's {name} to: {gains}", highlight=False)
    for step, o in s.get("rig_settings", {}).items():
        console.print(f"rig settings, {step.replace('_', ' ')} ({o['controller']}): "
                      f"{o['status']} — {o['message']}", highlight=False)
    v = s.get("verification")
    if v:
        console.print("verification (backstepping, drive → acceleration, table vs twin): "
                      + (f"tripped: {v['tripped']}" if v["tripped"] else
                         f"median {100 * v['median_difference']:.1f} %, largest "
                         f"{100 * v['max_difference']:.1f} % over {v['band_hz'][0]:g}–"
                         f"{v['band_hz'][1]:g} Hz"), highlight=False)
    _print_sines(console, v)
    console.print(f"table: {s['table']}", highlight=False)


def _print_sines(console, v: dict | None) -> None:
    if not v or ("sines" not in v and "sines_tripped" not in v):
        return
    if v.get("sines_tripped"):
        console.print(f"verification sines: tripped: {v['sines_tripped']}", highlight=False)
        return
    console.print("verification sines (backstepping, table acceleration / command; table vs "
                  "twin):", highlight=False)
    for r in v["sines"]:
        console.print(f"  {r['frequency_hz']:5.1f} Hz, {1e3 * r['amplitude_m']:.3g} mm: table "
                      f"{r['measured_ratio']:.3f} {r['measured_phase_deg']:+.1f}°, twin "
                      f"{r['predicted_ratio']:.3f} {r['predicted_phase_deg']:+.1f}° (ratio "
                      f"{r['ratio_to_prediction']:.3f}, {r['phase_difference_deg']:+.1f}°)",
                      highlight=False)

