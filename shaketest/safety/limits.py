"""The table's performance envelope and the check every drive passes before it is played.

The check judges the band-limited reconstruction of the drive, not its samples: the true peaks
of displacement, velocity, acceleration and actuator force of the motion the samples describe,
found between the samples (docs/limit-check.md is the normative definition). Content near the
Nyquist frequency, which sample differences read as nothing, is seen at its real size.

A drive is always checked joined to what the table was last commanded (``held``): at rest that
is :data:`AT_REST`, so a drive that starts away from the table's position (a step) is refused
by the same check, in the simulator as on a rig; a frame in the middle of a run is checked
joined to the end of the frame before it.

The actuator force is the rigid-body demand of the moving mass plus the largest friction; with
a :class:`Specimen` on the table the specimen's part is its own (resonant) absolute
acceleration, not the table's, because near its natural frequency it can be many times larger.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError, LimitError
from ..signals import bandlimited as bl
from ..signals.trace import Trace
from ..signals.units import G
from .specimen import Specimen, specimen_acceleration

#: previous commands joined to a drive: the K instants before it that its samples reach, and
#: the K samples their reconstruction depends on (docs/limit-check.md, section 4)
HELD_SAMPLES = 2 * bl.HALF_WIDTH
AT_REST = np.zeros(HELD_SAMPLES)  # m: the commands of a table at rest in its centre
AT_REST.setflags(write=False)  # a shared default: never to be changed in place


_LIMIT_FIELDS = ("stroke", "velocity", "acceleration", "force")

#: m: the largest command magnitude the reconstruction is evaluated for. No table's stroke is
#: near it, and below it no step of the check can overflow (the continuation multiplies a
#: sample by at most 4K² + 3, the acceleration weights by fs², the force by the moving mass);
#: a drive with a larger sample is refused on that sample alone, before any arithmetic
#: (docs/limit-check.md, section 3), so a 1e308 never becomes inf − inf = NaN, "within" a limit.
LARGEST_COMMAND = 1.0e9
#: Hz, kg, N: the largest rate, moving mass and friction the check computes with (same reason)
LARGEST_RATE = 1.0e9
LARGEST_MASS = 1.0e15


@dataclass(frozen=True)
class TableLimits:
    """Peak values the table may reach (all SI, symmetric ±), for every channel or per channel.

    Each field is one number (the same limit on every drive channel: the single-axis case) or
    one number per channel (a sequence, stored as a tuple); all per-channel fields have the
    same length.

    Parameters
    ----------
    stroke : float or sequence of float
        Displacement, m.
    velocity : float or sequence of float
        m/s.
    acceleration : float or sequence of float
        m/s².
    force : float or sequence of float
        Actuator force, N.
    """

    stroke: float | tuple[float, ...]
    velocity: float | tuple[float, ...]
    acceleration: float | tuple[float, ...]
    force: float | tuple[float, ...]

    def __post_init__(self):
        lengths = set()
        for name in _LIMIT_FIELDS:
            value = getattr(self, name)
            if np.ndim(value) == 1:
                value = tuple(float(v) for v in value)
                object.__setattr__(self, name, value)
                lengths.add(len(value))
            elif np.ndim(value) != 0:
                raise ValueError(f"TableLimits: {name} must be a number or one per channel")
        if len(lengths) > 1 or 0 in lengths:
            raise ValueError(f"TableLimits: per-channel limits have different lengths "
                             f"{sorted(lengths)}; give one value per drive channel")

    @property
    def n_channels(self) -> int | None:
        """Channels the limits are given for, or None when they hold for every channel."""
        for name in _LIMIT_FIELDS:
            if isinstance(getattr(self, name), tuple):
                return len(getattr(self, name))
        return None

    def channel(self, k: int) -> TableLimits:
        """The scalar limits of drive channel ``k``."""
        return TableLimits(*(v[k] if isinstance(v, tuple) else v
                             for v in (getattr(self, n) for n in _LIMIT_FIELDS)))

    def as_dict(self) -> dict:
        return {n: list(v) if isinstance(v, tuple) else v
                for n, v in ((n, getattr(self, n)) for n in _LIMIT_FIELDS)}


def actuator_force(acceleration: np.ndarray, fs: float, moving_mass: float,
                   friction_force: float = 0.0, specimen: Specimen | None = None) -> np.ndarray:
    """Estimated actuator force magnitude, N, for a table acceleration (m/s²) from rest.

    ``|(M − m_s) a + m_s a_s| + F_friction`` with M the moving mass and a_s the specimen's
    absolute acceleration (:func:`specimen_acceleration`); ``|M a| + F_friction`` when rigid.
    """
    if specimen is None:
        return moving_mass * np.abs(acceleration) + friction_force
    a_s = specimen_acceleration(acceleration, fs, specimen)
    return (np.abs((moving_mass - specimen.mass) * acceleration + specimen.mass * a_s)
            + friction_force)


def held_samples(fs: float, specimen: Specimen | None = None) -> int:
    """Past commands a check needs: :data:`HELD_SAMPLES` for the reconstruction at the seam,
    plus the specimen's memory (:meth:`Specimen.memory_seconds`) when there is one."""
    if specimen is None:
        return HELD_SAMPLES
    return HELD_SAMPLES + int(np.ceil(specimen.memory_seconds() * fs))


