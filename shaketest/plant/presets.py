"""Plant presets: TOML files shipped in ``plant/presets/`` or given by path.

A preset may name a ``base`` preset whose values it overrides. Every key is checked: an unknown
key, a wrong type or a non-physical value is refused with the file and the key named.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from pathlib import Path

from ..control import registry
from ..defaults import PLANT
from ..errors import PresetError
from ..safety.interlocks import Interlocks
from ..safety.limits import TableLimits
from ..safety.specimen import SpecimenLimits
from .model import Friction, Hydraulics, Payload, PlantParams, Sensors, Timing, Valve
from .specimen_keys import hysteresis_of
from .table import split_spec, with_controller_of

PRESET_DIR = Path(__file__).with_name("presets")
#: largest magnitude of any number in a plant file (SI): the stiffest parameter of a hydraulic
#: table, the bulk modulus, is below 10⁹ Pa; far larger values (``stroke = 1e308``) would
#: overflow the kernel's and the limit check's arithmetic instead of being refused here
LARGEST_VALUE = 1.0e12

SECTIONS = {"hydraulics": Hydraulics, "valve": Valve, "friction": Friction,
            "payload": Payload, "sensors": Sensors, "timing": Timing, "limits": TableLimits}
CHOICES = {("valve", "model"): ("ideal", "first-order", "second-order"),
           ("controller_model.valve", "model"): ("ideal", "first-order", "second-order"),
           ("payload", "type"): ("rigid", "sdof"),
           ("controller_model.payload", "type"): ("rigid", "sdof")}
#: keys that may be zero (everything else numeric must be > 0), besides the gains each
#: controller's registry entry lists (:func:`may_be_zero`)
MAY_BE_ZERO = {"leakage", "viscous_damping", "displacement_noise", "velocity_noise",
               "pressure_noise", "acceleration_noise", "sigma2", "specimen_damping",
               # measurement filters and load observer: 0 switches them off
               "position_filter", "velocity_filter", "pressure_filter", "load_observer"}


def controller_gains() -> dict:
    """Gains dataclass of every registered controller, by its preset table name."""
    return {c.name: c.code().gains for c in registry.all_controllers()}


def may_be_zero() -> set:
    """:data:`MAY_BE_ZERO` and every registered controller's gains that may be zero."""
    return MAY_BE_ZERO.union(*(c.may_be_zero for c in registry.all_controllers()))
#: ``[commissioning]`` is what ``shaketest commission`` measured (fit, margins, provenance):
#: read by the tools that report it, not by the plant
TOP_LEVEL = {"base", "description", "controllers", "controller_model", "interlocks",
             "commissioning", "specimen", "acceptance", *SECTIONS}
#: sections of ``[controller_model]`` written as the plant's own, each key defaulting to the
#: plant's: what the controllers are told of instead of the truth (docs/control-design.md §6)
MODEL_SECTIONS = {"hydraulics": Hydraulics, "payload": Payload, "sensors": Sensors,
                  "friction": Friction}
MODEL_KEYS = ("friction", "mass", "valve_lag", "valve", "hydraulics", "payload", "sensors")


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def is_plant_file(name_or_path) -> bool:
    """A plant file is a path ending in ``.toml`` or holding a separator; anything else names a
    preset, so a file or folder that happens to be called ``paper`` never shadows one."""
    text = str(name_or_path)
    return text.endswith(".toml") or os.sep in text or bool(os.altsep and os.altsep in text)


def _locate(name_or_path: str) -> Path:
    if is_plant_file(name_or_path):
        p = Path(name_or_path)
        if not p.is_file():
            raise PresetError(f"{p}: no such plant file (check the path; a preset is named "
                              f"without .toml: {', '.join(preset_names())})")
        return p
    candidate = PRESET_DIR / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise PresetError(f"unknown plant preset '{name_or_path}' (known: "
                          f"{', '.join(preset_names())}; or give a path to a .toml file)")
    return candidate


