"""The white-noise pretest (paper Step 1): a small band-limited random drive and its response.

The drive is a displacement command, m. Its spectrum is flat in the band for the quantity named
by ``white`` and tapered (raised cosine) to zero over [lo/2, lo] and [hi, 1.5 hi], so the
identification's own band tapers (:func:`shaketest.chain.identify.band_weight`) see excitation:

* ``"acceleration"`` (default): the drive's second derivative is white, drive PSD ∝ f⁻⁴. The
  table acceleration, which H is measured on, then has the same signal-to-noise ratio at every
  frequency in the band; with a displacement-white drive the acceleration at 0.5 Hz is
  (20/0.5)² = 1600 times weaker than at 20 Hz and drowns in sensor noise and friction.
* ``"displacement"``: the drive itself is white (the paper's literal wording).
* ``"velocity"``: in between, drive PSD ∝ f⁻².

The level is either the RMS of the table acceleration in g, estimated from the drive's own
second derivative (central differences, as :mod:`shaketest.safety.limits` does) on the
constant-level part, assuming the table tracks the command in band; or the drive RMS in mm.
Half-cosine ramps bring the drive in and out smoothly.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .. import numbers
from ..defaults import (
    BACKEND,
    BAND_HZ,
    CONTROLLER,
    FIT_PRETEST_LEVEL,
    PLANT,
    PRETEST_DURATION_S,
    PRETEST_LEVEL,
    PRETEST_LEVEL_UNITS,
    PRETEST_WHITE,
    SEED,
    STROKE_MARGIN,
)
from ..errors import InputError
from ..signals.trace import Trace
from ..signals.units import MM, G
from .regularize import TAPER_ABOVE, TAPER_BELOW, check_band, raised_cosine

WHITE = {"displacement": 0, "velocity": 1, "acceleration": 2}


@dataclass(frozen=True)
class PretestConfig:
    """What the pretest plays.

    Parameters
    ----------
    band : (float, float)
        Identification band, Hz.
    level : float
        RMS level in ``level_units``.
    level_units : {"g", "mm"}
        ``g``: table-acceleration RMS in g; ``mm``: drive RMS in mm.
    duration : float
        Total length including ramps, s.
    seed : int
        Seed of the noise generator (numpy default_rng).
    white : {"acceleration", "velocity", "displacement"}
        Which quantity has a flat spectrum in the band.
    ramp : float, optional
        Length of each ramp, s; default min(max(2 s, 1/lo), duration/4).
    fit_to_table : bool
        Lower ``level`` on a table that cannot play it to what fits within
        :data:`~shaketest.defaults.STROKE_MARGIN` of every limit (:func:`fitted_config`),
        rather than refuse; a level that fits is played as it is.
    """

    band: tuple[float, float] = BAND_HZ
    level: float = PRETEST_LEVEL
    level_units: str = PRETEST_LEVEL_UNITS
    duration: float = PRETEST_DURATION_S
    seed: int = SEED
    white: str = PRETEST_WHITE
    ramp: float | None = None
    fit_to_table: bool = FIT_PRETEST_LEVEL

    def ramp_seconds(self) -> float:
        if self.ramp is not None:
            return float(self.ramp)
        return min(max(2.0, 1.0 / self.band[0]), self.duration / 4.0)

    def as_dict(self) -> dict:
        d = asdict(self)
        del d["fit_to_table"]  # how the level was chosen; a fitted level is in ``levels``
        d["band"] = list(self.band)
        d["ramp"] = self.ramp_seconds()
        return d


def parse_level(text: str) -> tuple[float, str]:
    """``"0.02"`` or ``"0.02g"`` → (0.02, "g"); ``"0.5mm"`` → (0.5, "mm")."""
    s = str(text).strip().lower().replace(" ", "")
    units = "g"
    for suffix in ("mm", "g"):
        if s.endswith(suffix):
            s, units = s[: -len(suffix)], suffix
            break
    try:
        value = float(s)
    except ValueError:
        raise InputError(f"--level {text!r}: expected a number with optional unit g or mm "
                         "(e.g. 0.02g or 0.5mm)") from None
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"--level {text!r}: must be positive")
    return value, units


def check_config(config: PretestConfig, fs: float) -> None:
    """Refuse a pretest the drive rate or its duration cannot support.

    Raises
    ------
    InputError
        Band outside (0, fs/3), duration under 4 cycles of the lower edge plus ramps, bad
        level, unit or spectrum name.
    """
    lo, hi = check_band(config.band, fs)
    numbers.seed(config.seed)
    duration = numbers.positive(config.duration, "--duration", "s")
    numbers.require_memory(duration * fs, numbers.PLAYED_ARRAYS,
                           f"--duration {duration:g} s: the pretest", "shorten --duration")
    if config.white not in WHITE:
        raise InputError(f"white={config.white!r}: choose one of {', '.join(WHITE)}")
    if config.level_units not in ("g", "mm") or not config.level > 0:
        raise InputError(f"--level {config.level}{config.level_units}: need a positive level "
                         "in g or mm")
    ramp = config.ramp_seconds()
    need = 4.0 / lo + 2.0 * ramp
    if not config.duration >= need:
        raise InputError(f"--duration {config.duration:g} s is too short for --band "
                         f"{lo:g} {hi:g}: needs ≥ {need:.3g} s (4 cycles of {lo:g} Hz plus "
                         f"two {ramp:.3g} s ramps)")


def noise_shape(frequency: np.ndarray, band: tuple[float, float], white: str) -> np.ndarray:
    """Amplitude spectrum of the drive: (f/lo)^(−p) in band, p = 0/1/2, raised-cosine skirts."""
    lo, hi = band
    f = np.asarray(frequency, dtype=float)
    p = WHITE[white]
    with np.errstate(divide="ignore"):
        tilt = np.where(f > 0, (np.maximum(f, lo * TAPER_BELOW) / lo) ** (-p), 0.0)
    below = raised_cosine((f - lo * TAPER_BELOW) / (lo * (1.0 - TAPER_BELOW)))
    above = raised_cosine((hi * TAPER_ABOVE - f) / (hi * (TAPER_ABOVE - 1.0)))
    return tilt * np.where(f < lo, below, np.where(f > hi, above, 1.0))


def ramp_window(npts: int, ramp_samples: int) -> np.ndarray:
    """1 in the middle, half-cosine ramps of ``ramp_samples`` at both ends (0 at the ends)."""
    w = np.ones(npts)
    if ramp_samples > 0:
        r = raised_cosine(np.arange(ramp_samples) / ramp_samples)
        w[:ramp_samples] = r
        w[npts - ramp_samples:] = r[::-1]
    return w


def acceleration_rms(drive: Trace, ramp_samples: int) -> float:
    """RMS of the drive's second derivative (central differences) on the plateau, m/s²."""
    a = np.gradient(np.gradient(drive.data, drive.dt), drive.dt)
    core = a[ramp_samples: drive.npts - ramp_samples]
    return float(np.sqrt(np.mean(core ** 2)))


