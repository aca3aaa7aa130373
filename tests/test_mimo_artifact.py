"""The multi-channel impedance artifact: (f × outputs × inputs) datasets with channel names."""

import h5py
import numpy as np
import pytest
from scipy import signal

from shaketest.artifacts import write_artifact
from shaketest.chain.identify import identify, identify_mimo
from shaketest.chain.impedance_artifact import (
    impedance_artifact,
    mimo_impedance_artifact,
    read_impedance,
    read_mimo_impedance,
)
from shaketest.errors import ArtifactError
from shaketest.signals.trace import Trace

FS, BAND = 100.0, (1.0, 20.0)


def _mimo():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((6000, 2))
    b, a = signal.butter(2, 10.0, fs=FS)
    y = np.column_stack([signal.lfilter(b, a, x[:, 0]) + 0.3 * x[:, 1],
                         signal.lfilter(b, a, x[:, 1]) - 0.2 * x[:, 0]])
    return identify_mimo(Trace(x, FS, "m", "drive", channel_names=("x", "y")),
                         Trace(y, FS, "m/s^2", "acc", channel_names=("ax", "ay")), BAND)


def test_mimo_impedance_round_trips_with_channel_names(tmp_path):
    m = _mimo()
    path = write_artifact(tmp_path / "imp.h5", mimo_impedance_artifact(m, {"test": 1}, {}))
    with h5py.File(path) as f:  # the documented layout
        assert f["H"].shape == (m.frequency.size, 2, 2)
        assert f["H_inv"].shape == (m.frequency.size, 2, 2)
        assert f["coherence"].shape == (m.frequency.size, 2)
        assert f["coherence_ordinary"].shape == (m.frequency.size, 2, 2)
        assert f["spectra/G_xx"].shape == (m.frequency.size, 2, 2)
        assert f["H"].attrs["units"] == "(m/s^2)/m"
    back, art = read_mimo_impedance(path)
    assert back.frf.inputs == ("x", "y") and back.frf.outputs == ("ax", "ay")
    assert back.inverse.inputs == ("ax", "ay")
    for a, b in ((back.frf.H, m.frf.H), (back.H_inv, m.H_inv), (back.lam, m.lam),
                 (back.frf.coherence, m.frf.coherence), (back.spectra.G_yx, m.spectra.G_yx)):
        np.testing.assert_array_equal(a, b)
    assert back.band == m.band and art.attrs["method"] == "h1"
    with pytest.raises(ArtifactError, match="multi-channel impedance .* single-axis"):
        read_impedance(path)


def test_single_axis_artifact_reads_as_the_one_by_one_case(tmp_path):
    rng = np.random.default_rng(5)
    x = rng.standard_normal(6000)
    y = signal.lfilter(*signal.butter(2, 10.0, fs=FS), x)
    imp = identify(Trace(x, FS, "m", "drive"), Trace(y, FS, "m/s^2", "acc"), BAND)
    path = write_artifact(tmp_path / "imp1.h5", impedance_artifact(imp, {}, {}))
    m, _ = read_mimo_impedance(path)
    assert m.frf.is_siso and m.siso is not None
    np.testing.assert_array_equal(m.H_inv[:, 0, 0], imp.H_inv)


def test_edited_inverse_is_refused(tmp_path):
    path = write_artifact(tmp_path / "imp.h5", mimo_impedance_artifact(_mimo(), {}, {}))
    with h5py.File(path, "r+") as f:
        f["H_inv"][5, 0, 1] = f["H_inv"][5, 0, 1] * 2
    with pytest.raises(ArtifactError, match="not the regularised inverse"):
        read_mimo_impedance(path)


def test_multi_channel_trace_round_trips_through_an_artifact(tmp_path):
    from shaketest.artifacts import Artifact, read_artifact

    data = np.column_stack([np.arange(5.0), -np.arange(5.0)])
    art = Artifact("pretest")
    art.add_trace("drive", Trace(data, FS, ("m", "rad"), "drive", channel_names=("x", "yaw")))
    art.add_trace("one", Trace(np.arange(5.0), FS, "m", "one"))
    path = write_artifact(tmp_path / "p.h5", art)
    back = read_artifact(path, "pretest")
    t = back.trace("drive")
    assert t.channels == ("x", "yaw") and t.channel_units == ("m", "rad")
    np.testing.assert_array_equal(t.data, data)
    assert back.datasets["drive"].units == "per channel"
    one = back.trace("one")
    assert one.data.ndim == 1 and one.units == "m"
    with h5py.File(path, "r+") as f:
        f["drive"].attrs["channels"] = '["x"]'
    with pytest.raises(ArtifactError, match="dataset 'drive': .*channel names"):
        read_artifact(path, "pretest").trace("drive")


def test_mimo_identification_coherence_and_h1_under_output_noise():
    # a 2x2 FIR system (exact FRFs by freqz) with white output noise of known level: the
    # multiple coherence is Σ|H_oi|² / (Σ|H_oi|² + σ²) and H1 stays unbiased
    rng = np.random.default_rng(11)
    taps = {(0, 0): [1.0, 0.5], (0, 1): [0.3, -0.2], (1, 0): [-0.4, 0.1], (1, 1): [0.8, 0.3]}
    n, sigma = 400_000, np.array([0.5, 1.0])
    x = rng.standard_normal((n, 2))
    y = np.column_stack([sum(signal.lfilter(taps[o, i], 1.0, x[:, i]) for i in range(2))
                         for o in range(2)]) + sigma * rng.standard_normal((n, 2))
    from shaketest.chain.identify import SpectraConfig

    m = identify_mimo(Trace(x, FS, "m"), Trace(y, FS, "m/s^2"), BAND,
                      SpectraConfig(nperseg=256, prewhiten=False))
    sel = m.in_band()
    f = m.frequency[sel]
    H = np.stack([np.stack([signal.freqz(taps[o, i], 1.0, f, fs=FS)[1] for i in range(2)],
                           axis=1) for o in range(2)], axis=1)
    power = np.sum(np.abs(H) ** 2, axis=2)
    expected = power / (power + sigma ** 2)
    dev = m.frf.coherence[sel] - expected  # ≈ 3000 averages: a scatter of ≈ 0.006 per bin
    assert np.all(np.abs(dev.mean(axis=0)) < 0.005) and np.abs(dev).max() < 0.05
    err = m.frf.H[sel] - H
    assert np.all(np.abs(err.mean(axis=0)) < 0.01) and np.abs(err).mean() < 0.02
