"""The package's shape: no import cycle between modules, no import from a lower layer to a
higher one (docs/architecture.md).

Every ``import`` and ``from ... import`` of every module under ``shaketest/`` is read with
``ast`` (also those inside functions and under ``TYPE_CHECKING``: a dependency is a dependency,
however late it is resolved). ``from package import name`` counts as an import of the submodule
``package.name`` where there is one.
"""

from __future__ import annotations

import ast
import graphlib
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "shaketest"

#: module or package -> layer, low to high; a module takes the entry of its longest prefix.
#: The package root only holds ``__version__`` and the API's table of lazily imported names.
LAYERS = {
    "shaketest": 0, "shaketest.errors": 0, "shaketest.callable_module": 0, "shaketest.memory": 0,
    "shaketest.signals.units": 0, "shaketest.defaults": 0,  # every default, read by all layers
    "shaketest.signals": 1, "shaketest.artifacts": 1,
    "shaketest.live.channel": 1,  # the live view's side channel: the frame loop writes to it
    "shaketest.safety": 2,
    "shaketest.control": 3,  # the laws, and the LuGre functions they share with the plant
    "shaketest.plant": 4,  # its kernel closes the loop around the laws
    "shaketest.backends": 5,
    "shaketest.chain": 6,
    "shaketest.friction": 7,
    "shaketest.commission": 7,  # plays drives on a backend and fits the table, as friction/
    "shaketest.sinetests": 7,  # sine sweep, resonance search, sine-beat: built on the chain
    "shaketest.synthesis": 7,  # RRS, synthesised motions, a qualification run's verdict
    "shaketest.report": 8,
    "shaketest.live": 8,  # the live view: reads the side channel, judges with the chain's tools
    "shaketest.campaign": 9,
    "shaketest.qualify": 9,  # the qualification sequence: runs stages, writes the report
    "shaketest.bench": 10,
    "shaketest.cli": 11,
    "shaketest.__main__": 12,  # `python -m shaketest`: runs the command line
}


def module_files(root: Path = PACKAGE) -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package's ``__init__``)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def imports(module: str, path: Path, is_package: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``module`` (source at ``path``) imports."""
    package = module if is_package else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1])
                source = f"{base}.{node.module}" if node.module else base
            else:
                source = node.module or ""
            for a in node.names:
                found.add(f"{source}.{a.name}" if f"{source}.{a.name}" in known else source)
    return {m for m in found if m in known and m != module}


def import_graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    files = module_files(root)
    return {m: imports(m, path, is_package, set(files)) for m, (path, is_package) in
            files.items()}


def layer(module: str, layers: dict[str, int] = LAYERS) -> int:
    """The layer of ``module``: that of its longest listed prefix."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in layers:
            return layers[".".join(parts[:n])]
    raise KeyError(f"{module} has no layer: add its package to LAYERS and docs/architecture.md")


def cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (its modules in order), or None."""
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as exc:
        return exc.args[1]
    return None


def upward(graph: dict[str, set[str]], layers: dict[str, int] = LAYERS) -> list[str]:
    """Every import of a higher layer's module by a lower layer's, as ``a -> b`` lines."""
    return sorted(f"{a} (layer {layer(a, layers)}) -> {b} (layer {layer(b, layers)})"
                  for a, targets in graph.items() for b in targets
                  if layer(b, layers) > layer(a, layers))


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def test_graph_is_read(graph):
    # the reader sees relative, absolute, submodule and function-level imports
    assert "shaketest.signals.scipy_signal" in graph["shaketest.chain.invert"]  # in a function
    assert "shaketest.signals.bandlimited" in graph["shaketest.safety.limits"]
    assert "shaketest.bench.suite" in graph["shaketest.cli.bench"]
    assert "shaketest.backends" in graph["shaketest.cli.common"]  # in a function
    assert sum(map(len, graph.values())) > 150


