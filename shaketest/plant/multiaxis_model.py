"""Parameters and geometry of the multi-axis tables (docs/multiaxis.md).

A multi-axis preset names a single-axis ``actuator`` preset (``paper``, ``lab``: hydraulics,
valve, sensors, timing, limits, controller gains and the controller's own model); every actuator
of the table is one of those. The preset adds the platen (mass, yaw inertia), the planar bearing's
friction, where each actuator is mounted, the optional swivel geometry, a 2-DOF specimen with
rotated principal axes, force balance compensation and the yaw limit. A ``triaxial`` table adds Z,
roll and pitch: vertical actuators, heights of the attachment points, gravity and the roll and
pitch limits (docs/multiaxis.md §9). All values SI; angles are given in degrees in the TOML file
and held in radians.

The preset file is read and checked by :mod:`shaketest.plant.multiaxis_preset`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .model import Friction, PlantParams
from .spatial import SPATIAL_DOFS, spatial_row, unit3

KINDS = {"biaxial": ("x", "y"), "3dof": ("x", "y", "yaw"), "triaxial": SPATIAL_DOFS}
DOF_UNITS = {"x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}
#: the rotational DOF: held (zero reference), limited by their own angle limit
ROTATIONS = ("roll", "pitch", "yaw")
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
        return unit3(self.direction, self.elevation)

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
    #: accelerometers and displacement transducers on the platen (§10); () = none: the DOF are
    #: read from the actuators' strokes through the readout matrix (§2)
    platen_sensors: tuple = ()
    #: the controller's model of the mounts and of the sensors (``[controller_model]``, §10.2);
    #: () = the table's own (the model is right)
    model_mounts: tuple[Mount, ...] = ()
    model_platen_sensors: tuple = ()

    @property
    def controller_mounts(self) -> tuple[Mount, ...]:
        """The mounts the controllers and the chain compute with (the model's, §10.2)."""
        return self.model_mounts or self.mounts

    @property
    def controller_platen_sensors(self) -> tuple:
        """Where the controllers believe the platen sensors are (§10.2)."""
        return self.model_platen_sensors or self.platen_sensors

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
        """J (actuators × DOF) of the table as built: row i = ∂l_i/∂q at rest, so strokes
        l = J q (§2, §9.1). What the simulator plays; the controllers use
        :meth:`model_geometry_matrix`."""
        return self._geometry(self.mounts)

    def model_geometry_matrix(self) -> np.ndarray:
        """J of the controller's model of the mounts (§10.2): the table's own unless the plant
        file declares ``[[controller_model.actuators]]``."""
        return self._geometry(self.controller_mounts)

    def _geometry(self, mounts) -> np.ndarray:
        if self.kind == "triaxial":
            return np.array([spatial_row(m.unit3, m.position3) for m in mounts])
        rows = []
        for m in mounts:
            n, (rx, ry) = m.unit, m.position
            rows.append([n[0], n[1], -n[0] * ry + n[1] * rx][:len(self.dofs)])
        return np.array(rows)

    def readout_matrix(self) -> np.ndarray:
        """J⁺ (DOF × actuators): the DOF from the actuators' strokes, least squares (§2), with
        the controller's model of the mounts."""
        return np.linalg.pinv(self.model_geometry_matrix())

    def transformation_matrix(self) -> np.ndarray:
        """T = (J⁺)⁺ (actuators × DOF): DOF displacement commands to actuator commands (§2)."""
        return np.linalg.pinv(self.readout_matrix())

    def redundant_direction(self) -> np.ndarray:
        """Unit n (actuators,) with Jᵀ n = 0: the force combination that moves no DOF (§4).

        Zeros when the table is not over-actuated (as many actuators as DOF). From the
        controller's model of the mounts (its force balance computes with it).
        """
        j = self.model_geometry_matrix()
        if j.shape[0] == j.shape[1]:
            return np.zeros(j.shape[0])
        _, _, vt = np.linalg.svd(j.T)
        n = vt[-1]
        return n * np.sign(n[np.argmax(np.abs(n))])

    def shares(self) -> list[int]:
        """How many actuators push along each mount's line (they share its mass and friction),
        as the controller's model of the mounts has it."""
        units = [m.unit3 for m in self.controller_mounts]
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
