"""A multi-axis table's preset (name or TOML file) loaded and checked into
:class:`~shaketest.plant.multiaxis_model.MultiAxisParams` (docs/multiaxis.md); a wrong key is
refused in one line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..defaults import MULTIAXIS_PLANT
from ..errors import PresetError
from .model import Friction
from .multiaxis_model import KINDS, Mount, MultiAxisParams, Specimen2D
from .platen_sensors import QUANTITIES, PlatenSensor, rank_problem
from .presets import _build, _raw, apply_overrides, load_preset

TOP_LEVEL = {"description", "kind", "actuator", "platen", "friction", "geometry", "actuators",
             "specimen", "force_balance", "limits", "gravity", "platen_sensors",
             "controller_model"}
#: keys of a ``[[controller_model.actuators]]`` / ``[[controller_model.platen_sensors]]`` entry:
#: the geometry the controllers believe (docs/multiaxis.md §10.2)
MODEL_MOUNT_KEYS = {"name", "direction", "position"}
SPATIAL_KEYS = {"elevation", "height"}


def _number(table: dict, key: str, where: str, path: Path, default=None, *, low=0.0,
            zero_ok=False, negative_ok=False) -> float:
    """A finite number from ``table[key]``, checked; ``default`` if absent (None: required)."""
    full = f"{where}.{key}" if where else key
    if key not in table:
        if default is None:
            raise PresetError(f"{path}: key '{full}' is required")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PresetError(f"{path}: '{full}' must be a finite number, got {value!r}")
    if not negative_ok and (value < low or (value == 0 and not zero_ok)):
        raise PresetError(f"{path}: '{full}' must be {'>= 0' if zero_ok else 'positive'}, "
                          f"got {value!r}")
    return float(value)


def _pair(table: dict, key: str, where: str, path: Path, default=None, *, negative_ok=False,
          zero_ok=False) -> tuple[float, float]:
    if key not in table and default is not None:
        return default
    value = table.get(key)
    if not isinstance(value, list) or len(value) != 2:
        raise PresetError(f"{path}: '{where}.{key}' must be a list of two numbers, got {value!r}")
    return tuple(_number({key: v}, key, where, path, negative_ok=negative_ok, zero_ok=zero_ok)
                 for v in value)


def _table(raw: dict, key: str, path: Path, known: set) -> dict:
    table = raw.get(key, {})
    if not isinstance(table, dict):
        raise PresetError(f"{path}: '{key}' must be a table")
    unknown = sorted(set(table) - known)
    if unknown:
        raise PresetError(f"{path}: unknown key '{key}.{unknown[0]}' (known: "
                          f"{', '.join(sorted(known))})")
    return table


def _flag(table: dict, key: str, where: str, path: Path, default: bool) -> bool:
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise PresetError(f"{path}: '{where}.{key}' must be true or false, got {value!r}")
    return value


def _mounts(raw: dict, path: Path, kind: str) -> tuple[Mount, ...]:
    items = raw.get("actuators")
    if not isinstance(items, list) or not items or not all(isinstance(t, dict) for t in items):
        raise PresetError(f"{path}: '[[actuators]]' tables are required (name, direction, "
                          f"position)")
    mounts = []
    known = {"name", "direction", "position", "sensor_gain"}
    if kind == "triaxial":
        known |= {"elevation", "height"}
    for k, t in enumerate(items):
        where = f"actuators[{k}]"
        unknown = sorted(set(t) - known)
        if unknown:
            raise PresetError(f"{path}: unknown key '{where}.{unknown[0]}' (known: "
                              f"{', '.join(sorted(known))})")
        name = t.get("name")
        if not isinstance(name, str) or not name.isidentifier():
            raise PresetError(f"{path}: '{where}.name' must be a short name like 'x1', got "
                              f"{name!r}")
        direction = _number(t, "direction", where, path, negative_ok=True)
        mounts.append(Mount(name, math.radians(direction),
                            _pair(t, "position", where, path, negative_ok=True),
                            _number(t, "sensor_gain", where, path, 1.0),
                            math.radians(_number(t, "elevation", where, path, 0.0,
                                                 negative_ok=True)),
                            _number(t, "height", where, path, 0.0, negative_ok=True)))
    names = [m.name for m in mounts]
    if len(set(names)) != len(names):
        raise PresetError(f"{path}: 'actuators' names must differ, got {names}")
    return tuple(mounts)


def _specimen(raw: dict, path: Path, kind: str) -> Specimen2D | None:
    known = {"enabled", "mass", "frequencies", "dampings", "angle", "position"}
    t = _table(raw, "specimen", path, known | ({"height"} if kind == "triaxial" else set()))
    if not _flag(t, "enabled", "specimen", path, False):
        return None
    position = _pair(t, "position", "specimen", path, (0.0, 0.0), negative_ok=True)
    if kind == "biaxial" and position != (0.0, 0.0):
        raise PresetError(f"{path}: 'specimen.position' must be [0, 0] on a biaxial table "
                          f"(it has no yaw)")
    if kind == "triaxial" and position != (0.0, 0.0):
        raise PresetError(f"{path}: 'specimen.position' must be [0, 0] on a triaxial table "
                          f"(its dead weight is carried at the centre; use 'specimen.height')")
    return Specimen2D(_number(t, "mass", "specimen", path),
                      _pair(t, "frequencies", "specimen", path),
                      _pair(t, "dampings", "specimen", path, zero_ok=True),
                      math.radians(_number(t, "angle", "specimen", path, 0.0, negative_ok=True)),
                      position, _number(t, "height", "specimen", path, 0.0, zero_ok=True))


def load_multiaxis(name_or_path: str = MULTIAXIS_PLANT, overrides: dict | None = None
                   ) -> MultiAxisParams:
    """Load and validate a multi-axis preset (``biaxial``, ``3dof``, ``…-lab``) or TOML path.

    Parameters
    ----------
    name_or_path : str
    overrides : dict, optional
        Dotted keys to change after loading, e.g. ``{"specimen.enabled": True}``.

    Raises
    ------
    PresetError
        One line naming the file and the key that is wrong.
    """
    raw, path = _raw(name_or_path)
    if overrides:
        raw = apply_overrides(raw, overrides)
    unknown = sorted(set(raw) - TOP_LEVEL)
    if unknown:
        raise PresetError(f"{path}: unknown key '{unknown[0]}' (known: "
                          f"{', '.join(sorted(TOP_LEVEL))})")
    kind = raw.get("kind")
    if kind not in KINDS:
        raise PresetError(f"{path}: 'kind' must be one of {tuple(KINDS)}, got {kind!r}")
    base = raw.get("actuator")
    if not isinstance(base, str):
        raise PresetError(f"{path}: 'actuator' must name a single-axis preset (e.g. \"paper\")")
    if base.endswith(".toml") and not Path(base).is_absolute():
        base = str(path.parent / base)
    actuator = load_preset(base)
    spatial = kind == "triaxial"
    platen = _table(raw, "platen", path, {"mass", "yaw_inertia"}
                    | ({"roll_inertia", "pitch_inertia"} if spatial else set()))
    geometry = _table(raw, "geometry", path, {"swivel", "swivel_length"})
    balance = _table(raw, "force_balance", path, {"enabled", "gain"})
    limits = _table(raw, "limits", path, {"yaw"} | ({"roll", "pitch"} if spatial else set()))
    gravity = _table(raw, "gravity", path, {"enabled"} if spatial else set())
    friction = (_build(Friction, raw["friction"], "friction", path) if "friction" in raw
                else actuator.friction)
    mounts = _mounts(raw, path, kind)
    sensors = _platen_sensors(raw, path, kind, actuator.sensors)
    model = _table(raw, "controller_model", path, {"actuators", "platen_sensors"})
    swivel = _flag(geometry, "swivel", "geometry", path, False)
    if spatial and swivel:
        raise PresetError(f"{path}: 'geometry.swivel' is not modelled on a triaxial table; set "
                          f"it to false")
    three = kind in ("3dof", "triaxial")
    params = MultiAxisParams(
        name=path.stem if path.parent == Path(__file__).with_name("presets") else str(path),
        kind=kind, actuator=actuator, friction=friction,
        platen_mass=_number(platen, "mass", "platen", path), mounts=mounts,
        yaw_inertia=_number(platen, "yaw_inertia", "platen", path) if three else 0.0,
        swivel_length=_number(geometry, "swivel_length", "geometry", path) if swivel else 0.0,
        specimen=_specimen(raw, path, kind),
        force_balance_gain=(_number(balance, "gain", "force_balance", path)
                            if _flag(balance, "enabled", "force_balance", path, False) else 0.0),
        yaw_limit=_number(limits, "yaw", "limits", path) if three else 0.0,
        **(_spatial_fields(platen, limits, gravity, path) if spatial else {}),
        description=str(raw.get("description", "")), source=str(path),
        platen_sensors=sensors,
        model_mounts=_model_entries(model, "actuators", mounts, path, kind),
        model_platen_sensors=_model_entries(model, "platen_sensors", sensors, path, kind))
    _check_geometry(params, path)
    _check_sensors(params, path)
    return params


def _spatial_fields(platen: dict, limits: dict, gravity: dict, path: Path) -> dict:
    """The triaxial table's roll and pitch inertias and limits, and gravity (§9)."""
    from ..signals.units import G

    return {"roll_inertia": _number(platen, "roll_inertia", "platen", path),
            "pitch_inertia": _number(platen, "pitch_inertia", "platen", path),
            "roll_limit": _number(limits, "roll", "limits", path),
            "pitch_limit": _number(limits, "pitch", "limits", path),
            "gravity": G if _flag(gravity, "enabled", "gravity", path, True) else 0.0}


