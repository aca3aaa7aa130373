"""Averaged auto- and cross-spectra of drives and responses: the identification's spectral core.

One estimator for any number of channels (docs/theory.md §4, §4.1). Drive x (inputs) and
response y (outputs) are cut into Welch segments, each channel transformed once
(:class:`shaketest.signals.welch.Segments`), and averaged into the one-sided cross-spectral
matrices

    G_xx = <X Xᴴ>  (inputs × inputs),  G_yx = <Y Xᴴ>  (outputs × inputs),  G_yy = <Y Yᴴ>

per frequency, element [a, b] = <A_a B_b*> = ``scipy.signal.csd(b, a)``. The single-axis drive
and response are the 1 × 1 case: :func:`cross_spectra` returns S_ii = G_xx, S_oo = G_yy (as
``scipy.signal.welch``'s real PSD) and S_io = G_yx, with the same segments, window, detrend and
prewhitening as :func:`cross_spectral_matrices`. The drive is prewhitened by its exact second
difference and the known factor D2(f) undone (:class:`SpectraConfig`).

Spectral defaults: Hann window, 50 % overlap, mean removed per segment, segments of about 2
cycles of the band's lower edge (a power of two: 8192 samples = 8.2 s at 1 kHz for 0.25 Hz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import numbers
from ..errors import InputError
from ..signals.trace import Trace


@dataclass(frozen=True)
class SpectraConfig:
    """How the averaged spectra are estimated (scipy.signal.welch / csd).

    Parameters
    ----------
    nperseg : int, optional
        Segment length, samples. Default :func:`default_nperseg` (≈ 2 cycles of the band's lower
        edge, a power of two, at most the record length).
    overlap : float
        Fraction of a segment shared with the next one (0.5 for Hann).
    window : str
        Window name for scipy.signal.get_window.
    detrend : str or False
        Per-segment detrending (``"constant"`` removes sensor offsets).
    prewhiten : bool
        Estimate the drive's spectra from its second difference i″ (:func:`second_difference`)
        and undo the known factor exactly: S_ii = S_i″i″/|D2|², S_io = S_i″o/D2. In
        expectation this is the plain estimate; but the window then averages T = H/D2, which
        is nearly flat, instead of H ≈ −(2πf)² T, which is not, so the leakage bias of H at the
        band's lower edge drops from ≈ 7σ²/f² (σ² = 1/(3·segment²), Hann) to well under 0.1 %.
    """

    nperseg: int | None = None
    overlap: float = 0.5
    window: str = "hann"
    detrend: str | bool = "constant"
    prewhiten: bool = True


def welch_parameters(spectra) -> dict:
    """The Welch settings a set of spectra (single- or multi-channel) was estimated with."""
    return {"nperseg": spectra.nperseg, "noverlap": spectra.noverlap,
            "n_segments": spectra.n_segments, "window": spectra.window,
            "detrend": spectra.detrend, "prewhiten": spectra.prewhiten, "fs": spectra.fs}


@dataclass(frozen=True)
class Spectra:
    """Averaged one-sided auto- and cross-spectral densities of a drive i and output o.

    ``s_ii`` in i_units²/Hz, ``s_oo`` in o_units²/Hz, ``s_io`` = <I* O> in i_units·o_units/Hz.
    """

    frequency: np.ndarray
    s_ii: np.ndarray
    s_oo: np.ndarray
    s_io: np.ndarray
    fs: float
    nperseg: int
    noverlap: int
    n_segments: int
    window: str
    detrend: str | bool
    input_units: str
    output_units: str
    prewhiten: bool = False

    def parameters(self) -> dict:
        return welch_parameters(self)


@dataclass(frozen=True)
class MimoSpectra:
    """Averaged one-sided cross-spectral matrices, per frequency.

    ``G_xx`` (f × inputs × inputs), ``G_yx`` (f × outputs × inputs), ``G_yy``
    (f × outputs × outputs); element [a, b] is <A_a B_b*> (so G_yx[o, i] = csd(x_i, y_o)).
    """

    frequency: np.ndarray
    G_xx: np.ndarray
    G_yx: np.ndarray
    G_yy: np.ndarray
    fs: float
    nperseg: int
    noverlap: int
    n_segments: int
    window: str
    detrend: str | bool
    prewhiten: bool

    def parameters(self) -> dict:
        return welch_parameters(self)


def default_nperseg(fs: float, band: tuple[float, float], npts: int, cycles: float = 2.0) -> int:
    """Segment length, samples: the power of two ≥ ``cycles · fs / lo``, capped at ``npts``.

    Raises
    ------
    InputError
        If the record cannot hold one segment of 2 cycles of the lower band edge.
    """
    want = int(2 ** np.ceil(np.log2(cycles * fs / band[0])))
    n = want
    while n > npts:
        n //= 2
    if n < 2.0 * fs / band[0]:
        raise InputError(f"record of {npts / fs:.3g} s is too short to identify down to "
                         f"{band[0]:g} Hz (a segment needs ≥ {2.0 / band[0]:.3g} s); lengthen "
                         "--duration or raise the band's lower edge")
    return n


def require_enough_segments(npts: int, fs: float, band: tuple[float, float], n_inputs: int,
                            config: SpectraConfig = SpectraConfig()) -> None:
    """Refuse a pretest too short for H1 of ``n_inputs`` DOF (docs/multiaxis.md §9.6).

    G_xx is a sum of one rank-1 term per Welch segment, so with fewer segments than inputs it
    is singular and H1 = G_yx G_xx⁺ is the regulariser's, not the table's.

    Raises
    ------
    InputError
        Naming the pretest's length, its segments and the length it needs.
    """
    nperseg = config.nperseg or default_nperseg(fs, band, npts)
    step = nperseg - int(round(config.overlap * nperseg))
    n_seg = 1 + (npts - nperseg) // step if npts >= nperseg else 0
    if n_seg < n_inputs:
        need = (nperseg + (n_inputs - 1) * step) / fs
        raise InputError(f"pretest: {npts / fs:.3g} s gives {n_seg} spectral segments of "
                         f"{nperseg / fs:.3g} s, fewer than the {n_inputs} DOF it identifies "
                         f"(G_xx would be singular); lengthen the pretest (duration) to at "
                         f"least {need:.3g} s")


def second_difference(x: Trace) -> Trace:
    """(x[n+1] − 2x[n] + x[n−1]) fs², zeros outside the record (units/s²)."""
    y = np.convolve(x.data, [1.0, -2.0, 1.0], mode="same") * x.fs ** 2
    return x.processed("second difference", y, units=f"{x.units}/s^2", name=f"{x.name}''")


def second_difference_response(frequency: np.ndarray, fs: float) -> np.ndarray:
    """FRF of :func:`second_difference`: D2(f) = −4 fs² sin²(πf/fs) (real, zero-phase), 1/s²."""
    return -4.0 * fs ** 2 * np.sin(np.pi * np.asarray(frequency, dtype=float) / fs) ** 2


def _check_pair(drive: Trace, response: Trace) -> None:
    if not np.isclose(drive.fs, response.fs):
        raise InputError(f"drive at {drive.fs} Hz and response at {response.fs} Hz differ")
    if drive.npts != response.npts:
        raise InputError(f"drive has {drive.npts} samples, response {response.npts}")
    for t in (drive, response):
        if not np.all(np.isfinite(t.data)):
            raise InputError(f"{t.name or 'signal'} contains NaN or inf samples")


def _segments(drive: Trace, band: tuple[float, float], config: SpectraConfig):
    """The checked :class:`~shaketest.signals.welch.Segments` of a record of ``drive``'s length."""
    from ..signals.welch import Segments

    if config.nperseg is None:
        nperseg = default_nperseg(drive.fs, band, drive.npts)
    else:  # 0 is a bad segment, not the default
        nperseg = numbers.nperseg(config.nperseg, "nperseg")
    if nperseg > drive.npts:
        raise InputError(f"nperseg {nperseg} exceeds the record's {drive.npts} samples")
    noverlap = int(round(config.overlap * nperseg))
    return Segments(drive.fs, nperseg, noverlap, config.window, config.detrend)


