"""A fourth controller is one file written to the interface (docs/control-design.md §7).

The P-only loop u = kp (r − y_m) is the documented example, ``examples/controllers/p_only.py``,
loaded at test time as a user would (``--controller examples/controllers/p_only.py``); nothing in
shaketest is told about it. It then runs through the normal paths: the preset's
``[controllers.p-only]`` table, ``SimBackend`` by name, the analytic friction-free FRF, a
campaign's ``controller`` key and ``shaketest sine``.
"""

import ast
import hashlib
import importlib
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact
from shaketest.backends.sim import SimBackend
from shaketest.control import jit_cache, law_file, registry
from shaketest.errors import InputError
from shaketest.plant.linear import closed_loop_frf
from shaketest.plant.presets import load_preset

#: docs/control-design.md §7's worked example, as a file
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "controllers" / "p_only.py"


@pytest.fixture
def p_only():
    name = law_file.load_file(EXAMPLE)
    try:
        yield registry.get(name)
    finally:
        registry.unregister(name)


def test_the_documented_example_is_the_file_that_runs():
    doc = (EXAMPLE.parents[2] / "docs" / "control-design.md").read_text(encoding="utf-8")
    section = doc[doc.index("## 7. Adding a controller"):]
    block = section[section.index("```python\n") + len("```python\n"):]
    block = block[:block.index("```")]
    assert block == EXAMPLE.read_text(encoding="utf-8")
    # it is the whole law: no import of the package (the §7 example used to need one)
    imports = [n for n in ast.walk(ast.parse(block)) if isinstance(n, ast.ImportFrom)]
    assert imports and all(n.level == 0 and not n.module.startswith("shaketest")
                           for n in imports)


def _response_at(sim, freq, amp=1e-3):
    """Complex steady-state acceleration per drive displacement at ``freq`` Hz."""
    sim.open()
    fs = sim.info.fs
    t = np.arange(int(max(4.0, 12 / freq) * fs)) / fs
    acc = sim.play(amp * np.sin(2 * np.pi * freq * t)).channels["acceleration"]
    n = int(round(math.floor(t.size / 2 * freq / fs) * fs / freq))
    ts, seg = t[-n:], acc[-n:]
    basis = np.column_stack([np.sin(2 * np.pi * freq * ts), np.cos(2 * np.pi * freq * ts)])
    (b_sin, b_cos), *_ = np.linalg.lstsq(basis, seg, rcond=None)
    return (b_sin + 1j * b_cos) / amp


def test_registered_controller_runs_and_matches_its_analytic_frf(p_only):
    plant = load_preset("linear")
    assert plant.gains["p-only"] == p_only.code().gains() and plant.gains["p-only"].kp == 1000.0
    for freq in (2.0, 15.0):
        measured = _response_at(SimBackend(plant, "p-only"), freq)
        expected = closed_loop_frf(plant, "p-only", freq)
        # the kernel ran this module's law: its loop is not PID's
        assert abs(measured / expected - 1) < 5e-3
        assert abs(expected / closed_loop_frf(plant, "pid", freq) - 1) > 1e-2


def test_preset_table_sets_the_new_controllers_gains(p_only, tmp_path):
    soft = tmp_path / "soft.toml"
    soft.write_text('base = "paper"\n[controllers.p-only]\nkp = 500.0\n')
    assert load_preset(str(soft)).gains["p-only"].kp == 500.0
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper"\n[controllers.p-only]\nki = 5.0\n')
    with pytest.raises(InputError, match="unknown key 'controllers.p-only.ki'"):
        load_preset(str(bad))


def test_sine_cli_and_campaign_key_accept_the_new_controller(p_only, tmp_path, capsys):
    out = tmp_path / "sine.h5"
    code, stdout, _ = run_cli(["sine", "--controller", EXAMPLE, "--plant", "paper",
                               "--freq", "2", "--amplitude", "0.1", "--output", out, "--json"],
                              capsys)
    assert code == 0
    metrics = json.loads(stdout)
    art = read_artifact(out, "sine")
    assert art.attrs["parameters"]["controller"] == "p-only"
    # provenance: the law's file and the digest of the bytes that ran
    assert art.attrs["source"]["controller_file"] == str(EXAMPLE)
    assert art.attrs["source"]["controller_sha256"] == hashlib.sha256(
        EXAMPLE.read_bytes()).hexdigest()
    assert "response/observer_z0" not in art.datasets  # only backstepping has observers
    # the P loop tracks the 2 Hz fundamental within a few per cent; the table's friction,
    # which it does not compensate, shows as stick-slip spikes in the acceleration only
    assert metrics["acc_fundamental_g"] == pytest.approx(0.1, rel=0.05)
    assert metrics["disp_thd_fundamental_pct"] < 2.0
    assert metrics["acc_thd_fundamental_pct"] > 5.0
    from shaketest.campaign.keys import run_keys

    assert run_keys()["controller"].check("p-only") == "p-only"
    assert run_keys()["controller"].check(str(EXAMPLE)) == "p-only"  # the file: its NAME


def test_unknown_controller_is_refused_in_one_line():
    with pytest.raises(InputError) as exc:
        SimBackend("paper", "p-only")
    # the message lists what the registry holds, whatever it holds
    assert str(exc.value) == (f"--controller p-only: unknown controller (choose "
                              f"{registry.choices_text()})")
    for name in registry.names():
        assert name in str(exc.value)
    from shaketest.campaign.keys import run_keys

    with pytest.raises(ValueError) as exc:
        run_keys()["controller"].check("p-only")
    assert str(exc.value).startswith(f"must be one of {', '.join(registry.names())}")


