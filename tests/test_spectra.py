"""The spectral core (chain/spectra.py) against scipy's own estimators, and the 1 × 1 case.

Every element of the cross-spectral matrices is ``scipy.signal.csd`` of its pair, the single-axis
autos are ``scipy.signal.welch``; with prewhitening, the drive's spectra are scipy's of its
second difference with D2(f) divided out. The matrices' 1 × 1 case is the single-axis spectra.
"""

import numpy as np
import pytest
from scipy import signal

from shaketest.chain.spectra import (
    SpectraConfig,
    cross_spectra,
    cross_spectral_matrices,
    second_difference_response,
)
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

FS, BAND, NPERSEG = 200.0, (1.0, 20.0), 512


def _signals(n_in: int, n_out: int, npts: int = 8192, seed: int = 3):
    """Drives (npts × n_in) of white noise and responses (npts × n_out) mixing them through
    short FIRs plus a little independent noise (so the matrices are full rank)."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((npts, n_in)) * 1e-3
    y = np.empty((npts, n_out))
    for o in range(n_out):
        y[:, o] = 1e-5 * rng.standard_normal(npts)
        for i in range(n_in):
            y[:, o] += signal.lfilter(rng.standard_normal(4), [1.0], x[:, i])
    drive = Trace(x, FS, "m", "drive", channel_names=tuple(f"d{i}" for i in range(n_in)))
    resp = Trace(y, FS, "m/s^2", "acc", channel_names=tuple(f"a{o}" for o in range(n_out)))
    return drive, resp


def _csd(a, b, detrend="constant"):
    return signal.csd(a, b, fs=FS, nperseg=NPERSEG, noverlap=NPERSEG // 2, detrend=detrend)


@pytest.mark.parametrize("detrend", ["constant", False])
def test_every_matrix_element_is_scipys_csd_to_the_bit(detrend):
    drive, resp = _signals(2, 3)
    config = SpectraConfig(nperseg=NPERSEG, detrend=detrend, prewhiten=False)
    ms = cross_spectral_matrices(drive, resp, BAND, config)
    x, y = drive.as_2d(), resp.as_2d()
    f, _ = _csd(x[:, 0], y[:, 0], detrend)
    assert np.array_equal(ms.frequency, f)
    for o in range(3):
        for i in range(2):
            assert np.array_equal(ms.G_yx[:, o, i], _csd(x[:, i], y[:, o], detrend)[1])
    for G, z in ((ms.G_xx, x), (ms.G_yy, y)):
        for p in range(z.shape[1]):
            for q in range(p, z.shape[1]):  # on and above the diagonal: csd; below: mirrored
                want = _csd(z[:, q], z[:, p], detrend)[1]
                assert np.array_equal(G[:, p, q], np.conj(want) if p == q else want)
        off = ~np.eye(z.shape[1], dtype=bool)  # Hermitian to the bit off the diagonal
        assert np.array_equal(G[:, off], np.conj(np.swapaxes(G, 1, 2))[:, off])
        diag = np.diagonal(G, axis1=1, axis2=2)  # real to rounding, positive
        assert np.all(diag.real[1:] > 0)
        assert np.abs(diag.imag).max() <= 1e-14 * diag.real.max()
    assert ms.n_segments == 1 + (8192 - NPERSEG) // (NPERSEG // 2)


def test_prewhitened_matrices_are_scipys_spectra_of_the_second_difference():
    drive, resp = _signals(2, 2)
    ms = cross_spectral_matrices(drive, resp, BAND, SpectraConfig(nperseg=NPERSEG))
    x, y = drive.as_2d(), resp.as_2d()
    w = np.column_stack([np.convolve(x[:, k], [1.0, -2.0, 1.0], mode="same") * FS ** 2
                         for k in range(2)])
    f, _ = _csd(x[:, 0], y[:, 0])
    g = second_difference_response(f, FS)
    for o in range(2):
        for i in range(2):
            want = _csd(w[:, i], y[:, o])[1]
            np.testing.assert_allclose(ms.G_yx[1:, o, i], want[1:] / g[1:], rtol=1e-12)
            assert ms.G_yx[0, o, i] == _csd(x[:, i], y[:, o])[1][0]  # DC keeps the plain one
            want = _csd(w[:, i], w[:, o])[1]
            np.testing.assert_allclose(ms.G_xx[1:, o, i], want[1:] / g[1:] ** 2, rtol=1e-12)


@pytest.mark.parametrize("prewhiten", [False, True])
def test_single_axis_spectra_are_welch_and_csd_and_the_matrices_one_by_one(prewhiten):
    drive, resp = _signals(1, 1)
    config = SpectraConfig(nperseg=NPERSEG, prewhiten=prewhiten)
    sp = cross_spectra(drive.channel(0), resp.channel(0), BAND, config)
    ms = cross_spectral_matrices(drive, resp, BAND, config)
    x, y = drive.as_2d()[:, 0], resp.as_2d()[:, 0]
    welch = signal.welch(y, fs=FS, nperseg=NPERSEG, noverlap=NPERSEG // 2)[1]
    assert np.array_equal(sp.s_oo, welch)  # the output's PSD is welch's to the bit
    assert np.array_equal(sp.s_io, ms.G_yx[:, 0, 0])  # one cross-spectrum, one estimator
    # the autos are the matrices' diagonals without their rounding-level imaginary part
    np.testing.assert_allclose(sp.s_ii, ms.G_xx[:, 0, 0].real, rtol=1e-14)
    np.testing.assert_allclose(sp.s_oo, ms.G_yy[:, 0, 0].real, rtol=1e-14)
    assert np.abs(ms.G_xx[:, 0, 0].imag).max() <= 1e-14 * sp.s_ii.max()
    if not prewhiten:
        assert np.array_equal(sp.s_ii, signal.welch(x, fs=FS, nperseg=NPERSEG,
                                                    noverlap=NPERSEG // 2)[1])
        assert np.array_equal(sp.s_io, _csd(x, y)[1])


def test_too_few_segments_for_the_drives_is_refused_in_one_line():
    drive, resp = _signals(3, 3, npts=900)  # 2 segments of 512
    with pytest.raises(InputError, match="fewer than the 3 DOF"):
        cross_spectral_matrices(drive, resp, BAND, SpectraConfig(nperseg=512))


def test_mismatched_lengths_are_refused():
    drive, resp = _signals(2, 2)
    with pytest.raises(InputError, match="samples"):
        cross_spectral_matrices(drive, resp.slice(0, 4096), BAND, SpectraConfig(nperseg=512))
