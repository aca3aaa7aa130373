"""MIMO identification and inversion on a synthetic 2×2 linear system, and the 1×1 case.

The system is two masses coupled by a spring (and stiffness-proportional damping), each driven
by its own force, each measured by its acceleration: two coupled second-order sections,
M ẍ + C ẋ + K x = f, y = ẍ. It is discretised with a zero-order hold (scipy.signal.cont2discrete)
and simulated with scipy.signal.lfilter, so its exact transfer matrix is the discrete one,
H(z) = C_d (zI − A_d)⁻¹ B_d + D_d at z = e^{j2πf/fs}, computed here independently of the code
under test.
"""

import numpy as np
import pytest
from axes_helpers import coupled_masses, simulate
from scipy import signal

from shaketest.chain.identify import (
    MimoImpedance,
    SpectraConfig,
    cross_spectra,
    cross_spectral_matrices,
    h1_matrix,
    identify,
    identify_mimo,
)
from shaketest.chain.inversion_quality import identity_error, matrix_frequency_response
from shaketest.chain.invert import (
    apply_inverse,
    apply_matrix_inverse,
    design_inverse,
    design_matrix_inverse,
)
from shaketest.chain.regularize import tikhonov_inverse, tikhonov_lambda
from shaketest.errors import InputError
from shaketest.signals.trace import Trace

FS = 200.0
BAND = (1.0, 20.0)
NPERSEG = 16384  # 82 s segments: the leakage of the modes' decay stays ≈ 1e-4 of the output
DURATION = 600.0  # s: 13 averages
TAPS = 4096  # 20 s


def _system():
    """Discrete (A, B, C, D) of the coupled masses: modes 3.18 and 5.07 Hz, ζ ≈ 0.45 and 0.67."""
    return coupled_masses()


def _analytic(f):
    """The exact transfer matrix (f × 2 outputs × 2 inputs), (m/s²)/N."""
    Ad, Bd, Cd, Dd = _system()
    z = np.exp(2j * np.pi * np.asarray(f) / FS)
    return np.array([Cd @ np.linalg.solve(zk * np.eye(4) - Ad, Bd) + Dd for zk in z])


def _simulate(x):
    """Responses (n × 2) of the system to drives (n × 2) from rest."""
    return simulate(x)


@pytest.fixture(scope="module")
def identified():
    rng = np.random.default_rng(13)
    x = rng.standard_normal((int(DURATION * FS), 2))  # uncorrelated white forces, N
    drive = Trace(x, FS, "N", "drive", channel_names=("fx", "fy"))
    response = Trace(_simulate(x), FS, "m/s^2", "acceleration", channel_names=("ax", "ay"))
    return identify_mimo(drive, response, BAND, SpectraConfig(nperseg=NPERSEG))


def test_h1_matrix_recovers_the_analytic_transfer_matrix(identified):
    m = identified
    sel = m.in_band()
    H, Ha = m.frf.H[sel], _analytic(m.frequency[sel])
    # error relative to the matrix's size at each frequency (an element may pass through 0)
    norm_err = np.linalg.norm(H - Ha, ord=2, axis=(1, 2)) / np.linalg.norm(Ha, ord=2, axis=(1, 2))
    assert norm_err.max() < 0.01
    diag_err = np.abs(np.diagonal(H, axis1=1, axis2=2) / np.diagonal(Ha, axis1=1, axis2=2) - 1)
    assert diag_err.max() < 0.01
    assert m.frf.coherence[sel].min() > 0.999
    assert m.frf.coherence.shape == (m.frequency.size, 2)
    assert m.frf.ordinary.shape == (m.frequency.size, 2, 2)
    assert np.all((m.frf.ordinary >= 0) & (m.frf.ordinary <= 1))
    np.testing.assert_allclose(m.frf.condition[sel],
                               np.linalg.cond(Ha), rtol=0.02)
    assert m.frf.inputs == ("fx", "fy") and m.frf.outputs == ("ax", "ay")
    assert m.frf.units(0, 1) == "(m/s^2)/N"
    assert np.all(m.lam[sel] == 0.0)  # coherent and well-conditioned: H⁺ = pinv(H) in band


