"""One table of defaults (shaketest/defaults.py): no copy of a default elsewhere in the package,
and the library, the campaign keys and the CLI all show the table's values."""

from __future__ import annotations

import ast
import dataclasses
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
ALLOWED = {"defaults.py": set(TUPLES.values()) | set(NUMBERS.values()) | set(STRINGS.values()),
           "report/reproduce.py": {"PGA_G"}}
#: a grid over a band is a band: the first two arguments of these calls are read as a pair
GRIDS = ("geomspace", "linspace", "logspace")
#: modules that write defaults by design: the table itself
WRITES_DEFAULTS = {"defaults.py"}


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
        allowed = ALLOWED.get(rel, set())
        source = path.read_text()
        found += [f"{rel}:{line}: {name}" for line, name in copies(source)
                  if name not in allowed]
        if rel not in WRITES_DEFAULTS:
            found += [f"{rel}:{line}: {why}" for line, why in written_defaults(source, names)]
    assert not found, ("defaults written outside shaketest/defaults.py (or the paper's table "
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
    """One default each: the multi-axis API's PGA is the CLI's (it was 0.2 g beside 0.26 g),
    and a plan, ``sweep``, ``synthesize`` and ``beat`` start from the same numbers."""
    from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
    from shaketest.chain.mimo_earthquake import MimoEarthquakeTest
    from shaketest.qualification.beat import BeatSpec
    from shaketest.qualification.rrs import IEEE693_BAND
    from shaketest.qualify.plan import SCHEMA, TOP

    m = MimoEarthquakeTest()
    assert (m.record, m.pga_g, m.plant, m.controller, m.seed, m.fit_stroke) == (
        D.RECORD, D.PGA_G, D.MULTIAXIS_PLANT, D.CONTROLLER, D.SEED, D.FIT_STROKE)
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
    """Each name in the table carries a ``#:`` comment (units and why) right above it."""
    lines = (PACKAGE / "defaults.py").read_text().splitlines()
    names = [n for n in vars(D) if n.isupper()]
    assert len(names) > 40
    for name in names:
        i = next(i for i, line in enumerate(lines) if line.startswith(f"{name} = "))
        assert lines[i - 1].startswith("#: "), name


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