def test_every_module_has_a_layer(graph):
    for module in graph:
        layer(module)


def test_no_import_cycle(graph):
    found = cycle(graph)
    assert found is None, "import cycle: " + " -> ".join(found)


def test_no_upward_import(graph):
    found = upward(graph)
    assert not found, "imports from a lower layer to a higher one:\n" + "\n".join(found)


def test_checks_find_a_cycle_and_an_upward_import(tmp_path):
    # a package with a cycle (a <-> b) and a lower layer importing a higher one (low -> high)
    pkg = tmp_path / "shaketest"
    (pkg / "low").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "low" / "__init__.py").write_text("")
    (pkg / "low" / "a.py").write_text("from . import b\n")
    (pkg / "low" / "b.py").write_text("def f():\n    from .a import f\n")
    (pkg / "high.py").write_text("")
    (pkg / "low" / "c.py").write_text("import shaketest.high\n")
    g = import_graph(pkg)
    assert set(cycle(g)) == {"shaketest.low.a", "shaketest.low.b"}
    layers = {"shaketest": 0, "shaketest.high": 1}
    assert upward(g, layers) == ["shaketest.low.c (layer 0) -> shaketest.high (layer 1)"]
    with pytest.raises(KeyError, match="shaketest.low.a has no layer"):
        layer("shaketest.low.a", {"shaketest.high": 1})


ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.md"
#: a module named in the doc: a backticked file name, with the folders below its section's
MODULE_TOKEN = re.compile(r"`((?:[\w]+/)*[\w]+\.py)`")


def named_modules(text: str) -> dict[str, set[str]]:
    """Section of docs/architecture.md's "One line per module" ("" for the package root, else
    the folder, e.g. ``chain``) -> the module files it names, relative to the package
    (``chain/identify.py``; in the root's section ``artifacts/stream.py`` names itself)."""
    body = text.split("## One line per module", 1)[1].split("\n## ", 1)[0]
    sections: dict[str, set[str]] = {}
    folder = ""
    for line in body.splitlines():
        head = re.match(r"\*\*(?:Package root\.|`(\w+)/`)\*\*", line)
        if head:
            folder = head.group(1) or ""
        for name in MODULE_TOKEN.findall(line):
            if name.endswith("__init__.py"):  # a package: named by its section
                continue
            sections.setdefault(folder, set()).add(f"{folder}/{name}" if folder else name)
    return sections


def package_modules(root: Path = PACKAGE) -> set[str]:
    """Every module file of the package (relative, ``chain/identify.py``), packages'
    ``__init__.py`` aside: a package is named by its folder's section."""
    return {p.relative_to(root).as_posix() for p in root.rglob("*.py")
            if p.name != "__init__.py"}


def test_the_doc_names_every_module():
    named = set().union(*named_modules(ARCHITECTURE.read_text()).values())
    missing, stale = package_modules() - named, named - package_modules()
    assert not missing, ("modules docs/architecture.md does not name (add a line for each "
                         "under its folder in 'One line per module'):\n" + "\n".join(
                             sorted(missing)))
    assert not stale, ("docs/architecture.md names modules that do not exist:\n"
                       + "\n".join(sorted(stale)))


def test_the_doc_check_finds_a_missing_and_a_stale_module(tmp_path):
    (tmp_path / "chain").mkdir()
    for name in ("errors.py", "chain/__init__.py", "chain/identify.py", "chain/invert.py"):
        (tmp_path / name).write_text("")
    doc = ("## One line per module\n\n**Package root.** `errors.py` errors\n\n"
           "**`chain/`** — stages.\n- `identify.py` H; `framing.py` frames\n\n## Next\n"
           "`invert.py` is named outside the section\n")
    named = set().union(*named_modules(doc).values())
    assert package_modules(tmp_path) - named == {"chain/invert.py"}
    assert named - package_modules(tmp_path) == {"chain/framing.py"}
