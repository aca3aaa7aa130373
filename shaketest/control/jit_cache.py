"""Where numba caches the compiled code: a folder named after the sources it compiles from.

numba keys a cached function on its own file only, so editing a function it calls in another
file (a control law's estimator, the LuGre functions) would leave stale compiled code in use.
Naming the cache folder after a hash of every such source makes any edit start a fresh,
correct cache. The sources are found, not listed: the simulation kernels' modules and the
module of every registered controller (:mod:`shaketest.control.registry`), and every module
they import from the package, keeping those that define numba-compiled functions
(:func:`compiled_sources`). :func:`configure` runs before any ``@njit``: ``shaketest.plant``
and every compiling module of ``shaketest.control`` call it at import. The search parses
some 30 files; :func:`remembered_source_digest` keeps its result with the bytes it read, so a
process whose sources are unchanged hashes them instead of parsing them again.

Each edit leaves the previous version's folder behind (1–2 MB), so :func:`configure` also
removes the sibling ``kernel-<16 hex>`` folders no process has used for
:data:`~shaketest.defaults.JIT_CACHE_STALE_S` (:func:`prune_stale`). Age, not a count, decides:
another checkout or an older install sharing the base may be running an older version right
now, and every process touches its own folder when it starts, so a folder still in use is a
young one. Removing a folder a long-running process still uses costs it cached code only:
numba recreates a missing cache folder when it saves and treats a missing index as a miss.
Nothing else in the base is touched, and a removal that fails (permissions, another process
removing the same folder) is skipped: the cache never fails a run.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import re
import shutil
import time
from pathlib import Path

from ..defaults import JIT_CACHE_STALE_S

PACKAGE = "shaketest"
#: the package's root folder (``shaketest/``)
ROOT = Path(__file__).resolve().parents[1]
#: module of the simulation kernel (a root of the search besides the controllers)
KERNEL_MODULE = f"{PACKAGE}.plant.kernel"
#: every kernel's module: the single-axis one, the planar and the spatial multi-axis ones and
#: the planar-bearing variant of backstepping they swap in (roots of the search)
KERNEL_MODULES = (KERNEL_MODULE, f"{PACKAGE}.plant.multiaxis_kernel",
                  f"{PACKAGE}.plant.spatial_kernel", f"{PACKAGE}.control.planar_backstepping")
#: a cache folder's name: ``kernel-`` and the 16 hex digits of :func:`kernel_source_digest`
FOLDER = re.compile(r"kernel-[0-9a-f]{16}")
#: a user's law's cache folder inside the kernel's (control/law_file.py): ``law-`` and 16 hex
LAW_FOLDER = re.compile(r"law-[0-9a-f]{16}")
#: where :func:`configure` keeps what the digest was computed from (beside Python's bytecode of
#: ``control/``, not in numba's cache base, whose other entries are not touched)
SOURCES_RECORD = Path(__file__).resolve().parent / "__pycache__" / "kernel-sources.json"
#: a folder :func:`prune_stale` renamed and could not remove whole (removed on the next run)
REMOVING = re.compile(r"\.(kernel|law)-[0-9a-f]{16}\.removing-[0-9]+")

_configured = False


def _module_file(root: Path, dotted: str) -> Path | None:
    """File of ``shaketest.a.b`` under ``root`` (``a/b.py`` or ``a/b/__init__.py``), if any."""
    parts = dotted.split(".")
    if parts[0] != PACKAGE:
        return None
    base = root.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _imports(root: Path, path: Path, tree: ast.Module) -> list[str]:
    """Dotted package modules ``path`` imports (``from .x import y`` may name module x.y)."""
    here = [PACKAGE, *path.relative_to(root).with_suffix("").parts]
    if here[-1] == "__init__":
        here.pop()
    package = here[:-1] if path.name != "__init__.py" else here
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append(mod)
            out += [f"{mod}.{a.name}" for a in node.names]
    return out


def _compiles(tree: ast.Module) -> bool:
    """True if the module decorates a function with numba's ``njit``/``jit``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                target = dec.func if isinstance(dec, ast.Call) else dec
                name = target.attr if isinstance(target, ast.Attribute) else getattr(
                    target, "id", "")
                if name in ("njit", "jit"):
                    return True
    return False


def _walk(modules, root: Path) -> tuple[dict[Path, ast.Module], set[str]]:
    """The package files ``modules`` reach through their imports (parsed), and the dotted
    names they import that are no file of the package (a name imported from a module)."""
    seen: dict[Path, ast.Module] = {}
    missing: set[str] = set()
    todo = [m for m in modules]
    while todo:
        dotted = todo.pop()
        path = _module_file(root, dotted)
        if path is None:
            if dotted.split(".")[0] == PACKAGE:
                missing.add(dotted)
            continue
        if path in seen:
            continue
        seen[path] = tree = ast.parse(path.read_bytes(), filename=str(path))
        todo += _imports(root, path, tree)
    return seen, missing


