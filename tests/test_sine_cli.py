"""The sine command end to end: artifacts, limits refused before anything runs, bad presets."""

import json
import subprocess
import sys

import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact
from shaketest.errors import ArtifactError


def test_sine_json_and_artifact(tmp_path, capsys):
    out = tmp_path / "sine.h5"
    code, stdout, _ = run_cli(["sine", "--controller", "backstepping", "--output", str(out),
                               "--json"], capsys)
    assert code == 0
    metrics = json.loads(stdout)
    assert metrics["acc_thd_fundamental_pct"] < 1.0
    art = read_artifact(out, "sine")
    assert art.attrs["fs"] == 1000.0 and art.attrs["schema_version"] == 1
    assert art.attrs["parameters"]["controller"] == "backstepping"
    assert art.attrs["metrics"]["acc_thd_fundamental_pct"] == pytest.approx(
        metrics["acc_thd_fundamental_pct"])
    assert all(ds.units for ds in art.datasets.values())
    assert {"drive", "response/acceleration", "response/displacement",
            "response/observer_z0"} <= set(art.datasets)
    with pytest.raises(ArtifactError, match="expected 'impedance'.*shaketest identify"):
        read_artifact(out, "impedance")


@pytest.mark.parametrize("args, message", [
    (["--freq", "0.5", "--amplitude", "0.2"], "displacement .* exceeds 50 mm"),
    (["--freq", "3", "--amplitude", "2"], "velocity .* exceeds 0.6 m/s"),
    (["--freq", "40", "--amplitude", "7"], "acceleration .* exceeds 6 g"),
    (["--freq", "-1"], "--freq must be a positive"),
    (["--amplitude", "0"], "--amplitude must be a positive"),
    (["--freq", "400"], "above a tenth"),
])
def test_sine_refuses_before_running(tmp_path, capsys, args, message):
    out = tmp_path / "sine.h5"
    code, _, err = run_cli(["sine", *args, "--output", str(out)], capsys)
    assert code != 0
    assert len(err.strip().splitlines()) == 1
    assert __import__("re").search(message, err), err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_force_limit_refused(tmp_path, capsys):
    heavy = tmp_path / "heavy.toml"
    heavy.write_text('base = "paper"\n[payload]\nmass = 500.0\n')
    code, _, err = run_cli(["sine", "--freq", "20", "--amplitude", "5", "--plant", str(heavy),
                            "--output", str(tmp_path / "s.h5")], capsys)
    m = __import__("re").search(r"force ([\d.]+) kN exceeds 22.2 kN", err)
    assert code != 0 and m, err
    # closed form: moving mass 500 kg x 5 g + 500 N of friction = 25.02 kN (the band-limited
    # check reads the true peak; central differences read 24.84 kN)
    assert float(m.group(1)) == pytest.approx((500.0 * 5 * 9.80665 + 500.0) / 1e3, rel=2e-3)


@pytest.mark.parametrize("body, key", [
    ('base = "paper"\n[friction]\nsigmaX = 1.0\n', "friction.sigmaX"),
    ('base = "paper"\n[hydraulics]\npiston_area = -1.0\n', "hydraulics.piston_area"),
    ('base = "paper"\n[valve]\nmodel = "magic"\n', "valve.model"),
    ('base = "paper"\n[payload]\nmass = "heavy"\n', "payload.mass"),
    ('base = "paper"\n[friction]\nstatic = 100.0\n', "friction.static"),
    ('base = "paper"\n[colour]\nx = 1\n', "colour"),
    ('base = "paper"\n[friction\n', "not valid TOML"),
])
def test_malformed_preset_names_the_key(tmp_path, capsys, body, key):
    bad = tmp_path / "bad.toml"
    bad.write_text(body)
    code, _, err = run_cli(["plant", "show", str(bad)], capsys)
    assert code != 0 and key in err and str(bad) in err


def test_plant_show_derived_quantities(capsys):
    code, stdout, _ = run_cli(["plant", "show", "paper", "--json"], capsys)
    d = json.loads(stdout)["derived"]
    assert code == 0
    assert d["k2"] == pytest.approx(7.95e-6, rel=1e-3)
    assert d["k4"] == pytest.approx(-2.544e10, rel=1e-3)
    assert d["k6"] == pytest.approx(1.677e9, rel=1e-3)
    assert d["oil-column frequency"] == pytest.approx(71.6, abs=0.1)
    assert d["oil-column damping ratio"] == pytest.approx(0.62, abs=0.01)
    assert d["max velocity at u_max"] == pytest.approx(0.66, abs=0.01)
    assert d["stall force at supply pressure"] == pytest.approx(33.4e3, rel=1e-2)


def test_cli_start_up_imports_nothing_heavy():
    code = ("import sys, shaketest.cli.main; "
            "print([m for m in ('numba', 'matplotlib', 'scipy', 'h5py') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_preset_base_path_is_relative_to_the_preset(tmp_path, monkeypatch):
    sub = tmp_path / "presets"
    sub.mkdir()
    (sub / "heavy.toml").write_text('base = "paper"\n[payload]\nmass = 300.0\n')
    (sub / "heavier.toml").write_text('base = "heavy.toml"\n[friction]\ncoulomb = 350.0\n')
    monkeypatch.chdir(tmp_path)
    from shaketest.plant.presets import load_preset

    p = load_preset(str(sub / "heavier.toml"))
    assert p.payload.mass == 300.0 and p.friction.coulomb == 350.0
