"""`shaketest rig serve|check|clear|import`: the rig emulator, a rig health check, the operator's
"table is safe again", file import.

The rig token is never a command-line value: it comes from ``SHAKETEST_RIG_TOKEN``,
``--token-file`` or ``SHAKETEST_RIG_TOKEN_FILE`` (docs/rig-protocol.md).
"""

from __future__ import annotations

import os
from pathlib import Path

import typer

from .. import defaults
from .common import CONTROLLER, JSON, OVERWRITE, PLANT, SEED, checked_output, port_option

DEFAULT_LATCH = "rig-not-safe.json"  # where `rig serve` records a failed ramp-down
LATCH_FILE = typer.Option(Path(DEFAULT_LATCH), "--latch-file", help="File recording that a "
                          "ramp-down failed or was never confirmed: while it exists, `rig serve` "
                          "refuses every session (TABLE_NOT_SAFE); `rig clear` removes it. "
                          "FILE.moving beside it marks the table away from rest.")
TOKEN_FILE = typer.Option(None, "--token-file", help="File holding the rig token (chmod 600); "
                          "default: $SHAKETEST_RIG_TOKEN or $SHAKETEST_RIG_TOKEN_FILE.")


def _limits_rows(info) -> list[tuple[str, str]]:
    from ..signals.units import G

    lim = info.limits
    if lim.n_channels is not None:
        return _channel_limits_rows(info)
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


def _channel_limits_rows(info) -> list[tuple[str, str]]:
    """Per drive channel (protocol 3): its limits, moving mass (inertia) and friction, in the
    channel's units (an angle channel: rad, rad/s, rad/s², N·m, kg·m²)."""
    import numpy as np

    from ..backends.declaration import drive_channels

    rows = [("data rate", f"{info.fs:g} Hz")]
    for k, (name, units) in enumerate(drive_channels(info)):
        lim = info.limits.channel(k)
        mass = info.moving_mass[k] if np.ndim(info.moving_mass) else info.moving_mass
        friction = (info.friction_force[k] if np.ndim(info.friction_force)
                    else info.friction_force)
        angle = units == "rad"
        rows += [(f"{name}: stroke", f"±{_quantity(lim.stroke, units)}"),
                 (f"{name}: velocity", f"±{lim.velocity:.4g} {units}/s"),
                 (f"{name}: acceleration", f"±{_quantity(lim.acceleration, units + '/s^2')}"),
                 (f"{name}: force", f"±{lim.force / 1e3:.4g} {'kN·m' if angle else 'kN'}"),
                 (f"{name}: moving mass", f"{mass:.4g} {'kg·m²' if angle else 'kg'}"),
                 (f"{name}: friction", f"{friction:.4g} {'N·m' if angle else 'N'}")]
    rows.append(("specimen", "none declared"))
    return rows


def _quantity(value: float, units: str) -> str:
    """A threshold at the user's edge: mm, g (with m/s²), kN."""
    from ..signals.units import G

    if units == "m":
        return f"{value * 1e3:.4g} mm"
    if units == "m/s^2":
        return f"{value / G:.4g} g ({value:.4g} m/s²)"
    if units == "N":
        return f"{value / 1e3:.4g} kN"
    return f"{value:.4g} {units}"


def _interlock_rows(info) -> list[tuple[str, str]]:
    from ..safety.interlocks import DETECTOR_UNITS

    d = info.interlocks.as_dict()
    rms = {"high_frequency_acceleration"}  # an RMS level, not a peak
    rows = [(f"interlock: {name.replace('_', ' ')}",
             f"{'RMS ' if name in rms else '±'}{_quantity(d[name], units)}")
            for name, units in DETECTOR_UNITS.items()]
    rows.append(("interlock: ramp-down on a trip", f"≤ {d['ramp_down_seconds']:g} s"))
    rows.append(("acceleration noise", f"{info.acceleration_noise:.3g} m/s² RMS"))
    return rows


