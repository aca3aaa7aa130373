"""Options and helpers shared by the CLI commands (kept free of heavy imports)."""

from __future__ import annotations

from contextlib import contextmanager

import typer

from .. import defaults, numbers
from ..control import registry


def checked(check):
    """A typer callback refusing a bad value with ``check(value, option)`` of
    :mod:`shaketest.numbers` (one line, exit 2) while the command line is parsed, before
    anything is read, allocated or played."""
    def callback(ctx: typer.Context, param: typer.CallbackParam, value):
        if value is None or ctx.resilient_parsing:
            return value
        return check(value, param.opts[0])

    return callback


def seed_option(help: str = "Seed for sensor noise and random drives.", default=defaults.SEED):
    """``--seed``: an integer in 0 … 2³² − 1 (:func:`shaketest.numbers.seed`)."""
    return typer.Option(default, "--seed", help=help, callback=checked(numbers.seed))


def dt_option(help: str):
    """``--dt``: a record's sample interval, s (:func:`shaketest.numbers.sample_interval`)."""
    return typer.Option(None, "--dt", help=help, callback=checked(numbers.sample_interval))


def port_option(default: int, help: str):
    """``--port``: a TCP port, 0 … 65535 (:func:`shaketest.numbers.port`)."""
    return typer.Option(default, "--port", help=help, callback=checked(numbers.port))


PLANT = typer.Option(defaults.PLANT, "--plant",
                     help="Plant preset (paper, linear, lab) or TOML path.")
def load_controller(ctx: typer.Context, param: typer.CallbackParam, value):
    """Register a ``--controller`` that is a law's ``.py`` file or an installed entry point
    (:mod:`shaketest.control.law_file`) before anything else runs, and pass on its name; a
    registered name passes as it is, an unknown one is refused where it is used."""
    if value is None or ctx.resilient_parsing or value in registry.names():
        return value  # a shipped name: nothing to load (and nothing more imported)
    from ..control import law_file

    if law_file.is_law_file(value):
        return law_file.load_file(value)
    law_file.load_entry_point(value)
    return value


def controller_option(default: str, help: str):
    """``--controller``: a registered name, a law's ``.py`` file or an entry point."""
    return typer.Option(default, "--controller", callback=load_controller,
                        help=f"{help} Or a control law's .py file, or an installed one's "
                             f"entry point (docs/control-design.md §7).")


CONTROLLER = controller_option(defaults.CONTROLLER,
                               f"Inner loop: {registry.choices_text()}.")
BACKEND = typer.Option(defaults.BACKEND, "--backend",
                       help="sim (simulated table), rig://HOST:PORT or files:DIR.")


def _with_table(ctx: typer.Context, table: str | None) -> str | None:
    """Run the plant of ``--plant`` with the controllers of ``--table`` (plant/table.py)."""
    if table is not None and "plant" in ctx.params:
        from ..plant.table import join_spec

        if not str(table).endswith(".toml"):
            raise typer.BadParameter(f"{table}: a table file ends in .toml (written by "
                                     f"`shaketest commission`, or any plant file)")
        ctx.params["plant"] = join_spec(ctx.params["plant"], table)
    return table


#: declared after ``--plant`` in every command: its callback rewrites the plant spec
TABLE = typer.Option(None, "--table", callback=_with_table,
                     help="TABLE.toml whose [controllers.*] and [controller_model] the plant "
                          "of --plant runs with (a commissioned table, docs/commissioning.md).")
ALLOW_UNDESIGNED = typer.Option(
    False, "--allow-undesigned", help="Play a controller that the TABLE.toml of --table (or "
    "a TABLE.toml given as --plant) marks not designed: its gains miss their margins or trip "
    "on the twin (docs/commissioning.md §6.5). Without it such a run is refused.")


def refuse_not_designed(plant: str, controller: str, allow: bool) -> None:
    """Refuse, before anything is written or moves, a controller that the plant spec's
    TABLE.toml marks not designed (plant/table.py), unless ``--allow-undesigned``."""
    from ..plant.table import refuse_not_designed as refuse

    refuse(plant, controller, allow)


SEED = seed_option()
AXIS = typer.Option(None, "--axis",
                    help="On a multi-axis plant: the translation driven (x, y or z; not "
                         "given: the first), every other DOF held at zero; the artifact "
                         "stores every axis's response.")


def one_axis_table(backend: str, plant, controller: str, seed: int, axis, params: dict):
    """The table a one-axis stage plays (``make_backend(..., one_axis=True)``); on a
    multi-axis plant ``params`` records the axis driven (a single-axis run's stay as they
    were)."""
    from ..backends import make_backend

    table = make_backend(backend, plant=plant, controller=controller, seed=seed,
                         one_axis=True, axis=axis)
    driven = getattr(table, "axis", None)  # an AxisView's (a rig is not asked: no session)
    if driven is not None:
        params["axis"] = driven
    return table


JSON = typer.Option(False, "--json", help="Print one JSON object on stdout instead of tables.")
LIVE = typer.Option(False, "--live", help="Serve a live view of the test at "
                    f"http://127.0.0.1:{defaults.LIVE_PORT}/ (see --live-port) while it runs "
                    "(docs/live.md); `shaketest watch OUTPUT` follows it from elsewhere.")
LIVE_TERMINAL = typer.Option(False, "--live-terminal", help="The live view printed in this "
                             "terminal instead of a page (one line per frame).")
