"""Packing the triaxial table for its kernel (``plant/spatial_kernel.py``, docs/multiaxis.md §9).

The mechanics vector (masses, inertias, specimen, dead weight), the per-actuator geometry (the
rows of J, the horizontal normals, the static pressure and valve command of §9.2) and the state
at the static equilibrium the table is lifted to before a test.
"""

from __future__ import annotations

import numpy as np

from ..plant import spatial_kernel as SK
from ..plant.multiaxis_model import MultiAxisParams
from ..plant.spatial import static_equilibrium


def spatial_mechanics(p: MultiAxisParams, vt_slot: int) -> np.ndarray:
    """The ``SK.M_*`` vector: horizontally the platen alone moves on the bearing (the specimen
    on its springs), vertically and in dead weight the platen and the specimen (§9.3)."""
    mp = np.zeros(SK.N_MECH)
    mp[SK.M_INV_MH] = 1.0 / p.platen_mass
    mp[SK.M_INV_MZ] = 1.0 / p.total_mass
    mp[SK.M_INV_IR], mp[SK.M_INV_IP] = 1.0 / p.roll_inertia, 1.0 / p.pitch_inertia
    mp[SK.M_INV_IY] = 1.0 / p.yaw_inertia
    mp[SK.M_INV_MS] = 1.0
    if p.specimen is not None:
        k, c = p.specimen.stiffness(), p.specimen.damping()
        mp[SK.M_SPEC], mp[SK.M_INV_MS] = 1.0, 1.0 / p.specimen.mass
        mp[SK.M_KXX], mp[SK.M_KXY], mp[SK.M_KYY] = k[0, 0], k[0, 1], k[1, 1]
        mp[SK.M_CXX], mp[SK.M_CXY], mp[SK.M_CYY] = c[0, 0], c[0, 1], c[1, 1]
        mp[SK.M_HS] = p.specimen.height
        mp[SK.M_WS] = p.specimen.mass * p.gravity
    mp[SK.M_WEIGHT] = p.total_mass * p.gravity
    mp[SK.M_VT_SLOT] = vt_slot
    return mp


def spatial_geometry(p: MultiAxisParams, readout: np.ndarray) -> np.ndarray:
    """The ``SK.G_*`` rows, one per actuator."""
    ga = np.zeros((len(p.mounts), SK.N_GEOM))
    j = p.geometry_matrix()
    null = p.redundant_direction()
    load = static_equilibrium(p)
    for i, m in enumerate(p.mounts):
        ga[i, SK.G_J:SK.G_J + 6] = j[i]
        if not m.vertical:  # the horizontal normal of the planar backstepping law (§5)
            n = m.unit3[:2] / np.linalg.norm(m.unit3[:2])
            ga[i, SK.G_TX], ga[i, SK.G_TY] = -n[1], n[0]
        ga[i, SK.G_GAIN] = m.sensor_gain
        ga[i, SK.G_NULL] = null[i]
        ga[i, SK.G_RDX], ga[i, SK.G_RDY] = readout[0, i], readout[1, i]
        ga[i, SK.G_P0], ga[i, SK.G_U0] = load.pressure[i], load.valve_command[i]
    return ga


def equilibrium_state(p: MultiAxisParams, ga: np.ndarray) -> np.ndarray:
    """The plant state at rest on the static load: every chamber at p0, every valve open by u0
    (so that K_q u0 = K_ce p0), the platen and specimen at the centre (§9.2)."""
    x = np.zeros(SK.n_states(len(p.mounts)))
    for i in range(len(p.mounts)):
        b = SK.X_ACT + SK.ACT_STRIDE * i
        x[b] = ga[i, SK.G_P0]
        if p.actuator.valve.model != "ideal":
            x[b + 1] = ga[i, SK.G_U0]
    return x


def stroke_and_rate(x: np.ndarray, ga: np.ndarray, i: int) -> tuple[float, float]:
    """Actuator ``i``'s true stroke (m) and stroke rate (m/s)."""
    return (float(SK.row_dot(ga, i, x, SK.X_Q)), float(SK.row_dot(ga, i, x, SK.X_QD)))