@dataclass(frozen=True)
class Exceedance:
    """One limit a signal would break: which, by how much, and when."""

    quantity: str
    peak: float
    limit: float
    units: str
    time: float

    def __str__(self) -> str:
        scale, units = {"m/s^2": (1.0 / G, "g"), "m": (1e3, "mm"),
                        "N": (1e-3, "kN")}.get(self.units, (1.0, self.units))
        peak, limit = self.peak * scale, self.limit * scale
        if not np.isfinite(peak):  # a huge sample: shown in SI rather than as "inf mm"
            peak, limit, units = self.peak, self.limit, self.units
        ratio = self.peak / self.limit if self.limit > 0 else np.inf
        over = (f"by {100.0 * (ratio - 1.0):.1f} %" if ratio < 1e4
                else f"{ratio:.3g} times over" if np.isfinite(ratio)
                else "by more than 1e300 times")
        return (f"{self.quantity} {peak:.4g} {units} exceeds {limit:.4g} {units} "
                f"{over} at t = {self.time:.3f} s")


COARSE_POINTS = 4  # instants per sample of the first look: peaks found to within 10.1 %
FINE_POINTS = 32  # where a peak may be within that of its limit: to within 0.16 %
BLOCK_SAMPLES = 16384  # drive samples per block: bounds the memory of a long drive
_QUANTITIES = (("displacement", "m"), ("velocity", "m/s"), ("acceleration", "m/s^2"),
               ("force", "N"))


def _joined(held, x: np.ndarray) -> tuple[np.ndarray, int, int]:
    """(z, origin, seam): rest padding, held commands, the drive and its continuation.

    ``z[origin]`` is the drive's first sample; the ``seam`` instants before it (one kernel
    half-width, or fewer held samples) are judged too, since the drive's samples reach them.
    """
    k = bl.HALF_WIDTH
    h = np.asarray(held, dtype=float).ravel()
    pad = np.full(2 * k, h[0] if h.size else x[0])  # the table held that before
    tail = np.concatenate([pad, h, x[-(k + 1):]])[-(k + 1):]
    z = np.concatenate([pad, h, x, bl.continuation(tail)])
    return z, pad.size + h.size, min(k, h.size)


def _block_values(z: np.ndarray, start: int, count: int, points: int, fs: float,
                  force_args: tuple, preroll: int) -> np.ndarray:
    """(4, count · points): displacement, velocity, acceleration, force at ``start + j/points``.

    With a specimen its filter first runs over ``preroll`` samples before the block (its
    memory), from the rest that the padding of :func:`_joined` provides at the start.
    """
    begin = max(bl.HALF_WIDTH, start - preroll)
    values = bl.evaluate(z, begin, start + count - begin, points, fs)
    force = actuator_force(values[2], fs * points, *force_args)
    cut = (start - begin) * points
    return np.vstack([values[:, cut:], force[cut:]])


