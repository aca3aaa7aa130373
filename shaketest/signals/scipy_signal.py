"""scipy.signal without scipy.stats: what a command that filters loads, and no more.

``scipy.signal`` imports ``scipy.stats`` whole for one name (``_peak_finding`` takes
``scoreatpercentile``, used by ``find_peaks_cwt`` alone): about a third of scipy.signal's
import (0.3 s of CPU here), paid by every command that designs a filter or runs the simulator,
none of which uses scipy.stats. :func:`load` imports scipy.signal with a stand-in for
``scipy.stats`` that offers that one name as a function importing the real one when called,
then removes the stand-in, so a later ``import scipy.stats`` (or ``from scipy import stats``)
gets the real module. Should scipy.signal ask the stand-in for anything else (another scipy
version), the import is done again the ordinary way: the stand-in never leaks.

The modules that import scipy.signal first in a command call :func:`load` before they do; any
other import of scipy.signal after it finds it loaded.
"""

from __future__ import annotations

import sys
import types

#: the names of scipy.stats that scipy.signal takes at import (scipy 1.17: _peak_finding)
STATS_NAMES = ("scoreatpercentile",)


def _forwarder(name: str):
    def forward(*args, **kwargs):
        import importlib

        return getattr(importlib.import_module("scipy.stats"), name)(*args, **kwargs)

    forward.__name__ = forward.__qualname__ = name
    return forward


def _stand_in() -> types.ModuleType:
    stub = types.ModuleType("scipy.stats", "stand-in while scipy.signal is imported")
    for name in STATS_NAMES:
        setattr(stub, name, _forwarder(name))

    def missing(name):  # `from scipy.stats import other` then fails with ImportError
        raise AttributeError(f"scipy.stats stand-in has no {name!r}")

    stub.__getattr__ = missing
    return stub


def load():
    """The ``scipy.signal`` module, imported without ``scipy.stats`` where neither is loaded."""
    if "scipy.signal" in sys.modules or "scipy.stats" in sys.modules:
        import scipy.signal

        return scipy.signal
    import scipy

    stub = _stand_in()
    sys.modules["scipy.stats"] = stub
    try:
        import scipy.signal
    except ImportError:  # it wanted more of scipy.stats: import it the ordinary way
        _remove(stub, scipy)
        import scipy.signal
    finally:
        _remove(stub, scipy)
    return scipy.signal


def _remove(stub, scipy) -> None:
    if sys.modules.get("scipy.stats") is stub:
        del sys.modules["scipy.stats"]
    if vars(scipy).get("stats") is stub:
        delattr(scipy, "stats")