def test_matrix_inverse_fir_makes_the_system_an_identity_in_band(identified):
    # 20 s of taps (20 cycles of the band's lower edge) also smooth the estimate's scatter
    inv = design_matrix_inverse(identified, taps=TAPS)
    assert inv.h.shape == (TAPS, 2, 2) and inv.drives == ("fx", "fy")
    f = np.linspace(BAND[0], BAND[1], 381)
    assert identity_error(inv, f, _analytic(f)).max() < 0.01


def test_long_matrix_fir_inverts_the_identified_matrix_itself(identified):
    # the design, apart from the estimate: with 2 x nperseg taps H F = I on the grid
    inv = design_matrix_inverse(identified, taps=2 * NPERSEG)
    assert identity_error(inv, identified.frequency, identified.frf.H).max() < 0.001


def test_inverse_drive_through_the_system_reproduces_a_two_axis_reference(identified):
    inv = design_matrix_inverse(identified, taps=TAPS)
    rng = np.random.default_rng(4)
    n = int(120 * FS)
    sos = signal.butter(4, [2.0, 15.0], "bandpass", fs=FS, output="sos")
    r = signal.sosfiltfilt(sos, rng.standard_normal((n, 2)), axis=0)
    reference = Trace(r, FS, "m/s^2", "reference", channel_names=("ax", "ay"))
    drive = apply_matrix_inverse(reference, inv, pad=True)
    assert drive.channels == ("fx", "fy") and drive.units == "m"
    assert drive.start == pytest.approx(-inv.delay_samples / FS)
    y = _simulate(drive.data)[inv.delay_samples: inv.delay_samples + n]
    core = slice(int(20 * FS), n - int(20 * FS))
    err = np.sqrt(np.mean((y[core] - r[core]) ** 2, axis=0) / np.mean(r[core] ** 2, axis=0))
    assert err.max() < 0.01


def test_matrix_convolution_is_the_sum_of_element_convolutions():
    rng = np.random.default_rng(2)
    from shaketest.chain.invert import MatrixInverseFilter

    h = rng.standard_normal((16, 2, 3))
    inv = MatrixInverseFilter(h, 100.0, 5, (1.0, 10.0), 16, ("a", "b"), ("x", "y", "z"))
    r = rng.standard_normal((50, 3))
    d = apply_matrix_inverse(Trace(r, 100.0, "m/s^2"), inv)
    for i in range(2):
        want = sum(np.convolve(r[:, o], h[:, i, o])[5:55] for o in range(3))
        np.testing.assert_allclose(d.data[:, i], want, atol=1e-12)
    F = matrix_frequency_response(inv, np.array([3.0]), compensate_delay=False)
    k = np.arange(16)
    np.testing.assert_allclose(F[0], np.einsum("kio,k->io", h, np.exp(-2j * np.pi * 3.0 * k
                                                                     / 100.0)))
    with pytest.raises(InputError, match="2 channels but the inverse filter takes 3"):
        apply_matrix_inverse(Trace(r[:, :2], 100.0, "m/s^2"), inv)
    with pytest.raises(InputError, match="m/s\\^2 is needed"):
        apply_matrix_inverse(Trace(r, 100.0, ("m/s^2", "m", "m/s^2")), inv)


def _siso_pair():
    rng = np.random.default_rng(7)
    x = rng.standard_normal(int(120 * FS))
    b, a = signal.butter(2, 8.0, fs=FS)
    y = signal.lfilter(b, a, x) + 0.05 * rng.standard_normal(x.size)
    return Trace(x, FS, "m", "drive"), Trace(y, FS, "m/s^2", "acceleration")


