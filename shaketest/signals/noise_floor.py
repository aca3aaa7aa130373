"""The noise floors of a run: what the declared sensor noise alone would give on this table and
record, criterion by criterion (docs/acceptance.md, "The floor"), and the out-of-band threshold
that depends on the same reference and noise.

White noise of variance σ² sampled at ``fs`` spreads evenly over 0 … fs/2, so a band
``[f1, f2]`` holds the fraction ``(f2 − f1)/(fs/2)`` of it (:func:`.band_metrics.noise_in_band`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .band_metrics import band_rms, noise_in_band
from .units import G


@dataclass(frozen=True)
class NoiseContext:
    """What the floors and the out-of-band threshold depend on: the reference and the noise.

    Parameters
    ----------
    acceleration_noise : float
        Declared sensor noise, m/s² RMS at ``fs`` (0: none declared, no floors).
    fs : float
        Data rate, Hz.
    samples : int
        Record length, samples.
    band : (float, float)
        The reference's band, Hz.
    reference_rms, reference_inband_rms, reference_peak : float
        RMS, RMS within ``band`` and peak of the reference, m/s².
    """

    acceleration_noise: float
    fs: float
    samples: int
    band: tuple
    reference_rms: float
    reference_inband_rms: float
    reference_peak: float

    @classmethod
    def of(cls, reference: np.ndarray, fs: float, band, acceleration_noise: float):
        """The context of a reference acceleration (m/s²) in its band (Hz)."""
        r = np.asarray(reference, dtype=float)
        return cls(float(acceleration_noise), float(fs), int(r.size),
                   (float(band[0]), float(band[1])), float(np.sqrt(np.mean(r * r))),
                   band_rms(r, fs, float(band[0]), float(band[1])),
                   float(np.max(np.abs(r))))

    def out_of_band_threshold(self, spec: dict) -> float:
        """The out-of-band error allowed, m/s² (docs/acceptance.md)."""
        return max(spec["out_of_band_noise_factor"] * self.acceleration_noise,
                   spec["out_of_band_reference_fraction"] * self.reference_rms)

    def floors(self) -> dict:
        """The value of each noise-limited criterion with sensor noise alone (None: not
        noise-limited, or no noise declared).

        * in-band RMS error ``σ_B / rms(B(r))``, σ_B the noise in the band;
        * in-band correlation ``1/√(1 + ε²)`` with that ε (a ceiling);
        * instantaneous peak error: the median largest |noise| of ``samples`` independent
          samples, ``σ Φ⁻¹((1 + 2^(−1/N))/2)``, over the reference's peak;
        * out-of-band error: the noise above the band, ``σ √((fs/2 − hi)/(fs/2))``, in g;
        * 50–500 Hz ratio: 1 (the noise alone is that content).
        """
        s = self.acceleration_noise
        if s <= 0 or self.reference_inband_rms <= 0:
            return {}
        from scipy.special import ndtri

        lo, hi = self.band
        eps = noise_in_band(s, self.fs, lo, hi) / self.reference_inband_rms
        n = max(self.samples, 1)
        peak = s * float(ndtri((1.0 + 2.0 ** (-1.0 / n)) / 2.0))
        return {"correlation": 1.0 / math.sqrt(1.0 + eps * eps), "inband_rms_error": eps,
                "instantaneous_peak_error": peak / self.reference_peak,
                "out_of_band_error": noise_in_band(s, self.fs, hi, None) / G,
                "high_band_ratio": 1.0}

    def as_dict(self) -> dict:
        return {"acceleration_noise_m_per_s2": self.acceleration_noise, "fs": self.fs,
                "samples": self.samples, "band_hz": list(self.band),
                "reference_rms_m_per_s2": self.reference_rms,
                "reference_inband_rms_m_per_s2": self.reference_inband_rms,
                "reference_peak_m_per_s2": self.reference_peak, "floors": self.floors()}
