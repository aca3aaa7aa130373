"""A session on a simulated multi-axis table: N-channel drives in, named responses out.

The multi-channel counterpart of :class:`~shaketest.backends.sim.SimBackend` for the
``biaxial``, ``3dof`` and ``triaxial`` presets (docs/multiaxis.md). It is not a
:class:`~shaketest.backends.interface.Backend` (whose frames are one channel): it declares
per-channel limits for every DOF and actuator, plays (n × DOF) drives frame by frame with the
state carried over, and refuses a frame whose actuator commands would exceed an actuator's
limits (each actuator's stroke command is checked by :func:`shaketest.limits.drive_exceedances`,
joined to what it played before; a vertical actuator's force budget is its rated force less the
dead weight it carries, docs/multiaxis.md §9.2) or whose roll, pitch or yaw would exceed its
limit.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..defaults import CONTROLLER, MULTIAXIS_PLANT, SEED, SIM_RAMP_DOWN_S
from ..errors import InputError, LimitError
from ..plant.multiaxis_model import DOF_UNITS, ROTATIONS, MultiAxisParams
from ..plant.spatial import static_equilibrium
from ..safety.limits import AT_REST, HELD_SAMPLES, TableLimits, drive_exceedances
from ..signals.trace import Trace
from .interface import Session
from .multiaxis_sim import MultiAxisResult, MultiAxisSim

RAMP_DOWN_SECONDS = SIM_RAMP_DOWN_S


@dataclass(frozen=True)
class ChannelLimits:
    """Envelope of one DOF or actuator: stroke, velocity, acceleration, force (SI; rad and
    N·m for yaw)."""

    units: str
    stroke: float
    velocity: float
    acceleration: float
    force: float


@dataclass(frozen=True)
class MultiAxisInfo:
    """What the multi-axis table declares (names, rate, units, limits, geometry)."""

    name: str
    fs: float
    dofs: tuple[str, ...]
    drive_units: tuple[str, ...]
    actuators: tuple[str, ...]
    channels: dict
    dof_limits: dict
    actuator_limits: dict
    transformation: np.ndarray
    readout: np.ndarray
    provenance: dict = field(default_factory=dict)
    #: the translating mass (platen + specimen), kg: what a translation's drive moves
    moving_mass: float = 0.0
    #: declared accelerometer noise of each DOF as read out, RMS at ``fs`` (m/s², rad/s²)
    acceleration_noise: tuple[float, ...] = ()


def dof_limits(params: MultiAxisParams) -> dict:
    """Per-DOF limits implied by the actuators' (docs/multiaxis.md §2).

    A translation is limited by the actuators on its line (stroke, velocity, acceleration as
    one actuator's; force the sum of their rated forces, less the dead weight on Z); a rotation
    (roll, pitch, yaw) by its own limit, the actuators' velocity and acceleration over the
    largest lever arm, and the torque they can give.
    """
    lim = params.actuator.limits
    j = np.abs(params.model_geometry_matrix())  # what the controller knows of the table
    out = {}
    for d, dof in enumerate(params.dofs):
        if dof in ROTATIONS:
            arm = float(j[:, d].max())
            out[dof] = ChannelLimits("rad", params.rotation_limit(dof), lim.velocity / arm,
                                     lim.acceleration / arm, float(j[:, d].sum()) * lim.force)
        else:
            weight = params.total_mass * params.gravity if dof == "z" else 0.0
            out[dof] = ChannelLimits(DOF_UNITS[dof], lim.stroke, lim.velocity, lim.acceleration,
                                     float(j[:, d].sum()) * lim.force - weight)
    return out


def dof_acceleration_noise(params: MultiAxisParams) -> np.ndarray:
    """Declared accelerometer noise of each DOF as read out (RMS at fs): σ ‖R_d‖ with R the
    readout matrix; on a table with platen sensors their least-squares estimate's
    (docs/multiaxis.md Eq. 10.3)."""
    if params.platen_sensors:
        from ..plant.platen_sensors import readouts

        ro = readouts(params.platen_sensors, params.controller_platen_sensors, params.dofs)
        return ro["acceleration"].dof_noise()[:len(params.dofs)]
    sigma = params.actuator.sensors.acceleration_noise
    return sigma * np.linalg.norm(params.readout_matrix(), axis=1)[:len(params.dofs)]


def actuator_force_budget(params: MultiAxisParams) -> np.ndarray:
    """Each actuator's force left for the motion, N: rated less its static load (§9.2)."""
    rated = params.actuator.limits.force
    if params.gravity == 0.0:
        return np.full(len(params.mounts), rated)
    return rated - np.abs(static_equilibrium(params).force)


def platen_provenance(params: MultiAxisParams, sim: MultiAxisSim) -> dict:
    """Where the platen sensors are and what the controllers' model says (docs/multiaxis.md
    §10): the sensors as declared (positions m, angles deg, noise SI) and the model's mounts
    and sensors; {} on a table that declares neither (its provenance stays as it was)."""
    out = {}
    if sim.platen is not None:
        out["platen_sensors"] = sim.platen.description()
    if params.model_mounts or params.model_platen_sensors:
        from .platen_readout import describe

        out["controller_model"] = {
            "actuators": [describe(m) for m in params.controller_mounts],
            "platen_sensors": [describe(s) for s in params.controller_platen_sensors]}
    return out


class MultiAxisSimBackend(Session):
    """Simulated ``biaxial``/``3dof``/``triaxial`` table as a session of N-channel frames.

    Parameters
    ----------
    plant : MultiAxisParams or str
        A multi-axis preset name/path or loaded parameters.
    controller : str
        Inner loop of every actuator: ``pid``, ``backstepping`` or ``tvc``.
    seed : int
        Seed of the sensor noise.
    """

    def __init__(self, plant: MultiAxisParams | str = MULTIAXIS_PLANT,
                 controller: str = CONTROLLER, seed: int = SEED):
        self.sim = MultiAxisSim(plant, controller, seed)
        p = self.sim.params
        lim = p.actuator.limits
        self.info = MultiAxisInfo(
            name=f"sim:{p.name}/{self.sim.controller}", fs=self.sim.fs, dofs=p.dofs,
            drive_units=tuple(DOF_UNITS[d] for d in p.dofs),
            actuators=tuple(m.name for m in p.mounts),
            channels=dict(zip(self.sim.names, self.sim.units, strict=True)),
            dof_limits=dof_limits(p),
            actuator_limits={m.name: ChannelLimits("m", lim.stroke, lim.velocity,
                                                   lim.acceleration, lim.force)
                             for m in p.mounts},
            transformation=self.sim.transformation, readout=self.sim.readout,
            provenance={"backend": "sim-multiaxis", "plant": p.name, "plant_source": p.source,
                        "actuator_plant": p.actuator.name, "controller": self.sim.controller,
                        "seed": seed, "control_rate_hz": p.actuator.timing.control_rate,
                        **self.sim.entry.provenance(), **platen_provenance(p, self.sim)},
            moving_mass=p.total_mass,
            acceleration_noise=tuple(float(v) for v in dof_acceleration_noise(p)))
        self._open = False

    def describe(self) -> MultiAxisInfo:
        return self.info

    def open(self) -> MultiAxisInfo:
        self.sim.reset()
        self._held = np.tile(AT_REST, (self.sim.n_act, 1))  # actuator commands played last
        self._last = np.zeros(len(self.info.dofs))
        self._open = True
        return self.info

    def check(self, drive: np.ndarray) -> None:
        """Raise :class:`LimitError` if ``drive`` (n × DOF) would exceed a limit; else nothing."""
        p = self.sim.params
        cmd = drive @ self.sim.transformation.T
        found = []
        budget = actuator_force_budget(p)
        for i, m in enumerate(p.mounts):
            share = p.actuator_plant(i)
            friction = share.friction.static if share.friction.enabled else 0.0
            limits = (share.limits if budget[i] == share.limits.force
                      else dataclasses.replace(share.limits, force=float(budget[i])))
            for e in drive_exceedances(Trace(cmd[:, i], self.info.fs, "m"), limits,
                                       share.payload.total_mass, friction, self._held[i]):
                found.append(f"actuator {m.name}: {e}")
        for dof in (d for d in p.dofs if d in ROTATIONS):
            angle = drive[:, p.dofs.index(dof)]
            angle_limits = TableLimits(p.rotation_limit(dof), math.inf, math.inf, math.inf)
            held = np.full(HELD_SAMPLES, self._last[p.dofs.index(dof)])
            for e in drive_exceedances(Trace(angle, self.info.fs, "rad"), angle_limits, 0.0,
                                       held=held):
                found.append(f"{dof} {e.peak:.4g} rad exceeds its limit {e.limit:.4g} rad at "
                             f"t = {e.time:.3f} s")
        if found:
            raise LimitError(f"{self.info.name}: drive refused, it would exceed the table's "
                             f"limits: " + "; ".join(found))

    def play(self, drive: np.ndarray) -> MultiAxisResult:
        """Limit-check and play one frame of DOF drive (n × DOF, m and rad, at ``info.fs``)."""
        if not self._open:
            self.open()
        drive = np.atleast_2d(np.asarray(drive, dtype=float))
        if drive.ndim != 2 or drive.shape[1] != len(self.info.dofs):
            raise InputError(f"{self.info.name}: a drive frame is n × {len(self.info.dofs)} "
                             f"({', '.join(self.info.dofs)}), got shape {drive.shape}")
        self.check(drive)
        return self._play(drive)

    def _play(self, drive: np.ndarray) -> MultiAxisResult:
        result = self.sim.run(drive)
        cmd = drive @ self.sim.transformation.T
        self._held = np.concatenate([self._held, cmd.T], axis=1)[:, -HELD_SAMPLES:]
        self._last = drive[-1].copy()
        return result

    def ramp_down(self) -> MultiAxisResult | None:
        """Cosine ramp of every DOF command from where it is to zero, then a short settle.

        The abort path: not limit-checked (it stops a table that may be moving, as
        :meth:`SimBackend.ramp_down` does).
        """
        if not self._open:
            return None
        n = int(RAMP_DOWN_SECONDS * self.info.fs)
        shape = 0.5 * (1 + np.cos(np.linspace(0, np.pi, n)))
        ramp = np.concatenate([np.outer(shape, self._last), np.zeros((n // 4, self._last.size))])
        return self._play(ramp)

    def close(self) -> None:
        self._open = False

