"""A control law from a user's file or an installed package, registered without editing shaketest.

``--controller ./my_law.py`` (a path ending in ``.py``) or ``--controller NAME`` of an entry
point in the group :data:`GROUP` loads a module written to the interface of
docs/control-design.md §7 and registers it once in :mod:`.registry`, under the module's
``NAME`` (else the file's stem). From then on it is a controller like the shipped ones: the
kernel calls its ``step`` through the same function pointer, for one actuator or for each of a
multi-axis table's, and a plant file's ``[controllers.NAME]`` table sets its ``Gains``.

What the module defines (:data:`REQUIRED`): ``Gains`` (a frozen dataclass, SI units),
``parameter_vector(gains, plant) -> ndarray``, ``STATE_SIZE`` (an int >= 0) and ``step``, an
``@njit(cache=True)`` function of the kernel's signature (:mod:`.step`); optionally ``NAME``,
``HELP``, ``linear_law`` (the law on phasors, friction off), ``OBSERVERS`` (names of two integer
constants: the slots of the state recorded as the observer channels) and ``MAY_BE_ZERO``.

The cache: numba stores the step's compiled code keyed by its own file's contents, but not by a
helper it calls in another file. While the module is imported, numba's cache folder is
``<kernel folder>/law-<16 hex>``, the digest over the law's file and the files it imports from
its own folder (or package) (:func:`law_sources`): an edit of any of them compiles afresh, an
unchanged law loads its code, and the kernel folder around it follows the package's own sources
(:mod:`.jit_cache`). The law's file and the SHA-256 of its bytes go into the entry, and from
there into every artifact's provenance.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import os
import re
import sys
from dataclasses import is_dataclass
from pathlib import Path

from ..errors import InputError
from . import registry

#: entry-point group of installed controllers (``name = "package.module"``)
GROUP = "shaketest.controllers"
#: what a law's module must define
REQUIRED = ("Gains", "parameter_vector", "STATE_SIZE", "step")
#: where the interface is documented (every refusal names it)
DOC = "docs/control-design.md §7"
#: the kernel's step arguments, in order (control/step.py)
STEP_ARGS = ("ym", "vm", "pm", "am", "r0", "r1", "r2", "r3", "cp", "cs", "dt")
#: a law's cache folder inside the kernel's: ``law-`` and 16 hex digits of :func:`law_digest`
LAW_FOLDER_PREFIX = "law-"

#: law file (resolved) -> its registered name, for every law loaded in this process
_LOADED: dict[str, str] = {}


def is_law_file(spec: str) -> bool:
    """True if ``--controller`` names a file (it ends in ``.py``), not a registered name."""
    return str(spec).endswith(".py")


def _relative_base(path: Path, level: int) -> Path:
    base = path.parent
    for _ in range(level - 1):
        base = base.parent
    return base


def _local_file(base: Path, dotted: str) -> Path | None:
    if not dotted:
        candidate = base / "__init__.py"
        return candidate if candidate.is_file() else None
    stem = base.joinpath(*dotted.split("."))
    for candidate in (stem.with_suffix(".py"), stem / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def law_sources(path: Path) -> list[Path]:
    """The law's file and the files it imports from its own folder, followed through theirs.

    ``import helper`` / ``from helper import f`` count when ``helper.py`` (or a package
    ``helper/``) sits beside the importing file; ``from .x import f`` in a package counts
    relative to the importing file. Other imports are numba's or Python's business.
    """
    root = Path(path).resolve().parent
    seen: list[Path] = []
    todo = [Path(path).resolve()]
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.append(current)
        try:
            tree = ast.parse(current.read_bytes(), filename=str(current))
        except (OSError, SyntaxError, ValueError):
            continue  # the import reports it, with the line
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [(root, a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _relative_base(current, node.level) if node.level else root
                module = node.module or ""
                targets = [(base, module)] + [(base, f"{module}.{a.name}".lstrip("."))
                                              for a in node.names]
            for base, dotted in targets:
                found = _local_file(base, dotted)
                if found is not None and found.resolve() not in seen:
                    todo.append(found.resolve())
    return seen


def law_digest(path: Path) -> str:
    """16 hex digits of SHA-256 over :func:`law_sources` (names relative to the law, bytes)."""
    h = hashlib.sha256()
    path = Path(path).resolve()
    for source in sorted(law_sources(path)):
        h.update(os.path.relpath(source, path.parent).encode() + b"\0")
        h.update(source.read_bytes())
    return h.hexdigest()[:16]


def _cache_folder(path: Path) -> Path | None:
    """``<kernel folder>/law-<digest>``, touched (in use), old siblings pruned; None: no cache."""
    import numba

    from . import jit_cache

    jit_cache.configure()
    if not numba.config.CACHE_DIR:
        return None
    kernel_folder = Path(numba.config.CACHE_DIR)
    folder = kernel_folder / f"{LAW_FOLDER_PREFIX}{law_digest(path)}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)
    except OSError:
        pass  # numba reports an unusable cache folder itself
    jit_cache.prune_stale(kernel_folder, folder.name, pattern=jit_cache.LAW_FOLDER)
    return folder


def _import(path: Path, module_name: str):
    """Import the file as ``module_name`` with numba's cache in the law's folder."""
    import numba

    from . import jit_cache

    for shipped in registry.shipped():  # their @njit first, into the kernel's folder
        shipped.code()
    jit_cache.configure()
    folder = _cache_folder(path)
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    kept_dir, kept_path = numba.config.CACHE_DIR, list(sys.path)
    sys.modules[module_name] = module
    try:
        if folder is not None:
            numba.config.CACHE_DIR = str(folder)
        sys.path.insert(0, str(path.parent))
        spec.loader.exec_module(module)
    except Exception as exc:
        sys.modules.pop(module_name, None)
        raise InputError(f"{path}: the controller file does not load: {_one_line(exc)}"
                         ) from exc
    finally:
        numba.config.CACHE_DIR = kept_dir
        sys.path[:] = kept_path
    return module


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    where = ""
    if isinstance(exc, SyntaxError) and exc.lineno:
        where = f" (line {exc.lineno})"
    return f"{type(exc).__name__}: {text[0] if text else ''}{where}"


def _check(module, where: str) -> None:
    """Refuse a module that misses part of the interface, in one line naming what."""
    import numba

    missing = [n for n in REQUIRED if not hasattr(module, n)]
    if missing:
        raise InputError(f"{where}: defines no {', '.join(missing)} (a controller defines "
                         f"{', '.join(REQUIRED)}; {DOC})")
    gains = module.Gains
    if not (isinstance(gains, type) and is_dataclass(gains)
            and gains.__dataclass_params__.frozen):
        raise InputError(f"{where}: Gains must be a frozen dataclass of the gains "
                         f"(@dataclass(frozen=True); {DOC})")
    size = module.STATE_SIZE
    if isinstance(size, bool) or not isinstance(size, int) or size < 0:
        raise InputError(f"{where}: STATE_SIZE must be a whole number >= 0, not {size!r}")
    if not callable(module.parameter_vector):
        raise InputError(f"{where}: parameter_vector must be a function (gains, plant) -> array")
    step = module.step
    if not isinstance(step, numba.core.registry.CPUDispatcher):
        raise InputError(f"{where}: step must be compiled with numba "
                         f"(@njit(cache=True, error_model=\"numpy\"); {DOC})")
    if type(getattr(step, "_cache", None)).__name__ == "NullCache":
        raise InputError(f"{where}: step must be @njit(cache=True, ...) so that its compiled "
                         f"code is cached")
    args = step.py_func.__code__.co_varnames[:step.py_func.__code__.co_argcount]
    if len(args) != len(STEP_ARGS):
        raise InputError(f"{where}: step takes {len(args)} arguments; the kernel passes "
                         f"{len(STEP_ARGS)}: ({', '.join(STEP_ARGS)})")
    for name in getattr(module, "OBSERVERS", ()):
        slot = getattr(module, name, None)
        if isinstance(slot, bool) or not isinstance(slot, int) or not 0 <= slot < max(size, 1):
            raise InputError(f"{where}: OBSERVERS names {name!r}, which must be an integer "
                             f"slot of the state (0 … STATE_SIZE − 1)")


def _compile(module, where: str) -> None:
    """Compile (or load) the step for the kernel's signature now, before anything plays."""
    from .step import STEP_SIGNATURE

    try:
        module.step.compile(STEP_SIGNATURE)
    except Exception as exc:
        raise InputError(f"{where}: step does not compile for the kernel's signature "
                         f"({', '.join(STEP_ARGS)}) -> float: {_one_line(exc)}") from exc


