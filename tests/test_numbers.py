"""Every number checked at the command line and in the API: one line, exit 2, before anything
is allocated or played (shaketest/numbers.py)."""

import math
import re

import pytest
from cli_helpers import run_cli

from shaketest import numbers
from shaketest.errors import InputError


@pytest.fixture(scope="module")
def impedance(tmp_path_factory):
    from shaketest.artifacts import write_artifact
    from shaketest.chain.impedance_artifact import identify_pretest
    from shaketest.chain.pretest import PretestConfig, pretest_stage

    folder = tmp_path_factory.mktemp("impedance")
    pretest_stage(PretestConfig(duration=20.0, band=(0.5, 20.0)), "sim", "linear", "pid", 0,
                  output=folder / "pretest.h5")
    _, art = identify_pretest(folder / "pretest.h5")
    return write_artifact(folder / "impedance.h5", art)


@pytest.fixture(scope="module")
def rrs_file(tmp_path_factory):
    from shaketest.synthesis.rrs import ieee693, write_rrs

    path = tmp_path_factory.mktemp("rrs") / "rrs.csv"
    write_rrs(ieee693("moderate", low=1.0), path)
    return path


CASES = [
    (["sine", "--seed", "-1"], "--seed -1: must be in 0–4294967295"),
    (["sweep", "--seed", "-1"], "--seed -1: must be in 0–4294967295"),
    (["beat", "--freq", "2", "--amplitude", "0.1", "--cycles", "100000000"],
     "--cycles 100000000 --beats 5: the 2.5e+08 s beat test would need about"),
    # the output's free space is checked first (the artifact would not fit either)
    (["pretest", "--duration", "1e7"],
     r"(--duration 1e\+07 s: the pretest would need about|pretest\.h5: needs about .* GB free)"),
    (["rig", "serve", "--port", "70000"], "--port 70000: must be in 0–65535"),
    (["rig", "serve", "--port", "-1"], "--port -1: must be in 0–65535"),
    (["records", "show", "elcentro", "--dt", "1e6"], "--dt 1e+06 s: must be at most 0.1 s"),
    (["records", "show", "elcentro", "--dt", "nan"], "--dt nan: must be a finite number"),
    (["iterate", "--dt", "0"], "--dt 0 s: must be positive"),
    (["identify", "--nperseg", "0"], "--nperseg 0: must be at least 16"),
    (["identify", "--nperseg", "1001"], "--nperseg 1001: must be even"),
    (["campaign", "run", "PLAN", "--output", "existing-file.h5"],
     "(--output )?existing-file.h5: is a file"),
    (["campaign", "run", "PLAN", "--output", "out", "--scheduler", "http://x"],
     "--scheduler http://x: not a Dask scheduler address"),
]


@pytest.mark.parametrize(("args", "message"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_a_bad_number_is_refused_in_one_line(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "existing-file.h5").write_bytes(b"not a folder")
    (tmp_path / "PLAN").write_text('[defaults]\nkind = "sine"\namplitude_g = 0.1\n'
                                   '[matrix]\nfreq_hz = [1.0]\n')
    code, _, err = run_cli(args, capsys)
    assert code == 2, err
    assert re.match(f"error: {message}" if "(" in message else re.escape(f"error: {message}"),
                    err), err
    assert err.count("\n") == 1
    assert not (tmp_path / "out").exists() and sorted(p.name for p in tmp_path.iterdir()) == [
        "PLAN", "existing-file.h5"]


def test_synthesize_seed_and_duration_are_refused(rrs_file, tmp_path, capsys):
    for args, message in ((["--seed", "-1"], "--seed -1: must be in 0–4294967295"),
                          (["--duration", "1e7"], "--duration 1e+07 s: the motion would need")):
        code, _, err = run_cli(["synthesize", "--rrs", rrs_file, "--output",
                                tmp_path / "m.csv", *args], capsys)
        assert code == 2 and err.startswith(f"error: {message}") and err.count("\n") == 1, err
    assert not (tmp_path / "m.csv").exists()


def test_invert_refuses_a_filter_of_a_hundred_million_taps_at_once(impedance, tmp_path,
                                                                   capsys):
    code, _, err = run_cli(["invert", impedance, "--taps", "100000000",
                            "--output", tmp_path / "inv.h5"], capsys)
    assert code == 2
    assert err.startswith("error: --taps 100000000: must be in 8–262144"), err
    assert not (tmp_path / "inv.h5").exists()


def test_the_api_checks_the_same_numbers():
    from shaketest.backends.emulator import EmulatorConfig
    from shaketest.backends.sim import SimBackend
    from shaketest.chain.pretest import PretestConfig, noise_drive
    from shaketest.sinetests.beat import BeatSpec, beat_drive

    with pytest.raises(InputError, match="seed -1"):
        SimBackend("paper", "pid", -1)
    with pytest.raises(InputError, match="port 70000"):
        EmulatorConfig(port=70000)
    with pytest.raises(InputError, match="the pretest would need"):
        noise_drive(PretestConfig(duration=1e7), 1000.0)
    with pytest.raises(InputError, match="--seed -1"):
        noise_drive(PretestConfig(seed=-1), 1000.0)
    with pytest.raises(InputError, match="beat test would need"):
        beat_drive(BeatSpec(2.0, 1.0, cycles=100_000_000), 1000.0)


def test_the_identification_refuses_a_zero_segment_instead_of_the_default():
    import numpy as np

    from shaketest.chain.identify import SpectraConfig, cross_spectra
    from shaketest.signals.trace import Trace

    x = Trace(np.random.default_rng(0).standard_normal(4096), 1000.0, "m", "drive")
    with pytest.raises(InputError, match="nperseg 0: must be at least 16"):
        cross_spectra(x, x.with_data(x.data, name="response"), (1.0, 20.0),
                         SpectraConfig(nperseg=0))


def test_memory_estimate_uses_the_free_memory(monkeypatch):
    monkeypatch.setattr(numbers, "available_bytes", lambda: 1e9)
    numbers.require_memory(1e6, 24, "small", "fix")  # 192 MB of 800 MB
    with pytest.raises(InputError, match=r"would need about 1.79 GiB .* 763 MiB"):
        numbers.require_memory(1e7, 24, "big", "fix")
    monkeypatch.setattr(numbers, "available_bytes", lambda: None)
    numbers.require_memory(1e12, 24, "unknown free memory", "not checked")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0, 0.0])
def test_a_sample_interval_must_be_finite_and_positive(bad):
    with pytest.raises(InputError):
        numbers.sample_interval(bad)