def _columns(trace: Trace) -> list[np.ndarray]:
    data = trace.as_2d()
    return [data[:, k] for k in range(data.shape[1])]


def _matrix(segments, a: list, b: list, hermitian: bool = False) -> np.ndarray:
    """G[:, p, q] = <A_p B_q*> = csd(b_q, a_p) from the channels' transforms.

    A ``hermitian`` matrix (b is a) is estimated on and above its diagonal and mirrored,
    G[q, p] = conj(G[p, q]) (the diagonal too, whose imaginary part is rounding, ~1e-16 of
    its real part), so it is Hermitian to the bit off the diagonal.
    """
    G = np.empty((segments.frequencies.size, len(a), len(b)), dtype=complex)
    for p, sa in enumerate(a):
        for q, sb in enumerate(b):
            if hermitian and q < p:
                continue
            G[:, p, q] = segments.cross(sb, sa)
            if hermitian:
                G[:, q, p] = np.conj(G[:, p, q])
    return G


def _undo_prewhitening(frequency, fs, plain, whitened, power: int):
    """``plain`` with every bin but DC replaced by ``whitened / D2(f)**power`` (in place)."""
    g = second_difference_response(frequency, fs)
    nz = g != 0  # every bin but DC, which keeps the plain estimate
    shape = (-1,) + (1,) * (plain.ndim - 1)
    plain[nz] = whitened[nz] / (g[nz] ** power).reshape(shape)
    return plain


