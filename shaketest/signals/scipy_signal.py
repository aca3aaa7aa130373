"""scipy.signal without the scipy packages it imports for a few rarely used functions.

``scipy.signal`` imports four scipy packages whole for names that only a few of its functions
use, none of which a shaketest command calls:

* ``scipy.stats`` for ``scoreatpercentile`` (``_peak_finding``: ``find_peaks_cwt``);
* ``scipy.interpolate`` (which imports ``scipy.optimize`` and ``scipy.sparse``) for
  ``make_interp_spline`` (``_ltisys``: ``lsim``) and ``BSpline`` (``_spline_filters``: the
  cubic and quadratic B-spline kernels);
* ``scipy.spatial`` for ``cKDTree`` (``_signaltools``: ``unique_roots``);
* ``scipy.optimize`` as a module (``_filter_design``: ``buttord`` for band-stops and Bessel
  filters normalised by magnitude or delay).

Together they are more than half of scipy.signal's import (0.55 s of CPU in 0.99 s at load
average 10 here, docs/architecture.md, start-up), paid by every command that designs a filter,
conditions a record or runs the simulator. :func:`load` imports scipy.signal with a stand-in
module for each package that is not loaded yet; a stand-in offers the names scipy.signal takes
(:data:`STAND_INS`) as deferred objects, which import the real package on first use and pass
every call and attribute on to the real object, and then removes the stand-ins. A later
``import scipy.stats`` (or ``from scipy import interpolate``) therefore gets the real package,
and a scipy.signal function that uses one of the names gets the real object. Should
scipy.signal use anything of a stand-in while it is imported (another scipy version), that
raises inside the import, and the import is finished the ordinary way: a stand-in never
leaks, and a deferred object already handed out forwards to the real package.

The modules that import scipy.signal first in a command call :func:`load` before they do; any
other import of scipy.signal after it finds it loaded.
"""

from __future__ import annotations

import importlib
import sys
import types

#: the scipy packages scipy.signal imports at its own import, and the names it takes from
#: each (scipy 1.17); a package named with no names is bound as a module (``from scipy
#: import optimize``)
STAND_INS = {
    "scipy.stats": ("scoreatpercentile",),
    "scipy.interpolate": ("make_interp_spline", "BSpline"),
    "scipy.spatial": ("cKDTree",),
    "scipy.optimize": (),
}


class StandInActive(AttributeError):
    """scipy.signal used a stand-in's name while it was imported."""


class Deferred:
    """A name of a scipy package, imported when it is first called or asked for an attribute
    (once the stand-ins are gone: while they are in place, using it raises
    :class:`StandInActive`)."""

    def __init__(self, package: str, name: str, stub: types.ModuleType):
        self._package, self._name, self._stub = package, name, stub

    def _target(self):
        return getattr(_real(self._package, self._stub), self._name)

    def __call__(self, *args, **kwargs):
        return self._target()(*args, **kwargs)

    def __getattr__(self, attr):
        if attr.startswith("_"):  # copy, pickle and introspection probe these
            raise AttributeError(attr)
        return getattr(self._target(), attr)

    def __repr__(self):
        return f"<deferred {self._package}.{self._name}>"


def _real(package: str, stub: types.ModuleType) -> types.ModuleType:
    if sys.modules.get(package) is stub:
        raise StandInActive(f"{package} is a stand-in while scipy.signal is imported")
    return importlib.import_module(package)


def _stand_in(package: str, names: tuple) -> types.ModuleType:
    stub = types.ModuleType(package, "stand-in while scipy.signal is imported")
    for name in names:
        setattr(stub, name, Deferred(package, name, stub))

    def forward(name):  # a module bound by scipy.signal reaches the real one afterwards
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(_real(package, stub), name)

    stub.__getattr__ = forward
    return stub


def load():
    """The ``scipy.signal`` module, imported without the packages of :data:`STAND_INS` where
    they are not loaded yet."""
    if "scipy.signal" in sys.modules:
        import scipy.signal

        return scipy.signal
    import scipy

    stubs = {p: _stand_in(p, names) for p, names in STAND_INS.items() if p not in sys.modules}
    sys.modules.update(stubs)
    try:
        import scipy.signal
    except (ImportError, AttributeError):  # it used a stand-in: import it the ordinary way
        _remove(stubs, scipy)
        import scipy.signal
    finally:
        _remove(stubs, scipy)
    return scipy.signal


def _remove(stubs: dict, scipy) -> None:
    for package, stub in stubs.items():
        if sys.modules.get(package) is stub:
            del sys.modules[package]
        short = package.rsplit(".", 1)[1]
        if vars(scipy).get(short) is stub:
            delattr(scipy, short)
