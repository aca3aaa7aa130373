"""Any multi-axis :class:`~.interface.Backend` as the session the multi-axis chain plays.

The multi-axis chain (:mod:`shaketest.chain.earthquake`) opens its sessions through
:func:`~shaketest.backends.make_backend` and plays them through :func:`dof_session`: frames of
(n × DOF) drive in, a :class:`~.multiaxis_sim.MultiAxisResult` of named channels out, a
:class:`~.multiaxis_backend.MultiAxisInfo` declared (docs/multiaxis-chain.md §6).

- The simulated table (:class:`~.multiaxis_table.MultiAxisTable`) is played through its own
  session (:class:`~.multiaxis_backend.MultiAxisSimBackend`), which measures every channel of
  the simulator (the platen sensors' readings and the true platen motion as well as those a
  rig serves) and checks every actuator's command of a whole pass before it moves.
- Any other table with several drive channels (a rig over protocol 3) is wrapped by
  :class:`DofSession`: its declaration is read as a MultiAxisInfo (:func:`axes_info`), a whole
  pass is checked against the declared per-DOF limits before it moves (the rig checks every
  actuator itself, frame by frame, before it plays the frame), and each response becomes a
  MultiAxisResult of the served channels.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..plant.multiaxis_model import DOF_UNITS, ROTATIONS
from ..safety.interlocks import InterlockTrip
from ..safety.limits import require_within_limits
from ..signals.trace import Trace
from .interface import Backend, BackendInfo, Response, Session
from .multiaxis_backend import ChannelLimits, MultiAxisInfo
from .multiaxis_sim import MultiAxisResult
from .multiaxis_table import AXES_KEY, MultiAxisTable

#: the fix a refusal names
SERVE_IT = "serve a multi-axis table (`shaketest rig serve --plant biaxial`)"


def _per_channel(value, n: int) -> tuple[float, ...]:
    """A declared value (one for every channel, or one per channel) as one per channel."""
    return tuple(float(v) for v in np.broadcast_to(np.asarray(value, dtype=float), (n,)))


def axes_info(info: BackendInfo) -> MultiAxisInfo:
    """The multi-axis view of a table's declaration.

    The DOF are its drive channels; their units and limits as declared per channel; the
    actuators and the transformation matrix (actuator strokes per DOF) from its provenance,
    and from its provenance's :data:`~.multiaxis_table.AXES_KEY` entry each actuator's limits,
    the translating mass and each DOF's acceleration noise. A table that declares no such
    entry is taken with no actuator limits, the moving mass of its first translation and the
    declared acceleration noise on every DOF.

    Raises
    ------
    InputError
        The table has one drive channel, or does not declare its actuators and transformation.
    """
    dofs = tuple(info.drive_channels)
    prov = info.provenance or {}
    if len(dofs) < 2:
        raise InputError(f"{info.name} drives one axis ({dofs[0]}); a multi-axis plant needs a "
                         f"table of several drive channels: {SERVE_IT}")
    if "transformation" not in prov or "actuators" not in prov:
        raise InputError(f"{info.name} declares no actuators and transformation matrix in its "
                         f"provenance; the multi-axis chain needs them: {SERVE_IT}")
    n = len(dofs)
    lim = {q: _per_channel(getattr(info.limits, q), n)
           for q in ("stroke", "velocity", "acceleration", "force")}
    units = tuple(info.channels.get(f"{d}.displacement", DOF_UNITS.get(d, "m")) for d in dofs)
    extra = prov.get(AXES_KEY) or {}
    mass = _per_channel(info.moving_mass, n)
    translating = [mass[k] for k, d in enumerate(dofs) if d not in ROTATIONS]
    noise = extra.get("acceleration_noise") or _per_channel(info.acceleration_noise, n)
    return MultiAxisInfo(
        name=info.name, fs=float(info.fs), dofs=dofs, drive_units=units,
        actuators=tuple(prov["actuators"]), channels=dict(info.channels),
        dof_limits={d: ChannelLimits(units[k], *(lim[q][k] for q in lim))
                    for k, d in enumerate(dofs)},
        actuator_limits={a: ChannelLimits(**c)
                         for a, c in (extra.get("actuator_limits") or {}).items()},
        transformation=np.asarray(prov["transformation"], dtype=float),
        readout=np.asarray(prov.get("readout", np.eye(n)), dtype=float),
        provenance=dict(prov),
        moving_mass=float(extra.get("translating_mass",
                                    translating[0] if translating else mass[0])),
        acceleration_noise=tuple(float(v) for v in noise))


def as_result(response: Response) -> MultiAxisResult:
    """A response's channels as one (n × channels) MultiAxisResult, in the declared order."""
    names = tuple(response.channels)
    data = (np.column_stack([np.asarray(response.channels[n], dtype=float) for n in names])
            if names else np.zeros((0, 0)))
    return MultiAxisResult(data, names, tuple(response.units[n] for n in names), response.fs)


class DofSession(Session):
    """A multi-axis :class:`Backend` (a rig) as the chain's session of (n × DOF) frames.

    ``info`` is the table's declaration read by :func:`axes_info` (a rig declares itself in
    its handshake: before a session is open, reading ``info`` opens and closes one).
    """

    def __init__(self, backend: Backend):
        self.backend = backend
        self._info: MultiAxisInfo | None = None
        self._declared: BackendInfo | None = None

    @property
    def info(self) -> MultiAxisInfo:
        if self._info is None:
            self._adopt(self.backend.describe())
        return self._info

    def _adopt(self, declared: BackendInfo) -> None:
        self._declared, self._info = declared, axes_info(declared)

    def describe(self) -> MultiAxisInfo:
        return self.info

    def open(self) -> MultiAxisInfo:
        self._adopt(self.backend.open())
        return self._info

    def check(self, drive: np.ndarray) -> None:
        """Raise :class:`~shaketest.errors.LimitError` if ``drive`` (n × DOF, from rest) would
        exceed a declared per-DOF limit, or the table's own check refuses it; else nothing."""
        info, declared = self.info, self._declared
        trace = Trace(np.asarray(drive, dtype=float), info.fs, info.drive_units, "drive",
                      channel_names=info.dofs)
        require_within_limits(trace, declared.limits, declared.moving_mass,
                              declared.friction_force, what=f"{info.name}: drive")
        self.backend.check_frame(trace.data)

    def play(self, drive: np.ndarray) -> MultiAxisResult:
        """Play one (n × DOF) frame; its response as a MultiAxisResult. A trip's ``partial``
        (the tripped frame up to the trip) is turned into one too."""
        try:
            return as_result(self.backend.play(np.asarray(drive, dtype=float)))
        except InterlockTrip as trip:
            if isinstance(trip.partial, Response):
                trip.partial = as_result(trip.partial)
            raise

    def ramp_down(self) -> None:
        self.backend.ramp_down()

    def close(self) -> None:
        self.backend.close()


def dof_session(backend: Backend):
    """The session the multi-axis chain plays on ``backend`` (see the module docstring)."""
    if isinstance(backend, MultiAxisTable):
        return backend.table
    return DofSession(backend)
