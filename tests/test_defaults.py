"""One table of defaults (the package shaketest/defaults/): no copy of a default elsewhere in
the package, and the library, the campaign keys and the CLI all show the table's values."""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from shaketest import defaults as D

PACKAGE = Path(__file__).resolve().parents[1] / "shaketest"

#: pairs that are a default wherever they are written (band, spectrum band, tolerance, high band)
TUPLES = {D.BAND_HZ: "BAND_HZ", D.SPECTRUM_BAND_HZ: "SPECTRUM_BAND_HZ",
          D.SPECTRUM_TOLERANCE: "SPECTRUM_TOLERANCE", D.HIGH_BAND_HZ: "HIGH_BAND_HZ"}
#: numbers too distinctive to be anything but a copy: of the table, or of the paper's table
#: (plant/presets/paper.toml: piston area, rated force, 6 g in m/s², bulk modulus, LuGre σ0)
NUMBERS = {D.FRAME_COHERENCE_MIN: "FRAME_COHERENCE_MIN", D.PGA_G: "PGA_G", D.RIG_PORT: "RIG_PORT",
           D.SYNTHESIS_AIM: "SYNTHESIS_AIM", D.SYNTHESIS_TRS_SHARE: "SYNTHESIS_TRS_SHARE",
           15.9e-4: "paper.toml hydraulics.piston_area", 22.2e3: "paper.toml limits.force",
           58.8399: "paper.toml limits.acceleration", 7e8: "paper.toml hydraulics.bulk_modulus",
           6e6: "paper.toml friction.sigma0", 26.2e-3: "paper.toml hydraulics.valve_flow_gain"}
#: strings that are a default wherever they stand alone
STRINGS = {D.RIG_HOST: "RIG_HOST"}
#: modules allowed to write one of them: the table itself, and the paper's own experiment list
#: (report/reproduce.py reproduces the paper's El Centro at 0.26 g whatever the default PGA)
ALLOWED = {"report/reproduce.py": {"PGA_G"}}
#: a grid over a band is a band: the first two arguments of these calls are read as a pair
GRIDS = ("geomspace", "linspace", "logspace")
#: the table itself (a package: shaketest/defaults/, its topic modules re-exported by its
#: __init__): the one place that writes defaults
TABLE = "defaults/"


def _is_table(rel: str) -> bool:
    return rel.startswith(TABLE)


def _number(node) -> float | None:
    """The value of a numeric literal, also ``-0.1`` (a unary minus on a constant)."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        inner = _number(node.operand)
        return None if inner is None else -inner
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return node.value
    return None


def copies(source: str) -> list[tuple[int, str]]:
    """(line, name in the table) of every copy of a default in ``source``: a pair, also as
    the first two arguments of a grid (``np.geomspace(1.0, 20.0, n)`` is a band), or a
    distinctive number."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and ast.unparse(node.func).split(".")[-1] in GRIDS \
                and len(node.args) >= 2:
            node = ast.Tuple(node.args[:2], lineno=node.lineno)
        if isinstance(node, (ast.Tuple, ast.List)) and len(node.elts) == 2:
            pair = tuple(_number(e) for e in node.elts)
            if None not in pair and pair in TUPLES:
                found.append((node.lineno, TUPLES[pair]))
        elif isinstance(node, ast.Constant) and _number(node) is not None \
                and node.value in NUMBERS:
            found.append((node.lineno, NUMBERS[node.value]))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and node.value in STRINGS:
            found.append((node.lineno, STRINGS[node.value]))
    return sorted(found)


def test_the_scan_finds_copies():
    src = ("band = (0.25, 20.0)\ndef f(b=[0.25, 20]):\n    return b\ntol = (-0.1, 0.3)\n"
           "c = 0.995\narea = 15.9e-4\nfine = (0.5, 20.0), 0.25, 20.0\nport = 50020\n"
           "f = np.geomspace(1.0, 20.0, 20), np.geomspace(0.5, 2.0, 9)\n"
           "AIM = 1.08\nHOST = '127.0.0.1'\nURL = 'rig://127.0.0.1:50020'\n")
    assert copies(src) == [(1, "BAND_HZ"), (2, "BAND_HZ"), (4, "SPECTRUM_TOLERANCE"),
                           (5, "FRAME_COHERENCE_MIN"), (6, "paper.toml hydraulics.piston_area"),
                           (8, "RIG_PORT"), (9, "SPECTRUM_BAND_HZ"), (10, "SYNTHESIS_AIM"),
                           (11, "RIG_HOST")]


