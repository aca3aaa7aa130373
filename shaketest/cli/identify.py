"""`shaketest pretest | identify | invert | drive`: the identification chain (paper Steps 1–3)."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import typer

from .. import defaults, numbers
from .common import (
    ALLOW_UNDESIGNED,
    BACKEND,
    CONTROLLER,
    JSON,
    OVERWRITE,
    PLANT,
    SEED,
    TABLE,
    checked,
    checked_output,
    dt_option,
    frame_progress,
    given,
    refuse_not_designed,
)

BAND = typer.Option(defaults.BAND_HZ, "--band", help="Identification band LO HI, Hz.")
LEVEL = typer.Option(f"{defaults.PRETEST_LEVEL:g}{defaults.PRETEST_LEVEL_UNITS}", "--level",
                     help="Noise level: table-acceleration RMS in g (0.02 or 0.02g) or drive "
                     "RMS in mm (0.5mm). Not given, the default is lowered on a table that "
                     "cannot play it; a level given is played or refused.")
DURATION = typer.Option(defaults.PRETEST_DURATION_S, "--duration",
                        help="Pretest length including ramps, s.")
WHITE = typer.Option(defaults.PRETEST_WHITE, "--white", help="Quantity with a flat spectrum in "
                     "band: acceleration, velocity or displacement (the drive itself).")


@contextmanager
def _busy(description: str, quiet: bool):
    """A rich spinner on stderr while a stage computes (nothing with --json)."""
    if quiet:
        yield
        return
    from .output import err_console

    with err_console.status(description):
        yield


def _pretest_config(band, level, duration, seed, white, fit_level):
    from ..chain.pretest import PretestConfig, parse_level

    value, units = parse_level(level)
    return PretestConfig(band=(float(band[0]), float(band[1])), level=value,
                         level_units=units, duration=duration, seed=seed, white=white,
                         fit_to_table=fit_level)


def _run_pretest(config, backend, plant, controller, seed, output: Path, quiet: bool) -> dict:
    from ..chain.pretest import pretest_stage

    with frame_progress(f"pretest {config.band[0]:g}–{config.band[1]:g} Hz",
                        not quiet) as on_frame:
        pt, _ = pretest_stage(config, backend, plant, controller, seed, on_frame, output)
    return {"artifact": str(output), "backend": pt.info.name, "band_hz": list(config.band),
            "duration_s": pt.drive.duration, "fs_hz": pt.drive.fs,
            "channels": sorted(pt.response.channels), **pt.levels}


def _print(title: str, rows: list[tuple[str, str]], artifacts: list[str]) -> None:
    from rich.table import Table

    from .output import console

    t = Table(title=title)
    t.add_column("quantity")
    t.add_column("value", justify="right")
    for row in rows:
        t.add_row(*row)
    console.print(t)
    for a in artifacts:
        console.print(f"artifact: {a}")


def _where(key: str) -> str:
    """``max_magnitude_error_below_8hz`` → ``below 8 Hz``."""
    side, f = key.split("_")[-2:]
    return f"{side} {f[:-2]} Hz"


def _impedance_rows(s: dict) -> list[tuple[str, str]]:
    rows = [("band", f"{s['band_hz'][0]:g}–{s['band_hz'][1]:g} Hz"),
            ("estimator", s["method"]),
            ("mean coherence in band", f"{s['mean_coherence']:.5f}"),
            ("worst coherence", f"{s['min_coherence']:.5f} at {s['worst_frequency_hz']:.3g} Hz"),
            ("frequencies regularised (low coherence)", f"{100 * s['fraction_regularized']:.1f} %")]
    dev = s.get("model_deviation")
    if dev:
        for key, value in dev.items():
            if key.startswith("max_magnitude"):
                rows.append((f"|H| vs friction-free model, {_where(key)}",
                             f"{100 * value:.2f} %"))
            elif key.startswith("max_phase"):
                rows.append((f"phase vs friction-free model, {_where(key)}",
                             f"{value:.2f}°"))
    return rows


def register(app: typer.Typer) -> None:
    @app.command()
    def pretest(ctx: typer.Context, plant: str = PLANT, table: str = TABLE,
                allow_undesigned: bool = ALLOW_UNDESIGNED,
                controller: str = CONTROLLER, backend: str = BACKEND,
                band: tuple[float, float] = BAND, level: str = LEVEL,
                duration: float = DURATION, seed: int = SEED, white: str = WHITE,
                output: Path = typer.Option(Path("pretest.h5"), "--output", "-o",
                                            help="HDF5 pretest artifact to write."),
                overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """White-noise pretest (Step 1): band-limited random drive, recorded response."""
        from .output import print_json

        refuse_not_designed(plant, controller, allow_undesigned)
        checked_output(output, inputs={"--plant": plant, "--table": table}, overwrite=overwrite)
        config = _pretest_config(band, level, duration, seed, white,
                                 defaults.FIT_PRETEST_LEVEL and not given(ctx, "level"))
        info = _run_pretest(config, backend, plant, controller, seed, output, json_out)
        if json_out:
            print_json(info)
            return
        _print(f"pretest — {info['backend']}", [
            ("band", f"{band[0]:g}–{band[1]:g} Hz, {white}-white"),
            ("duration", f"{info['duration_s']:.1f} s at {info['fs_hz']:g} Hz"),
            ("table acceleration RMS (from drive)", f"{info['acceleration_rms_g']:.4f} g"
             + (f" (lowered from {info['level_fitted_from']:g} {config.level_units} to fit "
                f"the {info['level_fitted_by']} limit)" if "level_fitted_from" in info else "")),
            ("drive RMS / peak", f"{info['drive_rms_mm']:.3f} / {info['drive_peak_mm']:.3f} mm"),
            ("channels", ", ".join(info["channels"]))], [info["artifact"]])

    # click ends a short help at the first full stop, which "Eq. 32" would be
    @app.command(short_help="Impedance H and H⁻¹ = S_ii/S_io from a pretest (Eq 32).")
    def identify(
        ctx: typer.Context,
        pretest_file: Path | None = typer.Argument(None, metavar="[PRETEST]", help="Pretest "
                                                   "artifact; without it the pretest is run."),
        output: Path = typer.Option(Path("impedance.h5"), "--output", "-o",
                                    help="HDF5 impedance artifact to write."),
        band: tuple[float, float] | None = typer.Option(
            None, "--band", help="Band LO HI, Hz (default: the pretest's; a pretest run here: "
            f"{defaults.BAND_HZ[0]:g} {defaults.BAND_HZ[1]:g})."),
        method: str = typer.Option(defaults.IDENTIFY_METHOD, "--method",
                                   help="h1 (Eq. 32: H⁻¹ = S_ii/S_io), h2, or hv "
                                   "(noise-robust, between h1 and h2)."),
        nperseg: int | None = typer.Option(None, "--nperseg", callback=checked(numbers.nperseg),
                                           help="Welch segment, samples "
                                           "(default ≈ 2 cycles of LO, a power of two)."),
        plant: str = PLANT, table: str = TABLE, allow_undesigned: bool = ALLOW_UNDESIGNED,
        controller: str = CONTROLLER, backend: str = BACKEND,
        level: str = LEVEL, duration: float = DURATION, seed: int = SEED, white: str = WHITE,
        pretest_output: Path | None = typer.Option(None, "--pretest-output", help="Where the "
                                                   "pretest goes when it is run here "
                                                   "(default OUTPUT-pretest.h5)."),
        overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Impedance (Eq. 32): averaged spectra, H, H⁻¹ = S_ii/S_io, coherence, regularisation."""
        from ..artifacts import write_artifact
        from ..chain.impedance_artifact import identify_pretest
        from .output import print_json

        if pretest_file is None:  # the pretest plays the controller on the table
            refuse_not_designed(plant, controller, allow_undesigned)
        out: dict = {}
        written = []
        checked_output(output, inputs={"PRETEST": pretest_file, "--plant": plant, "--table": table},
                       overwrite=overwrite)
        if pretest_file is None:
            config = _pretest_config(band or defaults.BAND_HZ, level, duration, seed, white,
                                     defaults.FIT_PRETEST_LEVEL and not given(ctx, "level"))
            pretest_file = pretest_output or output.with_name(f"{output.stem}-pretest.h5")
            checked_output(pretest_file, inputs={"--output": output, "--plant": plant,
                                                 "--table": table},
                           overwrite=overwrite)
            if pretest_file.absolute() == output.absolute():
                from ..errors import InputError

                raise InputError(f"{output}: --pretest-output and --output are the same "
                                 "file; the impedance would replace the pretest")
            out["pretest"] = _run_pretest(config, backend, plant, controller, seed,
                                          pretest_file, json_out)
            written.append(str(pretest_file))
        with _busy("identifying (averaged spectra, Eq. 32)", json_out):
            imp, art = identify_pretest(pretest_file, band, method, nperseg)
        s = imp.summary()
        if "model_deviation" in art.attrs:
            s["model_deviation"] = art.attrs["model_deviation"]
        write_artifact(output, art)
        written.append(str(output))
        out.update(artifact=str(output), nperseg=imp.spectra.nperseg,
                   n_segments=imp.spectra.n_segments, **s)
        if json_out:
            print_json(out)
            return
        _print(f"impedance — {art.attrs['source'].get('backend_name', '')}",
               _impedance_rows(s) + [("Welch segments", f"{imp.spectra.n_segments} × "
                                      f"{imp.spectra.nperseg} samples, Hann, 50 %")], written)

    @app.command(short_help="Inverse impulse response h⁻¹ = IFFT(H⁻¹) as a FIR (Eq 33).")
    def invert(impedance: Path = typer.Argument(..., help="Impedance artifact."),
               output: Path = typer.Option(Path("inverse.h5"), "--output", "-o",
                                           help="HDF5 inverse artifact to write."),
               taps: int | None = typer.Option(None, "--taps", help="FIR length, samples "
                                               "(default ≈ 8 cycles of LO, a power of two)."),
               overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Inverse impulse response h⁻¹ = IFFT(H⁻¹) (Eq. 33) as a delayed FIR, and its error."""
        from ..artifacts import write_artifact
        from ..chain.inverse_artifact import invert_impedance
        from .output import print_json

        checked_output(output, inputs={"IMPEDANCE": impedance}, overwrite=overwrite)
        with _busy("inverting (IFFT of H⁻¹, Eq. 33)", json_out):
            inv, s, art = invert_impedance(impedance, taps)
        write_artifact(output, art)
        out = {"artifact": str(output), "taps": inv.taps, "delay_samples": inv.delay_samples,
               "delay_s": inv.delay_samples / inv.fs, **s}
        if json_out:
            print_json(out)
            return
        _print(f"inverse — {inv.taps} taps, delay {inv.delay_samples} samples "
               f"({inv.delay_samples / inv.fs:.3g} s)", _impedance_rows(s) + [
                   ("inverse error in band (max)", f"{100 * s['inverse_max_error']:.3f} % at "
                    f"{s['inverse_worst_frequency_hz']:.3g} Hz"),
                   ("inverse error in band (RMS)", f"{100 * s['inverse_rms_error']:.3f} %")],
               [str(output)])

    @app.command()
    def drive(record: str = typer.Option(..., "--record", help="Record name (see `records "
                                         "list`) or an AT2 / two-column time-acceleration file."),
              inverse: Path = typer.Option(..., "--inverse", help="Inverse artifact."),
              output: Path = typer.Option(Path("drive.h5"), "--output", "-o",
                                          help="HDF5 drive artifact to write."),
              pga: float = typer.Option(defaults.PGA_G, "--pga", help="Scale the reference to "
                                        "this peak acceleration, g (iterate's default)."),
              units: str | None = typer.Option(None, "--units", help="Units of a file that "
                                               "does not state them: g, m/s^2, cm/s^2."),
              dt: float | None = dt_option("Sample interval, s, of a one-column "
                                                   "record file."),
              accept_conditioning: bool = typer.Option(
                  False, "--accept-conditioning", help="Make the drive even if fitting the "
                  "stroke changes the record's response spectrum by more than "
                  f"{100 * defaults.CONDITIONING_SPECTRUM_TOLERANCE:g} %."),
              overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """First drive d = r * h⁻¹ (Step 3), delay-compensated, checked against the limits."""
        from ..artifacts import write_artifact
        from ..chain.drive import drive_stage
        from .output import print_json

        checked_output(output, inputs={"--record": record, "--inverse": inverse},
                       overwrite=overwrite)
        with _busy(f"conditioning {record} and convolving with h⁻¹", json_out):
            fd, art = drive_stage(record, inverse, pga, units, dt, accept_conditioning)
        write_artifact(output, art)
        peaks, cond, fs = art.attrs["peaks"], fd.conditioning, fd.drive.fs
        out = {"artifact": str(output), "record": record, "band_hz": cond["band_requested_hz"],
               "lead_in_s": fd.lead_in_samples / fs, "reference": cond, **peaks}
        if json_out:
            print_json(out)
            return
        lim = art.attrs["table"]["limits"]
        _print(f"first drive — {record}", [
            ("reference PGA / band", f"{cond['pga_g']:.3f} g, {cond['band_hz'][0]:.3g}–"
             f"{cond['band_hz'][1]:g} Hz"),
            ("drive peak displacement", f"{peaks['displacement_mm']:.2f} mm "
             f"(stroke ±{1e3 * lim['stroke']:g} mm)"),
            ("drive peak velocity", f"{peaks['velocity_m_per_s']:.3f} m/s"),
            ("drive peak acceleration", f"{peaks['acceleration_g']:.3f} g"),
            ("length", f"{peaks['duration_s']:.1f} s incl. {fd.lead_in_samples / fs:.3g} s "
             "lead-in")], [str(output)])
