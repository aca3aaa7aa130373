"""The inverse impulse response h⁻¹ = IFFT(H⁻¹) (paper Step 2, Eq. 33) and its use d = r * h⁻¹.

H⁻¹ lives on the rfft grid of the identification (``nfft = nperseg`` points). Its IFFT is a
circular, two-sided impulse response: the acausal part (the inverse of a low-pass table leads
the reference) sits at the end of the circular buffer. :func:`design_inverse` rotates it by an
explicit ``delay_samples`` D, keeps ``taps`` samples and applies a Tukey window, giving a real,
causal FIR whose response is H⁻¹(f)·e^{−j2πfD/fs}. :func:`apply_inverse` convolves a reference
with it and removes the delay again. :func:`inversion_quality` measures how well the FIR inverts
a forward FRF: the in-band error of h * h⁻¹ against the delayed impulse, |H·F·e^{j2πfD/fs} − 1|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import numbers
from ..errors import InputError
from ..signals.trace import Trace

#: default Tukey taper fraction of the FIR window (flat in the middle 75 %)
TUKEY_ALPHA = 0.25
#: longest FIR, in multiples of the default (8 cycles of the band's lower corner, whose ringing
#: is down to 0.2 % above twice the corner): 16 times that adds nothing but cost, and a
#: filter of 10⁸ taps takes minutes to design and gigabytes to hold
MAX_TAPS_FACTOR = 16


@dataclass(frozen=True)
class InverseFilter:
    """A real FIR approximation of H⁻¹ with an explicit delay.

    Parameters
    ----------
    h_inv : ndarray
        FIR coefficients, m/(m/s²) = s² (d[n] = Σ_k h[k] r[n−k] maps m/s² to m).
    fs : float
        Sample rate, Hz.
    delay_samples : int
        D: the coefficient of time 0 of the two-sided inverse is ``h_inv[D]``.
    band : (float, float)
        Hz, band of the impedance it was made from.
    nfft : int
        Length of the frequency grid it was designed on (``taps ≤ nfft``).
    window : str
        Window applied to the coefficients.
    """

    h_inv: np.ndarray
    fs: float
    delay_samples: int
    band: tuple[float, float]
    nfft: int
    window: str = f"tukey({TUKEY_ALPHA})"

    @property
    def taps(self) -> int:
        return int(self.h_inv.size)

    @property
    def units(self) -> str:
        return "m/(m/s^2)"


@dataclass(frozen=True)
class InversionQuality:
    """In-band error of h * h⁻¹ against a delayed impulse: e(f) = |H F e^{j2πfD/fs} − 1|.

    ``max_error`` and ``rms_error`` are fractions (0.02 = 2 %); ``worst_frequency_hz`` is where
    the maximum is; ``error`` is e(f) at ``frequency`` (Hz).
    """

    max_error: float
    rms_error: float
    worst_frequency_hz: float
    frequency: np.ndarray
    error: np.ndarray

    def as_dict(self) -> dict:
        return {"max_error": self.max_error, "rms_error": self.rms_error,
                "worst_frequency_hz": self.worst_frequency_hz,
                "n_frequencies": int(self.frequency.size)}


def default_taps(fs: float, band: tuple[float, float], cycles: float = 8.0) -> int:
    """FIR length, samples: the power of two ≥ ``cycles · fs / lo``.

    H⁻¹ holds a band-limited double integration (acceleration → displacement) whose impulse
    response rings at the lower band edge for several of its periods; 8 periods keep the
    in-band error near 1 % at the edge and ≈ 0.2 % above 2·lo (measured, tests/test_invert.py).
    """
    return int(2 ** np.ceil(np.log2(cycles * fs / band[0])))


def _loglog_interp(f_new: np.ndarray, f: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Complex interpolation: log|z| linear in log f (exact for power laws), phase in f."""
    mag = np.abs(z)
    phase = np.interp(f_new, f, np.unwrap(np.angle(z)))
    lin = np.interp(f_new, f, mag)
    k = np.clip(np.searchsorted(f, f_new, side="right") - 1, 0, f.size - 2)
    m0, m1, f0, f1 = mag[k], mag[k + 1], f[k], f[k + 1]
    ok = (m0 > 0) & (m1 > 0) & (f0 > 0) & (f_new > 0)
    safe = np.where(ok, 1.0, 0.0)
    t = np.log(np.where(ok, f_new, 2.0) / np.where(ok, f0, 1.0)) / np.log(
        np.where(ok, f1, 2.0) / np.where(ok, f0, 1.0))
    logmag = np.log(np.where(ok, m0, 1.0)) + t * np.log(np.where(ok, m1, 1.0) /
                                                         np.where(ok, m0, 1.0))
    return np.where(ok, np.exp(logmag * safe), lin) * np.exp(1j * phase)


