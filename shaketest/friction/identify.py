"""Run the friction identification on a table and gather its fits.

The procedure and its equations are in docs/friction-identification.md: Stribeck runs at
constant velocity in both directions give F_c, F_s, v_s and σ2; small pre-sliding sines give σ0
and σ1. Everything is measured from what the table declares (load pressure or actuator force,
acceleration, displacement); the simulator's own friction channel is never used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..backends.interface import Response, play_drive
from ..signals.trace import Trace
from .drives import FrictionTestConfig, Segment, friction_drive
from .fit import PreslidingFit, StribeckFit, fit_presliding, fit_stribeck
from .measure import (
    ForceSource,
    Harmonic,
    StribeckWindows,
    force_source,
    friction_force,
    presliding_harmonics,
    stribeck_windows,
)

#: LuGre keys of ``[controller_model.friction]`` (shaketest.plant.model.Friction) -> units
MODEL_KEYS = {"sigma0": "N/m", "sigma1": "N s/m", "sigma2": "N s/m", "coulomb": "N",
              "static": "N", "stribeck_velocity": "m/s"}


@dataclass
class FrictionResult:
    """Everything one identification measured and fitted."""

    info: object          # BackendInfo
    config: FrictionTestConfig
    source: ForceSource
    drive: Trace
    response: Response
    force: np.ndarray     # N, measured friction, sample by sample
    segments: list[Segment]
    levels: np.ndarray    # m/s
    windows: StribeckWindows
    harmonics: list[Harmonic]
    stribeck: StribeckFit
    presliding: PreslidingFit

    def model(self) -> dict:
        """The identified LuGre parameters, SI, keyed like ``[controller_model.friction]``."""
        s, p = self.stribeck.values, self.presliding.values
        return {"sigma0": p["sigma0"], "sigma1": p["sigma1"], "sigma2": s["sigma2"],
                "coulomb": s["coulomb"], "static": s["static"],
                "stribeck_velocity": s["stribeck_velocity"]}

    def errors(self) -> dict:
        """Standard errors of :meth:`model`, same keys and units."""
        s, p = self.stribeck.errors, self.presliding.errors
        return {"sigma0": p["sigma0"], "sigma1": p["sigma1"], "sigma2": s["sigma2"],
                "coulomb": s["coulomb"], "static": s["static"],
                "stribeck_velocity": s["stribeck_velocity"]}


def default_piston_area(backend) -> float | None:
    """A_p, m², as the table declares it (``BackendInfo.piston_area``), else None.

    The simulator declares its controller model's area (the data sheet's), never the area it
    simulates, so identification on it learns nothing the lab would not know.
    """
    area = getattr(backend.info, "piston_area", None)
    return float(area) if area is not None else None


def check_table(backend, piston_area: float | None = None) -> ForceSource:
    """Refuse, before anything moves, a table whose channels cannot give the friction force.

    See :func:`shaketest.friction.measure.force_source` (raises InputError).
    """
    area = piston_area if piston_area is not None else default_piston_area(backend)
    return force_source(backend.info, area)


def identify_friction(backend, config: FrictionTestConfig | None = None,
                      piston_area: float | None = None, on_frame=None,
                      source: ForceSource | None = None) -> FrictionResult:
    """Play the identification drive on an open backend and fit the LuGre parameters.

    Parameters
    ----------
    backend : Backend
        An open session.
    config : FrictionTestConfig, optional
    piston_area : float, optional
        A_p, m², when the force comes from the load pressure (default: the area the table
        declares, :func:`default_piston_area`).
    on_frame : callable, optional
        Progress callback of :func:`shaketest.backends.interface.play_drive`.
    source : ForceSource, optional
        How the force is formed, given whole (a commissioning passes the piston area, moving
        mass and specimen it fitted); default: from what the table declares
        (:func:`check_table`).

    Raises
    ------
    InputError
        Missing channels or settings that do not fit the table, before anything moves.
    LimitError, PlaybackInterrupted
        From :func:`~shaketest.backends.interface.play_drive`.
    """
    config = config or FrictionTestConfig()
    info = backend.info
    source = source if source is not None else check_table(backend, piston_area)
    samples, segments, levels = friction_drive(config, info.limits, info.fs)
    drive = Trace(samples, info.fs, "m", "drive")
    response = play_drive(backend, drive, on_frame=on_frame)
    return fit_response(info, config, source, drive, response, segments, levels)


def refit(result: FrictionResult, source: ForceSource) -> FrictionResult:
    """The same measurement fitted again with another force source (a commissioning's
    updated moving mass): nothing is played."""
    return fit_response(result.info, result.config, source, result.drive, result.response,
                        result.segments, result.levels)


def fit_response(info, config, source: ForceSource, drive, response, segments,
                 levels) -> FrictionResult:
    """Form the friction force of a played identification drive and fit it."""
    force = friction_force(response, source)
    windows = stribeck_windows(response, segments, force)
    stribeck = fit_stribeck(windows)
    harmonics = presliding_harmonics(response, segments, force)
    presliding = fit_presliding(harmonics, stribeck.values["sigma2"], stribeck.errors["sigma2"])
    return FrictionResult(info, config, source, drive, response, force, segments, levels,
                          windows, harmonics, stribeck, presliding)