#: defaults that go under these names wherever they are a default (a parameter's, a field's):
#: a literal there is a copy of the table's, whatever its value
KEYED = ("seed", "pga_g", "pga", "damping", "fit_stroke", "fs_out", "highpass", "plant",
         "controller", "record", "backend", "band")
#: a command's option or a plan's key: every literal default (but "not given", "off", "")
#: is one of the table's
NEUTRAL = (None, Ellipsis, False, "")


def _pair(node) -> tuple | None:
    if isinstance(node, (ast.Tuple, ast.List)) and len(node.elts) == 2:
        pair = tuple(_number(e) for e in node.elts)
        return None if None in pair else pair
    return None


def _literal(node):
    """(True, value) for a literal (a number, string, bool, None, ..., or a tuple/list of
    them), else (False, None)."""
    if _number(node) is not None:
        return True, _number(node)
    if isinstance(node, ast.Constant):
        return True, node.value
    if isinstance(node, (ast.Tuple, ast.List)):
        items = [_literal(e) for e in node.elts]
        if all(ok for ok, _ in items):
            return True, tuple(v for _, v in items)
    return False, None


def _is_option(node) -> bool:
    return isinstance(node, ast.Call) and (
        ast.unparse(node.func).split(".")[-1] in ("Option", "Argument")) and bool(node.args)


def default_positions(tree) -> list[tuple[int, str, str, object]]:
    """(line, name, where, value) of every literal default in ``tree``: a parameter's default
    (``where`` "parameter"), a class field's ("field"), a typer option's ("option") and a
    ``"key": (check, default)`` entry of a key table ("key")."""
    out = []

    def add(name, node, where):
        ok, value = _literal(node)
        if ok:
            out.append((node.lineno, name, where, value))

    for node in ast.walk(tree):
        if _is_option(node):  # a parameter's default, or kept in a name for several commands
            flags = [a.value for a in node.args[1:] if isinstance(a, ast.Constant)]
            add(flags[0] if flags else "", node.args[0], "option")
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            positional = a.posonlyargs + a.args
            pairs = list(zip(positional[len(positional) - len(a.defaults):], a.defaults,
                             strict=True))
            pairs += [(arg, d) for arg, d in zip(a.kwonlyargs, a.kw_defaults, strict=True)
                      if d is not None]
            for arg, d in pairs:
                add(arg.arg, d, "parameter")
        elif isinstance(node, ast.ClassDef):
            for st in node.body:
                if isinstance(st, ast.AnnAssign) and st.value is not None \
                        and isinstance(st.target, ast.Name):
                    add(st.target.id, st.value, "field")
    for table in _key_tables(tree):
        for k, v in zip(table.keys, table.values, strict=True):
            if isinstance(k, ast.Constant) and isinstance(v, ast.Tuple) \
                    and len(v.elts) == 2 and isinstance(v.elts[0], (ast.Name, ast.Call)):
                add(k.value, v.elts[1], "key")
    return out


def _key_tables(tree) -> list:
    """The dicts of a module's key tables: constants (``SCHEMA = {...}``) whose entries are
    ``"key": (check, default)``."""
    return [node for st in tree.body if isinstance(st, ast.Assign)
            and all(isinstance(t, ast.Name) and t.id.isupper() for t in st.targets)
            for node in ast.walk(st.value) if isinstance(node, ast.Dict)]


def shipped_names() -> set[str]:
    """What a string default names: a plant preset, a controller, a record, a backend."""
    from shaketest.control import registry
    from shaketest.plant.presets import PRESET_DIR
    from shaketest.signals.records import list_records

    return ({p.stem for p in PRESET_DIR.glob("*.toml")} | set(registry.names())
            | {r.name for r in list_records()} | {D.BACKEND})


