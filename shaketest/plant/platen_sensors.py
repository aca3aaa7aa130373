"""Platen sensors: accelerometers and displacement transducers fixed to a multi-axis platen, and
the least-squares DOF motion computed from them (docs/multiaxis.md §10).

A sensor measures the platen's motion at its position ``r`` along its axis ``n``: for a small
rigid-body motion ``q`` the point moves by ``d + ω × r``, so the reading is
``s = n·(d + ω × r) = (n, r × n)·q`` (the row of an actuator's geometry matrix, §9.1, Eq. 10.1).
The DOF are the least-squares solution over the sensors of one quantity, ``q̂ = S⁺ s``
(Eq. 10.2), with ``S`` built from the positions and axes the controller's model believes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spatial import SPATIAL_DOFS, spatial_row, unit3

#: what a platen sensor measures -> its SI units
QUANTITIES = {"acceleration": "m/s^2", "displacement": "m"}


@dataclass(frozen=True)
class PlatenSensor:
    """One sensor on the platen (``[[platen_sensors]]`` of a multi-axis plant file)."""

    name: str
    quantity: str                    # "acceleration" or "displacement"
    direction: float                 # rad from the X axis, in the horizontal plane
    position: tuple[float, float]    # m, from the platen's centre (of mass, on triaxial)
    noise: float                     # RMS, white at the data rate (m/s² or m)
    elevation: float = 0.0           # rad above the horizontal (π/2: measures along +Z)
    height: float = 0.0              # m, above the centre of mass (triaxial)

    @property
    def units(self) -> str:
        return QUANTITIES[self.quantity]

    @property
    def unit3(self) -> np.ndarray:
        """The sensor's axis as a 3-D unit vector (cos 90° snapped to an exact 0)."""
        return unit3(self.direction, self.elevation)

    @property
    def position3(self) -> np.ndarray:
        return np.array([self.position[0], self.position[1], self.height])


def sensor_row(sensor, dofs: tuple[str, ...]) -> np.ndarray:
    """``(n, r × n)`` restricted to a table's DOF: ∂s/∂q of one sensor (Eq. 10.1).

    On a planar table (x, y[, yaw]) with the sensor in the plane this is
    ``(n_x, n_y, r_x n_y − r_y n_x)``, the actuator row of docs/multiaxis.md §2.
    """
    full = spatial_row(sensor.unit3, sensor.position3)
    return np.array([full[SPATIAL_DOFS.index(d)] for d in dofs])


def sensor_matrix(sensors, dofs: tuple[str, ...]) -> np.ndarray:
    """S (sensors × DOF): the readings of a rigid-body motion, ``s = S q``."""
    return np.array([sensor_row(s, dofs) for s in sensors]).reshape(len(sensors), len(dofs))


@dataclass(frozen=True)
class SensorReadout:
    """How the DOF of one quantity are computed from its sensors (Eq. 10.2).

    ``indices`` are the sensors' places in the plant file's list; ``truth`` the matrix of their
    real positions and axes (the simulator's); ``estimate`` ``S_model⁺`` (DOF × sensors).
    """

    quantity: str
    indices: tuple[int, ...]
    truth: np.ndarray
    estimate: np.ndarray
    noise: np.ndarray

    def dof_noise(self) -> np.ndarray:
        """The RMS noise of each estimated DOF, ``sqrt(diag(S⁺ Σ S⁺ᵀ))`` (Eq. 10.3)."""
        return np.sqrt(np.einsum("dk,k,dk->d", self.estimate, self.noise**2, self.estimate))


def readouts(true_sensors, model_sensors, dofs: tuple[str, ...]) -> dict[str, SensorReadout]:
    """The readout of each quantity that has sensors: quantity -> :class:`SensorReadout`."""
    out = {}
    for quantity in QUANTITIES:
        idx = tuple(k for k, s in enumerate(true_sensors) if s.quantity == quantity)
        if not idx:
            continue
        truth = sensor_matrix([true_sensors[k] for k in idx], dofs)
        model = sensor_matrix([model_sensors[k] for k in idx], dofs)
        out[quantity] = SensorReadout(quantity, idx, truth, np.linalg.pinv(model),
                                      np.array([true_sensors[k].noise for k in idx]))
    return out


def rank_problem(sensors, dofs: tuple[str, ...]) -> str | None:
    """Why the sensors of each quantity cannot give every DOF, or None when they can."""
    for quantity in QUANTITIES:
        chosen = [s for s in sensors if s.quantity == quantity]
        if chosen:
            rank = np.linalg.matrix_rank(sensor_matrix(chosen, dofs))
            if rank < len(dofs):
                return (f"the {quantity} sensors measure {rank} independent motions, the table "
                        f"has {len(dofs)} DOF {dofs}")
    if not any(s.quantity == "acceleration" for s in sensors):
        return "at least one acceleration sensor is needed (the chain iterates on acceleration)"
    return None