def _check_geometry(params: MultiAxisParams, path: Path) -> None:
    j = params.geometry_matrix()
    if np.linalg.matrix_rank(j) < len(params.dofs):
        raise PresetError(f"{path}: the 'actuators' cannot move every DOF of a "
                          f"{params.kind} table {params.dofs} (geometry matrix rank "
                          f"{np.linalg.matrix_rank(j)}); check their direction and position")
    if params.kind == "triaxial" and params.force_balance_gain > 0:
        raise PresetError(f"{path}: 'force_balance' is not modelled on a triaxial table; "
                          f"set 'force_balance.enabled' to false")
    if params.force_balance_gain > 0 and j.shape[0] == j.shape[1]:
        raise PresetError(f"{path}: 'force_balance.enabled' needs more actuators than DOF "
                          f"(there is no redundant pair to balance)")


def is_multiaxis(plant) -> bool:
    """Whether ``plant`` is a multi-axis table: loaded :class:`MultiAxisParams`, or a preset
    name or TOML path whose ``kind`` is one of :data:`KINDS`. False for single-axis parameters,
    a single-axis preset, or one that cannot be read (its loader then says why). The one test
    of the package (``make_backend``, ``iterate``, campaigns)."""
    if isinstance(plant, MultiAxisParams):
        return True
    if not isinstance(plant, (str, Path)):
        return False
    try:
        raw, _ = _raw(str(plant))
    except (PresetError, OSError):
        return False
    return raw.get("kind") in KINDS


