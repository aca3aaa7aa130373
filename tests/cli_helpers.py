"""Running the `shaketest` entry point in-process, as a user would from the shell."""

import pytest

from shaketest.cli.main import main


def run_cli(args, capsys):
    """(exit code, stdout, stderr) of ``shaketest ARGS`` through the real entry point."""
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
        raise SystemExit(0)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err
