"""The simulator's platen sensors: readings from the true platen motion, and the DOF motion the
chain sees computed from them (docs/multiaxis.md §10).

The simulator plays the table as built (its mounts, its sensors where they really are); what it
reports as the DOF motion (``x.acceleration``, …) is the least-squares estimate from the
sensors with the controller's model of their positions, so a model that is wrong is seen as a
real table's measurement would show it. The true platen motion stays in the ``true.*`` channels,
for checking only.
"""

from __future__ import annotations

import numpy as np

from ..plant.platen_sensors import SensorReadout, readouts

#: the second stream of the simulator's seed: platen-sensor noise, apart from the actuators' own
#: (their sequence, and so every run without platen sensors, stays what it was)
SENSOR_STREAM = 1


class PlatenReadout:
    """The platen sensors of one simulated table.

    Parameters
    ----------
    params : MultiAxisParams
        With ``platen_sensors`` declared (the truth) and, optionally, the controller's model of
        them (``controller_platen_sensors``).
    seed : int
        The simulator's seed; the sensors' noise is drawn from its stream ``SENSOR_STREAM``.
    """

    def __init__(self, params, seed: int):
        self.dofs = params.dofs
        self.sensors = params.platen_sensors
        self.readouts: dict[str, SensorReadout] = readouts(
            params.platen_sensors, params.controller_platen_sensors, params.dofs)
        self.gravity = params.gravity
        self.seed = seed
        self.names = tuple(f"sensor.{s.name}" for s in self.sensors)
        self.units = tuple(s.units for s in self.sensors)
        self.reset()

    def reset(self) -> None:
        """Start the sensors' noise sequence again (a new session)."""
        self._rng = np.random.default_rng([self.seed, SENSOR_STREAM])

    def measure(self, q: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, dict]:
        """Readings (n × sensors, SI) and the DOF estimate per quantity (n × DOF).

        ``q``, ``qdd``: the true platen displacement and acceleration (n × DOF). An
        accelerometer on a tilted platen also reads gravity's component along its tilted axis,
        ``g (φ n_y − ϑ n_x)`` (Eq. 10.4); its reading at rest is zeroed.
        """
        n = len(q)
        readings = np.empty((n, len(self.sensors)))
        estimates = {}
        for quantity, ro in self.readouts.items():
            motion = qdd if quantity == "acceleration" else q
            s = motion @ ro.truth.T
            if quantity == "acceleration" and self.gravity and "roll" in self.dofs:
                s += self._tilt(q, ro)
            s += self._rng.standard_normal((n, len(ro.indices))) * ro.noise
            readings[:, list(ro.indices)] = s
            estimates[quantity] = s @ ro.estimate.T
        return readings, estimates

    def _tilt(self, q: np.ndarray, ro: SensorReadout) -> np.ndarray:
        roll, pitch = q[:, self.dofs.index("roll")], q[:, self.dofs.index("pitch")]
        axes = np.array([self.sensors[k].unit3 for k in ro.indices])
        return self.gravity * (np.outer(roll, axes[:, 1]) - np.outer(pitch, axes[:, 0]))

    def dof_noise(self) -> np.ndarray:
        """Each DOF's acceleration noise as estimated from the sensors (RMS, Eq. 10.3)."""
        return self.readouts["acceleration"].dof_noise()

    def description(self) -> list[dict]:
        """The sensors as declared (for an artifact): name, quantity, units, position (m),
        height (m), direction and elevation (deg), noise (RMS, SI)."""
        return [{**describe(s), "quantity": s.quantity, "units": s.units, "noise": s.noise}
                for s in self.sensors]


def describe(item) -> dict:
    """Where a mount or a sensor is: name, position and height (m), direction and elevation
    (deg)."""
    return {"name": item.name, "position": [float(v) for v in item.position],
            "height": float(item.height), "direction_deg": float(np.degrees(item.direction)),
            "elevation_deg": float(np.degrees(item.elevation))}