def refine_inverse(frequency: np.ndarray, H_inv: np.ndarray, fs: float,
                   band: tuple[float, float], nfft: int) -> np.ndarray:
    """``H_inv`` on the finer rfft grid k·fs/nfft.

    The band taper w_band (:func:`shaketest.chain.identify.band_weight`) is divided out, the rest
    q = H⁻¹/w_band (continued into the stop bands as the power law of its two outermost pass
    bins) is interpolated with log|q| linear
    in log f, exact for power laws such as the double integration H⁻¹ ≈ −1/(2πf)² that
    dominates the low band (a linear interpolation would be off by several % there), and
    its unwrapped phase linearly in f; w_band is then evaluated on the fine grid. On the
    original grid points the result equals ``H_inv`` (to rounding).
    """
    from .identify import band_weight

    f_old = np.asarray(frequency, dtype=float)
    w_old = band_weight(f_old, band)
    pas = np.flatnonzero(w_old > 0)
    if pas.size == 0:
        raise InputError(f"band {band[0]:g}–{band[1]:g} Hz holds no frequency of the grid")
    idx = np.clip(np.arange(f_old.size), pas[0], pas[-1])
    q = np.asarray(H_inv, dtype=complex)[idx] / w_old[idx]
    if pas.size >= 2:  # continue the power law of the first/last two pass bins outwards
        for edge, nxt, out in ((pas[0], pas[1], np.arange(1, pas[0])),
                               (pas[-1], pas[-2], np.arange(pas[-1] + 1, f_old.size))):
            if out.size and abs(q[edge]) > 0 and abs(q[nxt]) > 0:
                slope = np.log(abs(q[nxt]) / abs(q[edge])) / np.log(f_old[nxt] / f_old[edge])
                q[out] = q[edge] * (f_old[out] / f_old[edge]) ** slope
        q[0] = q[1]
    f = np.arange(nfft // 2 + 1) * fs / nfft
    return _loglog_interp(f, f_old, q) * band_weight(f, band)


def design_inverse(imp, taps: int | None = None, delay: int | None = None,
                   tukey_alpha: float = TUKEY_ALPHA) -> InverseFilter:
    """h⁻¹ = IFFT(H⁻¹) (Eq. 33) as a causal FIR of ``taps`` samples with delay D.

    Parameters
    ----------
    imp : shaketest.chain.identify.Impedance
        Uses ``imp.H_inv`` (regularised inverse FRF on the rfft grid k·fs/nfft, m/(m/s²), 0
        outside the band), ``frequency``, ``fs`` and ``band`` only, so a caller may pass
        ``dataclasses.replace(imp, H_inv=...)`` to design the filter of another response.
    taps : int, optional
        FIR length, ≥ 8. Default :func:`default_taps` (≈ 8 cycles of the band's lower edge:
        32768 = 32.8 s at 1 kHz for 0.25 Hz, in-band error ≈ 1 % there). When taps > nfft,
        H⁻¹ is first refined onto a grid of the next power-of-two multiple of nfft ≥ taps
        (:func:`refine_inverse`): the band-limited double integration in H⁻¹ rings for several
        seconds at the band's lower edge and needs the longer filter.
    delay : int, optional
        D, 0 ≤ D < taps (default taps // 2, centring the two-sided response).
    tukey_alpha : float
        Taper fraction of the Tukey window on the coefficients (0 = rectangular).

    Returns
    -------
    InverseFilter
        ``h[n] = w[n] · IFFT(H⁻¹)[(n − D) mod nfft]``, n = 0 … taps − 1.
    """
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import get_window

    f = np.asarray(imp.frequency, dtype=float)
    fs = float(imp.fs)
    nfft = 2 * (f.size - 1)
    if f.size < 2 or not np.allclose(f, np.arange(f.size) * fs / nfft, rtol=0, atol=1e-9 * fs):
        raise InputError("impedance frequencies are not an rfft grid k·fs/nfft; re-make it "
                         "with `shaketest identify`")
    longest = MAX_TAPS_FACTOR * default_taps(fs, imp.band)
    taps = default_taps(fs, imp.band) if taps is None else numbers.integer(
        taps, "--taps", 8, longest, f"{MAX_TAPS_FACTOR} times the default, "
        f"{8 * MAX_TAPS_FACTOR:g} cycles of the band's {imp.band[0]:g} Hz corner: the inverse "
        "has rung out long before")
    delay = taps // 2 if delay is None else int(delay)
    if not 0 <= delay < taps:
        raise InputError(f"delay {delay} samples must lie in [0, {taps})")
    n_design = nfft
    while n_design < taps:
        n_design *= 2
    H_inv = imp.H_inv if n_design == nfft else refine_inverse(f, imp.H_inv, fs, imp.band, n_design)
    h_circ = np.fft.irfft(np.asarray(H_inv, dtype=complex), n=n_design)
    h = np.roll(h_circ, delay)[:taps]
    w = get_window(("tukey", tukey_alpha), taps, fftbins=False) if tukey_alpha > 0 else 1.0
    return InverseFilter(h * w, fs, delay, (float(imp.band[0]), float(imp.band[1])),
                         n_design, f"tukey({tukey_alpha})")


def frequency_response(inverse: InverseFilter, frequency: np.ndarray,
                       compensate_delay: bool = True) -> np.ndarray:
    """The FIR's DTFT F(f) = Σ h[k] e^{−j2πfk/fs} at ``frequency`` (Hz), m/(m/s²).

    With ``compensate_delay`` it is multiplied by e^{+j2πfD/fs}, so it compares with H⁻¹.
    """
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import freqz

    f = np.asarray(frequency, dtype=float)
    _, F = freqz(inverse.h_inv, 1.0, worN=f, fs=inverse.fs)
    if compensate_delay:
        F = F * np.exp(2j * np.pi * f * inverse.delay_samples / inverse.fs)
    return F


def inversion_quality(inverse: InverseFilter, frequency: np.ndarray, H: np.ndarray,
                      mask: np.ndarray | None = None) -> InversionQuality:
    """In-band error of the FIR against a forward FRF H (drive m → acceleration m/s²).

    e(f) = |H(f) F(f) e^{j2πfD/fs} − 1| is the spectrum of (h * h⁻¹)[n] − δ[n − D] (the
    forward impulse response convolved with the inverse, against the delayed impulse) at the
    frequencies of ``inverse.band`` (and ``mask``, if given).
    """
    f = np.asarray(frequency, dtype=float)
    sel = (f >= inverse.band[0]) & (f <= inverse.band[1])
    if mask is not None:
        sel &= np.asarray(mask, dtype=bool)
    if not sel.any():
        raise InputError("no frequency of the band to evaluate the inverse at")
    F = frequency_response(inverse, f[sel])
    err = np.abs(np.asarray(H)[sel] * F - 1.0)
    i = int(np.argmax(err))
    return InversionQuality(float(err[i]), float(np.sqrt(np.mean(err ** 2))), float(f[sel][i]),
                            f[sel], err)


def _check_reference(reference: Trace, inverse: InverseFilter) -> None:
    if not np.isclose(reference.fs, inverse.fs):
        raise InputError(f"reference {reference.name!r} is sampled at {reference.fs:g} Hz but "
                         f"the inverse filter at {inverse.fs:g} Hz; resample the reference")
    if reference.units != "m/s^2":
        raise InputError(f"reference {reference.name!r} is in {reference.units!r}; an "
                         "acceleration in m/s^2 is needed")
    if not np.all(np.isfinite(reference.data)):
        raise InputError(f"reference {reference.name!r} contains NaN or inf samples")


def filter_aligned(x: np.ndarray, inverse: InverseFilter) -> np.ndarray:
    """``x`` through the FIR with its delay D removed: y[n] = (x * h)[n + D], len(y) = len(x).

    Overlap-add convolution (scipy.signal.oaconvolve); the acausal lead-in before sample 0 and
    the tail after the end are cut.
    """
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import oaconvolve

    full = oaconvolve(x, inverse.h_inv)
    return full[inverse.delay_samples: inverse.delay_samples + x.size]


def apply_inverse(reference: Trace, inverse: InverseFilter, pad: bool = False) -> Trace:
    """Drive d = r * h⁻¹ (Step 3), delay-compensated, m.

    Parameters
    ----------
    reference : Trace
        Acceleration r, m/s², at ``inverse.fs``.
    inverse : InverseFilter
    pad : bool
        False: d has r's length, d[n] = (r * h)[n + D], the acausal lead-in before t = 0 and
        the tail after the end are cut. True: r is first zero-padded by D samples before and
        taps − 1 − D after, so d holds the whole convolution; ``d.meta["lead_in_samples"] = D``
        and ``d.start`` = reference start − D/fs (d[D] is reference time 0). Use
        :func:`pad_reference` for the matching reference.
    """
    _check_reference(reference, inverse)
    r = pad_reference(reference, inverse).data if pad else reference.data
    d = filter_aligned(r, inverse)
    lead_in = inverse.delay_samples if pad else 0
    meta = dict(reference.meta, lead_in_samples=lead_in)
    step = f"inverse filter: {inverse.taps} taps, delay {inverse.delay_samples}"
    return Trace(d, reference.fs, "m", "drive", meta, start=reference.start - lead_in /
                 reference.fs, history=reference.history + (step,))


def pad_reference(reference: Trace, inverse: InverseFilter) -> Trace:
    """``reference`` with D zeros before and taps − 1 − D after (aligned with a padded d).

    Its start moves back by D/fs, so reference time 0 stays at t = 0.
    """
    before = inverse.delay_samples
    after = inverse.taps - 1 - inverse.delay_samples
    data = np.concatenate([np.zeros(before), reference.data, np.zeros(after)])
    return reference.processed(f"zero-padded by {before} + {after} samples", data,
                               meta=dict(reference.meta, lead_in_samples=before),
                               start=reference.start - before / reference.fs)


from ..callable_module import make_callable  # noqa: E402  (docs/api.md)

make_callable(__name__, "shaketest.chain.invert:design_inverse")