def _platen_sensors(raw: dict, path: Path, kind: str, noise) -> tuple[PlatenSensor, ...]:
    """``[[platen_sensors]]``: name, quantity, direction (deg), position (m), noise (RMS, SI;
    default the actuator preset's accelerometer or displacement noise), and on a triaxial
    table elevation (deg) and height (m) (docs/multiaxis.md §10)."""
    items = raw.get("platen_sensors", [])
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise PresetError(f"{path}: 'platen_sensors' must be a list of [[platen_sensors]] tables")
    known = {"name", "quantity", "direction", "position", "noise"}
    known |= SPATIAL_KEYS if kind == "triaxial" else set()
    default_noise = {"acceleration": noise.acceleration_noise,
                     "displacement": noise.displacement_noise}
    out = []
    for k, t in enumerate(items):
        where = f"platen_sensors[{k}]"
        _known_keys(t, known, where, path)
        name = t.get("name")
        if not isinstance(name, str) or not name.isidentifier():
            raise PresetError(f"{path}: '{where}.name' must be a short name like 'ax1', got "
                              f"{name!r}")
        quantity = t.get("quantity", "acceleration")
        if quantity not in QUANTITIES:
            raise PresetError(f"{path}: '{where}.quantity' must be one of "
                              f"{tuple(QUANTITIES)}, got {quantity!r}")
        out.append(PlatenSensor(
            name, quantity, math.radians(_number(t, "direction", where, path, 0.0,
                                                 negative_ok=True)),
            _pair(t, "position", where, path, (0.0, 0.0), negative_ok=True),
            _number(t, "noise", where, path, default_noise[quantity], zero_ok=True),
            math.radians(_number(t, "elevation", where, path, 0.0, negative_ok=True)),
            _number(t, "height", where, path, 0.0, negative_ok=True)))
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise PresetError(f"{path}: 'platen_sensors' names must differ, got {names}")
    return tuple(out)