def written_defaults(source: str, names: set[str]) -> list[tuple[int, str]]:
    """(line, why) of every literal default in ``source`` that belongs in the table: a
    command's option or a key table's default, a default under a :data:`KEYED` name, a
    string naming something shipped (``names``), a pair a grid is made over."""
    tree = ast.parse(source)
    found = []
    for line, name, where, value in default_positions(tree):
        if any(value is n for n in NEUTRAL) or value == "":
            continue
        if where in ("option", "key") or name in KEYED:
            found.append((line, f"{where} {name!r} = {value!r}"))
        elif isinstance(value, str) and value in names:
            found.append((line, f"{where} {name!r} = {value!r} (a shipped name)"))
    return sorted(found)


def test_the_default_scan_finds_written_defaults():
    src = ("import typer\nimport numpy as np\n"
           "def f(seed: int = 0, plant='biaxial', n=3, name='x', low=None):\n"  # 3
           "    return {'a': (check, 1.0)}\n"  # 4: not a key table
           "class T:\n    pga_g: float = 0.2\n    mode: str = 'fast'\n"  # 5-7
           "def cmd(rate: float = typer.Option(2.0, '--rate'), out=typer.Option(None),\n"
           "        flag: bool = typer.Option(False), need: str = typer.Option(...)):\n"
           "    pass\n"  # 8-10
           "SCHEMA = {'t': {'to': (_number(what='Hz'), 33.0), 'file': (_text, None)}}\n"
           "LAW = typer.Option('pid', '--controller', help='...')\n")
    assert written_defaults(src, {"biaxial"}) == [
        (3, "parameter 'plant' = 'biaxial'"), (3, "parameter 'seed' = 0"),
        (6, "field 'pga_g' = 0.2"),
        (8, "option '--rate' = 2.0"), (11, "key 'to' = 33.0"),
        (12, "option '--controller' = 'pid'")]


def test_no_default_is_written_twice():
    found = []
    names = shipped_names()
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if _is_table(rel):
            continue
        allowed = ALLOWED.get(rel, set())
        source = path.read_text()
        found += [f"{rel}:{line}: {name}" for line, name in copies(source)
                  if name not in allowed]
        found += [f"{rel}:{line}: {why}" for line, why in written_defaults(source, names)]
    assert not found, ("defaults written outside shaketest/defaults/ (or the paper's table "
                       "outside plant/presets/paper.toml):\n" + "\n".join(found))


def test_the_rig_and_the_report_read_the_table():
    from shaketest.backends.emulator import EmulatorConfig
    from shaketest.backends.rig import DEFAULT_TIMEOUT
    from shaketest.report.build import FORMATS

    rig = EmulatorConfig()
    assert (rig.port, rig.heartbeat_timeout, rig.handshake_timeout) == (
        D.RIG_PORT, D.RIG_HEARTBEAT_TIMEOUT_S, D.RIG_HANDSHAKE_TIMEOUT_S)
    assert DEFAULT_TIMEOUT == D.RIG_TIMEOUT_S and FORMATS == D.REPORT_FORMATS


def test_the_stages_and_campaign_keys_read_the_table():
    from shaketest.campaign.keys import run_keys
    from shaketest.chain.earthquake import EarthquakeTest
    from shaketest.chain.iterate import IterateConfig
    from shaketest.chain.pretest import PretestConfig

    cfg, pre, test = IterateConfig(), PretestConfig(), EarthquakeTest()
    assert (cfg.band, cfg.iterations, cfg.frame_seconds, cfg.splice_seconds, cfg.beta,
            cfg.coherence_min, cfg.merge_alpha, cfg.taps, cfg.frame_nperseg) == (
        D.BAND_HZ, D.ITERATIONS, D.FRAME_S, D.SPLICE_S, D.BETA, D.FRAME_COHERENCE_MIN,
        D.MERGE_ALPHA, D.FRAME_TAPS, D.FRAME_NPERSEG)
    assert (pre.band, pre.level, pre.level_units, pre.duration, pre.white) == (
        D.BAND_HZ, D.PRETEST_LEVEL, D.PRETEST_LEVEL_UNITS, D.PRETEST_DURATION_S,
        D.PRETEST_WHITE)
    assert (test.record, test.pga_g, test.plant, test.backend, test.seed) == (
        D.RECORD, D.PGA_G, D.PLANT, D.BACKEND, D.SEED)
    keys = run_keys()
    assert keys["band"].default == list(D.BAND_HZ) and keys["beta"].default == D.BETA
    assert keys["pretest_level_g"].default == D.PRETEST_LEVEL