def test_one_by_one_is_the_single_axis_path_bit_for_bit():
    drive, acc = _siso_pair()
    imp = identify(drive, acc, BAND)
    m = identify_mimo(drive, acc, BAND)
    assert isinstance(m, MimoImpedance) and m.frf.is_siso
    assert np.array_equal(m.frf.H[:, 0, 0], imp.H)
    assert np.array_equal(m.H_inv[:, 0, 0], imp.H_inv)
    assert np.array_equal(m.frf.coherence[:, 0], imp.coherence)
    # also from (n × 1) traces
    m2 = identify_mimo(Trace(drive.data[:, None], FS, "m"), Trace(acc.data[:, None], FS,
                                                                   "m/s^2"), BAND)
    assert np.array_equal(m2.H_inv, m.H_inv)
    inv, inv1 = design_inverse(imp, taps=2048), design_matrix_inverse(m, taps=2048)
    assert np.array_equal(inv1.h[:, 0, 0], inv.h_inv)
    ref = Trace(acc.data[:4000], FS, "m/s^2", "reference")
    for pad in (False, True):
        assert np.array_equal(apply_matrix_inverse(ref, inv1, pad).data,
                              apply_inverse(ref, inv, pad).data)
    # the lead-in of a padded drive is its start time; each step is in the history
    padded = apply_inverse(ref, inv, pad=True)
    assert padded.start == -padded.meta["lead_in_samples"] / FS == -inv.delay_samples / FS
    assert padded.history == ("inverse filter: 2048 taps, delay 1024",)


def test_one_by_one_general_formulas_reduce_to_the_single_axis_ones():
    drive, acc = _siso_pair()
    sp = cross_spectra(drive, acc, BAND)
    ms = cross_spectral_matrices(drive, acc, BAND)
    np.testing.assert_allclose(ms.G_xx[:, 0, 0].real, sp.s_ii, rtol=1e-10)
    np.testing.assert_allclose(ms.G_yx[:, 0, 0], sp.s_io, rtol=1e-10)
    imp = identify(drive, acc, BAND)
    H, multiple, ordinary = h1_matrix(ms)
    inb = imp.in_band()
    np.testing.assert_allclose(H[inb, 0, 0], imp.H[inb], rtol=1e-10)
    np.testing.assert_allclose(multiple[inb, 0], imp.coherence[inb], rtol=1e-9)
    np.testing.assert_allclose(ordinary[inb, 0, 0], imp.coherence[inb], rtol=1e-9)
    # H⁺ = (HᴴH + λI)⁻¹Hᴴ with the coherence λ is the single-axis Tikhonov weighting
    coh = np.where(imp.frequency > 0, imp.coherence, 1.0)
    lam = tikhonov_lambda(imp.H[:, None, None], coh[:, None], imp.coherence_min)
    Hp = tikhonov_inverse(imp.H[:, None, None], lam, imp.frequency, imp.band)
    np.testing.assert_allclose(Hp[1:, 0, 0], imp.H_inv[1:], rtol=1e-9, atol=0)


def test_low_coherence_and_ill_conditioning_shrink_the_inverse():
    H = np.array([[[1.0, 0.0], [0.0, 1e-3]]] * 3, dtype=complex)  # κ = 1000
    coh = np.array([[1.0, 1.0], [1.0, 1.0], [0.45, 1.0]])
    lam = tikhonov_lambda(H, coh, coherence_min=0.9, condition_max=100.0)
    assert lam[0] == pytest.approx(1e-4 - 1e-6)  # σ_max²/κ_max² − σ_min²
    assert lam[2] == pytest.approx(1.0)  # σ_max² (0.9/0.45 − 1), larger than the cond part
    Hp = tikhonov_inverse(H, lam, np.array([2.0, 3.0, 4.0]), (1.0, 10.0))
    # weakest direction: gain σ/(σ² + λ) = 1e-3/1e-4 = 10 (not 1000); strong one ≈ 1
    assert abs(Hp[0, 1, 1]) == pytest.approx(10.0)
    assert abs(Hp[0, 0, 0]) == pytest.approx(1.0 / (1.0 + lam[0]))
    assert abs(Hp[2, 0, 0]) == pytest.approx(0.5)


def test_refuses_mismatched_traces_in_one_line():
    x = np.zeros((1000, 2))
    with pytest.raises(InputError, match="samples"):
        identify_mimo(Trace(x, FS, "N"), Trace(x[:900], FS, "m/s^2"), BAND)
    with pytest.raises(InputError, match="Hz"):
        identify_mimo(Trace(x, FS, "N"), Trace(x, 2 * FS, "m/s^2"), BAND)