def _known_keys(t: dict, known: set, where: str, path: Path) -> None:
    unknown = sorted(set(t) - known)
    if unknown:
        raise PresetError(f"{path}: unknown key '{where}.{unknown[0]}' (known: "
                          f"{', '.join(sorted(known))})")


def _model_entries(model: dict, key: str, true: tuple, path: Path, kind: str) -> tuple:
    """The controller's model of the mounts or sensors: each entry names one of the table's and
    replaces the keys it gives (direction and elevation in degrees, position and height in m);
    the rest are the table's. () when the plant file declares none (the model is right)."""
    items = model.get(key, [])
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise PresetError(f"{path}: 'controller_model.{key}' must be a list of "
                          f"[[controller_model.{key}]] tables")
    if not items:
        return ()
    known = MODEL_MOUNT_KEYS | (SPATIAL_KEYS if kind == "triaxial" else set())
    by_name = {t.name: t for t in true}
    changed = {}
    for k, t in enumerate(items):
        where = f"controller_model.{key}[{k}]"
        _known_keys(t, known, where, path)
        name = t.get("name")
        if name not in by_name:
            raise PresetError(f"{path}: '{where}.name' must name one of the table's {key} "
                              f"({', '.join(by_name)}), got {name!r}")
        fields = {}
        for angle in ("direction", "elevation"):
            if angle in t:
                fields[angle] = math.radians(_number(t, angle, where, path, negative_ok=True))
        if "position" in t:
            fields["position"] = _pair(t, "position", where, path, negative_ok=True)
        if "height" in t:
            fields["height"] = _number(t, "height", where, path, negative_ok=True)
        changed[name] = dataclasses.replace(by_name[name], **fields)
    return tuple(changed.get(t.name, t) for t in true)


def _check_sensors(params: MultiAxisParams, path: Path) -> None:
    if np.linalg.matrix_rank(params.model_geometry_matrix()) < len(params.dofs):
        raise PresetError(f"{path}: 'controller_model.actuators' cannot move every DOF "
                          f"{params.dofs}; check their direction and position")
    if not params.platen_sensors:
        return
    for sensors, where in ((params.platen_sensors, "platen_sensors"),
                           (params.controller_platen_sensors, "controller_model.platen_sensors")):
        problem = rank_problem(sensors, params.dofs)
        if problem:
            raise PresetError(f"{path}: '{where}': {problem}; add sensors along other "
                              f"directions or at other positions")