def test_the_multi_axis_test_and_the_qualification_read_the_table():
    """One default each: a multi-axis test is the one specification's (its PGA the CLI's; it
    was 0.2 g beside 0.26 g), and a plan, ``sweep``, ``synthesize`` and ``beat`` start from the
    same numbers."""
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
    from shaketest.chain.earthquake import EarthquakeTest
    from shaketest.qualify.plan import SCHEMA, TOP
    from shaketest.sinetests.beat import BeatSpec
    from shaketest.synthesis.rrs import IEEE693_BAND

    m = EarthquakeTest(plant=D.MULTIAXIS_PLANT)  # one specification for every table
    assert m.multiaxis and not EarthquakeTest().multiaxis
    assert (m.record, m.pga_g, m.controller, m.seed, m.fit_stroke) == (
        D.RECORD, D.PGA_G, D.CONTROLLER, D.SEED, D.FIT_STROKE)
    assert m.pga_g == _command("iterate").params[
        [p.name for p in _command("iterate").params].index("pga")].default
    assert MultiAxisSimBackend().info.provenance["seed"] == D.SEED
    plan = {t: {k: d for k, (_, d) in keys.items()} for t, keys in SCHEMA.items()}
    assert plan["sweep"] == {"from": D.SWEEP_FROM_HZ, "to": D.SWEEP_TO_HZ,
                             "rate": D.SWEEP_RATE_OCT_PER_MIN,
                             "amplitude": D.SWEEP_AMPLITUDE_G, "specimen_channel": None}
    assert plan["iterate"]["band"] == list(D.QUALIFY_BAND_HZ)
    assert (plan["synthesis"]["duration"], plan["synthesis"]["strong"]) == (
        D.SYNTHESIS_DURATION_S, D.SYNTHESIS_STRONG_S)
    assert plan["table"]["plant"] == D.QUALIFY_PLANT and TOP["axes"][1] == list(D.QUALIFY_AXES)
    beat = BeatSpec(1.0, 1.0)
    assert (beat.cycles, beat.beats, beat.pause) == (D.BEAT_CYCLES, D.BEAT_COUNT,
                                                     D.BEAT_PAUSE_S)
    assert IEEE693_BAND[0] == D.IEEE693_LOW_HZ


#: command -> option (parameter name) -> the table's value it must show
CLI_DEFAULTS = {
    "iterate": {"record": D.RECORD, "pga": D.PGA_G, "band": D.BAND_HZ, "plant": D.PLANT,
                "backend": D.BACKEND, "seed": D.SEED, "fit_stroke": D.FIT_STROKE,
                "iterations": D.ITERATIONS, "frame": D.FRAME_S, "beta": D.BETA,
                "online": D.ONLINE_UPDATE, "stop_on_stall": D.STOP_ON_STALL},
    "pretest": {"band": D.BAND_HZ, "duration": D.PRETEST_DURATION_S, "white": D.PRETEST_WHITE,
                "level": f"{D.PRETEST_LEVEL:g}{D.PRETEST_LEVEL_UNITS}"},
    "identify": {"method": D.IDENTIFY_METHOD, "duration": D.PRETEST_DURATION_S},
    "sine": {"freq": D.SINE_FREQ_HZ, "amplitude": D.SINE_AMPLITUDE_G},
    "report": {"tolerance": D.SPECTRUM_TOLERANCE, "formats": ",".join(D.REPORT_FORMATS)},
    "export": {"units": D.EXPORT_UNITS},
    "rig serve": {"port": D.RIG_PORT, "heartbeat_timeout": D.RIG_HEARTBEAT_TIMEOUT_S,
                  "handshake_timeout": D.RIG_HANDSHAKE_TIMEOUT_S, "plant": D.PLANT,
                  "host": D.RIG_HOST},
    "sweep": {"f_start": D.SWEEP_FROM_HZ, "f_stop": D.SWEEP_TO_HZ,
              "rate": D.SWEEP_RATE_OCT_PER_MIN, "amplitude": D.SWEEP_AMPLITUDE_G,
              "seed": D.SEED, "controller": D.CONTROLLER},
    "beat": {"cycles": D.BEAT_CYCLES, "beats": D.BEAT_COUNT, "pause": D.BEAT_PAUSE_S},
    "synthesize": {"duration": D.SYNTHESIS_DURATION_S, "strong": D.SYNTHESIS_STRONG_S,
                   "seed": D.SEED, "plant": D.PLANT},
    "rrs ieee693": {"level": D.IEEE693_LEVEL, "damping": D.IEEE693_DAMPING,
                    "low": D.IEEE693_LOW_HZ},
    "friction identify": {"controller": D.FRICTION_CONTROLLER},
    "rig check": {"timeout": D.RIG_TIMEOUT_S},
    "records show": {"band": D.BAND_HZ, "plant": D.PLANT, "fit_stroke": D.FIT_STROKE},
    "plant show": {"preset": D.PLANT},
}