def _print_check(url: str, report) -> None:
    from rich.table import Table

    from .output import console

    decl = report.declaration
    t = Table(title=f"{url}: {decl['name']} (protocol v{report.info.provenance['protocol']}, "
              f"session {decl['session']}, every message authenticated)")
    t.add_column("declared")
    t.add_column("value", justify="right")
    for row in _limits_rows(report.info) + _interlock_rows(report.info):
        t.add_row(*row)
    t.add_row("heartbeat timeout", f"{decl['heartbeat_timeout']:g} s")
    t.add_row("longest frame", f"{decl['max_frame_samples']} samples")
    t.add_row("ramp-down time", f"≤ {decl['ramp_down_seconds']:g} s")
    t.add_row("drive channels", ", ".join(f"{n} ({u})" for n, u in decl["drive_channels"]))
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
              host: str = typer.Option(defaults.RIG_HOST, "--host",
                                       help="Interface to listen on."),
              port: int = port_option(defaults.RIG_PORT, "TCP port (0: any free)."),
              allow_remote: bool = typer.Option(False, "--allow-remote",
                                                help="Permit a non-loopback --host."),
              heartbeat_timeout: float = typer.Option(
                  defaults.RIG_HEARTBEAT_TIMEOUT_S, "--heartbeat-timeout",
                  help="Client silence, s, before the table is ramped down."),
              handshake_timeout: float = typer.Option(
                  defaults.RIG_HANDSHAKE_TIMEOUT_S, "--handshake-timeout",
                  help="Time, s, a new connection has in all to authenticate."),
              latch_file: Path = LATCH_FILE,
              token_file: Path = TOKEN_FILE):
        """Serve the simulated table over the rig protocol (one client at a time).

        After a ramp-down fails, every new session is refused (TABLE_NOT_SAFE) until the
        operator has inspected the table and run `shaketest rig clear`.
        """
        import signal

        from ..backends import make_backend
        from ..backends.auth import load_token
        from ..backends.declaration import drive_channels
        from ..backends.emulator import EmulatorConfig, RigEmulator
        from .output import err_console

        token = load_token(token_file)
        config = EmulatorConfig(host=host, port=port, allow_remote=allow_remote,
                                heartbeat_timeout=heartbeat_timeout,
                                handshake_timeout=handshake_timeout,
                                latch_file=str(latch_file))
        table = make_backend("sim", plant=plant, controller=controller,
                             seed=seed)  # biaxial, 3dof, triaxial: protocol 3
        emulator = RigEmulator(table, token, config,
                               on_event=lambda line: err_console.print(line, highlight=False))
        emulator.start()
        try:  # a Ctrl-C from here on stops the emulator cleanly, even before it is announced
            signal.signal(signal.SIGTERM, lambda *_: emulator.request_stop())
            versions = "/".join(f"v{v}" for v in emulator.versions)
            drives = ", ".join(f"{n} ({u})" for n, u in drive_channels(table.info))
            err_console.print(f"serving {table.info.name} on {emulator.url} (protocol {versions}, "
                              f"drive channels {drives}); Ctrl-C to stop", highlight=False,
                              soft_wrap=True)  # one write: the emulator's thread prints events too
            if emulator.latch is not None:
                err_console.print(f"TABLE NOT SAFE ({emulator.latch['reason']}): every session is "
                                  f"refused until `shaketest rig clear --latch-file {latch_file}`",
                                  highlight=False)
            emulator.serve_forever()
        except KeyboardInterrupt:
            emulator.stop()  # idempotent; serve_forever stops it too, but Ctrl-C may come sooner
        err_console.print(f"stopped after {emulator.sessions_served} sessions and "
                          f"{emulator.frames_played} frames; table at rest: "
                          f"{emulator.at_rest}", highlight=False)

    @rig_app.command("check")
    def check(url: str = typer.Argument(..., help="rig://HOST:PORT"),
              token_file: Path = TOKEN_FILE,
              timeout: float = typer.Option(defaults.RIG_TIMEOUT_S, "--timeout",
                                            help="Longest wait, s."),
              json_out: bool = JSON):
        """Connect, authenticate, print declared channels, rate and limits; round-trip zeros."""
        from ..backends.rig import RigBackend
        from ..backends.rig_check import check_rig
        from ..errors import BackendError, ShaketestError
        from .output import print_json

        try:
            report = check_rig(RigBackend.from_url(url, token_file, timeout=timeout,
                                                   connect_timeout=timeout))
        except ShaketestError:
            raise
        except Exception as exc:  # whatever the rig sends, one line and no traceback
            raise BackendError(f"{url}: rig check failed: {type(exc).__name__}: {exc}") from exc
        if json_out:
            print_json({"url": url, "declaration": report.declaration,
                        "round_trip_ms": report.round_trip_s * 1e3,
                        "zero_frame_samples": report.zero_frame_samples,
                        "zero_frame_peaks": report.zero_frame_peaks})
            return
        _print_check(url, report)

    @rig_app.command("clear")
    def clear(latch_file: Path = LATCH_FILE):
        """Declare the table safe again after a failed ramp-down (inspect it first)."""
        from ..backends.latch import clear_latch
        from ..errors import InputError
        from .output import console

        try:
            latch = clear_latch(latch_file)
        except OSError as exc:
            raise InputError(f"{latch_file}: cannot remove the latch ({exc.strerror or exc}); "
                             "remove it by hand once the table has been inspected") from None
        if latch is None:
            console.print(f"{latch_file}: no latch; the rig was not refusing sessions")
            return
        console.print(f"cleared {latch_file} (set {latch['time']}: {latch['reason']}); "
                      "`rig serve` accepts sessions again")

    @rig_app.command("import")
    def import_(response: Path = typer.Argument(..., help="Controller's exported response "
                                                "CSV (columns with units, e.g. time_s, "
                                                "acceleration_g, displacement_mm)."),
                drive: Path = typer.Option(..., "--drive", help="drive or pretest artifact "
                                           "whose drive was played."),
                output: Path = typer.Option(Path("pretest.h5"), "--output", "-o",
                                            help="pretest artifact to write."),
                overwrite: bool = OVERWRITE, json_out: bool = JSON):
        """Convert an exported response into a pretest artifact (drive + response/*)."""
        from ..artifacts import read_artifact
        from ..backends.files import import_response
        from .output import console, print_json

        checked_output(output, inputs={"RESPONSE": response, "--drive": drive},
                       overwrite=overwrite)
        path = import_response(response, drive, output)
        art = read_artifact(path, kind="pretest")
        channels = sorted(k.split("/", 1)[1] for k in art.keys_under("response"))
        npts = int(art.array("drive").shape[0])
        if json_out:
            print_json({"artifact": str(path), "fs_hz": art.attrs["fs"], "samples": npts,
                        "channels": channels})
            return
        console.print(f"wrote {path}: {npts} samples at {art.attrs['fs']:g} Hz, response "
                      f"channels {', '.join(channels)}")

    token_app = typer.Typer(help="The rig token: the secret a rig and its clients share.",
                            no_args_is_help=True)

    @token_app.command("new")
    def token_new(output: Path = typer.Option(None, "--output", "-o", help="File to create "
                                              "(mode 600, never overwritten); default: print "
                                              "the token.")):
        """Make a new random rig token (32 random bytes as 64 hex digits)."""
        from ..backends.auth import new_token
        from ..errors import InputError

        token = new_token()
        if output is None:
            typer.echo(token)
            return
        try:
            fd = os.open(output, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            raise InputError(f"{output}: exists; a token file is never overwritten (remove it "
                             "first, or pick another --output)") from None
        except OSError as exc:
            raise InputError(f"{output}: cannot create ({exc.strerror}); pick another "
                             "--output") from None
        with os.fdopen(fd, "w") as f:
            f.write(token + "\n")
        typer.echo(f"wrote a new rig token to {output} (readable by you only); give the rig "
                   "and its clients the same file, or set SHAKETEST_RIG_TOKEN")

    rig_app.add_typer(token_app, name="token")
    app.add_typer(rig_app, name="rig")