def _n_segments(npts: int, segments) -> int:
    return 1 + (npts - segments.nperseg) // (segments.nperseg - segments.noverlap)


def cross_spectral_matrices(drive: Trace, response: Trace, band: tuple[float, float],
                            config: SpectraConfig = SpectraConfig()) -> MimoSpectra:
    """G_xx, G_yx, G_yy of ``drive`` (n × inputs) → ``response`` (n × outputs), Welch.

    Every element on and above the diagonals of G_xx and G_yy, and every element of G_yx, is
    ``scipy.signal.csd`` of its pair to the bit (tests/test_spectra.py); below, and on the
    diagonal, G_xx and G_yy are mirrored conjugates. With
    prewhitening the drive's spectra are estimated from its second difference and the known
    factor D2(f) (real) undone, G_xx = G_x″x″/D2², G_yx = G_yx″/D2, except at DC.

    Raises
    ------
    InputError
        On mismatched rates or lengths, non-finite samples, a record too short for the band, or
        fewer segments than drive channels (:func:`require_enough_segments`).
    """
    _check_pair(drive, response)
    require_enough_segments(drive.npts, drive.fs, band, drive.n_channels, config)
    seg = _segments(drive, band, config)
    f = seg.frequencies
    sx = [seg.transform(x) for x in _columns(drive)]
    sy = [seg.transform(y) for y in _columns(response)]
    G_xx, G_yx = _matrix(seg, sx, sx, hermitian=True), _matrix(seg, sy, sx)
    G_yy = _matrix(seg, sy, sy, hermitian=True)
    if config.prewhiten:
        sw = [seg.transform(second_difference(drive.channel(k)).data)
              for k in range(drive.n_channels)]
        _undo_prewhitening(f, drive.fs, G_xx, _matrix(seg, sw, sw, hermitian=True), 2)
        _undo_prewhitening(f, drive.fs, G_yx, _matrix(seg, sy, sw), 1)
    return MimoSpectra(f, G_xx, G_yx, G_yy, float(drive.fs), seg.nperseg, seg.noverlap,
                       _n_segments(drive.npts, seg), config.window, config.detrend,
                       config.prewhiten)


def cross_spectra(drive: Trace, response: Trace, band: tuple[float, float],
                  config: SpectraConfig = SpectraConfig()) -> Spectra:
    """The 1 × 1 case: S_ii, S_oo, S_io of one drive → one response (Welch's method).

    ``S_io = scipy.signal.csd(drive, response)`` = <I* O> (G_yx), and the autos are
    ``scipy.signal.welch``'s real PSDs (the diagonals of G_xx, G_yy to rounding, without
    their rounding-level imaginary part), so H1 = S_io/S_ii; each signal is transformed once.

    Raises
    ------
    InputError
        On mismatched rates or lengths, non-finite samples or a record too short for the band.
    """
    _check_pair(drive, response)
    seg = _segments(drive, band, config)
    f = seg.frequencies
    s_response, s_drive = seg.transform(response.data), seg.transform(drive.data)
    s_oo, s_ii = seg.auto(s_response), seg.auto(s_drive)
    s_io = seg.cross(s_drive, s_response)
    if config.prewhiten:
        s_d2 = seg.transform(second_difference(drive).data)
        _undo_prewhitening(f, drive.fs, s_ii, seg.auto(s_d2), 2)
        _undo_prewhitening(f, drive.fs, s_io, seg.cross(s_d2, s_response), 1)
    return Spectra(f, s_ii, s_oo, s_io, float(drive.fs), seg.nperseg, seg.noverlap,
                   _n_segments(drive.npts, seg), config.window, config.detrend, drive.units,
                   response.units, config.prewhiten)
