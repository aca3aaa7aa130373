"""The inverse impulse response h⁻¹ = IFFT(H⁻¹) (paper Step 2, Eq. 33) and its use d = r * h⁻¹.

H⁻¹ lives on the rfft grid of the identification (``nfft = nperseg`` points). Its IFFT is a
circular, two-sided impulse response: the acausal part (the inverse of a low-pass table leads
the reference) sits at the end of the circular buffer. :func:`design_inverse` rotates it by an
explicit ``delay_samples`` D, keeps ``taps`` samples and applies a Tukey window, giving a real,
causal FIR whose response is H⁻¹(f)·e^{−j2πfD/fs}. :func:`apply_inverse` convolves a reference
with it and removes the delay again. How well the FIR inverts a forward FRF is measured by
:mod:`.inversion_quality`.

A table of several DOF has an inverse matrix H⁺ (f × drives × references): each element h⁺_io
is designed exactly as the single-axis inverse, all with the same taps and delay, so the matrix
filter (:class:`MatrixInverseFilter`) has one delay, and the drive is the sum of the filtered
references, d_i[n] = Σ_o (r_o * h⁺_io)[n + D]. With one reference and one drive channel every
matrix function is the single-axis one.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .. import numbers
from ..errors import InputError
from ..signals.trace import Trace
from .inverse_refine import refine_inverse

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


def default_taps(fs: float, band: tuple[float, float], cycles: float = 8.0) -> int:
    """FIR length, samples: the power of two ≥ ``cycles · fs / lo``.

    H⁻¹ holds a band-limited double integration (acceleration → displacement) whose impulse
    response rings at the lower band edge for several of its periods; 8 periods keep the
    in-band error near 1 % at the edge and ≈ 0.2 % above 2·lo (measured, tests/test_invert.py).
    """
    return int(2 ** np.ceil(np.log2(cycles * fs / band[0])))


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


@dataclass(frozen=True)
class MatrixInverseFilter:
    """A real matrix FIR of H⁺ with one delay: ``h[k, i, o]`` from reference o to drive i.

    Parameters
    ----------
    h : ndarray
        (taps × drives × references), s² (drive m per reference m/s²).
    fs : float
        Hz.
    delay_samples : int
        D, the sample of time 0 of every element.
    band : (float, float)
        Hz.
    nfft : int
        Length of the grid it was designed on.
    drives, references : tuple of str
        Channel names of the drive (H's inputs) and of the reference (H's outputs).
    window : str
        Window applied to the coefficients.
    """

    h: np.ndarray
    fs: float
    delay_samples: int
    band: tuple[float, float]
    nfft: int
    drives: tuple[str, ...]
    references: tuple[str, ...]
    window: str = f"tukey({TUKEY_ALPHA})"

    @property
    def taps(self) -> int:
        return int(self.h.shape[0])

    def element(self, drive: int, reference: int) -> InverseFilter:
        """The single-axis :class:`InverseFilter` from reference channel to drive channel."""
        return InverseFilter(self.h[:, drive, reference], self.fs, self.delay_samples,
                             self.band, self.nfft, self.window)


def design_matrix_inverse(mimp, taps: int | None = None, delay: int | None = None,
                          tukey_alpha: float = TUKEY_ALPHA) -> MatrixInverseFilter:
    """h⁺ = IFFT(H⁺) per element, each by :func:`design_inverse`.

    ``mimp`` is a :class:`shaketest.chain.identify.MimoImpedance` (its H⁺, frequency, fs, band and
    channel names are used).

    The 1×1 filter is the single-axis filter of ``mimp.siso`` (or of H⁺ itself) bit for bit.
    """
    H_inv = mimp.inverse.H
    n_drive, n_ref = H_inv.shape[1], H_inv.shape[2]
    elements = {}
    for i in range(n_drive):
        for o in range(n_ref):
            source = SimpleNamespace(frequency=mimp.frequency, H_inv=H_inv[:, i, o],
                                     fs=mimp.fs, band=mimp.band)
            elements[i, o] = design_inverse(source, taps, delay, tukey_alpha)
    first = elements[0, 0]
    h = np.empty((first.taps, n_drive, n_ref))
    for (i, o), e in elements.items():
        h[:, i, o] = e.h_inv
    return MatrixInverseFilter(h, first.fs, first.delay_samples, first.band, first.nfft,
                               mimp.frf.inputs, mimp.frf.outputs, first.window)


def _check_matrix_reference(reference: Trace, inverse: MatrixInverseFilter) -> None:
    if reference.n_channels != len(inverse.references):
        raise InputError(f"reference {reference.name!r} has {reference.n_channels} channels "
                         f"but the inverse filter takes {len(inverse.references)} "
                         f"({', '.join(inverse.references)}); give one column per channel")
    if not np.isclose(reference.fs, inverse.fs):
        raise InputError(f"reference {reference.name!r} is sampled at {reference.fs:g} Hz but "
                         f"the inverse filter at {inverse.fs:g} Hz; resample the reference")
    bad = [u for u in reference.channel_units if u != "m/s^2"]
    if bad:
        raise InputError(f"reference {reference.name!r} has a channel in {bad[0]!r}; an "
                         "acceleration in m/s^2 is needed on every channel")
    if not np.all(np.isfinite(reference.data)):
        raise InputError(f"reference {reference.name!r} contains NaN or inf samples")


def filter_matrix(x: np.ndarray, inverse: MatrixInverseFilter) -> np.ndarray:
    """y_i[n] = Σ_o (x_o * h_io)[n + D] for (n × references) samples, (n × drives).

    The delay-aligned matrix convolution itself, on bare arrays of any units (e.g. a
    displacement through the FIR of H⁺ D₂, :mod:`shaketest.chain.mimo_iterate`).
    """
    x = np.asarray(x, dtype=float)
    y = np.empty((x.shape[0], inverse.h.shape[1]))
    for i in range(inverse.h.shape[1]):
        y[:, i] = filter_aligned(x[:, 0], inverse.element(i, 0))
        for o in range(1, inverse.h.shape[2]):
            y[:, i] += filter_aligned(x[:, o], inverse.element(i, o))
    return y


def apply_matrix_inverse(reference: Trace, inverse: MatrixInverseFilter,
                         pad: bool = False) -> Trace:
    """Drive d = h⁺ * r (n × drives, m) of a reference (n × references, m/s²).

    ``pad`` as in :func:`apply_inverse`: the reference is first padded
    by D zeros before and taps − 1 − D after, the drive then starts at t = −D/fs
    (``start``) and ``meta["lead_in_samples"] = D``. With one channel each way this is
    :func:`apply_inverse` itself.
    """
    if reference.n_channels == 1 and inverse.h.shape[1:] == (1, 1):
        return apply_inverse(reference.channel(0) if reference.data.ndim == 2 else reference,
                             inverse.element(0, 0), pad)
    _check_matrix_reference(reference, inverse)
    r = reference.as_2d()
    before = inverse.delay_samples if pad else 0
    if pad:
        r = np.pad(r, ((before, inverse.taps - 1 - before), (0, 0)))
    d = filter_matrix(r, inverse)
    meta = dict(reference.meta, lead_in_samples=before)
    step = f"matrix inverse filter: {inverse.taps} taps, delay {inverse.delay_samples}"
    return Trace(d, reference.fs, "m", "drive", meta, inverse.drives,
                 reference.start - before / reference.fs, reference.history + (step,))


from ..callable_module import make_callable  # noqa: E402  (docs/api.md)

make_callable(__name__, "shaketest.chain.invert:design_inverse")
