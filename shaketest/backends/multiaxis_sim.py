"""The multi-axis simulator: a DOF drive in, named (n × channels) measurements out.

Wraps the compiled kernel (``plant/multiaxis_kernel.py``; ``plant/spatial_kernel.py`` for a
``triaxial`` table, packed by :mod:`.multiaxis_spatial`) for the presets of
``plant/multiaxis_model.py``: packs the parameters, keeps the state across calls (frames), maps
the DOF drive to the actuators with the transformation matrix and the actuators' measurements
back to the DOF with the readout matrix (docs/multiaxis.md §2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import numbers
from ..control import law_file
from ..control import planar_backstepping as planar
from ..defaults import CONTROLLER, MULTIAXIS_PLANT, SEED
from ..errors import BackendError, InputError
from ..plant import kernel as K
from ..plant import multiaxis_kernel as MK
from ..plant import spatial_kernel as SK
from ..plant.multiaxis_model import DOF_UNITS, MultiAxisParams
from ..plant.multiaxis_preset import load_multiaxis
from ..safety.interlocks import DETECTOR_UNITS, DETECTORS, NON_FINITE, InterlockTrip
from . import multiaxis_spatial as spatial
from . import sim_stop
from .platen_readout import PlatenReadout
from .sim_pack import command_filter, interlock_vector, plant_vector

#: per-actuator channel -> (kernel column offset, SI units)
ACTUATOR_CHANNELS = {"displacement": (MK.A_DISP, "m"), "velocity": (MK.A_VEL, "m/s"),
                     "pressure": (MK.A_PRESSURE, "Pa"), "voltage": (MK.A_VOLTAGE, "V"),
                     "acceleration": (MK.A_ACC, "m/s^2"), "reference": (MK.A_REF, "m"),
                     "force": (MK.A_FORCE, "N")}
OBSERVER_CHANNELS = {"observer_z0": (MK.A_ZH0, "m"), "observer_z1": (MK.A_ZH1, "m")}


def platen_channels(kern) -> dict:
    """The bearing's channels in a kernel's layout (``MK`` or ``SK``)."""
    return {"friction.x": (kern.C_FRICTION, "N"), "friction.y": (kern.C_FRICTION + 1, "N"),
            "bristle.x": (kern.C_Z, "m"), "bristle.y": (kern.C_Z + 1, "m")}


def specimen_channels(kern) -> dict:
    """The specimen's channels in a kernel's layout."""
    return {"specimen.x.displacement": (kern.C_SPEC, "m"),
            "specimen.y.displacement": (kern.C_SPEC + 1, "m"),
            "specimen.x.velocity": (kern.C_SPEC_V, "m/s"),
            "specimen.y.velocity": (kern.C_SPEC_V + 1, "m/s"),
            "specimen.x.acceleration": (kern.C_SPEC_ACC, "m/s^2"),
            "specimen.y.acceleration": (kern.C_SPEC_ACC + 1, "m/s^2")}


def balance_channels(kern) -> dict:
    """The force fight's channels in a kernel's layout."""
    return {"force_fight": (kern.C_FIGHT, "N"), "force_balance": (kern.C_BALANCE, "m")}


PLATEN_CHANNELS = platen_channels(MK)
SPECIMEN_CHANNELS = specimen_channels(MK)
BALANCE_CHANNELS = balance_channels(MK)
DOF_QUANTITIES = (("displacement", ""), ("velocity", "/s"), ("acceleration", "/s^2"))


@dataclass
class MultiAxisResult:
    """Measurements at ``fs``: ``data`` (n × channels) with ``names`` and SI ``units``."""

    data: np.ndarray
    names: tuple[str, ...]
    units: tuple[str, ...]
    fs: float

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no channel '{name}' (channels: {', '.join(self.names)})") from None

    def unit(self, name: str) -> str:
        return self.units[self.names.index(name)]


class MultiAxisTrip(InterlockTrip):
    """An actuator's interlock tripped (or the state diverged): the run stopped there and every
    actuator was ramped to rest (``partial``, ``ramp_down``: :class:`MultiAxisResult`).

    ``actuator`` names the actuator whose detector tripped (None for a non-finite state);
    ``time`` is from the start of the session (the last :meth:`MultiAxisSim.reset`).
    """

    def __init__(self, actuator: str | None, detector: str, value: float, limit: float,
                 units: str, time: float):
        super().__init__(detector, value, limit, units, time)
        if actuator is not None:
            self.args = (f"actuator {actuator}: {self.args[0]}",)
        self.actuator = actuator


class MultiAxisSim:
    """Closed-loop simulation of a ``biaxial``, ``3dof`` or ``triaxial`` table (docs/multiaxis.md).

    Parameters
    ----------
    params : MultiAxisParams or str
        A multi-axis preset name/path or loaded parameters.
    controller : str
        A registered controller (:mod:`shaketest.control.registry`: ``pid``, ``backstepping``,
        ``tvc``, ..., or a law's ``.py`` file or entry point, :mod:`shaketest.control.law_file`):
        the inner loop of every actuator (each with its own states).
    seed : int
        Seed of the sensor-noise generator (only used when the actuator preset has noise).
    """

    def __init__(self, params: MultiAxisParams | str = MULTIAXIS_PLANT,
                 controller: str = CONTROLLER, seed: int = SEED):
        entry = law_file.controller(controller)  # a law's file is loaded before the plant
        controller, code = entry.name, entry.code()
        self.entry = entry
        self.params = load_multiaxis(params) if isinstance(params, str) else params
        self.controller, self.seed = controller, numbers.seed(seed, "seed")
        p = self.params
        self._spatial = p.kind == "triaxial"
        self._kern = SK if self._spatial else MK
        t = p.actuator.timing
        self.dt = 1.0 / t.control_rate
        self.fs = t.data_rate
        self.n_act = len(p.mounts)
        self.transformation = p.transformation_matrix()
        self.readout = p.readout_matrix()
        self._step, self._observers = code.step, code.observer_slots
        self._has_observers = bool(entry.observers)
        self._cp = np.array([code.parameter_vector(law_file.gains_of(p.actuator, entry),
                                                   p.actuator_plant(i))
                             for i in range(self.n_act)])
        self._state_size = max(code.state_size, 1)
        self._vt_slot = -1
        variant = planar.planar_variant(code.step)  # friction model of the planar bearing (§5)
        if variant is not None:
            self._step, self._state_size, self._vt_slot = variant
        self._pp = self._plant_vector()
        if self._spatial:
            self._mp = spatial.spatial_mechanics(p, self._vt_slot)
            self._ga = spatial.spatial_geometry(p, self.readout)
        else:
            self._mp = self._mechanics()
            self._ga = self._geometry()
        self._ad, self._bd = command_filter(t.reference_filter, self.dt)
        s = p.actuator.sensors
        self._noisy = any(v > 0 for v in (s.displacement_noise, s.velocity_noise,
                                           s.pressure_noise, s.acceleration_noise))
        self.platen = PlatenReadout(p, self.seed) if p.platen_sensors else None
        self.names, self.units, self._columns = self._channel_table()
        self.interlocks = p.actuator.interlock_thresholds  # every actuator's detectors
        self._il = interlock_vector(self.interlocks, self.dt)
        self._il_off = self._il.copy()  # the ramp-down after a trip is not itself checked
        self._il_off[:K.N_DETECTORS] = self._il_off[K.IL_HF_SQUARED] = np.inf
        self._fallback = np.array([sim_stop.fallback_gains(p.actuator_plant(i))
                                   for i in range(self.n_act)])
        self.reset()

    # -- packing ---------------------------------------------------------------------------------
    def _plant_vector(self) -> np.ndarray:
        """The actuator's ``kernel.P_*`` vector, friction entries = the planar bearing's."""
        pp = plant_vector(self.params.actuator)
        f = self.params.friction
        pp[K.P_FRICTION] = 1.0 if f.enabled else 0.0
        pp[K.P_S0], pp[K.P_S1], pp[K.P_S2] = f.sigma0, f.sigma1, f.sigma2
        pp[K.P_FC], pp[K.P_FS], pp[K.P_VS] = f.coulomb, f.static, f.stribeck_velocity
        return pp

    def _mechanics(self) -> np.ndarray:
        p = self.params
        mp = np.zeros(MK.N_MECH)
        mp[MK.M_INV_MASS] = 1.0 / p.platen_mass
        mp[MK.M_INV_YAW] = 1.0 / p.yaw_inertia if p.kind == "3dof" else 0.0
        mp[MK.M_INV_MS] = 1.0
        if p.specimen is not None:
            k, c = p.specimen.stiffness(), p.specimen.damping()
            mp[MK.M_SPEC], mp[MK.M_INV_MS] = 1.0, 1.0 / p.specimen.mass
            mp[MK.M_KXX], mp[MK.M_KXY], mp[MK.M_KYY] = k[0, 0], k[0, 1], k[1, 1]
            mp[MK.M_CXX], mp[MK.M_CXY], mp[MK.M_CYY] = c[0, 0], c[0, 1], c[1, 1]
            mp[MK.M_RSX], mp[MK.M_RSY] = p.specimen.position
        mp[MK.M_INV_L] = 1.0 / p.swivel_length if p.swivel_length > 0 else 0.0
        mp[MK.M_BALANCE] = p.force_balance_gain
        mp[MK.M_VT_SLOT] = self._vt_slot
        return mp

    def _geometry(self) -> np.ndarray:
        ga = np.zeros((self.n_act, MK.N_GEOM))
        null = self.params.redundant_direction()
        for i, m in enumerate(self.params.mounts):
            n = m.unit
            ga[i, [MK.G_NX, MK.G_NY, MK.G_TX, MK.G_TY]] = n[0], n[1], -n[1], n[0]
            ga[i, [MK.G_RX, MK.G_RY]] = m.position
            ga[i, MK.G_GAIN] = m.sensor_gain
            ga[i, MK.G_NULL] = null[i]
            ga[i, [MK.G_RDX, MK.G_RDY]] = self.readout[0, i], self.readout[1, i]
        return ga

    def _channel_table(self):
        p, kern = self.params, self._kern
        n_q = SK.N_Q if self._spatial else 3
        table = {}
        for d, dof in enumerate(p.dofs):  # platen, true (not measured) motion
            for q, (quantity, per) in enumerate(DOF_QUANTITIES):
                table[f"true.{dof}.{quantity}"] = (kern.C_Q + n_q * q + d, DOF_UNITS[dof] + per)
        table.update(platen_channels(kern))
        if p.specimen is not None:
            table.update(specimen_channels(kern))
        if p.force_balance_gain > 0 or self.n_act > len(p.dofs):
            table.update(balance_channels(kern))
        per_act = dict(ACTUATOR_CHANNELS)
        if self._has_observers:
            per_act.update(OBSERVER_CHANNELS)
        for i, m in enumerate(p.mounts):
            for quantity, (offset, unit) in per_act.items():
                table[f"act.{m.name}.{quantity}"] = (kern.C_ACT + MK.A_STRIDE * i + offset, unit)
        dof_names = [f"{dof}.{q}" for q, _ in DOF_QUANTITIES for dof in p.dofs]
        dof_units = [DOF_UNITS[dof] + per for _, per in DOF_QUANTITIES for dof in p.dofs]
        names = (*dof_names, *table)
        units = (*dof_units, *(u for _, u in table.values()))
        if self.platen is not None:  # each platen sensor's raw reading (§10)
            names, units = (*names, *self.platen.names), (*units, *self.platen.units)
        return names, units, np.array([c for c, _ in table.values()], dtype=int)

    # -- running ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Put the table at rest in its centre, every controller and filter state zeroed (a
        triaxial table at rest on its static load, docs/multiaxis.md §9.2)."""
        n = self.n_act
        self._x = (spatial.equilibrium_state(self.params, self._ga) if self._spatial
                   else np.zeros(MK.n_states(n)))
        self._cs = np.zeros((n, self._state_size))
        self._rf = np.zeros((n, 4))
        self._loop = np.zeros((n, K.N_LOOP))
        self._balance = np.zeros(1)
        self._rng = np.random.default_rng(self.seed)
        self._ist = np.zeros((n, K.N_IST))
        self._ist[:, K.S_TRIP] = -1.0
        if self.platen is not None:
            self.platen.reset()
        self.trip: MultiAxisTrip | None = None  # set by a trip, cleared by reset()

    def _n_ctrl(self, fs: float) -> int:
        ratio = self.params.actuator.timing.control_rate / fs
        if not (fs > 0 and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9):
            raise InputError(f"sample rate {fs:g} Hz must divide the control rate "
                             f"{1 / self.dt:g} Hz")
        return int(round(ratio))

    def run_actuators(self, cmd: np.ndarray, fs: float | None = None) -> MultiAxisResult:
        """Play actuator stroke commands ``cmd`` (n × actuators, m) sampled at ``fs`` Hz.

        Raises
        ------
        MultiAxisTrip
            An actuator's interlock tripped: the run stopped and the table was ramped to rest.
        BackendError
            If an interlock tripped earlier (:meth:`reset` starts a new session).
        """
        if self.trip is not None:
            raise BackendError(f"{self.trip}; reset the simulator to play again")
        fs = self.fs if fs is None else float(fs)
        cmd = np.ascontiguousarray(np.atleast_2d(np.asarray(cmd, dtype=float)))
        if cmd.ndim != 2 or cmd.shape[1] != self.n_act or not np.all(np.isfinite(cmd)):
            raise InputError(f"actuator command must be finite (n × {self.n_act}), "
                             f"got shape {cmd.shape}")
        out, done = self._kernel(cmd, fs, self._il)
        if done < cmd.shape[0]:
            raise self._tripped(self._result(out[:done], fs), fs)
        return self._result(out, fs)

    def _kernel(self, cmd: np.ndarray, fs: float, il: np.ndarray) -> tuple[np.ndarray, int]:
        n_ctrl = self._n_ctrl(fs)
        n = cmd.shape[0]
        noise = (self._rng.standard_normal((n * n_ctrl, self.n_act, 4)) if self._noisy
                 else np.zeros((0, self.n_act, 4)))
        out = np.empty((n, self._kern.n_columns(self.n_act)))
        done = self._kern.run_frame(cmd, n_ctrl, self.params.actuator.timing.substeps, self.dt,
                            self._pp, self._mp, self._ga, self._step, self._cp, self._x,
                            self._cs, self._rf, self._ad, self._bd, noise, self._loop,
                            self._balance, out, il, self._ist, *self._observers)
        return out, done

    def _tripped(self, partial: MultiAxisResult, fs: float) -> MultiAxisTrip:
        """Build the trip from the detector states and bring every actuator to rest."""
        tripped = np.flatnonzero(self._ist[:, K.S_TRIP] >= 0)
        i = int(tripped[0])
        index = int(self._ist[i, K.S_TRIP])
        # the kernel's clock starts one data sample before the drive's sample 0
        value, t = float(self._ist[i, K.S_VALUE]), float(self._ist[i, K.S_TIME]) - 1.0 / fs
        if index == K.D_NONFINITE:
            trip = MultiAxisTrip(None, NON_FINITE, value, np.inf, "", t)
        else:
            name = DETECTORS[index]
            trip = MultiAxisTrip(self.params.mounts[i].name, name, value, float(self._il[index]),
                                 DETECTOR_UNITS[name], t)
        trip.partial = partial
        trip.ramp_down = self._safe_stop(fs)
        self.trip = trip
        return trip

    def _safe_stop(self, fs: float) -> MultiAxisResult | None:
        """Every actuator on the fallback loop from where it is to rest (as ``sim_stop``).

        A state that is no longer finite has nothing to ramp from: it is put back at rest and
        None is returned.
        """
        if not np.all(np.isfinite(self._x)):
            self._x[:] = (spatial.equilibrium_state(self.params, self._ga) if self._spatial
                          else 0.0)
            self._loop[:] = 0.0
            return None
        lead = sim_stop.filter_delay(self.params.actuator.timing.reference_filter)
        trajectories = []
        inv_l = 0.0 if self._spatial else self._mp[MK.M_INV_L]
        qd = self._x[MK.X_QD:MK.X_QD + 3]
        for i in range(self.n_act):
            if self._spatial:
                ell, v = spatial.stroke_and_rate(self._x, self._ga, i)
            else:
                ell, j0, j1, j2, _ = MK.line(self._x, self._ga, i, inv_l)
                v = j0 * qd[0] + j1 * qd[1] + j2 * qd[2]
            traj = sim_stop.stop_trajectory(ell, v, self.params.actuator.limits.acceleration,
                                            self.interlocks.ramp_down_seconds, fs, lead)
            self._rf[i] = [ell, v, 0.0, 0.0]
            self._loop[i, K.L_DPREV] = traj[0]
            trajectories.append(traj[1:])
        self._balance[:] = 0.0
        balance, slot = (None, SK.M_VT_SLOT) if self._spatial else (MK.M_BALANCE, MK.M_VT_SLOT)
        running = (self._step, self._cp, self._observers, self._mp.copy())
        self._step, self._cp, self._observers = sim_stop.fallback_step, self._fallback, (-1, -1)
        if balance is not None:
            self._mp[balance] = 0.0
        self._mp[slot] = -1.0
        try:
            out, _ = self._kernel(np.ascontiguousarray(np.column_stack(trajectories)), fs,
                                  self._il_off)
        finally:
            self._step, self._cp, self._observers, mp = running
            self._mp[:] = mp
        return self._result(out, fs)

    def run(self, drive_dof: np.ndarray, fs: float | None = None) -> MultiAxisResult:
        """Play a DOF drive (n × DOF: x, y [m], yaw [rad]) at ``fs`` Hz (default: data rate).

        The actuators are commanded ``T q*`` (the transformation matrix, docs/multiaxis.md §2);
        state carries over between calls (:meth:`reset` starts again at rest).
        """
        drive = np.atleast_2d(np.asarray(drive_dof, dtype=float))
        if drive.ndim != 2 or drive.shape[1] != len(self.params.dofs):
            raise InputError(f"DOF drive must be n × {len(self.params.dofs)} "
                             f"({', '.join(self.params.dofs)}), got shape {drive.shape}")
        return self.run_actuators(drive @ self.transformation.T, fs)

    def _result(self, out: np.ndarray, fs: float) -> MultiAxisResult:
        act = out[:, self._kern.C_ACT:].reshape(len(out), self.n_act, MK.A_STRIDE)
        # the DOF as a controller reads them: the readout matrix on the measured strokes
        dof = [act[:, :, col] @ self.readout.T for col in (MK.A_DISP, MK.A_VEL, MK.A_ACC)]
        if self.platen is None:
            return MultiAxisResult(np.column_stack([*dof, out[:, self._columns]]), self.names,
                                   self.units, fs)
        # with platen sensors the DOF displacement (when transducers are declared) and
        # acceleration are the sensors' least-squares estimate (docs/multiaxis.md §10)
        n_q, k = (SK.N_Q if self._spatial else 3), len(self.params.dofs)
        q = out[:, self._kern.C_Q:self._kern.C_Q + k]
        qdd = out[:, self._kern.C_Q + 2 * n_q:self._kern.C_Q + 2 * n_q + k]
        readings, estimates = self.platen.measure(q, qdd)
        dof[0] = estimates.get("displacement", dof[0])
        dof[2] = estimates["acceleration"]
        data = np.column_stack([*dof, out[:, self._columns], readings])
        return MultiAxisResult(data, self.names, self.units, fs)
