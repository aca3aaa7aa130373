"""`shaketest rig serve|check|import`: the rig emulator, a rig health check, file import.

The rig token is never a command-line value: it comes from ``SHAKETEST_RIG_TOKEN``,
``--token-file`` or ``SHAKETEST_RIG_TOKEN_FILE`` (docs/rig-protocol.md).
"""

from __future__ import annotations

from pathlib import Path

import typer

from .common import CONTROLLER, JSON, PLANT, SEED

DEFAULT_PORT = 50020  # same as shaketest.backends.emulator.DEFAULT_PORT (kept import-free)
TOKEN_FILE = typer.Option(None, "--token-file", help="File holding the rig token (chmod 600); "
                          "default: $SHAKETEST_RIG_TOKEN or $SHAKETEST_RIG_TOKEN_FILE.")


def _limits_rows(info) -> list[tuple[str, str]]:
    from ..units import G

    lim = info.limits
    return [("data rate", f"{info.fs:g} Hz"),
            ("stroke", f"±{lim.stroke * 1e3:.4g} mm"),
            ("velocity", f"±{lim.velocity:.4g} m/s"),
            ("acceleration", f"±{lim.acceleration / G:.4g} g ({lim.acceleration:.4g} m/s²)"),
            ("force", f"±{lim.force / 1e3:.4g} kN"),
            ("moving mass", f"{info.moving_mass:.4g} kg"),
            ("friction force", f"{info.friction_force:.4g} N"),
            ("specimen", "none (rigid payload)" if info.specimen is None else
             f"{info.specimen.mass:.4g} kg, {info.specimen.frequency:.4g} Hz, "
             f"{100 * info.specimen.damping:.3g} % damping")]


def _print_check(url: str, report) -> None:
    from rich.table import Table

    from .output import console

    decl = report.declaration
    t = Table(title=f"{url}: {decl['name']} (protocol v1, session {decl['session']})")
    t.add_column("declared")
    t.add_column("value", justify="right")
    for row in _limits_rows(report.info):
        t.add_row(*row)
    t.add_row("heartbeat timeout", f"{decl['heartbeat_timeout']:g} s")
    t.add_row("longest frame", f"{decl['max_frame_samples']} samples")
    t.add_row("ramp-down time", f"≤ {decl['ramp_down_seconds']:g} s")
    console.print(t)
    c = Table(title="channels")
    c.add_column("name")
    c.add_column("units")
    c.add_column("zero-frame peak", justify="right")
    for name, units in report.info.channels.items():
        c.add_row(name, units, f"{report.zero_frame_peaks[name]:.3g}")
    console.print(c)
    console.print(f"zero frame of {report.zero_frame_samples} samples round-tripped in "
                  f"{report.round_trip_s * 1e3:.2f} ms; table ramped down and at rest")


def register(app: typer.Typer) -> None:
    rig_app = typer.Typer(help="Rig protocol: serve the simulated table, check a rig, import "
                          "a controller's exported response.", no_args_is_help=True)

    @rig_app.command("serve")
    def serve(plant: str = PLANT, controller: str = CONTROLLER, seed: int = SEED,
              host: str = typer.Option("127.0.0.1", "--host", help="Interface to listen on."),
              port: int = typer.Option(DEFAULT_PORT, "--port", help="TCP port (0: any free)."),
              allow_remote: bool = typer.Option(False, "--allow-remote",
                                                help="Permit a non-loopback --host."),
              heartbeat_timeout: float = typer.Option(
                  3.0, "--heartbeat-timeout", help="Client silence, s, before the table is "
                  "ramped down."),
              token_file: Path = TOKEN_FILE):
        """Serve the simulated table over the rig protocol (one client at a time)."""
        import signal

        from ..backends import make_backend
        from ..backends.auth import load_token
        from ..backends.emulator import EmulatorConfig, RigEmulator
        from .output import err_console

        token = load_token(token_file)
        config = EmulatorConfig(host=host, port=port, allow_remote=allow_remote,
                                heartbeat_timeout=heartbeat_timeout)
        table = make_backend("sim", plant=plant, controller=controller, seed=seed)
        emulator = RigEmulator(table, token, config,
                               on_event=lambda line: err_console.print(line, highlight=False))
        emulator.start()
        signal.signal(signal.SIGTERM, lambda *_: emulator.request_stop())
        err_console.print(f"serving {table.info.name} on {emulator.url} (protocol v1); "
                          "Ctrl-C to stop", highlight=False)
        try:
            emulator.serve_forever()
        except KeyboardInterrupt:
            pass
        err_console.print(f"stopped after {emulator.sessions_served} sessions and "
                          f"{emulator.frames_played} frames; table at rest: "
                          f"{emulator.at_rest}", highlight=False)

    @rig_app.command("check")
    def check(url: str = typer.Argument(..., help="rig://HOST:PORT"),
              token_file: Path = TOKEN_FILE,
              timeout: float = typer.Option(5.0, "--timeout", help="Longest wait, s."),
              json_out: bool = JSON):
        """Connect, authenticate, print declared channels, rate and limits; round-trip zeros."""
        from ..backends.rig import RigBackend, check_rig
        from .output import print_json

        report = check_rig(RigBackend.from_url(url, token_file, timeout=timeout,
                                               connect_timeout=timeout))
        if json_out:
            print_json({"url": url, "declaration": report.declaration,
                        "round_trip_ms": report.round_trip_s * 1e3,
                        "zero_frame_samples": report.zero_frame_samples,
                        "zero_frame_peaks": report.zero_frame_peaks})
            return
        _print_check(url, report)

    @rig_app.command("import")
    def import_(response: Path = typer.Argument(..., help="Controller's exported response "
                                                "CSV (columns with units, e.g. time_s, "
                                                "acceleration_g, displacement_mm)."),
                drive: Path = typer.Option(..., "--drive", help="drive or pretest artifact "
                                           "whose drive was played."),
                output: Path = typer.Option(Path("pretest.h5"), "--output", "-o",
                                            help="pretest artifact to write."),
                json_out: bool = JSON):
        """Convert an exported response into a pretest artifact (drive + response/*)."""
        from ..artifacts import read_artifact
        from ..backends.files import import_response
        from .output import console, print_json

        path = import_response(response, drive, output)
        art = read_artifact(path, kind="pretest")
        channels = sorted(k.split("/", 1)[1] for k in art.keys_under("response"))
        npts = int(art.array("drive").size)
        if json_out:
            print_json({"artifact": str(path), "fs_hz": art.attrs["fs"], "samples": npts,
                        "channels": channels})
            return
        console.print(f"wrote {path}: {npts} samples at {art.attrs['fs']:g} Hz, response "
                      f"channels {', '.join(channels)}")

    app.add_typer(rig_app, name="rig")
