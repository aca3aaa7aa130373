"""Parameters and geometry of the multi-axis tables (docs/multiaxis.md).

A multi-axis preset names a single-axis ``actuator`` preset (``paper``, ``lab``: hydraulics,
valve, sensors, timing, limits, controller gains and the controller's own model); every actuator
of the table is one of those. The preset adds the platen (mass, yaw inertia), the planar bearing's
friction, where each actuator is mounted, the optional swivel geometry, a 2-DOF specimen with
rotated principal axes, force balance compensation and the yaw limit. A ``triaxial`` table adds Z,
roll and pitch: vertical actuators, heights of the attachment points, gravity and the roll and
pitch limits (docs/multiaxis.md §9). All values SI; angles are given in degrees in the TOML file
and held in radians.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..defaults import MULTIAXIS_PLANT
from ..errors import PresetError
from .model import Friction, PlantParams
from .presets import _build, _raw, apply_overrides, load_preset
from .spatial import SPATIAL_DOFS, spatial_row

KINDS = {"biaxial": ("x", "y"), "3dof": ("x", "y", "yaw"), "triaxial": SPATIAL_DOFS}
DOF_UNITS = {"x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}
#: the rotational DOF: held (zero reference), limited by their own angle limit
ROTATIONS = ("roll", "pitch", "yaw")
TOP_LEVEL = {"description", "kind", "actuator", "platen", "friction", "geometry", "actuators",
             "specimen", "force_balance", "limits", "gravity"}


@dataclass(frozen=True)
class Mount:
    """One actuator: its line of action and where it holds the platen (docs/multiaxis.md §1)."""

    name: str
    direction: float                 # rad from the X axis (0: pushes along +X)
    position: tuple[float, float]    # m, attachment point from the platen's centre
    sensor_gain: float = 1.0         # displacement transducer calibration (1 = exact)
    elevation: float = 0.0           # rad above the horizontal (π/2: pushes along +Z; triaxial)
    height: float = 0.0              # m, attachment point above the centre of mass (triaxial)

    @property
    def unit(self) -> np.ndarray:
        """n: unit vector of the line of action at rest (cos 90° snapped to an exact 0)."""
        n = np.array([math.cos(self.direction), math.sin(self.direction)])
        n[np.abs(n) < 1e-12] = 0.0
        return n

    @property
    def unit3(self) -> np.ndarray:
        """The 3-D unit vector of the line of action (docs/multiaxis.md §9.1)."""
        c = math.cos(self.elevation)
        n = np.array([c * math.cos(self.direction), c * math.sin(self.direction),
                      math.sin(self.elevation)])
        n[np.abs(n) < 1e-12] = 0.0
        return n

    @property
    def position3(self) -> np.ndarray:
        """The 3-D attachment point from the platen's centre of mass, m."""
        return np.array([self.position[0], self.position[1], self.height])

    @property
    def vertical(self) -> bool:
        """Whether the actuator pushes along Z (it carries dead weight, not the bearing)."""
        return abs(float(self.unit3[2])) > 0.999


