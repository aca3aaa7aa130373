"""Multi-channel artifacts for the report tests: a 2×2 impedance identified from a linear
system, and multi-axis iterate artifacts in the chain's ``iterate-mimo`` layout."""

import numpy as np
from scipy import signal

from shaketest.artifacts import Artifact, write_artifact
from shaketest.chain.identify import SpectraConfig, identify_mimo
from shaketest.chain.impedance_artifact import add_frf_group, mimo_impedance_artifact
from shaketest.signals.records import read_record
from shaketest.signals.trace import Trace

FS = 200.0
BAND = (1.0, 20.0)


def coupled_masses():
    """Discrete (A, B, C, D) of two masses coupled by a spring, forces in, accelerations out
    (the system of tests/test_identify_matrix.py)."""
    M = np.diag([1.0, 1.5])
    w1, w2, w12 = 2 * np.pi * 3.0, 2 * np.pi * 5.0, 2 * np.pi * 2.0
    K = np.array([[1.2 * w1 ** 2, -w12 ** 2], [-w12 ** 2, 1.5 * w2 ** 2]])
    C = 2.0 * M + 0.04 * K
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])
    B = np.vstack([np.zeros((2, 2)), Mi])
    Cy = np.hstack([-Mi @ K, -Mi @ C])
    return signal.cont2discrete((A, B, Cy, Mi), 1.0 / FS, "zoh")[:4]


def simulate(x):
    Ad, Bd, Cd, Dd = coupled_masses()
    y = np.zeros_like(x)
    for i in range(x.shape[1]):
        num, den = signal.ss2tf(Ad, Bd, Cd, Dd, input=i)
        for o in range(y.shape[1]):
            y[:, o] += signal.lfilter(num[o], den, x[:, i])
    return y


def identified_2x2(duration=120.0, seed=13):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((int(duration * FS), 2))
    drive = Trace(x, FS, "N", "drive", channel_names=("fx", "fy"))
    resp = Trace(simulate(x), FS, "m/s^2", "acceleration", channel_names=("ax", "ay"))
    return identify_mimo(drive, resp, BAND, SpectraConfig(nperseg=2048))


def write_impedance_2x2(path):
    mimp = identified_2x2()
    art = mimo_impedance_artifact(mimp, {"backend_name": "test", "provenance": {
        "controller": "none", "plant": "coupled masses"}}, {"name": "coupled masses"})
    write_artifact(path, art)
    return mimp


def elcentro_xy(seconds=30.0):
    """El Centro 1940, 180 on x and 270 on y, at its own 100 Hz, (n × 2) m/s²."""
    a, b = read_record("elcentro"), read_record("elcentro-270")
    n = int(seconds * a.fs)
    return np.column_stack([a.data[:n], b.data[:n]]), a.fs


def _disp(x, fs):
    """A smooth double integral (frequency domain, below 0.25 Hz held flat)."""
    n = x.shape[0]
    f = np.fft.rfftfreq(n, 1 / fs)
    w = 2 * np.pi * np.maximum(f, 0.25)
    return np.fft.irfft(-np.fft.rfft(x, axis=0) / (w ** 2)[:, None], n, axis=0)


def write_axes_iterate(path, ref, fs, passes, axes=("x", "y"), order=None, displacement=True,
                       frf=None, units="m/s^2"):
    """A multi-axis iterate artifact in the ``iterate-mimo`` layout the chain writes
    (shaketest.chain.mimo_iterate_artifact): ``ref`` (n × axes) and one (n × axes) achieved
    acceleration per pass; ``order`` permutes the stored response columns. Its ``metrics``
    entries hold no per-axis figures (so the report has none to compare with)."""
    art = Artifact("iterate-mimo")
    art.add_trace("reference", Trace(ref, fs, units, "reference", channel_names=axes))
    if displacement:
        art.add_trace("reference_displacement",
                      Trace(_disp(ref, fs), fs, "m", "reference", channel_names=axes))
    cols = list(range(len(axes))) if order is None else list(order)
    names = tuple(axes[c] for c in cols)
    col_units = (units,) * len(axes) if isinstance(units, str) else tuple(units[c] for c in cols)
    for k, ach in enumerate(passes, start=1):
        key = f"passes/{k}"
        art.add_trace(f"{key}/acceleration",
                      Trace(ach[:, cols], fs, col_units, "acc", channel_names=names))
        if displacement:
            art.add_trace(f"{key}/displacement", Trace(_disp(ach, fs)[:, cols], fs, "m",
                                                       "disp", channel_names=names))
        art.add_trace(f"{key}/drive", Trace(_disp(ach, fs), fs, "m", "drive",
                                            channel_names=axes))
    if frf is not None:
        add_frf_group(art, "impedance", frf)
    driven = [a for k, a in enumerate(axes) if np.any(ref[:, k] != 0)]
    art.attrs.update(parameters={"record": "elcentro", "pga_g": 0.2, "controller":
                                 "backstepping", "plant": "biaxial",
                                 "config": {"band": [0.25, 20.0], "iterations": len(passes)}},
                     dofs=list(axes), driven=driven,
                     metrics=[{"index": k} for k in range(1, len(passes) + 1)],
                     source={"backend_name": "test"})
    write_artifact(path, art)
    return art
