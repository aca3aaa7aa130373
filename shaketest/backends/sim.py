"""The simulated friction table behind the :class:`~shaketest.backends.interface.Backend` API."""

from __future__ import annotations

import math

import numpy as np

from .. import numbers
from ..control import law_file, registry
from ..defaults import CONTROLLER, PLANT, SEED, SIM_RAMP_DOWN_S
from ..errors import BackendError, InputError
from ..plant import hysteresis as H
from ..plant import kernel as K
from ..plant import shear_building
from ..plant.model import PlantParams
from ..plant.presets import load_preset
from ..safety.interlocks import (
    DETECTOR_UNITS,
    DETECTORS,
    NON_FINITE,
    STOREY_DRIFT,
    Interlocks,
    InterlockTrip,
)
from ..safety.limits import Specimen
from .interface import Backend, BackendInfo, Response
from .sim_noise import NoiseStream
from .sim_pack import command_filter, interlock_vector, plant_vector

#: recorded channel -> (kernel column, SI units)
CHANNELS = {
    "acceleration": (K.CH_ACC, "m/s^2"),
    "displacement": (K.CH_DISP, "m"),
    "velocity": (K.CH_VEL, "m/s"),
    "pressure": (K.CH_PRESSURE, "Pa"),
    "voltage": (K.CH_VOLTAGE, "V"),
    "friction": (K.CH_FRICTION, "N"),
    "bristle": (K.CH_Z, "m"),
    "reference": (K.CH_REF, "m"),
}
OBSERVER_CHANNELS = {"observer_z0": (K.CH_ZH0, "m"), "observer_z1": (K.CH_ZH1, "m")}
SPECIMEN_CHANNELS = {"specimen_acceleration": (K.CH_SPEC_ACC, "m/s^2")}
#: a hysteretic specimen's running first-mode frequency (computed from the secant channels)
FREQUENCY_CHANNEL = "specimen_frequency"


def storey_columns(n: int) -> int:
    """Kernel columns a specimen of ``n`` hysteretic storeys adds (``hysteresis.C_*``)."""
    return H.C_STRIDE * n + 1


def storey_channels(n: int) -> dict:
    """Channels of a specimen of ``n`` hysteretic storeys -> (kernel column or None, units):
    per storey drift, restoring force and secant stiffness, then the dissipated energy and
    the running frequency (docs/artifacts.md, "Specimen channels")."""
    out = {}
    for i in range(n):
        c = K.N_CHANNELS + H.C_STRIDE * i
        out[f"specimen_drift_{i + 1}"] = (c + H.C_DRIFT, "m")
        out[f"specimen_force_{i + 1}"] = (c + H.C_FORCE, "N")
        out[f"specimen_secant_stiffness_{i + 1}"] = (c + H.C_KSEC, "N/m")
    out["specimen_hysteretic_energy"] = (K.N_CHANNELS + H.C_STRIDE * n, "J")
    out[FREQUENCY_CHANNEL] = (None, "Hz")
    return out


RAMP_DOWN_SECONDS = SIM_RAMP_DOWN_S


def specimen_of(payload) -> Specimen | None:
    """The payload's SDOF specimen for the force estimate, or None for a rigid payload."""
    if payload.type != "sdof":
        return None
    return Specimen(payload.specimen_mass, payload.specimen_frequency, payload.specimen_damping)


