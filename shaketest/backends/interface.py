"""The small interface every table sits behind: the simulator, a rig over TCP, file exchange.

A stage opens a session, plays drive frames (displacement command, m, at the backend's data
rate) and gets back the measured response of each frame; the state of the table carries over from
one frame to the next. ``ramp_down`` brings the table smoothly back to rest (used on abort).
Use :func:`play_drive` rather than calling ``play`` by hand: it checks the whole drive against
the limits first and keeps every frame already measured if something fails.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from ..errors import BackendError, InputError
from ..live import channel as live
from ..safety.interlocks import Interlocks, InterlockTrip
from ..safety.limits import Specimen, TableLimits, require_within_limits
from ..safety.specimen import ModalSpecimen, SpecimenLimits
from ..safety.storey_drift import StoreyModel
from ..signals.trace import Trace

#: Channels every backend measures (name -> SI units).
REQUIRED_CHANNELS = {"acceleration": "m/s^2", "displacement": "m"}


@dataclass(frozen=True)
class BackendInfo:
    """What a backend declares when a session opens.

    Parameters
    ----------
    name : str
        Human-readable identity, e.g. ``"sim:paper/backstepping"`` or ``"rig://lab:5020"``.
    fs : float
        Data rate of drive and response frames, Hz.
    channels : dict
        Measured channel name -> SI units. Always includes :data:`REQUIRED_CHANNELS`.
    limits : TableLimits
        The envelope any drive must stay within (per drive channel on a multi-axis table).
    moving_mass : float or tuple of float
        Mass the actuator moves (table + payload), kg: used to estimate the force of a drive;
        one per drive channel on a multi-axis table (kg·m² for an angle channel).
    friction_force : float or tuple of float
        Largest expected friction force, N (added to the force estimate); one per drive
        channel or the same for all.
    specimen : Specimen or None
        An SDOF specimen on the table (its mass is part of ``moving_mass``): the force estimate
        then follows its resonance (:func:`shaketest.safety.limits.actuator_force`).
    interlocks : Interlocks or None
        The detectors that watch the table while it plays (:mod:`shaketest.safety.interlocks`).
    acceleration_noise : float
        RMS noise of the acceleration sensor as measured at ``fs``, m/s² (0 if not declared):
        the floor that acceptance judges out-of-band error against.
    provenance : dict
        Everything needed to say where measurements came from (preset, controller, seed ...).
    drive_channels : tuple of str
        The drive channels the table takes, in the column order of a drive frame (one for a
        single-axis table).
    specimen_limits : SpecimenLimits or None
        What the specimen may take (:mod:`shaketest.safety.specimen`); None: the defaults.
    piston_area : float or None
        The actuator's piston area A_p as the lab knows it (its data sheet, what the controller
        computes with), m²; None: not declared (friction identify then needs ``--piston-area``).
    storeys : StoreyModel or None
        A yielding specimen's storeys and declared storey drift limit
        (:mod:`shaketest.safety.storey_drift`): drives are checked against the limit before
        they play; None: no yielding specimen.
    specimen_modes : ModalSpecimen or None
        A specimen of several modes seen along the one axis a stage drives (a multi-axis
        table's 2-DOF specimen, :class:`~shaketest.backends.axis_view.AxisView`): its limits
        are checked as an SDOF specimen's are (:attr:`specimen_model`); None: none.
    """

    name: str
    fs: float
    channels: dict
    limits: TableLimits
    moving_mass: float
    friction_force: float = 0.0
    provenance: dict = field(default_factory=dict)
    specimen: Specimen | None = None
    interlocks: Interlocks | None = None
    acceleration_noise: float = 0.0
    drive_channels: tuple[str, ...] = ("drive",)
    specimen_limits: SpecimenLimits | None = None
    piston_area: float | None = None
    storeys: StoreyModel | None = None
    specimen_modes: ModalSpecimen | None = None

    @property
    def specimen_model(self) -> Specimen | ModalSpecimen | None:
        """The specimen whose predicted response is judged against its limits: the SDOF
        ``specimen``, else ``specimen_modes``."""
        return self.specimen if self.specimen is not None else self.specimen_modes


@dataclass
class Response:
    """Measured channels over one or more frames, all at ``fs``."""

    channels: dict
    fs: float
    units: dict

    @property
    def npts(self) -> int:
        return len(next(iter(self.channels.values()))) if self.channels else 0

    def trace(self, name: str) -> Trace:
        return Trace(self.channels[name], self.fs, self.units[name], name)

    @property
    def acceleration(self) -> Trace:
        return self.trace("acceleration")

    @property
    def displacement(self) -> Trace:
        return self.trace("displacement")

    @staticmethod
    def consume(parts: list[Response]) -> Response:
        """:meth:`concatenate`, releasing each frame's copy of a channel as soon as it is
        joined, so a long pass holds its response once rather than twice; ``parts`` are left
        without channels."""
        if not parts:
            raise ValueError("no frames to concatenate")
        joined = {}
        for name in list(parts[0].channels):
            joined[name] = np.concatenate([p.channels[name] for p in parts])
            for p in parts:
                del p.channels[name]
        return Response(joined, parts[0].fs, dict(parts[0].units))

    @staticmethod
    def concatenate(parts: list[Response]) -> Response:
        if not parts:
            raise ValueError("no frames to concatenate")
        names = parts[0].channels.keys()
        return Response({n: np.concatenate([p.channels[n] for p in parts]) for n in names},
                        parts[0].fs, dict(parts[0].units))


class PlaybackInterrupted(BackendError):
    """Playback stopped early; ``partial`` holds every frame measured before it stopped."""

    def __init__(self, message: str, partial: Response | None, frames_done: int):
        super().__init__(message)
        self.partial = partial
        self.frames_done = frames_done


class Session:
    """``with table:`` opens a session, ramps the table down if the block raised, and closes.

    For any table with ``open``, ``ramp_down`` and ``close`` (:class:`Backend`, and the
    multi-axis simulator's session).
    """

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is not None:
                try:
                    self.ramp_down()
                except Exception:  # the exception that got us here is the one to report
                    pass
        finally:
            self.close()


class Backend(Session, ABC):
    """A shaking table, real or simulated, seen as a session of drive frames."""

    info: BackendInfo

    @abstractmethod
    def open(self) -> BackendInfo:
        """Start a session with the table at rest; return what the table declares."""

    @abstractmethod
    def play(self, drive: np.ndarray) -> Response:
        """Play one frame of displacement command (m, at ``info.fs``); return its response.

        ``drive`` is (n,) on a single-axis table and (n × channels) on one with several
        ``info.drive_channels``; :func:`play_frames` hands each backend the shape it takes
        (:func:`drive_frame`).
        """

    @abstractmethod
    def ramp_down(self) -> None:
        """Bring the table smoothly to rest from wherever it is (abort path)."""

    @abstractmethod
    def close(self) -> None:
        """End the session; safe to call twice."""

    def check_frame(self, frame: np.ndarray) -> None:
        """Raise :class:`~shaketest.errors.LimitError` if the table's own checks, beyond the
        declared limits, refuse ``frame`` (e.g. each actuator of a multi-axis table); nothing
        moves. The default has none; a rig runs it after the declared-limit check."""
        return None

    def response_model(self, f_hz: np.ndarray) -> np.ndarray | None:
        """Predicted table displacement per drive displacement (complex) at ``f_hz`` (Hz) from
        the backend's own linear model of the closed loop, or None when it has none (a rig):
        sine-type tests then assume a table that follows its drive (docs/safety.md)."""
        return None

    def settings_capability(self) -> dict | None:
        """The inner-loop settings the table takes (docs/rig-protocol.md §25):
        ``{"controllers": [names], "active": name, "id": text}``, or None (the default: its
        controller is set by other means, e.g. by the operator)."""
        return None

    def with_settings(self, settings) -> Backend:
        """A backend of the same table whose inner loop runs ``settings``
        (:class:`shaketest.plant.settings.ControllerSettings`), not yet opened.

        Raises
        ------
        InputError
            The table does not take them (the default), or refuses these: the message says
            why (an unknown controller or gain, a value out of range).
        """
        raise InputError("this table takes no inner-loop settings")

    def describe(self) -> BackendInfo:
        """What the table declares, without playing anything.

        The default opens and closes a session (a rig declares itself in its handshake);
        backends that know their table beforehand override it.
        """
        with self:
            return self.info



def play_drive(backend: Backend, drive: Trace, frame_samples: int | None = None,
               on_frame: Callable[[int, int, Response], None] | None = None,
               what: str = "drive") -> Response:
    """Check ``drive`` against the table's limits, then play it frame by frame.

    Parameters
    ----------
    backend : Backend
        An open session.
    drive : Trace
        Displacement command, m, at ``backend.info.fs``.
    frame_samples : int, optional
        Samples per frame (default: 5 s of data).
    on_frame : callable, optional
        Called as ``on_frame(index, n_frames, response)`` after each frame; an exception it
        raises stops playback (the table is ramped down, :func:`play_frames`).
    what : str
        What a refusal names: the stage and its level (``"beat 6 Hz at 0.2 g"``).

    Raises
    ------
    LimitError
        Before anything moves, if the drive would exceed a limit.
    PlaybackInterrupted
        If the backend fails or the user interrupts; carries the frames already measured.
    """
    info = backend.info
    if not np.isclose(drive.fs, info.fs):
        raise BackendError(f"drive is sampled at {drive.fs} Hz but {info.name} runs at "
                           f"{info.fs} Hz; resample the drive")
    _require_channels(drive.n_channels, info)
    require_within_limits(drive, info.limits, info.moving_mass, info.friction_force,
                          what=what, specimen=info.specimen)
    n = frame_samples or int(round(5.0 * info.fs))
    starts = range(0, drive.npts, n)
    return play_frames(backend, (drive.data[s:s + n] for s in starts), len(starts), on_frame)


def _require_channels(n_channels: int, info: BackendInfo) -> None:
    want = len(info.drive_channels)
    if n_channels != want:
        raise InputError(f"the drive has {n_channels} channel(s) but {info.name} takes {want} "
                         f"({', '.join(info.drive_channels)}); give one column per drive "
                         "channel")


def drive_frame(frame: np.ndarray, info: BackendInfo) -> np.ndarray:
    """``frame`` in the shape the backend takes: (n,) for one channel, else (n × channels).

    A 1-D frame for a single-channel table is passed on as it is; an (n × 1) column is
    flattened for it. A frame whose channels do not match ``info.drive_channels`` is refused.
    """
    frame = np.asarray(frame)
    n_channels = 1 if frame.ndim == 1 else frame.shape[1]
    _require_channels(n_channels, info)
    if frame.ndim == 2 and len(info.drive_channels) == 1:
        return frame[:, 0]
    return frame


def play_frames(backend: Backend, frames: Iterable[np.ndarray], n_frames: int,
                on_frame: Callable[[int, int, Response], None] | None = None,
                keep: bool = True) -> Response | None:
    """Play frames as they are produced (a stage may compute frame k+1 from frame k's response).

    ``frames`` is consumed lazily: the next frame is asked for only after ``on_frame`` has seen
    the previous response. Whoever produces the frames checks them against the limits (see
    :func:`play_drive`); an exception raised while producing a frame stops playback like a
    backend failure does: the table is ramped down and the frames measured so far are kept.

    With ``keep`` False the frames are not kept (``on_frame`` stores what it needs), None is
    returned and ``PlaybackInterrupted.partial`` holds only the frame cut short by a trip.

    Raises
    ------
    PlaybackInterrupted
        Carrying every frame measured before the failure or Ctrl-C (after an interlock trip,
        also the tripped frame up to the trip).
    """
    parts: list[Response] = []
    done = 0
    try:
        for i, frame in enumerate(frames):
            played = drive_frame(frame, backend.info)
            response = backend.play(played)
            done += 1
            live.frame(backend.info, i, n_frames, played, response)  # nothing unless --live
            if keep:
                parts.append(response)
            if on_frame is not None:
                on_frame(i, n_frames, response)
            del response
    except (Exception, KeyboardInterrupt) as exc:
        try:
            backend.ramp_down()
        except Exception:  # the original failure is the one to report
            pass
        if isinstance(exc, InputError) and done == 0:
            raise  # a drive the table cannot take, refused before anything moved
        if isinstance(exc, InterlockTrip) and exc.partial is not None:
            parts.append(exc.partial)  # the tripped frame, measured up to the trip
        partial = Response.concatenate(parts) if parts else None
        why = ("interrupted by user" if isinstance(exc, KeyboardInterrupt)
               else str(exc) or type(exc).__name__)  # MemoryError() says nothing itself
        live.stopped(why, exc.as_dict() if isinstance(exc, InterlockTrip) else None)
        raise PlaybackInterrupted(f"playback stopped after {done} of {n_frames} "
                                  f"frames: {why}", partial, done) from exc
    return Response.consume(parts) if keep else None  # nothing else holds the frames