#: the module attribute holding :func:`_checked_parameters` of the law's ``parameter_vector``
CHECKED_PARAMETERS = "_shaketest_parameter_vector"


def _checked_parameters(parameter_vector, where: str):
    """``parameter_vector`` whose result is refused unless it is a finite 1-D float array
    (the kernel reads ``cp`` as contiguous float64; anything else would fail inside numba)."""
    import numpy as np

    def checked(gains, plant):
        try:
            cp = np.ascontiguousarray(parameter_vector(gains, plant), dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: parameter_vector must return an array of floats "
                             f"({_one_line(exc)})") from None
        if cp.ndim != 1 or not np.all(np.isfinite(cp)):
            raise InputError(f"{where}: parameter_vector must return a 1-D array of finite "
                             f"floats, not shape {cp.shape}"
                             + ("" if cp.ndim != 1 else " with a NaN or inf"))
        return cp

    return checked


def _entry(module, name: str, module_name: str, source: Path | None) -> registry.Controller:
    digest = hashlib.sha256(source.read_bytes()).hexdigest() if source is not None else None
    setattr(module, CHECKED_PARAMETERS,
            _checked_parameters(module.parameter_vector, str(source or module_name)))
    return registry.Controller(
        name=name, help=getattr(module, "HELP", f"a control law from {source or module_name}"),
        module=module_name, gains="Gains", step="step", parameter_vector=CHECKED_PARAMETERS,
        linear_law=f"{module_name}:linear_law" if hasattr(module, "linear_law") else None,
        observers=tuple(getattr(module, "OBSERVERS", ())),
        may_be_zero=tuple(getattr(module, "MAY_BE_ZERO", ())),
        source_file=str(source) if source is not None else None, source_sha256=digest)