def _command(path: str):
    from shaketest.cli.main import app

    command = typer.main.get_command(app)
    for name in path.split():
        command = command.commands[name]
    return command


@pytest.mark.parametrize("name", sorted(CLI_DEFAULTS))
def test_the_cli_defaults_are_the_table(name):
    params = {p.name: p.default for p in _command(name).params}
    for option, value in CLI_DEFAULTS[name].items():
        shown = tuple(params[option]) if isinstance(value, tuple) else params[option]
        assert shown == value, f"shaketest {name} --{option}"


def test_the_help_shows_the_table():
    """What a user reads: ``--help`` prints the table's values as the defaults."""
    from shaketest.cli.main import app

    out = CliRunner().invoke(app, ["iterate", "--help"], env={"COLUMNS": "200"}).output
    for text in (f"{D.BAND_HZ[0]}, {D.BAND_HZ[1]}", f"default: {D.ITERATIONS}",
                 f"default: {D.BETA}", f"default: {D.PGA_G}", f"default: {D.RECORD}"):
        assert text in out, text


def test_the_friction_config_and_its_command_agree():
    from shaketest.friction.drives import FrictionTestConfig

    cfg = FrictionTestConfig()
    params = {p.name: p.default for p in _command("friction identify").params}
    assert (cfg.levels, cfg.v_min) == (params["levels"], params["v_min"]) == (
        D.FRICTION_LEVELS, D.FRICTION_V_MIN)
    assert cfg.presliding_amplitude == params["amplitude_um"] * 1e-6 == 8e-6
    assert (cfg.stroke_fraction, cfg.acceleration, cfg.cruise_time, cfg.min_window_time,
            cfg.settle_distance, cfg.settle_time, cfg.relief_amplitude, cfg.presliding_freqs,
            cfg.presliding_seconds) == (
        D.FRICTION_STROKE_FRACTION, D.FRICTION_ACCELERATION, D.FRICTION_CRUISE_S,
        D.FRICTION_MIN_WINDOW_S, D.FRICTION_SETTLE_DISTANCE, D.FRICTION_SETTLE_S,
        D.FRICTION_RELIEF_AMPLITUDE, D.FRICTION_PRESLIDING_FREQS_HZ, D.FRICTION_PRESLIDING_S)
    assert params["controller"] == D.FRICTION_CONTROLLER


def test_every_default_has_a_line_saying_why():
    """Each name in the table (any of its modules) carries a ``#:`` comment (units and why)
    right above it, and is defined once."""
    files = sorted((PACKAGE / TABLE).glob("*.py"))
    lines = [line for f in files for line in ["", *f.read_text().splitlines()]]
    names = [n for n in vars(D) if n.isupper()]
    assert len(names) > 40
    for name in names:
        at = [i for i, line in enumerate(lines) if line.startswith(f"{name} = ")]
        assert len(at) == 1, f"{name} is defined {len(at)} times in the table"
        assert lines[at[0] - 1].startswith("#: "), name