def _package_copy(tmp_path):
    root = tmp_path / "shaketest"
    shutil.copytree(jit_cache.ROOT, root, ignore=shutil.ignore_patterns("__pycache__",
                                                                         "*.h5", "data"))
    return root


def _reachable_compiled_files(modules) -> set:
    """Files of the numba functions that ``modules`` reach at run time: through their globals
    (a compiled function, a module of the package), followed into each function's own module.
    Independent of jit_cache's reading of the import statements."""
    from types import ModuleType

    from numba.core.registry import CPUDispatcher

    files, seen = set(), set()
    todo = [importlib.import_module(m) for m in modules]
    while todo:
        mod = todo.pop()
        if mod.__name__ in seen:
            continue
        seen.add(mod.__name__)
        for value in vars(mod).values():
            if isinstance(value, CPUDispatcher):
                files.add(Path(value.py_func.__code__.co_filename).resolve())
                todo.append(importlib.import_module(value.py_func.__module__))
            elif isinstance(value, ModuleType) and value.__name__.startswith("shaketest."):
                todo.append(value)
    return {f for f in files if jit_cache.ROOT in f.parents}


def test_cache_key_follows_the_compiled_sources(tmp_path):
    root = _package_copy(tmp_path)
    modules = jit_cache.kernel_modules()
    found = {p.relative_to(root).as_posix() for p in jit_cache.compiled_sources(modules, root)}
    # every kernel's module and every registered controller's, whatever the registry holds
    expected = {*jit_cache.KERNEL_MODULES, *(c.module for c in registry.shipped())}
    for module in expected:
        assert jit_cache._module_file(root, module).relative_to(root).as_posix() in found
    # every compiled function the kernel or a controller can reach is in a hashed file
    reached = {f.relative_to(jit_cache.ROOT).as_posix()
               for f in _reachable_compiled_files(sorted(expected))}
    assert reached <= found and len(reached) > len(expected)
    for name in found:  # and nothing that does not compile
        assert "njit" in (root / name).read_text(encoding="utf-8"), name
    before = jit_cache.kernel_source_digest(root)
    (root / "plant" / "presets.py").write_text("# not compiled\n", encoding="utf-8")
    assert jit_cache.kernel_source_digest(root) == before
    for compiled in sorted(found):
        path = root / compiled
        text = path.read_text(encoding="utf-8")
        path.write_text(text + "\n# edited\n", encoding="utf-8")
        assert jit_cache.kernel_source_digest(root) != before, compiled
        path.write_text(text, encoding="utf-8")
        assert jit_cache.kernel_source_digest(root) == before


def test_cache_key_includes_a_new_controllers_module(tmp_path, p_only):
    root = _package_copy(tmp_path)
    (root / "control" / "p_only.py").write_text(
        "from numba import njit\n\nfrom . import robust\n\n\n@njit(cache=True)\n"
        "def p_only_step(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, dt):\n"
        "    return cp[0] * (r0 - ym)\n", encoding="utf-8")
    # the loaded law lies outside the package: its own folder's digest covers it (law_file)
    assert jit_cache.kernel_source_digest(root) == jit_cache.kernel_source_digest(
        root, [m for m in jit_cache.kernel_modules() if m != p_only.module])
    modules = [*jit_cache.kernel_modules(), "shaketest.control.p_only"]
    found = {p.relative_to(root).as_posix() for p in jit_cache.compiled_sources(modules, root)}
    assert "control/p_only.py" in found
    assert jit_cache.kernel_source_digest(root, modules) != jit_cache.kernel_source_digest(root)


def test_the_remembered_digest_is_the_digest_and_follows_every_change(tmp_path, monkeypatch):
    root = _package_copy(tmp_path)
    record = tmp_path / "record.json"
    digest = jit_cache.remembered_source_digest(record, root)
    assert digest == jit_cache.kernel_source_digest(root)

    def no_parse(*args, **kwargs):
        raise AssertionError("parsed although nothing changed")

    with monkeypatch.context() as m:  # unchanged sources: the record answers, nothing parsed
        m.setattr(jit_cache.ast, "parse", no_parse)
        assert jit_cache.remembered_source_digest(record, root) == digest
    robust = root / "control" / "robust.py"  # a compiled file edited
    text = robust.read_text(encoding="utf-8")
    robust.write_text(text + "\n# edited\n", encoding="utf-8")
    assert jit_cache.remembered_source_digest(record, root) == \
        jit_cache.kernel_source_digest(root) != digest
    robust.write_text(text, encoding="utf-8")
    assert jit_cache.remembered_source_digest(record, root) == digest
    # a name the search found no file for gets one (that compiles): the record does not stand
    kept = json.loads(record.read_text())
    missing = next(m for m in kept["missing"] if m.startswith("shaketest.control.lugre."))
    new = root.joinpath(*missing.split(".")[1:]).with_suffix(".py")
    new.parent.mkdir()
    new.write_text("from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x\n",
                   encoding="utf-8")
    assert jit_cache.remembered_source_digest(record, root) == \
        jit_cache.kernel_source_digest(root) != digest
    record.write_text("{not json")  # a damaged record is computed again
    assert jit_cache.remembered_source_digest(record, root) == jit_cache.kernel_source_digest(root)