def _register(entry: registry.Controller, where: str) -> str:
    if entry.name in registry.names():
        raise InputError(f"{where}: NAME {entry.name!r} is taken by another controller "
                         f"({registry.get(entry.name).source_file or 'shipped'}); choose "
                         f"another NAME")
    registry.register(entry)
    return entry.name


def load_file(path) -> str:
    """Load and register the law in ``path`` (once per process); returns its name.

    Raises
    ------
    InputError
        One line naming the file and what is missing or wrong.
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise InputError(f"{path}: no such controller file (--controller takes "
                         f"{registry.choices_text()} or a .py file written to {DOC})")
    path = path.resolve()
    kept = _registered(str(path))
    if kept is not None:
        if kept.source_sha256 == hashlib.sha256(path.read_bytes()).hexdigest():
            return kept.name
        registry.unregister(kept.name)  # edited while this process runs: load the new one
    stem = re.sub(r"\W", "_", path.stem)
    module_name = f"shaketest_law_{stem}_{law_digest(path)}"
    module = _import(path, module_name)
    _check(module, str(path))
    _compile(module, str(path))
    name = getattr(module, "NAME", path.stem)
    if not isinstance(name, str) or not name.strip() or is_law_file(name):
        raise InputError(f"{path}: NAME must be a non-empty string not ending in .py")
    _LOADED[str(path)] = _register(_entry(module, name, module_name, path), str(path))
    return name


def _entry_point(name: str):
    from importlib import metadata  # only for a name no shipped controller has

    try:
        found = metadata.entry_points(group=GROUP, name=name)
    except Exception:  # a broken installed distribution must not break a shipped name
        return None
    return next(iter(found), None)


def load_entry_point(name: str) -> str | None:
    """Register the installed law of entry point ``name`` in :data:`GROUP`; None if none."""
    ep = _entry_point(name)
    if ep is None:
        return None
    where = f"entry point {name!r} ({ep.value})"
    module_name = ep.value.partition(":")[0].strip()
    spec = importlib.util.find_spec(module_name)
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        raise InputError(f"{where}: no module {module_name!r} (reinstall the package that "
                         f"declares it)")
    source = Path(spec.origin).resolve()
    import numba

    folder = _cache_folder(source)
    kept = numba.config.CACHE_DIR
    try:
        if folder is not None:
            numba.config.CACHE_DIR = str(folder)
        module = importlib.import_module(module_name)
    except Exception as exc:
        raise InputError(f"{where}: the module does not load: {_one_line(exc)}") from exc
    finally:
        numba.config.CACHE_DIR = kept
    _check(module, where)
    _compile(module, where)
    return _register(_entry(module, name, module_name, source), where)


def resolve(spec: str, option: str = "--controller") -> str:
    """The registered name of ``spec``: a registered name as it is, a ``.py`` file or an
    installed entry point loaded and registered first.

    Raises
    ------
    InputError
        An unknown name (naming ``option`` and the choices) or a file that does not meet the
        interface (naming the file and what is wrong).
    """
    spec = str(spec)
    if is_law_file(spec):
        return load_file(spec)
    if spec in registry.names():
        return spec
    if load_entry_point(spec) is not None:
        return spec
    return registry.get(spec, option).name  # raises, naming the choices


def controller(spec: str, option: str = "--controller") -> registry.Controller:
    """The registry entry of ``spec`` (:func:`resolve`)."""
    return registry.get(resolve(spec, option), option)


def gains_of(plant, entry: registry.Controller):
    """The gains of ``entry`` in ``plant``'s ``[controllers.NAME]`` table; the law's own
    defaults when the plant was loaded before the law was registered (it has no table)."""
    gains = plant.gains.get(entry.name)
    return entry.code().gains() if gains is None else gains


def _registered(path: str) -> registry.Controller | None:
    """The entry this process registered from the file ``path`` (resolved), if it still is
    registered (a name unregistered since may now be another file's)."""
    name = _LOADED.get(path)
    if name is None or name not in registry.names():
        return None
    entry = registry.get(name)
    return entry if entry.source_file == path else None


def loaded_files() -> tuple[str, ...]:
    """The law files registered in this process (for a worker process to load them too)."""
    return tuple(p for p in _LOADED if _registered(p) is not None)


def load_files(paths) -> None:
    """Load every law file of ``paths`` (a worker's start: the parent's laws)."""
    for path in paths:
        load_file(path)