def test_the_paper_table_comes_from_its_preset(tmp_path):
    """The paper's envelope and mass have one source, ``paper.toml``: the conditioning's
    default table, the files backend's example declaration and the benchmark echo table."""
    import tomllib

    from shaketest.backends.files import declaration_example
    from shaketest.plant.paper import paper_limits, paper_moving_mass
    from shaketest.plant.presets import PRESET_DIR

    raw = tomllib.loads((PRESET_DIR / "paper.toml").read_text())
    assert dataclasses.asdict(paper_limits()) == raw["limits"]
    assert paper_moving_mass() == raw["payload"]["mass"]
    example = tomllib.loads(declaration_example())
    assert example["moving_mass"] == raw["payload"]["mass"]
    assert {k: example["limits"][k] for k in ("stroke", "velocity", "force")} == {
        k: raw["limits"][k] for k in ("stroke", "velocity", "force")}
    assert example["limits"]["acceleration"] == pytest.approx(raw["limits"]["acceleration"],
                                                              rel=1e-4)


# --- the widened scan: every number a module writes as a default or a constant -----------------

#: numbers that are no default, by what they are (each name: ``NAME`` of a module constant,
#: ``function.parameter`` or ``Class.field``; ``"*"``: a whole module of that kind). Everything
#: else a module writes as a number with units (a float, or an int named for a unit, a seed or
#: a count of passes, cycles or harmonics) is a default and lives in shaketest/defaults/.
NOT_DEFAULTS = {
    "physical constants and unit factors": {
        "signals/units.py": "*", "bench/rig.py": {"MS"}},
    "the standards' published values (AC156, IEEE 693: spectra and duration rules)": {
        "synthesis/rrs.py": "*", "synthesis/duration.py": {"MIN_TOTAL_S, MIN_STRONG_S"}},
    "the paper's own experiments, reproduced whatever the defaults (report/reproduce.py)": {
        "report/reproduce.py": {"SINE_FREQ_HZ, SINE_AMPLITUDE_G"}},
    "the rig protocol's wire limits and the bounds of what input is accepted": {
        "backends/codes.py": "*", "numbers.py": "*", "signals/record_formats/": "*",
        "safety/limits.py": {"LARGEST_COMMAND", "LARGEST_RATE", "LARGEST_MASS"},
        "plant/presets.py": {"LARGEST_VALUE"}, "signals/records.py": {"PLAUSIBLE_PGA_G"},
        "backends/response_csv.py": {"DT_TOLERANCE"}},
    "codes and slots of the kernels' parameter and state vectors": {
        "plant/kernel.py": {"PAYLOAD_RIGID, SPECIMEN_LINEAR, SPECIMEN_HYSTERETIC"}},
    "the software's own pacing (polls, lingers, socket and process timeouts), no test's": {
        "backends/emulator.py": {"ACCEPT_POLL", "JOIN_TIMEOUT", "CLOSE_LINGER"},
        "backends/emulator_session.py": {"IDLE_POLL", "REALTIME_ALLOWANCE"},
        "backends/gate.py": {"CLOSE_LINGER", "SEND_TIMEOUT"},
        "backends/transport.py": {"DEFAULT_IO_TIMEOUT"}, "backends/rig.py": {"REALTIME_ALLOWANCE"},
        "live/server.py": {"KEEPALIVE_S"},
        "bench/dask_cluster.py": {"START_DEADLINE_S", "STOP_GRACE_S", "POLL_S"},
        "campaign/runner.py": {"CONNECT_TIMEOUT_S", "STOP_GRACE_S"},
        "campaign/manifest.py": {"MANIFEST_MIN_INTERVAL_S", "MANIFEST_WRITE_SHARE"}},
    "page and figure layout": {"report/pdf.py": "*", "report/style.py": "*",
                               "report/figures_grid.py": {"ROW_INCHES"},
                               "report/figures_sine.py": {"N_HARMONICS"}},
    "a law's own gains: the paper's, which every plant file's [controllers] table sets": {
        "control/backstepping.py": {f"BacksteppingGains.{g}" for g in (
            "c1", "c2", "c3", "c4", "lambda2", "mu1")},
        "control/pid.py": {"PIDGains.kp", "PIDGains.ki", "PIDGains.kd"},
        "control/tvc.py": {"TVCGains.kd", "TVCGains.kv", "TVCGains.ka"}},
    "a numerical method's own constants (a window's shape, a solver's tolerance, step or "
    "search ladder, a design rule's ratio), fixed with the method in its doc": {
        "chain/invert.py": {"TUKEY_ALPHA", "default_taps.cycles"},
        "chain/regularize.py": {"TAPER_BELOW, TAPER_ABOVE"},
        "chain/impedance_artifact.py": {"CONDITION_CAP"},
        "chain/record_shaping.py": {"QUIET"},
        "chain/spectra.py": {"SpectraConfig.overlap", "default_nperseg.cycles"},
        "commission/design.py": {"LAMBDA2", "OBSERVER_BACKOFF", "PID_KI_RATIO", "TVC_KV_RATIO",
                                 "TVC_KA_RATIO"},
        "commission/fit.py": {"SPECIMEN_MASS_SHARE", "SPECIMEN_GAIN", "SECOND_ORDER_GAIN",
                              "HOLD_SAMPLES", "COMPLIANCE_SPAN", "_full_jacobian.rel"},
        "friction/fit.py": {"fit_stribeck.floor_fraction"},
        "plant/valve_lead.py": {"LEAD_RATIO", "POLE_DAMPING"},
        "synthesis/duration.py": {"_GRID_HZ"},
        "synthesis/matching.py": {"_CONVERGED", "_LOW_FLOOR", "_LOW_STEP"},
        "signals/bandlimited.py": {"BETA"}, "signals/gof.py": {"FOURIER_BIN_OCTAVES"},
        "bench/yielding_design.py": {"yield_drift_for.bracket"},
        "report/acceptance.py": {"REL_TOL"}},
}
#: an int is a count, an index, a size or a code, unless its name says a unit, a seed or a
#: test's count (passes, cycles, harmonics)
UNIT_NAME = re.compile(r"(?i)(_s|_hz|_g|seconds|seed|passes|cycles|harmonics)$")


