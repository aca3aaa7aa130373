"""Resonance search: transmissibility of a specimen over the table, its peaks, and a modal fit.

Two estimates of the transmissibility T(f) = specimen acceleration / table acceleration are
made from a sweep (docs/qualification-sweep.md §4–5):

* the *tracked* one, cycle by cycle (:mod:`.tracking`), what a sine controller shows. A sweep
  passes a lightly damped resonance faster than its response settles (time constant
  1/(ζωₙ)), so this one is late and low at the peak: at 4 oct/min a 6 Hz, 3 % specimen peaks
  about 5 % high in frequency and 14 % low;
* the *spectral* one, H(f) = X_s(f)/X_t(f), the ratio of the Fourier transforms of the whole
  records (zero-padded, both starting and ending at rest). The specimen's response is its
  impulse response convolved with the table's motion whatever the sweep rate, so this ratio is
  the steady-state transmissibility, free of sweep-rate error, wherever the sweep put energy.

Peaks are found on the spectral estimate and each is fitted, near it, with the modal
transmissibility of a base-excited mode

    T(f) = 1 + g r² / (1 − r² + 2iζr),   r = f/fₙ,

which for g = 1 is the closed form of a base-excited SDOF, (1 + 2iζr)/(1 − r² + 2iζr)
(docs/qualification-sweep.md §5); g is that mode's participation at the measured point. Near
one mode of a larger specimen the others add a nearly constant background, so the fit is of
b + g r²/(1 − r² + 2iζr) (b = 1 for an SDOF).
The half-power bandwidth of the spectral peak is reported too, ζ ≈ (f₂ − f₁)/(2fₙ).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..defaults import RESONANCE_FIT_HALF_WIDTHS, RESONANCE_MIN_AMPLIFICATION

#: a peak must rise at least this high (|T|) to count as a resonance
MIN_AMPLIFICATION = RESONANCE_MIN_AMPLIFICATION
#: the fit uses the spectral estimate within this many half-power half-widths of the peak
FIT_HALF_WIDTHS = RESONANCE_FIT_HALF_WIDTHS


@dataclass(frozen=True)
class Resonance:
    """One resonance of the specimen.

    Attributes
    ----------
    frequency_hz : float
        Natural frequency fₙ of the fitted mode, Hz.
    damping_ratio : float
        ζ of the fitted mode (ratio of critical).
    amplification : float
        Peak |T| of the fitted mode (steady state).
    participation : float
        g of the fitted mode (1 for an SDOF specimen; negative for a mode whose point moves
        against the base).
    peak_frequency_hz, peak_amplification : float
        Where and how high the tracked (per-cycle) transmissibility peaked near it (NaN if no
        cycle was near).
    damping_half_power : float or None
        ζ from the spectral peak's half-power bandwidth (None if a side never fell to 1/√2).
    method : str
        ``"fit"``, or ``"half-power"`` if the fit failed and the peak's own values are given.
    """

    frequency_hz: float
    damping_ratio: float
    amplification: float
    participation: float
    peak_frequency_hz: float
    peak_amplification: float
    damping_half_power: float | None
    method: str = "fit"

    def as_dict(self) -> dict:
        return asdict(self)


def modal_transmissibility(f, fn: float, zeta: float, g: float = 1.0) -> np.ndarray:
    """T(f) = 1 + g r²/(1 − r² + 2iζr) (complex, dimensionless), r = f/fₙ (§5)."""
    r = np.asarray(f, dtype=float) / fn
    return 1.0 + g * r**2 / (1.0 - r**2 + 2j * zeta * r)


def sdof_transmissibility(f, fn: float, zeta: float) -> np.ndarray:
    """Closed-form base-excitation transmissibility (1 + 2iζr)/(1 − r² + 2iζr) of an SDOF."""
    r = np.asarray(f, dtype=float) / fn
    return (1.0 + 2j * zeta * r) / (1.0 - r**2 + 2j * zeta * r)


def spectral_transmissibility(table: np.ndarray, specimen: np.ndarray, fs: float,
                              band: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(f, H): X_s/X_t of the zero-padded records (Hz, complex) at the bins inside ``band``."""
    n = table.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    keep = (f >= band[0]) & (f <= band[1])
    xt = np.fft.rfft(table, nfft)[keep]
    xs = np.fft.rfft(specimen, nfft)[keep]
    return f[keep], xs / xt


def half_power(f: np.ndarray, mag: np.ndarray, i: int) -> tuple[float, float] | None:
    """Frequencies (Hz) either side of peak ``i`` where ``mag`` falls to peak/√2, interpolated
    linearly; None if it does not fall that far on one side."""
    level = mag[i] / np.sqrt(2.0)
    lo = np.flatnonzero(mag[:i] < level)
    hi = np.flatnonzero(mag[i + 1:] < level)
    if lo.size == 0 or hi.size == 0:
        return None
    a, b = lo[-1], i + 1 + hi[0]
    f1 = np.interp(level, [mag[a], mag[a + 1]], [f[a], f[a + 1]])
    f2 = np.interp(level, [mag[b], mag[b - 1]], [f[b], f[b - 1]])
    return float(f1), float(f2)