def noise_drive(config: PretestConfig, fs: float) -> Trace:
    """Band-limited random drive, m, at ``fs`` (seeded, deterministic).

    Gaussian white noise from ``numpy.random.default_rng(seed)`` is shaped in the frequency
    domain by :func:`noise_shape`, multiplied by :func:`ramp_window`, and scaled so that the
    plateau reaches ``level`` (table-acceleration RMS from the second derivative, or drive RMS).
    """
    check_config(config, fs)
    n = int(round(config.duration * fs))
    rng = np.random.default_rng(config.seed)
    spectrum = np.fft.rfft(rng.standard_normal(n))
    spectrum *= noise_shape(np.fft.rfftfreq(n, 1.0 / fs), config.band, config.white)
    x = np.fft.irfft(spectrum, n)
    nr = int(round(config.ramp_seconds() * fs))
    x *= ramp_window(n, nr)
    raw = Trace(x, fs, "m", "drive")
    if config.level_units == "g":
        now = acceleration_rms(raw, nr)
        target = config.level * G
    else:
        now = float(np.sqrt(np.mean(x[nr: n - nr] ** 2)))
        target = config.level * MM
    return raw.processed(f"pretest noise scaled to {config.level:g} {config.level_units} RMS",
                         x * (target / now), meta={"pretest": config.as_dict()})


def drive_levels(drive: Trace, ramp_samples: int) -> dict:
    """Plateau RMS of the drive (mm) and of its second derivative (g), peaks (mm, g)."""
    a = np.gradient(np.gradient(drive.data, drive.dt), drive.dt)
    core = slice(ramp_samples, drive.npts - ramp_samples)
    return {"drive_rms_mm": float(np.sqrt(np.mean(drive.data[core] ** 2)) / MM),
            "acceleration_rms_g": float(np.sqrt(np.mean(a[core] ** 2)) / G),
            "drive_peak_mm": float(np.max(np.abs(drive.data)) / MM),
            "acceleration_peak_g": float(np.max(np.abs(a)) / G)}


@dataclass
class Pretest:
    """A played pretest: the drive, every measured channel, and where it was measured."""

    drive: Trace
    response: object  # shaketest.backends.interface.Response
    info: object      # shaketest.backends.interface.BackendInfo
    config: PretestConfig
    levels: dict


def table_attrs(info) -> dict:
    """The table's identity and envelope from a BackendInfo, for the chain's artifacts."""
    return {"name": info.name, "fs": float(info.fs), "limits": info.limits.as_dict(),
            "moving_mass": float(info.moving_mass),
            "friction_force": float(info.friction_force),
            "specimen": info.specimen.as_dict() if info.specimen else None}


def describe_level(config: PretestConfig) -> str:
    """``pretest noise at 0.02 g RMS``: what a refusal names."""
    return f"pretest noise at {config.level:.3g} {config.level_units} RMS"