LIVE_PORT = typer.Option(defaults.LIVE_PORT, "--live-port", help="Port of the live page on "
                         "127.0.0.1 (0: any free port).",
                         callback=checked(numbers.port))
OVERWRITE = typer.Option(False, "--overwrite", help="Replace the output if it exists (without "
                         "it an existing output is refused before anything runs).")


@contextmanager
def live_option(output, command: str, live: bool, live_terminal: bool, port: int,
                folder: bool | None = None):
    """``--live`` / ``--live-terminal``: the block runs with its live view (shaketest/live/);
    the URL goes to stderr (stdout may be --json)."""
    from ..live.run import live_view
    from .output import err_console

    def say(line: str) -> None:
        err_console.print(line, highlight=False, soft_wrap=True)  # the URL stays one line

    with live_view(output, command, live, live_terminal, port, folder, say=say) as view:
        yield view


def checked_output(path, *, inputs: dict | None = None, overwrite: bool = False,
                   resume: bool = False, folder: bool = False, fills=()):
    """``path`` checked as a command's output before anything moves
    (:func:`shaketest.artifacts.outputs.check_output`); a folder made for it is named on
    stderr, so a typing slip in a folder name is seen."""
    from ..artifacts.outputs import check_output

    out = check_output(path, inputs=inputs, overwrite=overwrite, resume=resume, folder=folder,
                       fills=fills)
    if out.created is not None:
        from .output import err_console

        err_console.print(f"created the folder {out.created} for {path}", highlight=False,
                          soft_wrap=True)
    return out.path


@contextmanager
def frame_progress(description: str, enabled: bool = True):
    """A rich progress bar fed by ``play_drive``'s ``on_frame(i, n, response)`` callback.

    On stderr, and only on a terminal: stdout carries the tables and ``--json`` objects, and a
    log file should not fill with bar redraws. The bar appears with the first frame, so an
    input refused before playback is the only line printed.
    """
    from .output import err_console

    if not enabled or not err_console.is_terminal:
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn(
        "{task.completed}/{task.total} frames"), TimeElapsedColumn(), transient=True,
        console=err_console)
    task = progress.add_task(description, total=None)
    started = []

    def on_frame(i, n, _response):
        if not started:
            progress.start()
            started.append(True)
        progress.update(task, total=n, completed=i + 1)

    try:
        yield on_frame
    finally:
        if started:
            progress.stop()


def given(ctx: typer.Context, name: str) -> bool:
    """Whether option ``name`` was on the command line, not its default (a default level may
    be fitted to the table, a level the user gave is played or refused); by the source's
    name, as typer may bring its own copy of click's enum."""
    source = ctx.get_parameter_source(name)
    return source is not None and source.name not in ("DEFAULT", "DEFAULT_MAP")


def default_level_fitted(ctx: typer.Context, spec, fit, info, params: dict):
    """The spec to play: with no ``--amplitude`` on the command line, ``fit(spec, info)`` (the
    default level lowered to what the table and its specimen allow), noted on stderr and in
    ``params`` (``amplitude_g``, ``amplitude_fitted_from_g``); a level the user gave is kept,
    to be played or refused."""
    if given(ctx, "amplitude"):
        return spec
    fitted = fit(spec, info)
    if fitted is not spec:
        from ..signals.units import G
        from .output import err_console

        amplitude_g = fitted.amplitude / G
        params.update(amplitude_g=amplitude_g, amplitude_fitted_from_g=params["amplitude_g"])
        err_console.print(f"note: default amplitude lowered to {amplitude_g:.3g} g "
                          "to fit the table and its specimen", highlight=False)
    return fitted


ACCEPT = typer.Option(None, "--accept", metavar="NAME=VALUE",
                      help="Acceptance threshold over the defaults and the plant file's "
                           "[acceptance], e.g. inband_rms_error=0.02 (repeatable; names in "
                           "docs/acceptance.md).")


def verdict_table(verdict, title: str):
    """A :class:`shaketest.signals.criteria.Verdict` as a rich table, failing rows in red."""
    from rich import box
    from rich.table import Table

    from ..signals.criteria import format_value

    measured = any(c.floor_measured is not None for c in verdict.criteria)
    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 1, 0, 0),
              title_justify="left")
    cols = ("criterion", "value", "threshold", "floor") + (("measured",) if measured else ())
    for col in cols + ("verdict",):
        t.add_column(col, justify="left" if col == "criterion" else "right", no_wrap=True)
    for c in verdict.criteria:
        cells = [c.name, format_value(c.name, c.value),
                 f"{'≤' if c.direction == 'max' else '≥'} {format_value(c.name, c.threshold)}",
                 format_value(c.name, c.floor)]
        if measured:
            cells.append(format_value(c.name, c.floor_measured))
        t.add_row(*cells, c.text(), style=None if c.passed else "bold red")
    return t


def judged(plant: str, accept) -> dict:
    """The acceptance specification of a command on ``plant``: the defaults, the plant file's
    ``[acceptance]``, then ``--accept`` (docs/acceptance.md)."""
    from ..plant.presets import plant_acceptance
    from ..signals.criteria import parse_accept, resolve_spec

    return resolve_spec((plant_acceptance(plant), f"{plant}: [acceptance]"),
                        (parse_accept(accept), "--accept"))
