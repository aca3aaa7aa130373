"""Stage modules that are also the call they are named after.

``from shaketest import identify`` must give the identification call, but Python sets the
package attribute ``shaketest.chain.identify`` to the submodule whenever that submodule is imported.
So the module itself is made callable: ``shaketest.chain.identify(drive, response, band)`` calls
:func:`shaketest.chain.identify.identify`, and ``from shaketest.chain.identify import Impedance``
still works. The target may live in another module
(``"shaketest.chain.earthquake:run_earthquake_test"``) and is imported only when called, so no
import cycle arises.

``inspect.signature``, ``help`` and an editor's completion see the target's own signature and
docstring (``__signature__`` and ``__call__.__doc__`` resolve it on first use), not
``(*args, **kwargs)``.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import types


def make_callable(module_name: str, target: str) -> None:
    """Make ``sys.modules[module_name]`` callable as ``target`` (``"module:function"``)."""
    where, function = target.split(":")

    def resolve():
        return getattr(importlib.import_module(where), function)

    class CallableModule(types.ModuleType):
        def __call__(self, *args, **kwargs):
            return resolve()(*args, **kwargs)

        @property
        def __signature__(self) -> inspect.Signature:
            return inspect.signature(resolve())

    CallableModule.__call__.__doc__ = f"Call {where}.{function} (see its docstring)."
    sys.modules[module_name].__class__ = CallableModule