def _spec_number(node) -> bool:
    """A number with units: a float literal (also ``-0.5``, ``2.0 / 3.0``) or a tuple or list
    of number literals holding one."""
    if isinstance(node, (ast.Tuple, ast.List)):
        return bool(node.elts) and all(_numeric(e) for e in node.elts) \
            and any(_spec_number(e) for e in node.elts)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return _spec_number(node.operand)
    if isinstance(node, ast.BinOp):
        return _numeric(node) and (_spec_number(node.left) or _spec_number(node.right))
    return isinstance(node, ast.Constant) and type(node.value) is float


def _numeric(node) -> bool:
    if isinstance(node, ast.BinOp):
        return _numeric(node.left) and _numeric(node.right)
    return _number(node) is not None


def _neutral(node, constant: bool) -> bool:
    """0 (off, none) anywhere; 1 (the identity factor) for a parameter or a field."""
    if isinstance(node, (ast.Tuple, ast.List)):
        return all(_neutral(e, constant) for e in node.elts)
    value = _number(node) if not isinstance(node, ast.BinOp) else None
    return value == 0 or (not constant and value == 1)


def numbers_written(tree) -> list[tuple[int, str, str]]:
    """(line, name, value) of every number with units ``tree`` writes as a module constant
    (``NAME``), a parameter's default (``function.parameter``) or a class field's
    (``Class.field``); an int only when the name says a unit, a seed or a test's count
    (:data:`UNIT_NAME`)."""
    out = []

    def add(name, node, constant):
        if node is None or _neutral(node, constant):
            return
        bare = name.rpartition(".")[2]
        if _spec_number(node) or (_numeric(node) and UNIT_NAME.search(bare.replace(", ", "_"))):
            out.append((node.lineno, name, ast.unparse(node)))

    for st in tree.body:
        if isinstance(st, (ast.Assign, ast.AnnAssign)):
            targets = st.targets if isinstance(st, ast.Assign) else [st.target]
            for t in targets:
                name = ast.unparse(t).strip("()")
                if not name.startswith("__"):
                    add(name, st.value, True)
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            positional = a.posonlyargs + a.args
            pairs = list(zip(positional[len(positional) - len(a.defaults):], a.defaults,
                             strict=True)) + list(zip(a.kwonlyargs, a.kw_defaults, strict=True))
            for arg, d in pairs:
                add(f"{node.name}.{arg.arg}", d, False)
        elif isinstance(node, ast.ClassDef):
            for st in node.body:
                if isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name):
                    add(f"{node.name}.{st.target.id}", st.value, False)
                elif isinstance(st, ast.Assign):  # a class constant
                    for t in st.targets:
                        add(f"{node.name}.{ast.unparse(t).strip('()')}", st.value, True)
    return sorted(out)


