"""Errors that reach the user as one line and a non-zero exit code.

Every message should name the file (if any), the field, and the fix.
"""


class ShaketestError(Exception):
    """Base class: the CLI prints ``error: <message>`` and exits with :attr:`exit_code`."""

    exit_code = 2


class InputError(ShaketestError):
    """A user-supplied value, file or record is invalid; or an output that cannot be written
    where asked (it exists, is an input, is a folder, is read-only, lacks room), refused before
    anything moves (docs/artifacts.md, "Outputs")."""


class PresetError(InputError):
    """A plant preset is missing, malformed or non-physical."""


class ArtifactError(ShaketestError):
    """An HDF5 artifact is missing, foreign, of the wrong kind or version, or corrupt; or it
    could not be written (the disk filled during the run)."""


class LimitError(ShaketestError):
    """A drive would exceed the table's stroke, velocity, acceleration or force limits."""

    def __init__(self, message: str, exceedances=()):
        super().__init__(message)
        self.exceedances = list(exceedances)


class BackendError(ShaketestError):
    """The backend (simulator, rig, file exchange) failed or was interrupted."""

    exit_code = 3


class ShaketestWarning(UserWarning):
    """Something that works but is probably not what was meant (the CLI prints ``warning:``)."""


class Interrupted(ShaketestError):
    """Ctrl-C: the message says what was kept and how to continue (exit 128 + SIGINT)."""

    exit_code = 130


def in_cause_chain(exc: BaseException | None, kind: type) -> BaseException | None:
    """The first exception of ``kind`` in ``exc`` or its cause/context chain, or None (a stage
    that catches one error often raises another from it, so the original is found down the
    chain)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, kind):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None
