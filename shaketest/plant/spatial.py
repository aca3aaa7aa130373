"""Geometry and statics of the triaxial table: a rigid platen with six DOF (docs/multiaxis.md §9).

The DOF are q = (x, y, z, φ, ϑ, θ): the translations of the platen's centre of mass and its
small rotations about X (roll), Y (pitch) and Z (yaw). An actuator pushes along a unit vector
``n`` (3-D) at an attachment point ``r`` (3-D, from the centre of mass); its stroke for a small
motion is ``l = n·(d + ω × r) = n·d + (r × n)·ω``, so its row of the geometry matrix is
``J_i = (n, r × n)`` (§9.1). Gravity acts along −Z on the platen and the specimen; the vertical
actuators carry it at a static pressure found before the test (§9.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the DOF of a triaxial table, in the order of the geometry matrix's columns
SPATIAL_DOFS = ("x", "y", "z", "roll", "pitch", "yaw")


def unit3(direction: float, elevation: float) -> np.ndarray:
    """The 3-D unit vector at ``direction`` rad from X in plan and ``elevation`` rad above the
    horizontal, with cos 90° snapped to an exact 0 (docs/multiaxis.md §9.1)."""
    c = math.cos(elevation)
    n = np.array([c * math.cos(direction), c * math.sin(direction), math.sin(elevation)])
    n[np.abs(n) < 1e-12] = 0.0
    return n


def spatial_row(unit: np.ndarray, position: np.ndarray) -> np.ndarray:
    """J_i = (n, r × n): ∂l_i/∂q of one actuator (docs/multiaxis.md §9.1, Eq. 9.1).

    Parameters
    ----------
    unit : (3,) array
        Unit vector of the line of action at rest.
    position : (3,) array
        Attachment point from the platen's centre of mass, m.
    """
    return np.concatenate([unit, np.cross(position, unit)])


def gravity_load(params) -> np.ndarray:
    """The generalised force of gravity on the platen and specimen at rest, (6,) N and N·m.

    ``−W e_z`` with ``W = (m_platen + m_specimen) g``; the specimen stands on the platen's
    vertical through the centre of mass (the loader refuses it elsewhere), so gravity has no
    moment at rest (docs/multiaxis.md §9.2, Eq. 9.3).
    """
    g = np.zeros(6)
    g[2] = -params.total_mass * params.gravity
    return g


@dataclass(frozen=True)
class StaticLoad:
    """The equilibrium the table is lifted to before a test (docs/multiaxis.md §9.2).

    ``pressure`` (Pa) and ``force`` (N) of each actuator, ``valve_command`` (V) that holds it
    against the valve's leakage, ``weight`` (N) the dead weight carried.
    """

    pressure: np.ndarray
    force: np.ndarray
    valve_command: np.ndarray
    weight: float


def static_equilibrium(params) -> StaticLoad:
    """Actuator pressures that hold the platen and specimen still against gravity (Eq. 9.4).

    ``A Jᵀ p0 = −G``, solved in the least-norm sense (exact for a square geometry matrix);
    each valve then holds its chamber with ``K_q u0 = K_ce p0`` (theory §1's pressure equation
    at rest). Zero pressures on a table without gravity.
    """
    h = params.actuator.hydraulics
    area = h.piston_area
    j = params.geometry_matrix()
    p0 = np.linalg.pinv(area * j.T) @ (-gravity_load(params))
    p0[np.abs(p0) < 1e-9 * max(1.0, float(np.max(np.abs(p0))))] = 0.0
    kq = h.flow_gain
    kce = h.flow_pressure_coeff + h.leakage
    return StaticLoad(p0, area * p0, kce * p0 / kq, params.total_mass * params.gravity)
