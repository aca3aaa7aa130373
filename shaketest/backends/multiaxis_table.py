"""The simulated multi-axis table as a :class:`~shaketest.backends.interface.Backend`, so that
the rig emulator can serve it (protocol 3, docs/rig-protocol.md "Multi-channel tables") and a
stage can play it like any table.

It wraps :class:`~shaketest.backends.multiaxis_backend.MultiAxisSimBackend`: frames are
(n × DOF) drives (m, and rad for yaw), responses a :class:`Response` of the channels in
:data:`SERVED`. What it declares (docs/multiaxis.md §2, §7):

- one drive channel per DOF (``x``, ``y``, ``yaw``), with per-DOF limits from
  :func:`~shaketest.backends.multiaxis_backend.dof_limits`;
- per-DOF moving mass: the translating mass (platen + specimen) on ``x`` and ``y``, the yaw
  inertia (kg·m²) on ``yaw``, so the force figure of the limit check is the DOF's force
  (torque, N·m, on yaw); per-DOF friction: the bearing's static friction on ``x`` and ``y``,
  none on ``yaw`` (the bearing acts at the platen's centre);
- no SDOF specimen (a 2-DOF specimen is not one): its resonance is not in the force estimate;
- the actuator preset's interlocks (each actuator is watched by them);
- in its provenance the DOF, actuators and transformation matrix, and under
  :data:`AXES_KEY` each actuator's limits, the translating mass and each DOF's declared
  acceleration noise: what the multi-axis chain needs beyond the protocol's fields
  (:func:`~shaketest.backends.dof_session.axes_info` reads them back).

Beyond the declared limits, :meth:`check_frame` runs the table's own check of every
actuator's command and of yaw, which a rig runs on every frame before it moves.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from ..defaults import CONTROLLER, MULTIAXIS_PLANT, SEED
from ..plant.multiaxis_model import ROTATIONS, MultiAxisParams
from ..safety.limits import TableLimits
from .codes import MAX_CHANNELS
from .interface import Backend, BackendInfo, Response
from .multiaxis_backend import MultiAxisSimBackend, dof_limits

#: actuator channels served for each actuator ``act.<name>.<quantity>``
ACTUATOR_QUANTITIES = ("displacement", "force", "voltage", "reference")
#: the provenance entry that declares what the multi-axis chain computes with beyond the
#: protocol's fields (each actuator's limits, the translating mass, each DOF's noise), so
#: that a client sees the table as the in-process chain does (:mod:`.dof_session`)
AXES_KEY = "multiaxis"
#: DOF channels served for each DOF ``<dof>.<quantity>``
DOF_QUANTITIES = ("displacement", "velocity", "acceleration")


def served_channels(names: tuple[str, ...], dofs: tuple[str, ...],
                    actuators: tuple[str, ...]) -> list[str]:
    """The simulator's channels a rig serves, in this order: each DOF's displacement,
    velocity and acceleration; the specimen's accelerations; the force fight; each actuator's
    stroke, force, valve voltage and reference: 14 on ``biaxial``, 26 on ``3dof``, two more
    with the specimen; within the protocol's 32: on ``triaxial`` (18 DOF channels, six
    actuators) each actuator's reference and voltage are left out, 30 (32 with the specimen).

    Then, each group only while it fits within the 32 (:func:`checking_channels`): the platen
    sensors' readings (``sensor.<name>``), the platen's true acceleration and true displacement
    per DOF (``true.<dof>.<quantity>``, the simulator's truth, for checking only): 18 on
    ``biaxial``, 32 on ``3dof`` (29 with its specimen), none on ``triaxial``."""
    wanted = [f"{d}.{q}" for d in dofs for q in DOF_QUANTITIES]
    wanted += [f"specimen.{d}.acceleration" for d in dofs]
    wanted += ["force_fight"]
    quantities = ACTUATOR_QUANTITIES
    while True:  # a triaxial table keeps each actuator's stroke and force within the 32
        served = [n for n in wanted + [f"act.{a}.{q}" for a in actuators for q in quantities]
                  if n in names]
        if len(served) <= MAX_CHANNELS or len(quantities) <= 2:
            break
        quantities = quantities[:-1]
    for group in checking_channels(names, dofs):
        if len(served) + len(group) > MAX_CHANNELS:
            break
        served += group
    return served


def checking_channels(names: tuple[str, ...], dofs: tuple[str, ...]) -> list[list[str]]:
    """The groups a rig serves after the table's own channels, if they fit: the platen
    sensors' readings, the true acceleration, the true displacement (each complete or not at
    all: the multi-axis chain reads the truth of every DOF or none)."""
    groups = [[n for n in names if n.startswith("sensor.")]]
    for quantity in ("acceleration", "displacement"):
        group = [f"true.{d}.{quantity}" for d in dofs]
        groups.append(group if all(n in names for n in group) else [])
    return [g for g in groups if g]


def table_info(table: MultiAxisSimBackend) -> BackendInfo:
    """What the served table declares (see module docstring)."""
    ma, p = table.info, table.sim.params
    limits = dof_limits(p)
    dofs = ma.dofs
    friction = p.friction.static if p.friction.enabled else 0.0
    mass = tuple(p.rotational_inertia(d) if d in ROTATIONS else p.total_mass for d in dofs)
    names = served_channels(tuple(ma.channels), dofs, ma.actuators)
    return BackendInfo(
        name=ma.name, fs=ma.fs, channels={n: ma.channels[n] for n in names},
        limits=TableLimits(*(tuple(getattr(limits[d], q) for d in dofs)
                             for q in ("stroke", "velocity", "acceleration", "force"))),
        moving_mass=mass,
        friction_force=tuple(0.0 if d in ROTATIONS or d == "z" else friction for d in dofs),
        provenance={**ma.provenance, "dofs": list(dofs), "actuators": list(ma.actuators),
                    "transformation": ma.transformation.tolist(),
                    AXES_KEY: {"actuator_limits": {a: asdict(c) for a, c in
                                                   ma.actuator_limits.items()},
                               "translating_mass": ma.moving_mass,
                               "acceleration_noise": list(ma.acceleration_noise)}},
        specimen=None, interlocks=table.sim.interlocks,
        acceleration_noise=p.actuator.sensors.acceleration_noise, drive_channels=dofs)


class MultiAxisTable(Backend):
    """The simulated ``biaxial``/``3dof`` table behind the :class:`Backend` interface.

    Parameters
    ----------
    plant : MultiAxisParams or str
        A multi-axis preset name/path or loaded parameters.
    controller : str
        Inner loop of every actuator.
    seed : int
        Seed of the sensor noise.
    """

    def __init__(self, plant: MultiAxisParams | str = MULTIAXIS_PLANT,
                 controller: str = CONTROLLER, seed: int = SEED):
        self.table = MultiAxisSimBackend(plant, controller, seed)
        self.info = table_info(self.table)

    def describe(self) -> BackendInfo:
        return self.info

    def open(self) -> BackendInfo:
        self.table.open()
        return self.info

    def check_frame(self, frame: np.ndarray) -> None:
        """Every actuator's command and yaw, joined to what was played (LimitError if not)."""
        self.table.check(np.atleast_2d(np.asarray(frame, dtype=float)))

    def play(self, drive: np.ndarray) -> Response:
        """Play one (n × DOF) frame; the response holds the channels of :attr:`info`."""
        result = self.table.play(drive)
        return Response({n: np.ascontiguousarray(result[n]) for n in self.info.channels},
                        self.info.fs, dict(self.info.channels))

    def ramp_down(self) -> None:
        self.table.ramp_down()

    def close(self) -> None:
        self.table.close()
