"""The `shaketest` command: a thin layer that parses, calls a stage, and prints.

Each ``shaketest/cli/<name>.py`` module defines ``register(app)``; heavy imports (numba, scipy,
matplotlib, h5py) happen inside the command functions so ``shaketest --help`` stays fast.
"""

from __future__ import annotations

import importlib
import sys

import typer

from ..errors import ShaketestError
from ..signals import scipy_startup
from . import interrupts, output

scipy_startup.install()  # before any command imports scipy (signals/scipy_startup.py)

app = typer.Typer(
    name="shaketest",
    help="Earthquake tests on electro-hydraulic shaking tables (simulated or real).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help: rich's boxed panels wrap badly at 80 columns
)


def _print_version(value: bool) -> None:
    if value:
        from .. import __version__

        print(f"shaketest {__version__}")
        raise typer.Exit()


#: a Ctrl-C before a command started: nothing of it ran
STARTING = "interrupted while starting, before the command ran; nothing was written"
#: exit code of a bug in shaketest itself (sysexits' EX_SOFTWARE)
BUG_EXIT = 70
_debug = {"traceback": False}


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_print_version,
                                       is_eager=True, help="Print the version and exit."),
          debug: bool = typer.Option(False, "--debug", help="Print the traceback of an "
                                     "internal error.")):
    """Earthquake tests on electro-hydraulic shaking tables (simulated or real)."""
    _debug["traceback"] = debug


#: CLI modules, in the order their commands are listed.
COMMAND_MODULES = [
    "plant",
    "sine",
    "sweep",
    "iterate",
    "watch",
    "play",
    "records",
    "rrs",
    "qualify",
    "identify",
    "friction",
    "commission",
    "campaign",
    "report",
    "export",
    "rig",
    "bench",
]

for _name in COMMAND_MODULES:
    importlib.import_module(f"{__package__}.{_name}").register(app)
interrupts.wrap_commands(app)  # a Ctrl-C in any command says what it kept (cli/interrupts.py)


def _is_a(exc: BaseException, class_name: str) -> bool:
    """Whether ``exc`` is a click exception of that name, from click or typer's vendored copy.

    typer >= 0.22 raises its own vendored click (``typer._click``), older typer raises click's;
    matching on the class hierarchy's names serves both without importing private modules.
    """
    return any(c.__name__ == class_name for c in type(exc).__mro__)


def _exit_on_usage_error(exc: Exception, as_json: bool) -> None:
    """One error line plus the usage hint, exit 2, for a command-line usage error; returns
    for anything else."""
    if _is_a(exc, "NoArgsIsHelpError"):  # `shaketest` alone, or a group alone: its help
        help_text = exc.format_message()  # empty where rich printed the help already
        if help_text.strip():
            print(help_text)
        sys.exit(0)
    if _is_a(exc, "ClickException"):
        exc.show()
        if as_json:
            output.print_json({"error": exc.format_message(), "exit_code": exc.exit_code})
        sys.exit(exc.exit_code)
    if _is_a(exc, "Exit"):
        sys.exit(exc.exit_code)
    if _is_a(exc, "Abort"):
        print("error: aborted", file=sys.stderr)
        sys.exit(130)


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warning: <message>`` on stderr: what a user is told, without a source location."""
    print(f"warning: {message}", file=sys.stderr)


def _bug_behind(exc: BaseException) -> BaseException | None:
    """The bug that stopped playback, if ``exc`` came from one.

    Playback turns anything that stops it into :class:`PlaybackInterrupted` (so the table is
    ramped down and every frame measured is kept); what caused it may be a bug rather than a
    failure of the table, the link or the input, and then it must be reported as a bug.
    """
    from ..backends.interface import PlaybackInterrupted

    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, PlaybackInterrupted):
            cause = exc.__cause__
            expected = (ShaketestError, OSError, KeyboardInterrupt)
            return cause if cause is not None and not isinstance(cause, expected) else None
        exc = exc.__cause__ or (None if exc.__suppress_context__ else exc.__context__)
    return None


def _report_bug(bug: BaseException, as_json: bool, context: str = "") -> None:
    """One line naming the exception's type; the traceback with ``--debug``."""
    import os

    if _debug["traceback"] or os.environ.get("SHAKETEST_DEBUG"):
        import traceback

        traceback.print_exception(bug)
    where = f" ({context})" if context else ""
    _report_error(f"internal error: {type(bug).__name__}: {bug}{where}; this is a bug in "
                  "shaketest: please report it with the output of `shaketest --debug ...`",
                  BUG_EXIT, as_json)


def _take_back_folders() -> None:
    """Remove the output folders this command made and wrote nothing into, saying so."""
    from ..artifacts.outputs import remove_unused_folders

    for folder in remove_unused_folders():
        print(f"removed the folder {folder}, made for the output, as nothing was written in it",
              file=sys.stderr)


def _report_error(message: str, code: int, as_json: bool) -> None:
    """``error: ...`` on stderr; with ``--json`` also ``{"error", "exit_code"}`` on stdout, so
    a script that reads stdout learns of the failure in the same form as a result."""
    print(f"error: {message}", file=sys.stderr)
    _take_back_folders()
    if as_json:
        output.print_json({"error": message, "exit_code": code})
    sys.exit(code)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: one-line errors and non-zero exit codes for bad input."""
    import warnings

    warnings.showwarning = _one_line_warning
    interrupts.ARGV[:] = [str(a) for a in (sys.argv[1:] if argv is None else argv)]
    as_json = "--json" in interrupts.ARGV
    try:
        code = app(args=argv, standalone_mode=False)  # a typer.Exit comes back as its code
        sys.stdout.flush()
    except BrokenPipeError:  # plain prints; rich's console handles its own (cli.output)
        output.console.on_broken_pipe()
    except ShaketestError as exc:
        bug = _bug_behind(exc)
        if bug is not None:
            _report_bug(bug, as_json, context=str(exc))
        _report_error(str(exc), exc.exit_code, as_json)
    except KeyboardInterrupt:  # outside any command: while the command line was read
        _report_error(STARTING, 130, as_json)
    except Exception as exc:  # usage errors and aborts of whichever click typer uses; bugs
        _exit_on_usage_error(exc, as_json)
        _report_bug(exc, as_json)
    if code == 130:  # typer's bare exit for a Ctrl-C it caught before any command ran
        _report_error(STARTING, 130, as_json)
    if isinstance(code, int) and code:
        _take_back_folders()
        sys.exit(code)


if __name__ == "__main__":
    main()
