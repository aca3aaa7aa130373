"""First contact with an unknown table and the measurements a commissioning fits.

The table is first held by a low-gain displacement loop with the data sheet's feedforward
(docs/commissioning.md §1): its crossover, ``COMMISSION_PROBE_HZ``, is so far below any oil
column and valve that its stability does not depend on them. It then holds still (the sensor
noise of every channel) and plays a random drive whose acceleration is white over the measuring
band, scaled so that each of its RMS displacement, velocity, acceleration and force is a small
share of the declared envelope (§2). The spectra are cross-spectra with the drive: the drive is
the one signal no sensor noise or feedback reaches, so ratios of them are unbiased frequency
responses (§3).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..backends.interface import play_drive
from ..control.tvc import TVCGains
from ..defaults import (
    COMMISSION_DRIVE_S,
    COMMISSION_DRIVE_TILT,
    COMMISSION_HOLD_S,
    COMMISSION_LEVEL_FRACTION,
    COMMISSION_LOW_SEGMENT_S,
    COMMISSION_LOW_TOP_HZ,
    COMMISSION_PROBE_HZ,
    COMMISSION_RAMP_S,
    COMMISSION_SEGMENT_S,
    COMMISSION_TOP_HZ,
    SEED,
)
from ..errors import InputError
from ..signals.trace import Trace

#: the controller the first-contact loop is (its kd alone, with feedforward)
PROBE_CONTROLLER = "tvc"
#: channels a commissioning needs from the table (name -> what it gives)
NEEDED = {"voltage": "the valve command u", "pressure": "the load pressure",
          "velocity": "the table velocity", "acceleration": "the table acceleration",
          "displacement": "the table displacement"}
RAMP_S = COMMISSION_RAMP_S  # cosine ramps at either end of the drive, s; left out of the spectra


@dataclass(frozen=True)
class ProbeConfig:
    """What the commissioning plays (docs/commissioning.md §1–2)."""

    probe_hz: float = COMMISSION_PROBE_HZ
    level_fraction: float = COMMISSION_LEVEL_FRACTION
    seconds: float = COMMISSION_DRIVE_S
    segment: float = COMMISSION_SEGMENT_S
    hold: float = COMMISSION_HOLD_S
    low_segment: float = COMMISSION_LOW_SEGMENT_S
    top_hz: float = COMMISSION_TOP_HZ
    seed: int = SEED

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class Measurements:
    """Cross-spectra with the drive and the noise at rest, all SI.

    ``spectra[name]`` is S_{r,x}(f) of channel x with the drive r (x's units · m / Hz); the
    frequency response from u to x is ``spectra[x] / spectra["voltage"]``.
    """

    fs: float
    frequency: np.ndarray
    spectra: dict
    coherence: dict
    noise: dict
    levels: dict
    peaks: dict = field(default_factory=dict)
    #: the same from the specimen drive (1 Hz to COMMISSION_LOW_TOP_HZ, flat acceleration)
    low_spectra: dict = field(default_factory=dict)
    low_coherence: dict = field(default_factory=dict)
    low_frequency: np.ndarray | None = None
    #: the two drives and their responses as played (broadband, specimen) with the Welch
    #: segment of each, for the spectra of the friction-corrected force (commission/friction.py)
    records: list = field(default_factory=list)


def probe_settings(datasheet, probe_hz: float = COMMISSION_PROBE_HZ):
    """The data sheet with the first-contact loop as its TVC gains and no valve lead.

    kd = 2π f_probe A/K_q (a displacement loop of velocity constant 2π f_probe on the data
    sheet's flow gain), no velocity or acceleration feedback, the data sheet's feedforward.
    """
    h = datasheet.controller_hydraulics
    kd = 2 * math.pi * probe_hz * h.piston_area / h.flow_gain
    gains = dict(datasheet.gains, tvc=TVCGains(kd=kd, kv=0.0, ka=0.0, feedforward=True))
    return dataclasses.replace(datasheet, gains=gains, model_valve=None, model_valve_lag=0.0)


def check_channels(info) -> None:
    """Refuse, before anything moves, a table that does not report what the fit needs."""
    missing = [f"{name} ({what})" for name, what in NEEDED.items() if name not in info.channels]
    if missing:
        raise InputError(f"backend {info.name}: commissioning needs the channels "
                         f"{', '.join(missing)}; declare them in the rig's handshake")


def measuring_drive(limits, mass: float, fs: float, config: ProbeConfig,
                    top: float | None = None, tilt: float = COMMISSION_DRIVE_TILT,
                    seed_offset: int = 0) -> Trace:
    """Random drive, m: acceleration amplitude ∝ f^tilt from 1 Hz to ``top`` (default the
    measuring band's), cosine ramps.

    The broadband drive's acceleration rises as √f (``tilt`` 0.5): the table's response falls
    above its oil column and command filter, and the low frequencies have coherence to spare.
    The specimen drive (``tilt`` 0, ``top`` COMMISSION_LOW_TOP_HZ) puts all of its acceleration
    where specimens resonate, so that inertia outweighs friction there. Scaled so that RMS
    displacement, velocity, acceleration and force (``mass`` × acceleration) are each at most
    ``level_fraction`` of ``limits``: whichever binds sets the level, so a short stroke lowers
    it instead of refusing it.
    """
    n = int(round(config.seconds * fs))
    rng = np.random.default_rng(config.seed + seed_offset)
    f = np.fft.rfftfreq(n, 1.0 / fs)
    top = min(config.top_hz if top is None else top, 0.35 * fs)
    shape = np.where((f >= 1.0) & (f <= top), np.maximum(f, 1.0) ** tilt, 0.0)
    edge = (f > 0.5) & (f < 1.0)
    shape[edge] = np.sin(0.5 * np.pi * (f[edge] - 0.5) / 0.5) ** 2
    spec = shape * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    w = 2 * np.pi * np.where(f > 0, f, 1.0)
    disp = np.fft.irfft(-spec / w**2, n)
    vel = np.fft.irfft(1j * spec / w, n)
    acc = np.fft.irfft(spec, n)
    ramp = _ramp(n, int(RAMP_S * fs))
    rms = {"stroke": np.std(disp), "velocity": np.std(vel), "acceleration": np.std(acc),
           "force": mass * np.std(acc)}
    scale = min(config.level_fraction * scalar(getattr(limits, k)) / v for k, v in rms.items())
    return Trace(disp * scale * ramp, fs, "m", "commissioning drive",
                 meta={"rms": {k: float(v * scale) for k, v in rms.items()}})


def scalar(value) -> float:
    """A limit as one number: the smallest over the channels when given per channel."""
    return float(min(value)) if isinstance(value, tuple) else float(value)


def _ramp(n: int, m: int) -> np.ndarray:
    w = np.ones(n)
    r = 0.5 * (1 - np.cos(np.pi * np.arange(m) / m))
    w[:m], w[n - m:] = r, r[::-1]
    return w


def hold_noise(backend, config: ProbeConfig) -> dict:
    """RMS of every channel while the table holds still, SI (its mean removed)."""
    fs = backend.info.fs
    response = play_drive(backend, Trace(np.zeros(int(config.hold * fs)), fs, "m", "hold"))
    skip = int(0.25 * response.npts)  # the loop settles from first contact
    return {name: float(np.std(x[skip:] - np.mean(x[skip:])))
            for name, x in response.channels.items() if name in NEEDED}


def measure(backend, datasheet_mass: float, config: ProbeConfig) -> Measurements:
    """Hold, then play the measuring drive on an open session and form the spectra."""
    info = backend.info
    check_channels(info)
    noise = hold_noise(backend, config)
    fs = info.fs
    out, peaks, records = [], {name: 0.0 for name in NEEDED}, []
    for top, tilt, offset, segment in ((None, 0.5, 0, config.segment),
                                       (COMMISSION_LOW_TOP_HZ, 0.0, 1, config.low_segment)):
        drive = measuring_drive(info.limits, datasheet_mass, fs, config, top, tilt, offset)
        response = play_drive(backend, drive)
        channels = {name: response.channels[name] for name in NEEDED}
        f, spectra, coh = cross_spectra(drive.data, channels, fs, segment)
        for name in NEEDED:
            peaks[name] = max(peaks[name], float(np.max(np.abs(response.channels[name]))))
        out.append((f, spectra, coh, drive.meta["rms"]))
        records.append({"drive": drive.data, "segment": segment, **channels})
    (f, spectra, coh, levels), (low_f, low, low_coh, _) = out
    return Measurements(fs, f, spectra, coh, noise, levels, peaks, low, low_coh, low_f, records)


def cross_spectra(drive: np.ndarray, channels: dict, fs: float, segment: float):
    """(f, S_{r,x}, coherence) of every channel x with the drive r, the ramps left out."""
    from scipy.signal import coherence, csd

    skip = int(RAMP_S * fs)
    nper = int(segment * fs)
    r = drive[skip:-skip]
    spectra, coh = {}, {}
    for name, x in channels.items():
        f, spectra[name] = csd(r, x[skip:-skip], fs=fs, nperseg=nper)
        coh[name] = coherence(r, x[skip:-skip], fs=fs, nperseg=nper)[1]
    return f, spectra, coh
