"""The qualification plan: a TOML file with the table, the RRS, the synthesis, the iteration,
the resonance search and the judgement (docs/qualification-sequence.md, section 2).

Every key is checked with the campaign's checks (:mod:`shaketest.campaign.keys`), and a bad or
unknown key is one line naming the file, its line, the table and the key. Defaults come from
the stage functions, so a plan and the same ``shaketest sweep`` / ``synthesize`` / ``iterate``
commands agree.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..campaign.keys import (
    KeyLines,
    Location,
    _backend,
    _band,
    _boolean,
    _choice,
    _controller,
    _integer,
    _number,
    _text,
)
from ..defaults import (
    BACKEND,
    CONTROLLER,
    QUALIFY_AXES,
    QUALIFY_BAND_HZ,
    QUALIFY_ITERATIONS,
    QUALIFY_PLANT,
    QUALIFY_TRS_SHARE,
    RESONANCE_SHIFT,
    SEED,
    SWEEP_AMPLITUDE_G,
    SWEEP_FROM_HZ,
    SWEEP_RATE_OCT_PER_MIN,
    SWEEP_TO_HZ,
    SYNTHESIS_DURATION_S,
    SYNTHESIS_STRONG_S,
    TRS_MARGIN,
)
from ..errors import InputError

#: the axes a plan may list; z takes the vertical RRS
AXES = ("x", "y", "z")


def _axes(value):
    if (not isinstance(value, list) or not value or len(set(value)) != len(value)
            or any(a not in AXES for a in value)):
        raise ValueError('must be a non-empty list of distinct axes from "x", "y", "z"')
    return list(value)


def _fraction(value):
    value = _number(what="a fraction")(value)
    if value >= 1:
        raise ValueError("must be a fraction > 0 and < 1")
    return value


def _share(value):
    value = _number(upper=1.0, what="a share of points")(value)
    return value


#: table -> key -> (check, default); None default with ``required`` listed below
SCHEMA = {
    "table": {"plant": (_text, QUALIFY_PLANT), "backend": (_backend, BACKEND),
              "controller": (_controller, CONTROLLER),
              "seed": (_integer(0, "a seed"), SEED),
              "allow_undesigned": (_boolean, False)},
    "specimen": {"mass": (_number(what="a mass in kg"), None),
                 "frequency": (_number(what="a frequency in Hz"), None),
                 "damping": (_number(upper=1.0, what="a damping ratio"), None)},
    "rrs": {"standard": (_choice(("ac156",)), None), "file": (_text, None),
            "sds": (_number(upper=5.0, what="S_DS in g"), None),
            "z_over_h": (_number(positive=False, upper=1.0, what="z/h"), None)},
    "synthesis": {"duration": (_number(what="a duration in s"), SYNTHESIS_DURATION_S),
                  "strong": (_number(what="a duration in s"), SYNTHESIS_STRONG_S),
                  "seed": (_integer(0, "a seed"), SEED)},
    "iterate": {"iterations": (_integer(1, "a number of passes"), QUALIFY_ITERATIONS),
                "until": (_fraction, None), "band": (_band, list(QUALIFY_BAND_HZ))},
    "sweep": {"from": (_number(what="a frequency in Hz"), SWEEP_FROM_HZ),
              "to": (_number(what="a frequency in Hz"), SWEEP_TO_HZ),
              "rate": (_number(upper=60.0, what="a rate in octaves per minute"),
                       SWEEP_RATE_OCT_PER_MIN),
              "amplitude": (_number(upper=5.0, what="an acceleration in g"), SWEEP_AMPLITUDE_G),
              "specimen_channel": (_text, None)},
    "judge": {"frequency_shift": (_fraction, RESONANCE_SHIFT),
              "share": (_share, QUALIFY_TRS_SHARE),
              "margin": (_number(positive=False, upper=0.15, what="a margin fraction"),
                         TRS_MARGIN)},
}
TOP = {"axes": (_axes, list(QUALIFY_AXES))}


@dataclass(frozen=True)
class QualifyPlan:
    """A checked plan: one dict per table (every key present, defaults filled in), the axes,
    the file it came from and its text (whose digest keys the resume)."""

    path: Path
    axes: tuple
    table: dict
    specimen: dict
    rrs: dict
    synthesis: dict
    iterate: dict
    sweep: dict
    judge: dict

    def section(self, name: str) -> dict:
        return dict(getattr(self, name))

    def as_dict(self) -> dict:
        return {"plan": str(self.path), "axes": list(self.axes),
                **{name: self.section(name) for name in SCHEMA}}


def read_plan(path) -> QualifyPlan:
    """Read and check a plan file.

    Raises
    ------
    InputError
        Unreadable file, invalid TOML, unknown table or key, or a bad value: one line with
        the file, the line, the table and the key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        doc = tomllib.loads(text)
    except OSError as exc:
        raise InputError(f"{path}: cannot read the plan ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    lines = KeyLines.scan(text)
    try:
        out = {"axes": TOP["axes"][0](doc.get("axes", TOP["axes"][1]))}
    except ValueError as exc:
        raise InputError(f"{path}, line {lines.line((), 'axes')}: key 'axes' {exc}, got "
                         f"{doc['axes']!r}") from None
    for name in doc:
        if name not in SCHEMA and name not in TOP:
            raise Location(str(path), lines, (name,)).error(
                f"is not a plan table (known: {', '.join(SCHEMA)}, and axes)")
    for name, keys in SCHEMA.items():
        out[name] = _section(path, lines, name, doc.get(name, {}), keys)
    _check_table(path, lines, out)
    _check_rrs(path, lines, out["rrs"])
    _check_relations(path, lines, out)
    return QualifyPlan(path, tuple(out["axes"]), *(out[n] for n in SCHEMA))


def _checked(loc: Location, key: str, value, check):
    try:
        return check(value)
    except ValueError as exc:
        raise Location(loc.file, loc.lines, loc.table, key).error(f"{exc}, got {value!r}") \
            from None


def _section(path: Path, lines: KeyLines, name: str, table, keys: dict) -> dict:
    loc = Location(str(path), lines, (name,))
    if not isinstance(table, dict):
        raise loc.error("must be a table")
    out = {}
    for key, value in table.items():
        if key not in keys:
            raise Location(loc.file, lines, (name,), key).error(
                f"is unknown (known: {', '.join(keys)})")
        out[key] = _checked(loc, key, value, keys[key][0])
    return {key: out.get(key, default) for key, (_, default) in keys.items()}


def specimen_overrides(specimen: dict) -> dict:
    """Dotted preset overrides that put the plan's SDOF specimen on the table's plant."""
    out = {f"payload.specimen_{k}": v for k, v in specimen.items() if v is not None}
    return {"payload.type": "sdof", **out} if out else {}


def _check_table(path: Path, lines: KeyLines, out: dict) -> None:
    """A plant file relative to the plan; the plant with the plan's specimen must load."""
    from ..errors import PresetError
    from ..plant.multiaxis_preset import is_multiaxis
    from ..plant.presets import load_preset
    from ..plant.table import not_designed

    table = out["table"]
    table["plant"] = _relative_to_plan(path, table["plant"])
    if not table["allow_undesigned"]:  # kept out of the steps' inputs unless given
        del table["allow_undesigned"]
        found = not_designed(table["plant"], table["controller"])
        if found is not None:
            raise Location(str(path), lines, ("table",), "controller").error(
                found.message("[table] allow_undesigned = true"))
    if is_multiaxis(table["plant"]):
        _check_multiaxis(path, lines, out)
        return
    try:
        load_preset(table["plant"], specimen_overrides(out["specimen"]))
    except PresetError as exc:
        where = ("specimen",) if any(v is not None for v in out["specimen"].values()) else (
            "table",)
        raise Location(str(path), lines, where, None if where == ("specimen",) else
                       "plant").error(f"does not make a plant: {exc}") from None


def _relative_to_plan(path: Path, spec: str) -> str:
    """A plant spec with its files (``PLANT@TABLE.toml``: both) relative to the plan."""
    from ..plant.presets import is_plant_file
    from ..plant.table import join_spec, split_spec

    def resolve(part):
        return (str(path.parent / part) if is_plant_file(part) and not Path(part).is_absolute()
                else part)

    plant, table = split_spec(spec)
    return join_spec(resolve(plant), None if table is None else resolve(table))


def _check_multiaxis(path: Path, lines: KeyLines, out: dict) -> None:
    """A multi-axis table: it loads, carries its specimen in its own plant file, and has every
    axis of the plan (the plan then runs them at once, docs/qualification-sequence.md §5)."""
    from ..errors import PresetError
    from ..plant.multiaxis_preset import load_multiaxis

    if any(v is not None for v in out["specimen"].values()):
        raise Location(str(path), lines, ("specimen",)).error(
            "is for a single-axis table; a multi-axis table's specimen is set in its plant "
            "file ([specimen])")
    try:
        params = load_multiaxis(out["table"]["plant"])
    except PresetError as exc:
        raise Location(str(path), lines, ("table",), "plant").error(
            f"does not make a plant: {exc}") from None
    missing = [a for a in out["axes"] if a not in params.dofs]
    if missing:
        raise InputError(f"{path}, line {lines.line((), 'axes')}: key 'axes' lists "
                         f"{', '.join(missing)}, which the table {params.name} does not have "
                         f"(its axes: {', '.join(params.dofs)})")
    if len(out["axes"]) < 2:
        raise InputError(f"{path}, line {lines.line((), 'axes')}: key 'axes' on the multi-axis "
                         f"table {params.name} needs two or more axes tested at once, e.g. "
                         '["x", "z"]')


def _check_rrs(path: Path, lines: KeyLines, rrs: dict) -> None:
    loc = Location(str(path), lines, ("rrs",))
    if (rrs["standard"] is None) == (rrs["file"] is None):
        raise loc.error('needs either standard = "ac156" (with sds and z_over_h) or file = '
                        '"rrs.csv", not both')
    if rrs["standard"] == "ac156":
        for key in ("sds", "z_over_h"):
            if rrs[key] is None:
                raise loc.error(f'with standard = "ac156" needs {key} (S_DS in g, z/h 0..1)')
    elif rrs["sds"] is not None or rrs["z_over_h"] is not None:
        raise loc.error("sds and z_over_h belong to standard = \"ac156\", not to an RRS file")
    if rrs["file"] is not None:
        file = Path(rrs["file"])
        rrs["file"] = str(file if file.is_absolute() else path.parent / file)


def _check_relations(path: Path, lines: KeyLines, out: dict) -> None:
    from ..chain.iterate import IterateConfig

    syn, sweep = out["synthesis"], out["sweep"]
    frame = IterateConfig().frame_seconds
    if syn["duration"] < frame:
        raise Location(str(path), lines, ("synthesis",), "duration").error(
            f"{syn['duration']:g} s is shorter than one {frame:g} s frame of the iteration")
    if syn["strong"] > syn["duration"]:
        raise Location(str(path), lines, ("synthesis",), "strong").error(
            f"{syn['strong']:g} s is longer than the duration {syn['duration']:g} s")
    if sweep["from"] >= sweep["to"]:
        raise Location(str(path), lines, ("sweep",), "to").error(
            f"{sweep['to']:g} Hz must be above from = {sweep['from']:g} Hz")