class SimBackend(Backend):
    """The simulated table: servo-hydraulic plant + LuGre friction + an inner-loop controller.

    Parameters
    ----------
    plant : PlantParams or str
        A preset name/path or loaded parameters.
    controller : str
        A registered controller (:mod:`shaketest.control.registry`): ``pid``,
        ``backstepping``, ``tvc``, ..., or a law's ``.py`` file or installed entry point
        (:mod:`shaketest.control.law_file`).
    seed : int
        Seed of the sensor-noise generator (only used when the preset has noise).
    """

    def __init__(self, plant: PlantParams | str = PLANT, controller: str = CONTROLLER,
                 seed: int = SEED):
        entry = law_file.controller(controller)  # a law's file is loaded before the plant
        controller, code = entry.name, entry.code()  # file sets its [controllers.NAME] gains
        self.plant = load_preset(plant) if isinstance(plant, str) else plant
        self.controller = controller
        self.seed = numbers.seed(seed, "seed")
        t = self.plant.timing
        self.n_ctrl = int(round(t.control_rate / t.data_rate))
        self.dt = 1.0 / t.control_rate
        self._step, self._observers = code.step, code.observer_slots
        self._cp = code.parameter_vector(law_file.gains_of(self.plant, entry), self.plant)
        self._state_size = code.state_size
        self._pp = plant_vector(self.plant)
        self._ad, self._bd = command_filter(t.reference_filter, self.dt)
        self._channels = dict(CHANNELS)
        if entry.observers:
            self._channels.update(OBSERVER_CHANNELS)
        if self.plant.payload.type == "sdof":
            self._channels.update(SPECIMEN_CHANNELS)
        self._storeys = None
        self._carried: dict | None = None  # a specimen carried in (carry_specimen)
        if self.plant.hysteresis is not None:
            self._storeys = shear_building.storeys_of(self.plant)
            self._channels.update(storey_channels(self._storeys.count))
        self._noisy = any(v > 0 for v in (self.plant.sensors.displacement_noise,
                                           self.plant.sensors.velocity_noise,
                                           self.plant.sensors.pressure_noise,
                                           self.plant.sensors.acceleration_noise))
        self.info = BackendInfo(
            name=f"sim:{self.plant.name}/{controller}", fs=t.data_rate,
            channels={n: u for n, (_, u) in self._channels.items()},
            # the mass and specimen the lab declares (the controllers' model: the data sheet or
            # a commissioned TABLE.toml), never the truth the simulator plays; the friction
            # force stays the plant's: `lab` declares a model 20 % off, and its golden
            # artifacts record this value
            limits=self.plant.limits, moving_mass=self.plant.controller_mass,
            friction_force=self.plant.friction.static if self.plant.friction.enabled else 0.0,
            specimen=specimen_of(self.plant.controller_payload),
            interlocks=self.plant.interlock_thresholds,
            # the kernel samples the sensor once per data sample: white, same RMS at fs
            acceleration_noise=self.plant.sensors.acceleration_noise,
            specimen_limits=self.plant.specimen_limits,
            # the controller's model (the data sheet), not the truth the simulator plays
            piston_area=self.plant.controller_hydraulics.piston_area,
            storeys=shear_building.storey_model_of(self.plant),
            provenance={"backend": "sim", "plant": self.plant.name,
                        "plant_source": self.plant.source, "controller": controller,
                        "seed": seed, "control_rate_hz": t.control_rate,
                        "substeps": t.substeps, **entry.provenance()})
        self._open = False
        self.trip: InterlockTrip | None = None  # set by a trip, cleared by open()
        self._il = interlock_vector(self.interlocks, self.dt,
                                    shear_building.storey_drift_threshold(self.plant))
        self._il_off = self._il.copy()  # the fallback loop after a trip is not itself checked
        self._il_off[:K.N_DETECTORS] = self._il_off[K.IL_HF_SQUARED] = np.inf
        self._il_off[K.IL_DRIFT] = np.inf

    @property
    def interlocks(self) -> Interlocks:
        return self.info.interlocks

    def settings_capability(self) -> dict:
        """Every registered controller takes settings; the one running is active."""
        return {"controllers": list(registry.names()), "active": self.controller}

    def with_settings(self, settings) -> SimBackend:
        """The same table (truth, seed) with ``settings`` as its inner loop
        (:func:`shaketest.plant.settings.with_settings`: the plant file's own checks)."""
        from ..plant.settings import with_settings

        if settings.controller not in registry.names():
            raise InputError(f"settings: unknown controller '{settings.controller}' (this "
                             f"table runs {', '.join(registry.names())})")
        return SimBackend(with_settings(self.plant, settings), settings.controller, self.seed)

    def describe(self) -> BackendInfo:
        return self.info

    def response_model(self, f_hz: np.ndarray) -> np.ndarray:
        """Y/D of the friction-free closed loop of what the controllers know
        (:func:`shaketest.plant.table.knowledge_of`: the plant file's ``[controller_model]``,
        a commissioned table's twin, else the plant itself) through
        :func:`shaketest.plant.linear.closed_loop_frf`, with the controller's filters, valve
        lead, specimen and command filter; 1 at 0 Hz. Not the truth: a prediction."""
        from dataclasses import replace

        from ..plant.linear import closed_loop_frf
        from ..plant.table import knowledge_of

        f = np.asarray(f_hz, dtype=float)
        known = knowledge_of(self.plant)
        plant = replace(known, friction=replace(known.friction, enabled=False))
        pos = f > 0
        out = np.ones(f.shape, dtype=complex)
        out[pos] = closed_loop_frf(plant, self.controller, f[pos]) / -(2 * np.pi * f[pos]) ** 2
        return out

    def open(self) -> BackendInfo:
        n = 0 if self._storeys is None else self._storeys.count
        self._x = np.zeros(shear_building.state_size(n) if n else K.N_STATES)
        self._cs = np.zeros(max(self._state_size, 1))
        self._rf = np.zeros(4)
        self._loop = (np.zeros(K.N_LOOP) if self._storeys is None
                      else shear_building.initial_loop(K.N_LOOP, self.plant))
        if self._carried is not None:
            shear_building.place_specimen(self._carried, self._x, self._loop, K.N_LOOP)
        self._rng = np.random.default_rng(self.seed)
        self._noise = NoiseStream(self._rng)  # the next frame's drawn while this one is used
        self._ist = np.zeros(K.N_IST)
        self._ist[K.S_TRIP] = -1.0
        self.trip = None
        self._open = True
        return self.info

    def _run(self, cmd: np.ndarray, il: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Run the kernel over ``cmd``; the rows measured and how many (fewer on a trip)."""
        cmd = np.ascontiguousarray(cmd, dtype=float)
        n = cmd.size
        if self._noisy:
            noise = self._noise.take(n * self.n_ctrl)
        else:
            noise = np.zeros((0, 4))
        out = np.empty((n, K.N_CHANNELS + (0 if self._storeys is None else
                                           storey_columns(self._storeys.count))))
        done = K.run_frame(cmd, self.n_ctrl, self.plant.timing.substeps, self.dt, self._pp,
                           self._step, self._cp, self._x, self._cs, self._rf, self._ad,
                           self._bd, noise, self._loop, out, self._il if il is None else il,
                           self._ist, *self._observers)
        return out[:done], done

    def _response(self, out: np.ndarray) -> Response:
        channels = {n: out[:, col].copy() for n, (col, _) in self._channels.items()
                    if col is not None}
        if self._storeys is not None:  # the running frequency, from the storeys' secants
            n = self._storeys.count
            ksec = out[:, [K.N_CHANNELS + H.C_STRIDE * i + H.C_KSEC for i in range(n)]]
            channels[FREQUENCY_CHANNEL] = shear_building.first_mode_frequency(
                ksec, self._storeys.mass)
        return Response(channels, self.info.fs, dict(self.info.channels))

    def play(self, drive: np.ndarray) -> Response:
        """Play one frame; an interlock trip ramps the table down and raises InterlockTrip.

        Raises
        ------
        InterlockTrip
            With ``partial`` (the frame up to the trip) and ``ramp_down`` (the stop).
        BackendError
            If an interlock tripped earlier in this session (a new session resets it).
        """
        if not self._open:
            self.open()
        if self.trip is not None:
            raise BackendError(f"{self.trip}; open a new session to play again")
        out, done = self._run(drive)
        if done < np.size(drive):
            raise self._tripped(self._response(out))
        return self._response(out)

    def _tripped(self, partial: Response) -> InterlockTrip:
        """Build the trip from the kernel's detector state and bring the table to rest."""
        index = int(self._ist[K.S_TRIP])
        # the kernel's clock starts one data sample before the drive's sample 0 (the command
        # ramps from the held value to sample 0 over that first data interval)
        value, t = float(self._ist[K.S_VALUE]), float(self._ist[K.S_TIME]) - 1.0 / self.info.fs
        if index == K.D_NONFINITE:
            trip = InterlockTrip(NON_FINITE, value, math.inf, "", t)
        elif index == K.D_STOREY_DRIFT:
            trip = InterlockTrip(STOREY_DRIFT, value, float(self._il[K.IL_DRIFT]), "m", t,
                                 storey=int(self._ist[K.S_STOREY]),
                                 declared=self.plant.hysteresis.storey_drift_limit)
        else:
            name = DETECTORS[index]
            trip = InterlockTrip(name, value, float(self._il[index]), DETECTOR_UNITS[name], t)
        trip.partial = partial
        trip.ramp_down = self._safe_stop()
        self.trip = trip
        return trip

    def _safe_stop(self) -> Response | None:
        """Take the valve from the controller and bring the table to rest (sim_stop.py).

        A state that is no longer finite has nothing to ramp from: the simulated table is
        put back at rest and None is returned.
        """
        from . import sim_stop

        x, loop = self._x, self._loop
        if not np.all(np.isfinite(x)):
            x[:] = 0.0
            loop[:] = 0.0
            return None
        lead = sim_stop.filter_delay(self.plant.timing.reference_filter)
        traj = sim_stop.stop_trajectory(x[K.X_Y], x[K.X_V], self.plant.limits.acceleration,
                                        self.interlocks.ramp_down_seconds, self.info.fs, lead)
        self._rf[:] = [x[K.X_Y], x[K.X_V], 0.0, 0.0]
        loop[K.L_DPREV] = traj[0]
        running = self._step, self._cp, self._observers
        self._step, self._cp = sim_stop.fallback_step, sim_stop.fallback_gains(self.plant)
        self._observers = (-1, -1)
        try:
            out, _ = self._run(traj[1:], self._il_off)
        finally:
            self._step, self._cp, self._observers = running
        return self._response(out)

    def ramp_down(self) -> None:
        """Cosine ramp of the command from where it is to zero, then a short settle.

        After a trip the table is already at rest; a trip during the ramp stops it the same way.
        """
        if not self._open or self.trip is not None:
            return
        n = int(RAMP_DOWN_SECONDS * self.info.fs)
        start = self._loop[K.L_DPREV]
        ramp = start * 0.5 * (1 + np.cos(np.linspace(0, np.pi, n)))
        cmd = np.concatenate([ramp, np.zeros(n // 4)])
        out, done = self._run(cmd)
        if done < cmd.size:
            self._tripped(self._response(out))

    def interlock_peaks(self) -> dict:
        """Largest value each detector has seen this session (SI, :data:`DETECTOR_UNITS`)."""
        peaks = {name: float(self._ist[K.S_PEAK + i]) for i, name in enumerate(DETECTORS)}
        peaks[DETECTORS[K.D_HF]] = math.sqrt(peaks[DETECTORS[K.D_HF]])  # kept as mean square
        if self._storeys is not None:  # the largest |storey drift| of any storey, m
            peaks[STOREY_DRIFT] = float(self._ist[K.S_DRIFT_PEAK])
        return peaks

    def close(self) -> None:
        self._open = False

    def specimen_state(self) -> dict | None:
        """A yielding specimen as the session left it, brought to rest (docs/theory.md §8.6);
        None for any other specimen or before a session played."""
        if self._storeys is None or not hasattr(self, "_x") or not np.all(np.isfinite(self._x)):
            return None
        return shear_building.specimen_at_rest(self._x, self._loop, K.N_LOOP, self._pp)

    def carry_specimen(self, state: dict | None) -> None:
        """The next session starts with the specimen ``state`` (:meth:`specimen_state`) instead
        of a new one (None: a new one)."""
        self._carried = state if self._storeys is not None else None

    @property
    def at_rest(self) -> bool:
        """True when the table is still (|v| < 1 mm/s) and its command is zero."""
        return bool(abs(self._x[K.X_V]) < 1e-3 and self._loop[K.L_DPREV] == 0.0)