@dataclass(frozen=True)
class Specimen2D:
    """A mass on a planar spring/damper whose principal axes are rotated by ``angle`` (§3)."""

    mass: float                          # kg
    frequencies: tuple[float, float]     # Hz, fixed-base, along the principal axes 1, 2
    dampings: tuple[float, float]        # ratios of critical
    angle: float                         # rad, principal axis 1 from the table's X
    position: tuple[float, float] = (0.0, 0.0)  # m, where it stands on the platen
    height: float = 0.0              # m, where its springs hold it above the centre (triaxial)

    def _rotated(self, diag) -> np.ndarray:
        c, s = math.cos(self.angle), math.sin(self.angle)
        r = np.array([[c, -s], [s, c]])
        return r @ np.diag(diag) @ r.T

    def stiffness(self) -> np.ndarray:
        """K = R diag(m ω1², m ω2²) Rᵀ, N/m."""
        w = 2 * np.pi * np.asarray(self.frequencies)
        return self._rotated(self.mass * w**2)

    def damping(self) -> np.ndarray:
        """C = R diag(2 ζ1 m ω1, 2 ζ2 m ω2) Rᵀ, N·s/m."""
        w = 2 * np.pi * np.asarray(self.frequencies)
        return self._rotated(2 * np.asarray(self.dampings) * self.mass * w)

    def modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Fixed-base modes from the eigenproblem K φ = ω² m φ: (frequencies Hz, unit shapes
        as columns), lowest first."""
        from scipy.linalg import eigh

        w2, shapes = eigh(self.stiffness(), self.mass * np.eye(2))
        return np.sqrt(w2) / (2 * np.pi), shapes / np.linalg.norm(shapes, axis=0)


@dataclass(frozen=True)
class MultiAxisParams:
    """Everything the multi-axis simulator needs (docs/multiaxis.md)."""

    name: str
    kind: str
    actuator: PlantParams            # the single-axis actuator every mount carries
    friction: Friction               # the planar bearing's LuGre friction (acts on the platen)
    platen_mass: float               # kg: platen, pistons and any rigid load
    mounts: tuple[Mount, ...]
    yaw_inertia: float = 0.0         # kg·m² (3dof only)
    swivel_length: float = 0.0       # m, pivot-to-platen length; 0 = straight-line geometry
    specimen: Specimen2D | None = None
    force_balance_gain: float = 0.0  # m/(N·s); 0 = no force balance compensation
    yaw_limit: float = 0.0           # rad (3dof only)
    roll_inertia: float = 0.0        # kg·m², about X (triaxial only)
    pitch_inertia: float = 0.0       # kg·m², about Y (triaxial only)
    roll_limit: float = 0.0          # rad (triaxial only)
    pitch_limit: float = 0.0         # rad (triaxial only)
    gravity: float = 0.0             # m/s², along −Z (triaxial only; 0: no gravity)
    description: str = ""
    source: str = ""

    @property
    def dofs(self) -> tuple[str, ...]:
        return KINDS[self.kind]

    @property
    def total_mass(self) -> float:
        """Translating mass, kg (platen + specimen)."""
        return self.platen_mass + (self.specimen.mass if self.specimen else 0.0)

    def rotation_limit(self, dof: str) -> float:
        """The angle limit of a rotational DOF, rad."""
        return {"roll": self.roll_limit, "pitch": self.pitch_limit, "yaw": self.yaw_limit}[dof]

    def rotational_inertia(self, dof: str) -> float:
        """The platen's inertia about a rotational DOF's axis, kg·m²."""
        return {"roll": self.roll_inertia, "pitch": self.pitch_inertia,
                "yaw": self.yaw_inertia}[dof]

    def geometry_matrix(self) -> np.ndarray:
        """J (actuators × DOF): row i = ∂l_i/∂q at rest, so strokes l = J q (§2, §9.1)."""
        if self.kind == "triaxial":
            return np.array([spatial_row(m.unit3, m.position3) for m in self.mounts])
        rows = []
        for m in self.mounts:
            n, (rx, ry) = m.unit, m.position
            rows.append([n[0], n[1], -n[0] * ry + n[1] * rx][:len(self.dofs)])
        return np.array(rows)

    def readout_matrix(self) -> np.ndarray:
        """J⁺ (DOF × actuators): the DOF from the actuators' strokes, least squares (§2)."""
        return np.linalg.pinv(self.geometry_matrix())

    def transformation_matrix(self) -> np.ndarray:
        """T = (J⁺)⁺ (actuators × DOF): DOF displacement commands to actuator commands (§2)."""
        return np.linalg.pinv(self.readout_matrix())

    def redundant_direction(self) -> np.ndarray:
        """Unit n (actuators,) with Jᵀ n = 0: the force combination that moves no DOF (§4).

        Zeros when the table is not over-actuated (as many actuators as DOF).
        """
        j = self.geometry_matrix()
        if j.shape[0] == j.shape[1]:
            return np.zeros(j.shape[0])
        _, _, vt = np.linalg.svd(j.T)
        n = vt[-1]
        return n * np.sign(n[np.argmax(np.abs(n))])

    def shares(self) -> list[int]:
        """How many actuators push along each mount's line (they share its mass and friction)."""
        units = [m.unit3 for m in self.mounts]
        return [sum(abs(float(u @ w)) > 0.999 for w in units) for u in units]

    def actuator_plant(self, i: int) -> PlantParams:
        """The single-axis view of actuator ``i`` its controller is built from (§5).

        Its moving mass and friction are the platen's divided among the actuators on the same
        line; the controller's model mismatch (``controller_model``) is kept, scaled the same.
        A vertical actuator (triaxial) meets no bearing friction: its plant and its controller's
        model are friction-free (§9).
        """
        share = self.shares()[i]
        a = self.actuator
        if self.mounts[i].vertical:
            off = dataclasses.replace(self.friction, enabled=False)
            return dataclasses.replace(
                a, payload=dataclasses.replace(a.payload, type="rigid",
                                               mass=self.total_mass / share),
                friction=off, model_friction=off,
                model_mass=a.model_mass / share if a.model_mass is not None else None)

        def scaled(f: Friction) -> Friction:
            return dataclasses.replace(f, sigma0=f.sigma0 / share, sigma1=f.sigma1 / share,
                                       sigma2=f.sigma2 / share, coulomb=f.coulomb / share,
                                       static=f.static / share)

        model_friction = scaled(a.model_friction) if a.model_friction is not None else None
        model_mass = a.model_mass / share if a.model_mass is not None else None
        return dataclasses.replace(a, payload=dataclasses.replace(a.payload, type="rigid",
                                                                   mass=self.total_mass / share),
                                   friction=scaled(self.friction), model_friction=model_friction,
                                   model_mass=model_mass)


# -- loading --------------------------------------------------------------------------------------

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
        description=str(raw.get("description", "")), source=str(path))
    _check_geometry(params, path)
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


def is_multiaxis(name_or_path: str) -> bool:
    """Whether a preset name or TOML path is a multi-axis table (its ``kind`` is one of
    :data:`KINDS`); False for a single-axis preset or one that cannot be read."""
    try:
        raw, _ = _raw(name_or_path)
    except (PresetError, OSError):
        return False
    return raw.get("kind") in KINDS
