"""scipy's import without the work a command never sees: its docstring rewriting and numpy.f2py.

Two costs of importing scipy (1.17) that no computation uses, about half of what
``scipy.signal`` costs a new ``shaketest`` process (docs/architecture.md, start-up):

* every function carrying scipy's array-API decorator (``xp_capabilities``, ~500 of them in
  scipy.signal, .linalg, .special, .fft, .ndimage, .interpolate, .optimize) has its docstring
  parsed by scipy's numpydoc parser (``FunctionDoc``) and rendered again, to add a "Notes"
  table. :func:`install` gives the decorator a stand-in that appends the same note to the
  docstring as written (the text is the same, only not re-flowed), without the parse;
* scipy's array-API copy of numpy's namespace reads every public name of numpy, which imports
  ``numpy.f2py`` (the Fortran wrapper generator, ~0.1-0.3 s of CPU). While that copy is made,
  numpy's ``f2py`` is a stand-in that imports the real one when something of it is used; numpy
  itself gets the real module afterwards.

Neither changes a number: the decorator still records its capabilities, numpy and scipy's
functions are the same objects. The CLI calls :func:`install` before any command imports
scipy; a library user's process imports scipy the ordinary way. Each hook is applied only if
its module has not been imported yet, looks up what it replaces by name, and leaves the module
as it is when the name is missing (another scipy version): then the import costs what it did.
"""

from __future__ import annotations

import importlib.abc
import re
import sys
import types

#: the module whose decorator renders the array-API note, and the name of its parser
ARRAY_API = "scipy._lib._array_api"
#: the module whose ``clone_module`` copies numpy's namespace
COMPAT_INTERNAL = "scipy._lib.array_api_compat._internal"
#: the indentation of a docstring's body: that of its first indented line
_MARGIN = re.compile(r"\n([ \t]+)\S")


class NoteDoc:
    """What ``xp_capabilities`` asks of ``FunctionDoc``: ``doc['Notes'].append(note)`` and
    ``str(doc)`` (a signature line, then the docstring). The notes are appended to the
    docstring as written, indented like its body so that ``inspect.cleandoc`` (``help``)
    shows both flush left; the docstring itself is not parsed."""

    def __init__(self, func, *args, **kwargs):
        self._doc = (getattr(func, "__doc__", None) or "").rstrip()
        self._notes: list[str] = []

    def __getitem__(self, section: str) -> list:
        if section != "Notes":
            raise KeyError(section)
        return self._notes

    def __str__(self) -> str:
        found = _MARGIN.search(self._doc)
        margin = found.group(1) if found else ""
        notes = "".join("\n\n" + "\n".join(margin + line if line else line
                                            for line in note.splitlines())
                        for note in self._notes)
        return "\n" + self._doc + notes + "\n"


class _LazyModule(types.ModuleType):
    """Stands in for a module not imported yet; imports it on first use of an attribute."""

    def __getattr__(self, name):
        import importlib

        return getattr(importlib.import_module(self.__name__), name)


def _light_notes(module) -> None:
    if hasattr(module, "FunctionDoc"):
        module.FunctionDoc = NoteDoc


def _clone_without_f2py(module) -> None:
    clone = getattr(module, "clone_module", None)
    if clone is None:
        return

    def clone_module(mod_name, globals_):
        import numpy

        if mod_name != "numpy" or "numpy.f2py" in sys.modules or "f2py" in vars(numpy):
            return clone(mod_name, globals_)
        stand_in = _LazyModule("numpy.f2py")
        numpy.f2py = stand_in
        try:
            return clone(mod_name, globals_)
        finally:
            if vars(numpy).get("f2py") is stand_in:
                del numpy.f2py  # numpy's own lazy import serves ``numpy.f2py`` from now on

    module.clone_module = clone_module


#: module name -> what is done to it right after it has run
HOOKS = {ARRAY_API: _light_notes, COMPAT_INTERNAL: _clone_without_f2py}


class _AfterImport(importlib.abc.MetaPathFinder):
    """Finds the hooked modules with the other finders, then runs the hook after the module."""

    def __init__(self, hooks: dict):
        self.hooks = dict(hooks)

    def find_spec(self, name, path, target=None):
        hook = self.hooks.pop(name, None)
        if hook is None:
            return None
        if not self.hooks:
            uninstall()
        spec = None
        for finder in list(sys.meta_path):
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        if spec is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            hook(module)

        spec.loader.exec_module = exec_module
        return spec


def install() -> None:
    """Hook the modules of :data:`HOOKS` not imported yet (once per process)."""
    if any(isinstance(f, _AfterImport) for f in sys.meta_path):
        return
    hooks = {name: hook for name, hook in HOOKS.items() if name not in sys.modules}
    if hooks:
        sys.meta_path.insert(0, _AfterImport(hooks))


def uninstall() -> None:
    """Remove the hook (the modules already hooked keep their stand-ins)."""
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _AfterImport)]
