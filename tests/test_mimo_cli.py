"""`shaketest iterate` on a multi-axis plant dispatches to the MIMO chain; bad options refused."""

import json

from cli_helpers import run_cli

from shaketest.chain.mimo_iterate_artifact import read_mimo_iterate


def test_iterate_on_biaxial_runs_the_mimo_chain(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, stdout, _ = run_cli(["iterate", "--plant", "biaxial", "--record",
                               "northridge-sylmar-090", "--pga", "0.1", "--axes", "x",
                               "--iterations", "1", "--json", "-o", out], capsys)
    assert code == 0
    data = json.loads(stdout)
    assert data["driven"] == ["x"] and data["components"] == {"x": "northridge-sylmar-090"}
    assert data["baseline"]["coupling_rms_fraction"]["y"] >= 0
    assert len(data["iterations"]) == 1
    assert read_mimo_iterate(out).attrs["driven"] == ["x"]


def test_multiaxis_options_are_refused_on_a_single_axis_plant(capsys):
    code, _, err = run_cli(["iterate", "--plant", "paper", "--axes", "x"], capsys)
    assert code == 2 and "multi-axis plant" in err


def test_unknown_axis_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(["iterate", "--plant", "biaxial", "--components", "z=elcentro",
                            "-o", out], capsys)
    assert code == 2 and "axis 'z'" in err and not out.exists()


def test_an_online_update_asked_for_is_refused_on_a_multi_axis_plant(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(["iterate", "--plant", "biaxial", "--online-update", "-o", out],
                           capsys)
    assert code == 2 and "--online-update is not available on a multi-axis plant" in err
    assert not out.exists()
