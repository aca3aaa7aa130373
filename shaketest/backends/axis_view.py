"""One axis of a multi-axis table as a one-channel :class:`~shaketest.backends.interface.Backend`.

The stages that drive one axis (``sine``, ``sweep``, ``beat``, ``play``) run on a multi-axis
table through this view, with the code they run on a single-axis table (docs/multiaxis.md
§11): a frame of one channel (m) is played on the chosen translation, every other DOF
commanded to zero; the response holds the chosen axis's displacement and acceleration under
the single-axis names (``displacement``, ``acceleration``) beside every channel the table
measures under its own name (``x.acceleration``, ``y.acceleration``, ``act.x.force``, …), so
the cross-axis motion (the coupling) is stored with the rest.

What it declares: the chosen DOF's limits, moving mass and friction (the table's own, per
DOF); beyond them :meth:`AxisView.check_frame` runs the table's check of every actuator's
command (stroke, velocity, acceleration, force) and of the held rotations, which a stage
runs on the whole drive before anything moves (:func:`~shaketest.backends.interface.
require_table_accepts`) and the table runs again on every frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError, LimitError
from .interface import Backend, BackendInfo, Response

#: the DOF a one-axis stage may drive: translations (a rotation has no g or mm to report)
TRANSLATIONS = ("x", "y", "z")
#: the driven axis's channels stored also under the single-axis names
QUANTITIES = ("displacement", "velocity", "acceleration")


def driven_axis(drive_channels: tuple[str, ...], axis: str | None, name: str) -> str:
    """The DOF to drive: ``axis``, or the table's first translation when None.

    Raises
    ------
    InputError
        ``axis`` is not a translation the table drives (the message lists those it does).
    """
    offered = [d for d in drive_channels if d in TRANSLATIONS]
    if axis is None:
        if not offered:
            raise InputError(f"{name} drives no translation ({', '.join(drive_channels)})")
        return offered[0]
    if axis not in offered:
        raise InputError(f"--axis {axis}: {name} drives the translations "
                         f"{', '.join(offered)}; choose one of them")
    return axis


def axis_info(inner: BackendInfo, axis: str) -> BackendInfo:
    """What the view on ``axis`` of the table ``inner`` declares (module docstring)."""
    k = inner.drive_channels.index(axis)
    aliases = {q: inner.channels[f"{axis}.{q}"] for q in QUANTITIES
               if f"{axis}.{q}" in inner.channels}
    if "specimen_acceleration" not in inner.channels \
            and f"specimen.{axis}.acceleration" in inner.channels:
        aliases["specimen_acceleration"] = inner.channels[f"specimen.{axis}.acceleration"]

    def per_dof(value):
        return value[k] if isinstance(value, tuple) else value

    return BackendInfo(
        name=f"{inner.name} axis {axis}", fs=inner.fs, channels={**aliases, **inner.channels},
        limits=inner.limits.channel(k), moving_mass=per_dof(inner.moving_mass),
        friction_force=per_dof(inner.friction_force),
        provenance={**inner.provenance, "axis": axis, "dofs": list(inner.drive_channels),
                    "dof_limits": {d: inner.limits.channel(i).stroke  # m, or rad
                                   for i, d in enumerate(inner.drive_channels)},
                    "axis_channels": {a: (f"specimen.{axis}.acceleration"
                                          if a == "specimen_acceleration" else f"{axis}.{a}")
                                      for a in aliases}},
        specimen=None, interlocks=inner.interlocks, acceleration_noise=inner.acceleration_noise,
        drive_channels=(axis,), specimen_limits=inner.specimen_limits)


def specimen_modes(params, axis: str):
    """The 2-DOF specimen of the multi-axis table ``params`` (MultiAxisParams) as seen from a
    drive along ``axis``: its modes along the principal axes φ₁ = (cos α, sin α), φ₂ =
    (−sin α, cos α) (docs/multiaxis.md §3), each reached by the axis's component along it,
    rigid vertically (:class:`~shaketest.safety.specimen.ModalSpecimen`); None without one."""
    import math

    from ..safety.specimen import ModalSpecimen, Specimen

    sp = getattr(params, "specimen", None)
    if sp is None:
        return None
    u = {"x": (1.0, 0.0), "y": (0.0, 1.0), "z": (0.0, 0.0)}[axis]
    c, s = math.cos(sp.angle), math.sin(sp.angle)
    shapes = ((c, s), (-s, c))
    return ModalSpecimen(tuple(Specimen(sp.mass, f, z) for f, z in
                               zip(sp.frequencies, sp.dampings, strict=True)),
                         tuple(u[0] * a + u[1] * b for a, b in shapes),
                         rigid=1.0 if axis == "z" else 0.0)


class AxisView(Backend):
    """Axis ``axis`` (None: the first translation) of the multi-channel ``table``.

    Parameters
    ----------
    table : Backend
        A table with several drive channels (:class:`~shaketest.backends.multiaxis_table.
        MultiAxisTable`), not yet opened.
    axis : str or None
        The translation to drive (``x``, ``y``, ``z``); the others are commanded to zero.
    """

    def __init__(self, table: Backend, axis: str | None = None):
        self.table = table
        inner = table.describe()
        self.axis = driven_axis(inner.drive_channels, axis, inner.name)
        self.index = inner.drive_channels.index(self.axis)
        self.n_drive = len(inner.drive_channels)
        self.info = axis_info(inner, self.axis)
        modes = specimen_modes(getattr(getattr(getattr(table, "table", None), "sim", None),
                                       "params", None), self.axis)
        if modes is not None:  # the simulator's 2-DOF specimen, judged before a test moves
            self.info = dataclasses.replace(
                self.info, specimen_modes=modes,
                provenance={**self.info.provenance, "specimen_modes": modes.as_dict()})
        self.aliases = dict(self.info.provenance["axis_channels"])
        self._open = False

    def describe(self) -> BackendInfo:
        return self.info

    def full_drive(self, drive: np.ndarray) -> np.ndarray:
        """(n,) drive of the axis as the table's (n × DOF) frame, every other DOF at zero."""
        drive = np.asarray(drive, dtype=float).reshape(-1)
        full = np.zeros((drive.size, self.n_drive))
        full[:, self.index] = drive
        return full

    def open(self) -> BackendInfo:
        self.table.open()
        self._open = True
        return self.info

    def check_frame(self, frame: np.ndarray) -> None:
        """The table's check of every actuator and held rotation for ``frame`` on this axis,
        joined to what was played (from rest before a session); LimitError naming the
        actuator and the limit, nothing moves."""
        if not self._open:  # a check before the session: the table from rest
            self.table.open()
        try:
            self.table.check_frame(self.full_drive(frame))
        except LimitError as exc:
            detail = str(exc).split("limits: ", 1)[-1]
            raise LimitError(f"driving {self.axis} of {self.table.info.name}, the table's "
                             f"actuators would exceed their limits: {detail}") from None
        finally:
            if not self._open:
                self.table.close()

    def play(self, drive: np.ndarray) -> Response:
        """Play one frame (n,) on the axis; the response holds the table's every channel and
        the axis's under the single-axis names."""
        response = self.table.play(self.full_drive(drive))
        channels = {alias: response.channels[name] for alias, name in self.aliases.items()}
        channels.update(response.channels)
        return Response(channels, response.fs, {n: self.info.channels[n] for n in channels})

    def ramp_down(self) -> None:
        self.table.ramp_down()

    def close(self) -> None:
        self._open = False
        self.table.close()


def require_table_accepts(backend: Backend, drive, what: str) -> None:
    """Refuse, before anything moves, a whole drive (Trace, m) the table's own checks refuse
    (every actuator of a multi-axis table, :meth:`AxisView.check_frame`); a table without
    checks of its own accepts it here and is judged by its declared limits."""
    try:
        backend.check_frame(np.asarray(drive.data))
    except LimitError as exc:
        raise LimitError(f"{what} refused: {exc}") from None