def fitted_config(config: PretestConfig, info) -> tuple[PretestConfig, dict]:
    """The pretest the table ``info`` (a BackendInfo) can play, and what was changed.

    With ``config.fit_to_table`` a level whose drive would come within
    :data:`~shaketest.defaults.STROKE_MARGIN` of a limit is scaled down until it does not
    (:func:`shaketest.safety.fit.fit_scale`); the drive is linear in the level, so the scaled
    drive is the same noise, smaller. Returns the config to play and, when it was lowered,
    ``{"level_fitted_from": …, "level_fitted_by": <limit>}`` (else ``{}``).
    """
    from dataclasses import replace

    from ..safety.fit import fit_scale

    if not config.fit_to_table:
        return config, {}
    fit = fit_scale(noise_drive(config, info.fs), info.limits, info.moving_mass,
                    info.friction_force, STROKE_MARGIN, describe_level(config),
                    specimen=info.specimen)
    if not fit.fitted:
        return config, {}
    return (replace(config, level=config.level * fit.scale),
            {"level_fitted_from": config.level, "level_fitted_by": fit.limiting})


def run_pretest(backend, config: PretestConfig, on_frame=None) -> Pretest:
    """Make the noise drive for ``backend`` (an open session) and play it with ``play_drive``.

    A level the table cannot play is first lowered to one it can (:func:`fitted_config`,
    unless ``config.fit_to_table`` is False); the limits are checked before anything moves
    (:func:`shaketest.safety.limits.require_within_limits` via ``play_drive``), and a
    refusal names the pretest.

    Raises
    ------
    InputError
        If the band or duration does not fit the backend's data rate.
    LimitError
        If the drive would exceed the table's envelope (lower ``level``).
    PlaybackInterrupted
        If playback fails part way.
    """
    from ..backends.interface import play_drive

    config, fitted = fitted_config(config, backend.info)
    drive = noise_drive(config, backend.info.fs)
    from ..live import channel as live

    live.stage("pretest", fs=backend.info.fs, what=describe_level(config))
    response = play_drive(backend, drive, on_frame=on_frame, what=describe_level(config))
    nr = int(round(config.ramp_seconds() * drive.fs))
    return Pretest(drive, response, backend.info, config, {**drive_levels(drive, nr), **fitted})


def pretest_artifact(pt: Pretest, backend_spec: str = "", extra: dict | None = None):
    """The ``pretest`` artifact: ``drive`` (m) and ``response/<channel>`` for every channel.

    ``pt.response`` may be shorter than the drive, or None, when playback stopped early.
    """
    from ..artifacts import Artifact

    art = Artifact("pretest")
    art.add_trace("drive", pt.drive)
    for name in sorted(pt.response.channels if pt.response is not None else ()):
        art.add_trace(f"response/{name}", pt.response.trace(name))
    art.attrs["parameters"] = dict(pt.config.as_dict(), **(extra or {}))
    art.attrs["source"] = {"backend": backend_spec, "backend_name": pt.info.name,
                           "provenance": pt.info.provenance}
    art.attrs["table"] = table_attrs(pt.info)
    art.attrs["levels"] = pt.levels
    return art


def pretest_stage(config, backend: str = BACKEND, plant: str = PLANT,
                  controller: str = CONTROLLER, seed: int = SEED, on_frame=None,
                  output=None):
    """Open the table, play the pretest noise (:func:`run_pretest`), close it.

    With ``output`` the artifact is written there; if playback stops early (an interlock trip,
    a failure, Ctrl-C) it is written ``incomplete`` with what was measured and the trip
    (:mod:`shaketest.chain.stopped`) before the error is raised.

    Returns
    -------
    (Pretest, Artifact)

    Raises
    ------
    BackendError
        If playback stopped early.
    """
    from ..artifacts import write_artifact
    from ..backends import make_backend
    from ..backends.interface import PlaybackInterrupted
    from .stopped import mark_stopped, measured, stop_error

    table = make_backend(backend, plant=plant, controller=controller, seed=seed,
                         single_axis=True)
    extra = {"backend": backend, "plant": plant, "controller": controller}
    try:
        with table:
            n = config.duration * table.info.fs
            if output is not None and n > 0 and n < float("inf"):  # else run_pretest refuses
                from ..artifacts.outputs import require_room, series_bytes

                # the drive and every channel are stored
                require_room(output, series_bytes(int(n) + 1, len(table.info.channels) + 1))
            pt = run_pretest(table, config, on_frame)
    except PlaybackInterrupted as exc:
        if output is None:
            raise
        config, fitted = fitted_config(config, table.info)
        drive = noise_drive(config, table.info.fs)
        art = pretest_artifact(Pretest(drive, measured(exc), table.info, config, fitted), backend,
                               extra)
        mark_stopped(art, exc)
        write_artifact(output, art)
        raise stop_error(exc, output) from exc
    art = pretest_artifact(pt, backend, extra)
    if output is not None:
        write_artifact(output, art)
    return pt, art


from ..callable_module import make_callable  # noqa: E402  (docs/api.md)

make_callable(__name__, "shaketest.chain.pretest:run_pretest")
