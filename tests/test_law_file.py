"""A control law from a user's file or an installed entry point (shaketest/control/law_file.py,
docs/control-design.md §7): it runs on single- and multi-axis tables, its compiled code is
cached by its sources (counted compilations, not timings), and a file that misses part of the
interface is refused in one line naming the file and what is missing."""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.control import jit_cache, law_file, registry
from shaketest.errors import InputError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "controllers" / "p_only.py"


@pytest.fixture
def clean_registry():
    """Whatever a test registers goes again (the shipped controllers stay)."""
    before = registry.names()
    yield
    for name in registry.names():
        if name not in before:
            registry.unregister(name)


# --- multi-axis ---------------------------------------------------------------------------


def test_a_law_file_runs_iterate_on_a_multiaxis_plant(tmp_path, capsys, clean_registry):
    from shaketest.chain.mimo_iterate_artifact import read_mimo_iterate

    out = tmp_path / "run.h5"
    code, stdout, _ = run_cli(["iterate", "--plant", "biaxial", "--record",
                               "northridge-sylmar-090", "--pga", "0.1", "--axes", "x",
                               "--iterations", "1", "--controller", EXAMPLE, "--json",
                               "-o", out], capsys)
    assert code == 0
    data = json.loads(stdout)
    assert data["controller"] == "p-only"
    # the P loop closes every actuator's loop: the first pass tracks the record
    assert data["iterations"][0]["axes"]["x"]["correlation"] > 0.95
    source = read_mimo_iterate(out).attrs["source"]["backend"]
    assert source["controller"] == "p-only"
    assert source["controller_file"] == str(EXAMPLE)
    assert source["controller_sha256"] == hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()


def test_the_multiaxis_table_runs_the_files_law_on_every_actuator(clean_registry):
    from shaketest.backends.multiaxis_sim import MultiAxisSim

    def voltages(controller):
        sim = MultiAxisSim("biaxial", controller, seed=0)
        t = np.arange(400) / sim.fs
        x = 1e-3 * np.sin(2 * np.pi * 3 * t) * np.clip(t / 0.1, 0, 1)
        result = sim.run(np.column_stack([x, 0.5 * x]))
        return sim, np.column_stack([result[f"act.{m.name}.voltage"] for m in sim.params.mounts])

    law, mine = voltages(str(EXAMPLE))
    assert law.controller == "p-only" and law.entry.source_file == str(EXAMPLE)
    assert law._step is registry.get("p-only").code().step  # the file's step, not a copy
    assert np.array_equal(voltages("p-only")[1], mine)  # registered once, by its NAME
    assert np.all(np.abs(mine).max(axis=0) > 0)  # every actuator's loop ran
    for shipped in registry.shipped():  # and it is not any shipped law
        assert not np.allclose(voltages(shipped.name)[1], mine), shipped.name


# --- refusals -----------------------------------------------------------------------------

