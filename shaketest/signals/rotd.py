"""Orientation-independent response spectra of a horizontal pair: RotD50 and RotD100.

For each oscillator frequency both horizontal components drive the same linear SDOF oscillator
(:func:`shaketest.signals.metrics.sdof_displacement`, the exact Nigam–Jennings recurrence, one
filter call for both). The oscillator is linear, so the response to the motion rotated by θ is
the rotated response, ``u_θ(t) = u_1(t) cos θ + u_2(t) sin θ``, and no record has to be rotated
and filtered again per angle. The peak ``max_t |u_θ(t)|`` is taken at every θ = 0°, 1°, …,
179°; RotD50 is the median over the angles and RotD100 the maximum, both as pseudo-acceleration
``ω² max|u_θ|`` (docs/theory.md §6.1).

The peak over time needs only the samples that can be the peak at some angle: every
``|u_θ(t)| ≤ |u(t)|``, so a sample whose vector length is below a lower bound of the smallest
peak over the angles is never the maximum and is dropped before rotating. The bound is the
smallest peak over all angles of the samples that are the peak at 8 coarse angles, which no
true peak can undercut, so the result is exact (not the 70 % threshold heuristic of PEER's
"optimized" method).

References
----------
Boore, D. M. (2010). Orientation-independent, nongeometric-mean measures of seismic intensity
from two horizontal components of motion. *Bulletin of the Seismological Society of America*
100(4), 1830–1835. doi:10.1785/0120090400.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import SPECTRUM_BAND_HZ as SPECTRUM_BAND
from ..defaults import SPECTRUM_DAMPING, SPECTRUM_POINTS
from ..errors import InputError
from .metrics import sdof_displacement
from .trace import Trace

#: rotation angles, degrees (Boore 2010: 0…179° in 1° steps; 180° repeats 0°)
ANGLES_DEG = np.arange(180.0)
#: angles (evenly over 180°) whose peak samples give the lower bound of all the peaks
_BOUND_ANGLES = 8


@dataclass(frozen=True)
class RotDSpectrum:
    """RotD50 and RotD100 pseudo-acceleration spectra of a horizontal pair.

    Parameters
    ----------
    frequencies : ndarray
        Oscillator natural frequencies, Hz.
    rotd50, rotd100 : ndarray
        Median and maximum over the angles of ``ω² max|u_θ|``, m/s².
    angle100 : ndarray
        Angle of RotD100 per frequency, degrees from the first component towards the second.
    psa : ndarray
        (frequencies × 2): the as-recorded pseudo-acceleration of each component, m/s² (the
        θ = 0° and 90° values).
    damping : float
        Damping ratio.
    components : tuple of str
        Names of the two components.
    """

    frequencies: np.ndarray
    rotd50: np.ndarray
    rotd100: np.ndarray
    angle100: np.ndarray
    psa: np.ndarray
    damping: float
    components: tuple[str, str]

    def as_dict(self) -> dict:
        """Plain lists (SI: Hz, m/s², degrees) for an artifact attribute or JSON."""
        return {"frequency_hz": self.frequencies.tolist(), "rotd50": self.rotd50.tolist(),
                "rotd100": self.rotd100.tolist(), "angle100_deg": self.angle100.tolist(),
                "damping_ratio": self.damping, "components": list(self.components)}


def rotated_peaks(u: np.ndarray, angles_deg=ANGLES_DEG) -> np.ndarray:
    """``max_t |u_1 cos θ + u_2 sin θ|`` for each angle θ of a pair ``u`` (n × 2).

    Samples that cannot be the peak at any angle are dropped first (module docstring), so the
    result equals rotating every sample, at a fraction of the cost.
    """
    theta = np.radians(np.asarray(angles_deg, dtype=float))
    u1, u2 = np.ascontiguousarray(u[:, 0]), np.ascontiguousarray(u[:, 1])
    coarse = np.radians(np.arange(_BOUND_ANGLES) * 180.0 / _BOUND_ANGLES)
    # (angles × n) by broadcasting: a matrix product with an inner size of 2 is slower
    peak_at = np.abs(np.cos(coarse)[:, None] * u1 + np.sin(coarse)[:, None] * u2).argmax(axis=1)
    # every angle's peak is at least that of these samples: a lower bound of all the peaks,
    # lowered by a hair so rounding never drops the sample that sets it
    bound = _peaks(u1[peak_at], u2[peak_at], theta).min() * (1.0 - 1e-9)
    keep = u1 * u1 + u2 * u2 >= bound * bound
    return _peaks(u1[keep], u2[keep], theta)


def _peaks(u1: np.ndarray, u2: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``max |u1 cos θ + u2 sin θ|`` over the samples, per angle θ (rad)."""
    return np.abs(np.cos(theta)[:, None] * u1 + np.sin(theta)[:, None] * u2).max(axis=1)


def rotd_spectrum(pair: Trace, frequencies=None, damping: float = SPECTRUM_DAMPING,
                  angles_deg=ANGLES_DEG) -> RotDSpectrum:
    """RotD50 and RotD100 of the two horizontal components of ``pair``.

    Parameters
    ----------
    pair : Trace
        (n × 2) accelerations of two orthogonal horizontal components, m/s².
    frequencies : array_like, optional
        Oscillator frequencies, Hz; default 60 log-spaced points over
        :data:`~shaketest.signals.metrics.SPECTRUM_BAND`.
    damping : float
        Damping ratio (default 0.05).
    angles_deg : array_like
        Rotation angles, degrees (default 0…179 in 1° steps).

    Returns
    -------
    RotDSpectrum

    Raises
    ------
    InputError
        If ``pair`` is not two channels of acceleration in m/s².
    """
    if pair.n_channels != 2:
        raise InputError(f"RotD: {pair.name!r} has {pair.n_channels} channel(s); give the two "
                         "horizontal components as one (n × 2) trace")
    if set(pair.channel_units) != {"m/s^2"}:
        raise InputError(f"RotD: {pair.name!r} is in {pair.units!r}; give accelerations in "
                         "m/s^2")
    f = (np.geomspace(*SPECTRUM_BAND, SPECTRUM_POINTS) if frequencies is None
         else np.asarray(frequencies, dtype=float))
    angles = np.asarray(angles_deg, dtype=float)
    r50, r100, a100 = np.empty(f.size), np.empty(f.size), np.empty(f.size)
    psa = np.empty((f.size, 2))
    for j, fj in enumerate(f):
        u = sdof_displacement(pair, fj, damping)
        w2 = (2 * np.pi * fj) ** 2
        peaks = w2 * rotated_peaks(u, angles)
        r50[j], r100[j] = np.median(peaks), peaks.max()
        a100[j] = angles[int(np.argmax(peaks))]
        psa[j] = w2 * np.abs(u).max(axis=0)
    return RotDSpectrum(f, r50, r100, a100, psa, damping, tuple(pair.channels))
