"""A multi-axis run from an earlier identification (`iterate --plant biaxial --inverse RUN.h5`).

A short biaxial run identifies the table; a second run given its artifact plays no pretest, uses
that H and H⁺ bit for bit, and plays the same passes as the first (the same sessions and seeds).
Another rate or DOF is refused; another table or band is warned of.
"""

import numpy as np
import pytest
from cli_helpers import run_cli
from mimo_failing import patch_play, short_test

from shaketest.artifacts import file_digest, read_artifact
from shaketest.chain.earthquake import run_earthquake_test
from shaketest.chain.iterate import IterateConfig
from shaketest.errors import InputError, ShaketestWarning

PRETEST = 0  # the session seed of a run's pretest (short_test: seed 0)


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    path = tmp_path_factory.mktemp("mimo-first") / "run.h5"
    run_earthquake_test(short_test(), path)
    return path


def test_a_given_identification_replaces_the_pretest_bit_for_bit(first, tmp_path, monkeypatch):
    log = patch_play(monkeypatch)
    out = tmp_path / "second.h5"
    run_earthquake_test(short_test(inverse=str(first)), out)
    assert PRETEST not in {seed for seed, _ in log}  # no pretest was played
    a, b = read_artifact(first, "iterate-mimo"), read_artifact(out, "iterate-mimo")
    for key in ("impedance/H", "impedance/H_inv", "impedance/coherence"):
        assert np.array_equal(a.array(key), b.array(key)), key
    for key in ("passes/1/drive", "passes/2/acceleration", "baseline/drive"):
        assert np.array_equal(a.array(key), b.array(key)), key  # same inverse, same sessions
    ident = b.attrs["source"]["identification"]
    assert ident["inverse"] == str(first) and ident["file_digest"] == file_digest(first)
    assert ident["identification"] == a.attrs["source"]["identification"]
    assert b.attrs["parameters"]["inverse"] == str(first)


def test_an_identification_of_other_dof_or_the_output_itself_is_refused(first, tmp_path):
    with pytest.raises(InputError, match=r"identified for DOF x, y but .* has x, y, yaw"):
        run_earthquake_test(short_test(plant="3dof", inverse=str(first)),
                            tmp_path / "3dof.h5")
    with pytest.raises(InputError, match="the output is the --inverse input"):
        run_earthquake_test(short_test(inverse=str(first)), first)


def test_another_table_or_band_is_warned_of(first, tmp_path):
    other_band = IterateConfig(iterations=1, online_update=False, stop_on_stall=False,
                               band=(0.5, 20.0))
    with pytest.warns(ShaketestWarning, match=r"identified on 'sim:biaxial/backstepping', not "
                                              r"'sim:biaxial/pid'.*covers 0\.25-20 Hz"):
        run_earthquake_test(short_test(controller="pid", config=other_band,
                                            inverse=str(first)), tmp_path / "pid.h5")


def test_the_cli_takes_an_inverse_on_a_multi_axis_plant(first, tmp_path, capsys):
    out = tmp_path / "cli.h5"
    code, stdout, stderr = run_cli(["iterate", "--plant", "biaxial", "--record",
                                    "northridge-sylmar-090", "--pga", "0.1", "--axes", "x",
                                    "--iterations", "1", "--inverse", str(first), "-o", str(out)],
                                   capsys)
    assert code == 0, stderr
    art = read_artifact(out, "iterate-mimo")
    assert art.attrs["source"]["identification"]["inverse"] == str(first)