GOOD = EXAMPLE.read_text(encoding="utf-8")
BAD = {
    "no-step": (GOOD.replace("def step(", "def not_the_step("), "defines no step"),
    "no-gains": (GOOD.replace("class Gains:", "class G:").replace(
        "gains: Gains", "gains"), "defines no Gains"),
    "syntax": (GOOD + "\ndef broken(:\n", "SyntaxError"),
    "raises": (GOOD + "\nraise RuntimeError('no valve here')\n", "RuntimeError: no valve here"),
    "not-compiled": (GOOD.replace('@njit(cache=True, error_model="numpy")\n', ""),
                     "step must be compiled with numba"),
    "not-cached": (GOOD.replace('@njit(cache=True, error_model="numpy")',
                                '@njit(error_model="numpy")'), "cache=True"),
    "arguments": (GOOD.replace("def step(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, dt)",
                               "def step(ym, r0, cp)"), "step takes 3 arguments"),
    "not-frozen": (GOOD.replace("@dataclass(frozen=True)", "@dataclass"),
                   "Gains must be a frozen dataclass"),
    "state-size": (GOOD.replace("STATE_SIZE = 0", "STATE_SIZE = -1"), "STATE_SIZE must be"),
    "no-compile": (GOOD.replace("return cp[0] * (r0 - ym)", "return cp[0] * (r0 - ym) + cs"),
                   "step does not compile for the kernel's signature"),
    "shipped-name": (GOOD.replace('NAME = "p-only"', 'NAME = "pid"'), "NAME 'pid' is taken"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_file_missing_part_of_the_interface_is_refused_in_one_line(tmp_path, case,
                                                                      clean_registry):
    text, why = BAD[case]
    path = tmp_path / f"{case.replace('-', '_')}.py"
    path.write_text(text, encoding="utf-8")
    before = registry.names()
    with pytest.raises(InputError) as exc:
        law_file.load_file(path)
    message = str(exc.value)
    assert message.startswith(str(path)) and why in message and "\n" not in message, message
    assert registry.names() == before  # nothing half-registered


@pytest.mark.parametrize("returned, why", [("[[gains.kp]]", "not shape (1, 1)"),
                                            ("[float('nan')]", "with a NaN or inf"),
                                            ("['kp']", "must return an array of floats")])
def test_a_parameter_vector_that_is_no_vector_of_floats_is_refused(tmp_path, returned, why,
                                                                   clean_registry):
    from shaketest.backends.sim import SimBackend

    path = tmp_path / "law.py"
    path.write_text(GOOD.replace("return np.array([gains.kp])", f"return {returned}"),
                    encoding="utf-8")
    with pytest.raises(InputError) as exc:
        SimBackend("paper", str(path))
    assert str(exc.value).startswith(f"{path}: parameter_vector must return")
    assert why in str(exc.value)


def test_the_cli_refuses_a_bad_file_before_anything_is_written(tmp_path, capsys,
                                                               clean_registry):
    path = tmp_path / "law.py"
    path.write_text(GOOD.replace("def step(", "def not_the_step("), encoding="utf-8")
    out = tmp_path / "sine.h5"
    code, _, err = run_cli(["sine", "--controller", path, "--freq", "2", "--output", out],
                           capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and str(path) in lines[0]
    assert "defines no step" in lines[0] and not out.exists()
    missing = tmp_path / "nowhere.py"
    code, _, err = run_cli(["sine", "--controller", missing, "--output", out], capsys)
    assert code == 2 and f"{missing}: no such controller file" in err and not out.exists()


# --- an installed package's entry point ----------------------------------------------------


def test_an_entry_point_of_an_installed_package_is_a_controller(tmp_path, monkeypatch,
                                                                clean_registry):
    from shaketest.backends.sim import SimBackend

    site = tmp_path / "site"
    package = site / "userlaws"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("", encoding="utf-8")
    (package / "ponly.py").write_text(GOOD.replace('NAME = "p-only"\n', ""), encoding="utf-8")
    info = site / "userlaws-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: userlaws\nVersion: 1.0\n",
                                   encoding="utf-8")
    (info / "entry_points.txt").write_text(f"[{law_file.GROUP}]\nsoft-p = userlaws.ponly\n",
                                           encoding="utf-8")
    monkeypatch.syspath_prepend(str(site))
    assert "soft-p" not in registry.names()
    table = SimBackend("paper", "soft-p")
    assert table.controller == "soft-p" and "soft-p" in registry.names()
    assert table.info.provenance["controller_file"] == str((package / "ponly.py").resolve())
    table.open()
    t = np.arange(200) / table.info.fs
    assert np.isfinite(table.play(1e-3 * np.sin(2 * np.pi * 2 * t)).channels["acceleration"]
                       ).all()
    with pytest.raises(InputError, match="unknown controller"):
        SimBackend("paper", "no-such-law")
    monkeypatch.delitem(sys.modules, "userlaws.ponly")
    monkeypatch.delitem(sys.modules, "userlaws")


# --- the cache: counted compilations ------------------------------------------------------

SCRIPT = """
import hashlib, json, sys
import numpy as np
from shaketest.backends.sim import SimBackend
from shaketest.control import registry
table = SimBackend("paper", sys.argv[1], seed=0)
table.open()
t = np.arange(500) / table.info.fs
r = table.play(1e-3 * np.sin(2 * np.pi * 2 * t))
if len(sys.argv) > 2:  # the same law on a multi-axis table: the same compiled step
    from shaketest.backends.multiaxis_sim import MultiAxisSim
    sim = MultiAxisSim(sys.argv[2], sys.argv[1], seed=0)
    sim.run(np.zeros((50, len(sim.params.dofs))))
stats = registry.get(table.controller).code().step.stats
print(json.dumps({"hits": sum(stats.cache_hits.values()),
                  "compiled": sum(stats.cache_misses.values()),
                  "response": hashlib.sha256(r.channels["acceleration"].tobytes()).hexdigest()}))
"""

HELPER = """from numba import njit


@njit(cache=True)
def gain(cp):
    return cp[0] * 1.0
"""


def _run(law: Path, cache: Path, *multiaxis: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(law), *multiaxis], env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _warm_cache(base: Path) -> Path:
    """A cache base of this test's own holding a copy of this process's kernel folder (its
    laws' folders left out): the kernel need not compile again, no law is cached yet."""
    import numba

    import shaketest.plant  # noqa: F401  (numba's cache folder is set)

    kernel = Path(numba.config.CACHE_DIR)
    if kernel.is_dir():
        shutil.copytree(kernel, base / kernel.name,
                        ignore=shutil.ignore_patterns(f"{law_file.LAW_FOLDER_PREFIX}*"))
    return base


def test_an_unchanged_law_loads_its_code_and_a_changed_one_compiles(tmp_path):
    folder = tmp_path / "laws"
    folder.mkdir()
    law = folder / "p_helped.py"
    law.write_text(GOOD.replace("from numba import njit\n",
                                "from numba import njit\n\nfrom helper import gain\n")
                   .replace("return cp[0] * (r0 - ym)", "return gain(cp) * (r0 - ym)"),
                   encoding="utf-8")
    helper = folder / "helper.py"
    helper.write_text(HELPER, encoding="utf-8")
    cache = _warm_cache(tmp_path / "numba")
    first = _run(law, cache, "biaxial")  # one compilation serves both tables
    assert first["compiled"] == 1 and first["hits"] == 0
    again = _run(law, cache, "biaxial")
    assert again["compiled"] == 0 and again["hits"] == 1
    assert again["response"] == first["response"]  # the cached code computes the same bits
    # a helper the step calls, in another file: numba would keep the step's stale code
    stamp = helper.stat()
    helper.write_text(HELPER.replace("* 1.0", "* 0.5"), encoding="utf-8")
    os.utime(helper, ns=(stamp.st_atime_ns, stamp.st_mtime_ns))  # same size, same time
    halved = _run(law, cache)
    assert halved["compiled"] == 1 and halved["hits"] == 0
    assert halved["response"] != first["response"]  # the new gain ran
    # the law's own file edited (a comment): compiled again; restored: the first code is kept
    text = law.read_text(encoding="utf-8")
    law.write_text(text + "\n# tuned\n", encoding="utf-8")
    assert _run(law, cache)["compiled"] == 1
    helper.write_text(HELPER, encoding="utf-8")
    law.write_text(text, encoding="utf-8")
    back = _run(law, cache)
    assert back["compiled"] == 0 and back["response"] == first["response"]


def test_a_law_folder_unused_for_a_day_goes_and_the_kernels_stay(tmp_path):
    day = 24 * 3600.0
    old = tmp_path / "law-0123456789abcdef"
    young = tmp_path / "law-fedcba9876543210"
    kernel = tmp_path / "kernel-0123456789abcdef"
    for path in (old, young, kernel):
        path.mkdir()
    os.utime(old, (time.time() - 2 * day,) * 2)
    os.utime(kernel, (time.time() - 2 * day,) * 2)
    removed = jit_cache.prune_stale(tmp_path, "law-aaaaaaaaaaaaaaaa",
                                    pattern=jit_cache.LAW_FOLDER)
    assert removed == [old] and young.is_dir() and kernel.is_dir()


# --- a campaign's worker processes -------------------------------------------------------


def test_a_campaign_on_a_process_pool_runs_a_law_from_a_file(tmp_path, clean_registry):
    from shaketest.artifacts import read_artifact
    from shaketest.campaign.plan import load_campaign
    from shaketest.campaign.run import artifact_path
    from shaketest.campaign.runner import run_campaign

    plan = tmp_path / "plan.toml"
    plan.write_text(f'[defaults]\nkind = "sine"\namplitude_g = 0.1\nfreq_hz = 2.0\n\n'
                    f'[matrix]\ncontroller = ["{EXAMPLE}", "pid"]\n', encoding="utf-8")
    other = tmp_path / "other.py"  # a file of the same NAME, loaded and unregistered before
    other.write_text(GOOD, encoding="utf-8")
    registry.unregister(law_file.load_file(other))
    campaign = load_campaign(plan)
    assert law_file.loaded_files() == (str(EXAMPLE),)  # the workers load this one only
    result = run_campaign(campaign, tmp_path / "out", workers=2)  # the workers load the file
    assert [o.status for o in result.outcomes] == ["done", "done"], result.outcomes
    sources = {}
    for outcome in result.outcomes:
        art = read_artifact(artifact_path(tmp_path / "out", outcome.name), "sine")
        sources[art.attrs["parameters"]["controller"]] = art.attrs["source"]
    assert set(sources) == {"p-only", "pid"}
    assert sources["p-only"]["controller_file"] == str(EXAMPLE)
    assert "controller_file" not in sources["pid"]


def test_a_run_is_not_resumed_with_an_edited_law(tmp_path, clean_registry):
    from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
    from shaketest.chain.iterate import IterateConfig
    from shaketest.chain.pretest import PretestConfig

    law = tmp_path / "p_only.py"
    law.write_text(GOOD, encoding="utf-8")
    test = EarthquakeTest(record="northridge-sylmar-090", pga_g=0.1, controller=str(law),
                          config=IterateConfig(iterations=1, band=(0.5, 20.0)),
                          pretest=PretestConfig(band=(0.5, 20.0), duration=20.0))
    out = tmp_path / "run.h5"
    run_earthquake_test(test, out)
    run_earthquake_test(test, out, resume=True)  # the same file: it goes on
    law.write_text(GOOD.replace("kp: float = 1000.0", "kp: float = 1500.0"), encoding="utf-8")
    with pytest.raises(InputError, match="resume file was played by a controller file of "
                                         "SHA-256 [0-9a-f]{64} but this command's is "
                                         "[0-9a-f]{64}"):
        run_earthquake_test(test, out, resume=True)