def compiled_sources(modules, root: Path = ROOT) -> list[Path]:
    """Files under ``root`` that ``modules`` (dotted names) and their package imports compile.

    Follows the package's imports from each module (modules outside the package are skipped:
    numba checks their own file) and keeps the files that define ``@njit`` functions.
    """
    seen, _ = _walk(modules, root)
    return sorted(p for p, tree in seen.items() if _compiles(tree))


def kernel_modules() -> list[str]:
    """Every kernel's module (:data:`KERNEL_MODULES`) and every registered controller's."""
    from ..control import registry

    return [*KERNEL_MODULES, *(c.module for c in registry.all_controllers())]


def kernel_source_digest(root: Path = ROOT, modules=None) -> str:
    """16 hex digits of SHA-256 over the :func:`compiled_sources` (names and contents)."""
    h = hashlib.sha256()
    for path in compiled_sources(kernel_modules() if modules is None else modules, root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _contents_hash(root: Path, names) -> str | None:
    h = hashlib.sha256()
    try:
        for name in names:
            h.update(name.encode() + b"\0" + (root / name).read_bytes())
    except OSError:
        return None
    return h.hexdigest()


def remembered_source_digest(record: Path, root: Path = ROOT, modules=None) -> str:
    """:func:`kernel_source_digest`, without parsing the sources again when none changed.

    ``record`` (a small JSON file) keeps the digest with every file the search read and the
    package names it found no file for; while those files hold the same bytes (SHA-256) and
    those names still have no file, the search would read the same files and find the same
    compiled ones, so the digest stands. Otherwise it is computed again and the record
    rewritten (atomically; a record that cannot be written costs the next process the parse).
    """
    modules = list(kernel_modules() if modules is None else modules)
    key = {"root": str(root), "modules": modules}
    try:
        kept = json.loads(record.read_text())
        if ({k: kept[k] for k in key} == key
                and _contents_hash(root, kept["read"]) == kept["contents"]
                and all(_module_file(root, m) is None for m in kept["missing"])):
            return kept["digest"]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    seen, missing = _walk(modules, root)
    digest = kernel_source_digest(root, modules)
    read = sorted(p.relative_to(root).as_posix() for p in seen)
    text = json.dumps({**key, "read": read, "contents": _contents_hash(root, read),
                       "missing": sorted(missing), "digest": digest})
    try:
        tmp = record.with_name(f".{record.name}.{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, record)
    except OSError:
        pass
    return digest


def configure() -> None:
    """Point numba's cache at ``<base>/kernel-<digest>`` (once per process).

    ``<base>`` is ``$NUMBA_CACHE_DIR`` if set, else the package's ``control/__pycache__`` when
    writable, else ``~/.cache/shaketest``.
    """
    global _configured
    if _configured:
        return
    import numba

    base = os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        here = Path(__file__).resolve().parent / "__pycache__"
        try:
            here.mkdir(exist_ok=True)
            writable = os.access(here, os.W_OK)
        except OSError:
            writable = False
        base = str(here if writable else Path.home() / ".cache" / "shaketest")
    current = Path(base) / f"kernel-{remembered_source_digest(SOURCES_RECORD)}"
    numba.config.CACHE_DIR = str(current)
    _configured = True
    try:
        current.mkdir(parents=True, exist_ok=True)
        os.utime(current)  # in use: young, so no other process prunes it
    except OSError:
        pass  # numba reports an unusable cache folder itself
    prune_stale(Path(base), current.name)


def prune_stale(base: Path, current: str, max_age: float = JIT_CACHE_STALE_S,
                now: float | None = None, pattern: re.Pattern = FOLDER) -> list[Path]:
    """Remove the cache folders of other kernel versions unused for ``max_age`` seconds.

    Only directories of ``base`` named like ``pattern`` (:data:`FOLDER`; a user's law's
    folders inside the kernel's: :data:`LAW_FOLDER`) (not links, not files, not
    ``current``) whose modification time is older than ``now - max_age`` (s, default: the
    clock) go. They are first renamed out of the way (atomic), so a process starting with that
    version meanwhile makes a fresh folder instead of writing into one being removed. Errors
    (no permission, a folder another process removed first) skip that folder; what a failed
    removal leaves (:data:`REMOVING`) goes on a later call.

    Returns
    -------
    list of Path
        The folders removed.
    """
    now = time.time() if now is None else now
    removed = []
    try:
        entries = list(os.scandir(base))
    except OSError:
        return removed
    for entry in entries:
        try:
            if not entry.is_dir(follow_symlinks=False):
                continue
            if REMOVING.fullmatch(entry.name):
                shutil.rmtree(entry.path, ignore_errors=True)
                continue
            if entry.name == current or not pattern.fullmatch(entry.name) or \
                    now - entry.stat(follow_symlinks=False).st_mtime < max_age:
                continue
            doomed = Path(base) / f".{entry.name}.removing-{os.getpid()}"
            os.rename(entry.path, doomed)
        except OSError:
            continue
        shutil.rmtree(doomed, ignore_errors=True)
        removed.append(Path(entry.path))
    return removed