#: parsed preset files by (path, modification time, size): a run makes a backend per pass
_PARSED: dict = {}


def _read_toml(path: Path) -> dict:
    """The file's TOML (a copy of the one parsed before, while the file is unchanged)."""
    import copy

    try:
        st = path.stat()
        key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        key = None
    if key not in _PARSED:
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise PresetError(f"{path}: not valid TOML ({exc})") from None
        if key is None:
            return data
        _PARSED[key] = data
    return copy.deepcopy(_PARSED[key])


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _raw(name_or_path: str, seen: tuple = ()) -> tuple[dict, Path]:
    path = _locate(name_or_path)
    if path.resolve() in seen:
        raise PresetError(f"{path}: 'base' presets form a cycle")
    data = _read_toml(path)
    base = data.pop("base", None)
    if base is not None:
        base = str(base)
        if Path(base).suffix == ".toml" and not Path(base).is_absolute():
            base = str(path.parent / base)  # relative to the preset that names it
        parent, _ = _raw(base, (*seen, path.resolve()))
        data = _merge(parent, data)
    return data, path


def _build(cls, table: dict, where: str, path: Path):
    if not isinstance(table, dict):
        raise PresetError(f"{path}: '{where}' must be a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    missing = [k for k, f in fields.items() if k not in table
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise PresetError(f"{path}: key '{where}.{missing[0]}' is required")
    if unknown:
        raise PresetError(f"{path}: unknown key '{where}.{unknown[0]}' "
                          f"(known: {', '.join(fields)})")
    values = {}
    for key, value in table.items():
        default = fields[key].default
        if default is dataclasses.MISSING:  # no default (plant/model.py): the annotation's kind
            default = {"bool": False, "str": "", "int": 0}.get(fields[key].type, 0.0)
        full = f"{where}.{key}"
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise PresetError(f"{path}: '{full}' must be true or false, got {value!r}")
        elif isinstance(default, str) or fields[key].type == "str":
            choices = CHOICES.get((where, key))
            if not isinstance(value, str) or (choices and value not in choices):
                raise PresetError(f"{path}: '{full}' must be one of {choices}, got {value!r}")
        elif isinstance(default, int) and not isinstance(default, bool) and key == "substeps":
            if not isinstance(value, int) or value < 1:
                raise PresetError(f"{path}: '{full}' must be a whole number >= 1, got {value!r}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PresetError(f"{path}: '{full}' must be a number, got {value!r}")
            value = float(value)
            if not (value == value and abs(value) <= LARGEST_VALUE):
                raise PresetError(f"{path}: '{full}' must be finite and at most "
                                  f"{LARGEST_VALUE:g} (SI), got {value!r}")
            if value < 0 or (value == 0 and key not in may_be_zero()):
                raise PresetError(f"{path}: '{full}' must be positive, got {value!r}")
        values[key] = value
    return cls(**values)


def _check_physics(plant: PlantParams, path: Path) -> None:
    for name, fr in (("friction", plant.friction),
                     ("controller_model.friction", plant.model_friction)):
        if fr is not None and fr.static < fr.coulomb:
            raise PresetError(f"{path}: '{name}.static' ({fr.static} N) must be >= "
                              f"'{name}.coulomb' ({fr.coulomb} N)")
    t = plant.timing
    ratio = t.control_rate / t.data_rate
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise PresetError(f"{path}: 'timing.control_rate' ({t.control_rate} Hz) must be a "
                          f"whole multiple of 'timing.data_rate' ({t.data_rate} Hz)")
    if t.reference_filter >= 0.5 * t.control_rate:
        raise PresetError(f"{path}: 'timing.reference_filter' must be below half the control "
                          f"rate ({0.5 * t.control_rate} Hz)")


def _interlocks(table, limits: TableLimits, timing: Timing, path: Path) -> Interlocks:
    """``[interlocks]`` over the defaults for ``limits`` (docs/safety.md); keys checked."""
    if not isinstance(table, dict):
        raise PresetError(f"{path}: 'interlocks' must be a table")
    defaults = Interlocks.for_limits(limits).as_dict()
    il = _build(Interlocks, {**defaults, **table}, "interlocks", path)
    if il.high_frequency_corner >= 0.5 * timing.control_rate:
        raise PresetError(f"{path}: 'interlocks.high_frequency_corner' "
                          f"({il.high_frequency_corner:g} Hz) must be below half the control "
                          f"rate ({0.5 * timing.control_rate:g} Hz)")
    return il


def apply_overrides(raw: dict, overrides: dict) -> dict:
    """Set dotted keys (``{"friction.coulomb": 600}``) in a raw preset dict."""
    out = _merge(raw, {})
    for dotted, value in overrides.items():
        node = out
        parts = dotted.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise PresetError(f"override '{dotted}': '{part}' is not a table")
        node[parts[-1]] = value
    return out


def _model_valve(model: dict, valve_lag: float, path: Path) -> Valve | None:
    """``[controller_model.valve]``: the valve the controllers cancel (docs/control-design.md
    §6), written as the plant's ``[valve]``; one lead per controller, so not with a valve_lag."""
    if "valve" not in model:
        return None
    table = model["valve"]
    if isinstance(table, dict) and table.get("model") in ("ideal", "first-order"):
        table = {"damping": 1.0, **table}  # unused: a first-order or ideal valve has no ζ
    valve = _build(Valve, table, "controller_model.valve", path)
    if valve_lag > 0:
        raise PresetError(f"{path}: give one of 'controller_model.valve_lag' and "
                          f"[controller_model.valve] (set valve_lag = 0 to use the declared "
                          f"valve)")
    return valve


def _specimen_limits(table, path: Path) -> SpecimenLimits | None:
    """``[specimen.limits]`` (acceleration m/s², relative_displacement m) over the defaults."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise PresetError(f"{path}: '[specimen]' must be a table ([specimen.limits] "
                          f"acceleration, relative_displacement; model = \"bouc-wen\" and its "
                          f"keys, docs/theory.md §8)")
    limits = table.get("limits", {})
    if not isinstance(limits, dict):
        raise PresetError(f"{path}: 'specimen.limits' must be a table (acceleration, "
                          f"relative_displacement)")
    defaults = SpecimenLimits().as_dict()
    return _build(SpecimenLimits, {**defaults, **limits}, "specimen.limits", path)


def _model_section(model: dict, key: str, own, path: Path):
    """``[controller_model.<key>]`` over the plant's own section (keys it leaves out are the
    plant's), or None when the file does not state it."""
    if key not in model:
        return None
    if not isinstance(model[key], dict):
        raise PresetError(f"{path}: 'controller_model.{key}' must be a table")
    return _build(MODEL_SECTIONS[key], {**dataclasses.asdict(own), **model[key]},
                  f"controller_model.{key}", path)


def plant_acceptance(name_or_path: str = PLANT) -> dict:
    """The plant file's ``[acceptance]`` table (criterion name → threshold), checked; empty
    when it has none (docs/acceptance.md, "The acceptance specification").

    Raises
    ------
    PresetError
        Not a table, or an unknown criterion or bad value, naming the file.
    """
    from ..errors import InputError
    from ..signals.criteria import resolve_spec

    if "://" in str(name_or_path):
        return {}
    plant_spec, _ = split_spec(name_or_path)  # PLANT@TABLE.toml: the plant's own criteria
    raw, path = _raw(plant_spec)
    table = raw.get("acceptance", {})
    if not isinstance(table, dict):
        raise PresetError(f"{path}: 'acceptance' must be a table of criterion = threshold")
    try:
        resolve_spec((table, f"{path}: [acceptance]"))
    except InputError as exc:
        raise PresetError(str(exc)) from None
    return dict(table)


def load_preset(name_or_path: str = PLANT, overrides: dict | None = None) -> PlantParams:
    """Load and validate a preset by name (``paper``, ``linear``, ``lab``) or TOML path.

    Parameters
    ----------
    name_or_path : str
    overrides : dict, optional
        Dotted keys to change after loading, e.g. ``{"friction.coulomb": 600.0}``.

    Raises
    ------
    PresetError
        Naming the file and the key that is wrong.
    """
    plant_spec, table = split_spec(name_or_path)
    if table is not None:  # PLANT@TABLE.toml: the plant with the table's controllers
        return with_controller_of(load_preset(plant_spec, overrides), load_preset(table),
                                  name=str(name_or_path))
    raw, path = _raw(name_or_path)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return plant_from_raw(raw, path)


def plant_from_raw(raw: dict, path: Path) -> PlantParams:
    """A plant file's tables (as ``tomllib`` reads them, ``base`` resolved) checked and built,
    ``path`` naming them in errors (:func:`load_preset` without the file).

    Raises
    ------
    PresetError
        Naming ``path`` and the key that is wrong.
    """
    if "kind" in raw:  # docs/multiaxis.md: several actuators, not one
        raise PresetError(f"{path}: a multi-axis preset (kind = {raw['kind']!r}); load it with "
                          f"shaketest.plant.multiaxis_preset.load_multiaxis")
    unknown = sorted(set(raw) - TOP_LEVEL)
    if unknown:
        raise PresetError(f"{path}: unknown key '{unknown[0]}' (known: {', '.join(TOP_LEVEL)})")
    kwargs = {sec: _build(cls, raw.get(sec, {}), sec, path) for sec, cls in SECTIONS.items()}
    if "limits" not in raw:
        raise PresetError(f"{path}: the [limits] table is required (stroke, velocity, "
                          f"acceleration, force)")
    gains = {}
    ctrl = raw.get("controllers", {})
    known = controller_gains()
    for key in ctrl:
        if key not in known:
            raise PresetError(f"{path}: unknown controller 'controllers.{key}' "
                              f"(known: {', '.join(known)})")
    for key, cls in known.items():
        gains[key] = _build(cls, ctrl.get(key, {}), f"controllers.{key}", path)
    model = raw.get("controller_model", {})
    if not isinstance(model, dict):
        raise PresetError(f"{path}: 'controller_model' must be a table")
    extra = sorted(set(model) - set(MODEL_KEYS))
    if extra:
        raise PresetError(f"{path}: unknown key 'controller_model.{extra[0]}' "
                          f"(known: {', '.join(MODEL_KEYS)})")
    valve_lag = model.get("valve_lag", 0.0)
    if isinstance(valve_lag, bool) or not isinstance(valve_lag, (int, float)) or valve_lag < 0:
        raise PresetError(f"{path}: 'controller_model.valve_lag' must be a time >= 0 s")
    model_valve = _model_valve(model, valve_lag, path)
    sections = {key: _model_section(model, key, kwargs[key], path) for key in MODEL_SECTIONS}
    model_mass = model.get("mass")
    if model_mass is not None and (not isinstance(model_mass, (int, float)) or model_mass <= 0):
        raise PresetError(f"{path}: 'controller_model.mass' must be a positive number of kg")
    name = path.stem if path.parent == PRESET_DIR else str(path)
    interlocks = _interlocks(raw.get("interlocks", {}), kwargs["limits"], kwargs["timing"],
                             path)
    specimen_limits = _specimen_limits(raw.get("specimen"), path)
    hysteresis = (hysteresis_of(raw["specimen"], kwargs["payload"], path)
                  if "specimen" in raw else None)
    plant = PlantParams(interlocks=interlocks, specimen_limits=specimen_limits,
                        hysteresis=hysteresis, name=name,
                        model_friction=sections["friction"],
                        model_hydraulics=sections["hydraulics"],
                        model_payload=sections["payload"], model_sensors=sections["sensors"],
                        model_mass=None if model_mass is None else float(model_mass),
                        model_valve_lag=float(valve_lag), model_valve=model_valve,
                        gains=gains, source=str(path), **kwargs)
    _check_physics(plant, path)
    return plant