def local_mode(f, fn: float, zeta: float, g: float, b: float) -> np.ndarray:
    """b + g r²/(1 − r² + 2iζr): one mode over a real background b, the other modes' share
    near this one (b = 1 and g = 1 for an SDOF specimen; §5)."""
    return modal_transmissibility(f, fn, zeta, g) - 1.0 + b


def fit_mode(f: np.ndarray, h: np.ndarray, fn0: float, zeta0: float
             ) -> tuple[float, float, float, float] | None:
    """Least-squares (fₙ, ζ, g, b) of :func:`local_mode` to complex ``h`` at ``f``.

    The first g comes from the peak, where the resonant term is −ig/(2ζ). None when the fit
    does not converge to a mode inside the data (fₙ at the window's edge, ζ at a bound).
    """
    from scipy.optimize import least_squares

    def residual(p):
        d = local_mode(f, *p) - h
        return np.concatenate([d.real, d.imag])

    peak = h[np.argmin(np.abs(f - fn0))]
    g0 = float(np.clip(-2.0 * zeta0 * peak.imag, -9.0, 9.0)) or 1.0
    sol = least_squares(residual, [fn0, zeta0, g0, 1.0], x_scale=[fn0, zeta0, abs(g0), 1.0],
                        bounds=([f[0], 1e-4, -10.0, -10.0], [f[-1], 0.5, 10.0, 10.0]))
    fn, zeta, g, b = (float(v) for v in sol.x)
    if not sol.success or not f[0] < fn < f[-1] or not 1e-4 < zeta < 0.5:
        return None
    return fn, zeta, g, b


def peak_of_mode(fn: float, zeta: float, g: float, b: float = 1.0) -> float:
    """Largest |T| of the fitted mode over its background, over 0.5–2 fₙ."""
    grid = fn * np.linspace(0.5, 2.0, 20001)
    return float(np.max(np.abs(local_mode(grid, fn, zeta, g, b))))


def find_resonances(f_spec: np.ndarray, h_spec: np.ndarray, freq: np.ndarray,
                    tracked: np.ndarray, min_amplification: float = MIN_AMPLIFICATION
                    ) -> list[Resonance]:
    """Resonances of the spectral transmissibility, each fitted with a mode (§5).

    Peaks are looked for on |H| (steady state: the tracked estimate ripples after a lightly
    damped peak, where the specimen's free decay beats against the sweep); each peak's
    half-power bandwidth gives the first ζ and the window of the fit.

    Parameters
    ----------
    f_spec, h_spec : ndarray
        The spectral estimate (:func:`spectral_transmissibility`), Hz and complex.
    freq, tracked : ndarray
        Cycle frequencies (Hz) and the complex tracked transmissibility: its largest |T|
        near each resonance is reported beside the fit.
    min_amplification : float
        Peaks of |T| below this are not resonances.
    """
    from scipy.ndimage import median_filter
    from scipy.signal import find_peaks

    mag = median_filter(np.abs(h_spec), size=5, mode="nearest")
    peaks, _ = find_peaks(mag, height=min_amplification, prominence=0.5 * min_amplification)
    found = []
    for i in peaks:
        fp = float(f_spec[i])
        hp = half_power(f_spec, mag, i)
        zeta_hp = None if hp is None else (hp[1] - hp[0]) / (2.0 * fp)
        zeta0 = zeta_hp if zeta_hp else 1.0 / (2.0 * mag[i])
        width = FIT_HALF_WIDTHS * max(zeta0, 0.005) * fp
        near = (f_spec > fp - width) & (f_spec < fp + width)
        cyc = (freq > fp - width) & (freq < fp + width)
        k = np.flatnonzero(cyc)[np.argmax(np.abs(tracked[cyc]))] if cyc.any() else None
        peak_f = float(freq[k]) if k is not None else float("nan")
        peak_a = float(np.abs(tracked[k])) if k is not None else float("nan")
        fit = fit_mode(f_spec[near], h_spec[near], fp, zeta0) if near.sum() >= 6 else None
        if fit is None:
            found.append(Resonance(fp, zeta0, float(mag[i]), 1.0, peak_f, peak_a, zeta_hp,
                                   "half-power"))
            continue
        fn, zeta, g, b = fit
        found.append(Resonance(fn, zeta, peak_of_mode(fn, zeta, g, b), g, peak_f, peak_a,
                               zeta_hp))
    return found