def _look(z, start, count, points, span, fs, force_args, preroll):
    """(peak, index) per quantity over one block's judged instants at ``points`` per sample;
    the index counts instants of 1/FINE_POINTS sample in ``z``."""
    first, last, open_first = span
    lo = max(0, (first - start) * points + (1 if open_first else 0))
    hi = min(count * points, (last - start) * points + 1)
    values = np.abs(_block_values(z, start, count, points, fs, force_args, preroll)[:, lo:hi])
    i = np.argmax(values, axis=1)
    return values[np.arange(4), i], (start * points + lo + i) * (FINE_POINTS // points)


def _coarse_bounds(peaks: np.ndarray, fs: float, friction: float) -> np.ndarray:
    """Upper bounds of each block's true peaks from its coarse ones (docs/limit-check.md, 3).

    Acceleration and force: Bernstein, peak / (1 − ε). Displacement and velocity: their
    coarse peak plus what their curvature (acceleration, and jerk ≤ 2πB·fs times the largest
    acceleration) allows within half an interval h/2: curvature × h²/8.
    """
    eps = bl.underestimate(COARSE_POINTS)
    acc = peaks[:, 2] / (1.0 - eps)
    reach = 1.0 / (8.0 * (COARSE_POINTS * fs) ** 2)  # h²/8, s²
    largest = np.max(acc)
    return np.column_stack([
        peaks[:, 0] + largest * reach,
        peaks[:, 1] + 2.0 * np.pi * bl.bandwidth() * fs * largest * reach,
        acc, (peaks[:, 3] - friction) / (1.0 - eps) + friction])


def _judged_peaks(z, first, last, open_first, fs, limits, force_args, preroll):
    """Largest |value| and its index (in instants of 1/FINE_POINTS sample) per quantity over
    the judged instants (first, last] (or [first, last]): every block looked at coarsely, then
    again finely where the coarse look cannot rule out an exceedance."""
    lims = np.array([limits.stroke, limits.velocity, limits.acceleration, limits.force])
    span = (first, last, open_first)
    starts = range(first, last + 1, BLOCK_SAMPLES)
    counts = [min(BLOCK_SAMPLES, last + 1 - s) for s in starts]
    looks = [_look(z, s, n, COARSE_POINTS, span, fs, force_args, preroll)
             for s, n in zip(starts, counts, strict=True)]
    peaks = np.array([p for p, _ in looks])
    where = np.array([w for _, w in looks])
    bounds = _coarse_bounds(peaks, fs, force_args[1])
    for b in np.flatnonzero(np.any(bounds > lims, axis=1)):
        peaks[b], where[b] = _look(z, starts[b], counts[b], FINE_POINTS, span, fs, force_args,
                                   preroll)
    best = np.argmax(peaks, axis=0)
    return peaks[best, np.arange(4)], where[best, np.arange(4)]


def drive_exceedances(drive: Trace, limits: TableLimits, moving_mass: float,
                      friction_force: float = 0.0, held=(),
                      specimen: Specimen | None = None) -> list[Exceedance]:
    """Exceedances of a displacement drive (m) against the table's limits.

    Judges the band-limited reconstruction of the drive (docs/limit-check.md): the peaks of
    displacement, velocity and acceleration between the samples, and of the actuator force
    :func:`actuator_force` gives for that acceleration (rigid-body demand, or with the
    specimen's own response). Each peak is found to within :data:`FINE_POINTS`' bound
    (:func:`shaketest.signals.bandlimited.underestimate`, 0.16 %) of the true one, in blocks of
    :data:`BLOCK_SAMPLES` so that memory stays bounded for long drives.

    ``held`` (m) are the commands played just before the drive (e.g. :data:`AT_REST`); they
    are joined to it so that a jump at its start counts (and, with a specimen, so that it starts
    moving as it was; :func:`held_samples` says how many matter). Only the drive's own samples
    are judged, with the instants between the last held command and the first sample that the
    drive's samples reach; times are from its first sample (negative ones are in that seam).

    A drive of several channels, or limits given per channel, is judged channel by channel
    (each exceedance then names its channel when there are several).
    """
    if drive.n_channels > 1 or limits.n_channels is not None:
        return _channel_exceedances(drive, limits, moving_mass, friction_force, held, specimen)
    if drive.data.ndim == 2:  # one channel as an (n × 1) column
        drive = drive.channel(0)
    if drive.npts == 0:
        return []
    if not np.all(np.isfinite(drive.data)):
        return [Exceedance("drive (NaN/inf samples)", float("inf"), 0.0, "m", 0.0)]
    _require_computable(drive.fs, moving_mass, friction_force, held)
    x = np.asarray(drive.data, dtype=float)
    big = int(np.argmax(np.abs(x)))
    if abs(x[big]) > LARGEST_COMMAND:  # judged on the sample itself, which is exact
        return [Exceedance("displacement", float(abs(x[big])), limits.stroke, "m",
                           float(big * drive.dt))]
    z, origin, seam = _joined(held, x)
    preroll = 0 if specimen is None else int(np.ceil(specimen.memory_seconds() * drive.fs))
    peaks, where = _judged_peaks(z, origin - seam, origin + drive.npts - 1, seam > 0,
                                 drive.fs, limits, (moving_mass, friction_force, specimen),
                                 preroll)
    peaks = np.where(np.isnan(peaks), np.inf, peaks)  # a NaN is never "within" a limit
    lims = (limits.stroke, limits.velocity, limits.acceleration, limits.force)
    return [Exceedance(name, float(peak), lim, units,
                       float((at / FINE_POINTS - origin) * drive.dt))
            for (name, units), peak, lim, at in zip(_QUANTITIES, peaks, lims, where, strict=True)
            if peak > lim]


def _require_computable(fs: float, moving_mass: float, friction_force: float, held) -> None:
    """Refuse inputs with which the check's arithmetic could overflow (see
    :data:`LARGEST_COMMAND`): a rate, mass or friction beyond its bound, held commands that
    are not finite or beyond :data:`LARGEST_COMMAND`."""
    if not (np.isfinite(fs) and 0 < fs <= LARGEST_RATE):
        raise InputError(f"limit check: the drive's rate {fs!r} Hz is not in (0, "
                         f"{LARGEST_RATE:g}] Hz; give the table's data rate")
    for name, value in (("moving mass", moving_mass), ("friction force", friction_force)):
        if not (np.isfinite(value) and 0 <= value <= LARGEST_MASS):
            raise InputError(f"limit check: the table's {name} {value!r} is not in [0, "
                             f"{LARGEST_MASS:g}] (SI); declare the table's real value")
    h = np.asarray(held, dtype=float)
    if h.size and not (np.all(np.isfinite(h)) and np.max(np.abs(h)) <= LARGEST_COMMAND):
        raise InputError(f"limit check: held commands must be finite and within "
                         f"±{LARGEST_COMMAND:g} m")


def _per_channel(value, k: int):
    return value[k] if np.ndim(value) == 1 else value


def _channel_exceedances(drive: Trace, limits: TableLimits, moving_mass, friction_force,
                         held, specimen) -> list[Exceedance]:
    """:func:`drive_exceedances` of every channel with its own limits, named by channel.

    ``moving_mass`` and ``friction_force`` may be one per channel; ``held`` is (K,) for every
    channel or (K × channels).
    """
    n = drive.n_channels
    if limits.n_channels not in (None, n):
        raise InputError(f"the drive has {n} channel(s) but the table's limits are given for "
                         f"{limits.n_channels}; give one limit per drive channel")
    held = np.asarray(held, dtype=float)
    found = []
    for k, name in enumerate(drive.channels):
        h = held[:, k] if held.ndim == 2 else held
        for e in drive_exceedances(drive.channel(k), limits.channel(k),
                                   _per_channel(moving_mass, k),
                                   _per_channel(friction_force, k), h, specimen):
            found.append(replace(e, quantity=f"{name} {e.quantity}") if n > 1 else e)
    return found


#: the last drives found within their limits (keys of :func:`_check_key`), most recent last
_PASSED: list[bytes] = []
#: how many such drives are remembered
_PASSED_KEPT = 8


def _check_key(drive: Trace, limits, moving_mass, friction_force, held, specimen) -> bytes:
    """A digest of everything :func:`drive_exceedances` judges: the samples, rate and channels
    of ``drive``, the limits, masses, friction, the held state and the specimen."""
    import hashlib

    h = hashlib.blake2b(digest_size=32)
    data = np.ascontiguousarray(drive.data)
    h.update(repr((data.dtype.str, data.shape, float(drive.fs), tuple(drive.channels),
                   limits, specimen)).encode())
    h.update(data.tobytes())
    for value in (moving_mass, friction_force, held):
        array = np.ascontiguousarray(value, dtype=float)
        h.update(repr(array.shape).encode() + array.tobytes())
    return h.digest()


def require_within_limits(drive: Trace, limits: TableLimits, moving_mass: float,
                          friction_force: float = 0.0, what: str = "drive",
                          held=AT_REST, specimen: Specimen | None = None) -> None:
    """Raise :class:`LimitError` listing every exceedance, before anything is played.

    By default the drive is taken to start from a table at rest (``held`` = :data:`AT_REST`).
    A drive of several channels is judged channel by channel, each against its own limits
    (``limits`` per channel, or the same for all). A drive found within the same limits a
    moment ago (the same samples, limits, masses, held state and specimen: a stage checks the
    drive it plans, then playing it checks it again) is not judged twice; a refusal is never
    remembered, so a refused drive is judged, and refused, every time.
    """
    key = _check_key(drive, limits, moving_mass, friction_force, held, specimen)
    if key in _PASSED:
        return
    found = drive_exceedances(drive, limits, moving_mass, friction_force, held, specimen)
    if found:
        raise LimitError(f"{what} refused, it would exceed the table's limits: "
                         + "; ".join(str(e) for e in found), found)
    _PASSED.append(key)
    del _PASSED[:-_PASSED_KEPT]