def _not_a_default(rel: str, name: str) -> bool:
    for modules in NOT_DEFAULTS.values():
        for where, names in modules.items():
            if (rel == where or (where.endswith("/") and rel.startswith(where))) \
                    and (names == "*" or name in names):
                return True
    return False


def test_the_number_scan_finds_numbers_with_units():
    src = ("import numpy as np\nRATE = 200.0\nN_STATES = 8\nFRAME_S = 10\nSEED = 7\n"  # 2-5
           "OFF = 0.0\nGAIN = 2.0 / 3.0\nBAND = (0.25, 50)\nSLOTS = (0, 3, 6)\n"  # 6-9
           "def f(x, tilt=0.5, scale=1.0, n=4, low: float = 2.0, *, top=None, eps=-1e-6):\n"
           "    LOCAL = 3.5\n"  # 11: not a module constant, a local
           "class C:\n    gain: float = 0.8\n    level: float = 1.0\n    RATE_HZ = 1.0\n"
           "ONE = 1.0\nRAMP_CYCLES = 2\nN_POINTS = 4\n")
    assert numbers_written(ast.parse(src)) == [
        (2, "RATE", "200.0"), (4, "FRAME_S", "10"), (5, "SEED", "7"), (7, "GAIN", "2.0 / 3.0"),
        (8, "BAND", "(0.25, 50)"), (10, "f.eps", "-1e-06"), (10, "f.low", "2.0"),
        (10, "f.tilt", "0.5"), (13, "C.gain", "0.8"), (15, "C.RATE_HZ", "1.0"), (16, "ONE", "1.0"),
        (17, "RAMP_CYCLES", "2")]
    assert _not_a_default("signals/units.py", "G") and _not_a_default(
        "signals/record_formats/cosmos.py", "UNDEFINED")
    assert not _not_a_default("synthesis/synthesize.py", "SYNTHESIS_FS")


def test_every_number_with_units_is_in_the_table():
    """A module constant, a parameter's or a field's default that is a number with units (a
    rate, a frequency, a duration, a level, a fraction of a limit, a seed) is one of the
    table's, read from it by name; :data:`NOT_DEFAULTS` lists, by kind, the numbers that are
    no test's default."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if _is_table(rel):
            continue
        found += [f"{rel}:{line}: {name} = {value}"
                  for line, name, value in numbers_written(ast.parse(path.read_text()))
                  if not _not_a_default(rel, name)]
    assert not found, ("numbers with units written outside shaketest/defaults/ (move each to "
                       "a topic module there, with a '#:' line of units and why, and read it "
                       "by name; or, if it is no default, list it in NOT_DEFAULTS by kind):\n"
                       + "\n".join(found))


def test_the_allow_list_names_what_exists():
    """Every name :data:`NOT_DEFAULTS` allows is still written where it says (no stale entry
    hides a future default under an old name)."""
    written = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        written[rel] = {name for _, name, _ in numbers_written(ast.parse(path.read_text()))}
    stale = [f"{where}: {name}" for modules in NOT_DEFAULTS.values()
             for where, names in modules.items() if names != "*"
             for name in names if name not in written.get(where, set())]
    stale += [where for modules in NOT_DEFAULTS.values() for where in modules
              if not (PACKAGE / where).exists()]
    assert not stale, "NOT_DEFAULTS names numbers no module writes:\n" + "\n".join(stale)
