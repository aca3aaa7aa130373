"""`shaketest commission` end to end: its JSON fields, TABLE.toml usable as --plant and as
--table, and a commissioner that never sees the truth."""

import json
import tomllib

import pytest
from typer.testing import CliRunner

from shaketest.backends.sim import SimBackend
from shaketest.cli.main import app
from shaketest.commission.run import commission
from shaketest.plant.presets import load_preset
from shaketest.plant.table import knowledge_of, with_controller_of


@pytest.fixture(scope="module")
def commissioned(tmp_path_factory):
    out = tmp_path_factory.mktemp("c") / "TABLE.toml"
    res = CliRunner().invoke(app, ["commission", "--plant", "lab", "--output", str(out),
                                   "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), out


def test_the_json_has_every_field(commissioned):
    s, out = commissioned
    assert set(s["valve"]) >= {"order", "bandwidth_hz", "damping"}
    assert set(s["oil_column"]) >= {"frequency_hz", "damping"}
    for key in ("moving_mass_kg", "specimen", "friction", "noise", "margins", "table"):
        assert key in s
    assert set(s["margins"]) == {"pid", "tvc", "backstepping"} and s["table"] == str(out)
    # lab: a 100 Hz first-order valve, a 71.6 Hz oil column, 200 kg (plant/presets)
    assert s["valve"]["order"] == 1
    assert s["valve"]["bandwidth_hz"] == pytest.approx(100.0, rel=0.10)
    assert s["oil_column"]["frequency_hz"] == pytest.approx(71.575, rel=0.05)
    assert s["moving_mass_kg"] == pytest.approx(200.0, rel=0.03)
    assert s["noise"]["acceleration"] == pytest.approx(0.01, rel=0.1)
    # the designed backstepping loop on the table against its twin's analytic FRF
    v = s["verification"]
    assert v["tripped"] is None and v["median_difference"] < 0.03
    # the friction is measured, not the data sheet's (lab's controllers believe 360 / 600 N,
    # 0.06 m/s; the table has 300 / 500 N, 0.05 m/s)
    fr = s["friction"]
    assert fr["source"] == "identified"
    assert fr["coulomb_n"] == pytest.approx(300.0, rel=0.05)
    assert fr["static_n"] == pytest.approx(500.0, rel=0.05)
    assert fr["stribeck_velocity_m_s"] == pytest.approx(0.05, rel=0.1)
    # the sines on the table against the twin's own simulation, friction included
    assert v["sines_tripped"] is None and len(v["sines"]) >= 3
    for row in v["sines"]:
        assert row["ratio_to_prediction"] == pytest.approx(1.0, abs=0.05)
        assert abs(row["phase_difference_deg"]) < 5.0


def test_the_table_file_is_a_plant_and_a_table(commissioned):
    s, out = commissioned
    twin = load_preset(str(out))
    assert twin.valve.bandwidth == pytest.approx(s["valve"]["bandwidth_hz"])
    assert twin.model_valve == twin.valve  # the controllers cancel the fitted valve
    doc = tomllib.loads(out.read_text())
    assert doc["commissioning"]["backend"].startswith("sim:")
    assert "margins" in doc["commissioning"] and "date" in doc["commissioning"]
    assert doc["controller_model"]["friction"]["coulomb"] == pytest.approx(
        s["friction"]["coulomb_n"])
    sines = doc["commissioning"]["verification"]["sines"]
    assert sines["frequency_hz"] == [r["frequency_hz"] for r in s["verification"]["sines"]]
    for name, d in s["margins"].items():
        for key, value in d["gains"].items():
            assert doc["controllers"][name][key] == pytest.approx(value)
    on_lab = load_preset(f"lab@{out}")
    assert on_lab.hydraulics == load_preset("lab").hydraulics
    assert on_lab.controller_hydraulics == twin.hydraulics


def test_the_commissioner_never_sees_the_truth():
    """A table whose truth is far from its data sheet: the fit follows the table, and the
    commissioner is handed only sessions without a ``plant`` attribute."""
    truth = load_preset("lab", {"valve.bandwidth": 70.0, "payload.mass": 260.0,
                                "hydraulics.bulk_modulus": 9e8})
    seen = []

    class Hidden:
        def __init__(self, backend):
            self._b, self.info = backend, backend.describe()

        def __getattr__(self, name):
            seen.append(name)
            if name in ("open", "play", "ramp_down", "close", "describe"):
                return getattr(self._b, name)
            raise AttributeError(name)

        def __enter__(self):
            self._b.open()
            return self

        def __exit__(self, *exc):
            self._b.close()

    result = commission(lambda st, c: Hidden(SimBackend(with_controller_of(truth, st), c)),
                        knowledge_of(load_preset("lab")))
    assert set(seen) <= {"open", "play", "ramp_down", "close", "describe"}
    s = result.summary()
    assert s["valve"]["bandwidth_hz"] == pytest.approx(70.0, rel=0.10)
    assert s["moving_mass_kg"] == pytest.approx(260.0, rel=0.03)
    assert s["oil_column"]["frequency_hz"] == pytest.approx(
        truth.derived()["oil-column frequency"], rel=0.05)


def test_a_healthy_tables_designs_play_on_its_twin_unchanged(commissioned):
    """lab's designs play the pretest's drive on the twin at once: none is backed off, so the
    gains written are the linear design's (docs/commissioning.md §6.3); TABLE.toml says so."""
    import tomllib

    s, out = commissioned
    for name, d in s["margins"].items():
        tc = d["twin_check"]
        assert d["met"] and tc["played"] and tc["backed_off"] == 0, name
        assert tc["stopped"] == [""] and len(tc["tried"]) == 1
    written = tomllib.loads(out.read_text())["commissioning"]["twin_check"]
    assert set(written) == {"pid", "tvc", "backstepping"}
    assert all(w["played"] for w in written.values())


def test_a_rehearsed_run_starts_the_table_from_the_twins_drive(commissioned, tmp_path):
    import h5py
    import numpy as np

    _, table = commissioned
    out = tmp_path / "run.h5"
    res = CliRunner().invoke(app, ["iterate", "--plant", "lab", "--table", str(table),
                                   "--rehearse", "--iterations", "1", "--pga", "0.15",
                                   "--output", str(out), "--json"])
    assert res.exit_code == 0, res.output
    r = json.loads(res.stdout)["rehearsal"]
    twin = tmp_path / "run.twin.h5"
    assert r["twin_artifact"] == str(twin) and r["twin_passes"] == 1
    with h5py.File(twin) as t, h5py.File(out) as a:
        # the table's first pass plays the twin's last drive (to the rounding of the splice
        # crossfade, which blends a drive with itself)
        np.testing.assert_allclose(a["iterations/01/drive"][()], t["iterations/01/drive"][()],
                                   rtol=1e-12, atol=1e-15)
        assert "rehearsal" in a.attrs["source"]
    # the twin predicts the table's first pass: within a percentage point in band
    assert abs(r["first_pass_inband"] - r["predicted_inband"]) < 0.01


def test_rehearse_needs_a_table(tmp_path):
    res = CliRunner().invoke(app, ["iterate", "--plant", "lab", "--rehearse", "--output",
                                   str(tmp_path / "r.h5")])
    assert res.exit_code != 0 and "--rehearse needs --table" in str(res.exception)
    assert not (tmp_path / "r.h5").exists()
