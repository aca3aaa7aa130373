"""shaketest: earthquake tests on electro-hydraulic shaking tables.

Units are SI inside (m, m/s², N, Pa, V, s); accelerations are shown in g only at the user's edge.

The Python API (docs/api.md) is the set of calls the command line is built on::

    from shaketest import (read_record, condition, make_backend, pretest, identify, invert,
                           iterate, report)

Names are imported on first use, so ``import shaketest`` stays light.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: public name -> "module:attribute", or "module" where the stage module itself is the call
#: (shaketest.callable_module explains why)
_API = {
    "read_record": "shaketest.signals.records:read_record",
    "condition": "shaketest.chain.conditioning:condition",
    "make_backend": "shaketest.backends:make_backend",
    "pretest": "shaketest.chain.pretest",
    "PretestConfig": "shaketest.chain.pretest:PretestConfig",
    "identify": "shaketest.chain.identify",
    "invert": "shaketest.chain.invert",
    "apply_inverse": "shaketest.chain.invert:apply_inverse",
    "iterate": "shaketest.chain.iterate",
    "EarthquakeTest": "shaketest.chain.earthquake:EarthquakeTest",
    "IterateConfig": "shaketest.chain.iterate:IterateConfig",
    "report": "shaketest.report",
    "export_drive": "shaketest.chain.export:export_drive",
    "play_drive": "shaketest.backends.interface:play_drive",
    "read_artifact": "shaketest.artifacts:read_artifact",
    "write_artifact": "shaketest.artifacts:write_artifact",
    "Trace": "shaketest.signals.trace:Trace",
    "Frf": "shaketest.signals.frf:Frf",
    "identify_mimo": "shaketest.chain.identify:identify_mimo",
    "design_matrix_inverse": "shaketest.chain.invert:design_matrix_inverse",
    "apply_matrix_inverse": "shaketest.chain.invert:apply_matrix_inverse",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    try:
        module, _, attribute = _API[name].partition(":")
    except KeyError:
        raise AttributeError(f"module 'shaketest' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attribute:
        value = getattr(value, attribute)
        globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
