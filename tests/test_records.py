"""Records library, AT2 and two-column reading, malformed input, `shaketest records` CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from shaketest.errors import InputError
from shaketest.signals.records import (
    RecordUnitsWarning,
    find_record,
    list_records,
    read_record,
    records_dir,
)
from shaketest.signals.units import G

NGA_HEADER = """PEER NGA STRONG MOTION DATABASE RECORD
Synthetic-01, 1/1/2000, Test Station, 90
ACCELERATION TIME SERIES IN UNITS OF {units}
NPTS=    {npts}, DT=   .0200 SEC,
"""
OLD_HEADER = """PACIFIC ENGINEERING AND ANALYSIS STRONG-MOTION DATA
 SYNTHETIC 01/01/00 0000, TEST STATION, 90
 ACCELERATION TIME HISTORY IN UNITS OF G
 {npts}    0.02000   NPTS, DT
"""


def _at2_body(values, per_line=5) -> str:
    rows = [values[i:i + per_line] for i in range(0, len(values), per_line)]
    return "".join("".join(f"{v:15.7E}" for v in row) + "\n" for row in rows)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


VALUES = [0.0, 0.01, -0.02, 0.03, -0.04, 0.05, -0.06, 0.07]  # g: a plausible ground motion


# ---------------------------------------------------------------- the shipped library


def test_index_matches_every_file():
    entries = list_records()
    assert len(entries) == 12
    for e in entries:
        tr = read_record(e.name)
        assert tr.npts == e.npts == tr.meta["original_npts"]
        assert tr.dt == pytest.approx(e.dt)
        assert np.max(np.abs(tr.data)) / G == pytest.approx(e.pga_g, abs=6e-5)
        assert tr.meta["component"] == e.component
        assert e.licence and e.source


def test_elcentro_is_rsn6_180():
    tr = read_record("elcentro")
    assert tr.units == "m/s^2" and tr.fs == 100.0 and tr.npts == 5372
    assert tr.meta["source_file"].endswith("RSN6_IMPVALL.I_I-ELC180-hor1.AT2")
    assert tr.meta["header"][1].startswith("Imperial Valley-02")
    assert tr.meta["original_units"].upper() == "G"
    # first sample of the file: .9984852E-03 g
    assert tr.data[0] == pytest.approx(0.9984852e-3 * G)
    np.testing.assert_array_equal(read_record("ElCentro-180").data, tr.data)
    assert find_record("elcentro-270").component == "270"


def test_records_dir_env_override(tmp_path, monkeypatch):
    _write(tmp_path, "x.AT2", NGA_HEADER.format(units="G", npts=8) + _at2_body(VALUES))
    _write(tmp_path, "index.toml", '[[record]]\nname = "tiny"\nfile = "x.AT2"\n'
           'component = "90"\ndt = 0.02\nnpts = 8\npga_g = 0.07\n')
    monkeypatch.setenv("SHAKETEST_RECORDS", str(tmp_path))
    assert records_dir() == tmp_path
    assert [e.name for e in list_records()] == ["tiny"]
    assert read_record("tiny").meta["name"] == "tiny"


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(InputError, match="unknown record 'nowhere'.*elcentro"):
        read_record("nowhere")
    with pytest.raises(InputError, match="no such record file"):
        read_record("missing/file.csv")


# ---------------------------------------------------------------- good files


def test_at2_nga_header(tmp_path):
    p = _write(tmp_path, "nga.AT2", NGA_HEADER.format(units="G", npts=8) + _at2_body(VALUES))
    tr = read_record(p)
    np.testing.assert_allclose(tr.data, np.array(VALUES) * G)
    assert tr.fs == pytest.approx(50.0)
    assert tr.meta["format"] == "peer-at2" and tr.meta["component"] == "90"


def test_at2_old_header_line(tmp_path):
    p = _write(tmp_path, "old.at2", OLD_HEADER.format(npts=8) + _at2_body(VALUES, 4))
    tr = read_record(p)
    np.testing.assert_allclose(tr.data, np.array(VALUES) * G)
    assert tr.dt == pytest.approx(0.02) and tr.meta["format"] == "peer-at2-old"
    bare = OLD_HEADER.format(npts=8).replace("   NPTS, DT", "")
    tr2 = read_record(_write(tmp_path, "bare.AT2", bare + _at2_body(VALUES)))
    np.testing.assert_array_equal(tr2.data, tr.data)


def test_at2_cm_units(tmp_path):
    p = _write(tmp_path, "cm.AT2", NGA_HEADER.format(units="CM/SEC/SEC", npts=8)
               + _at2_body(VALUES))
    with pytest.warns(RecordUnitsWarning):  # 0.07 cm/s^2 is 7e-5 g: a suspiciously weak motion
        tr = read_record(p)
    np.testing.assert_allclose(tr.data, np.array(VALUES) * 0.01)


def test_csv_with_unit_in_header(tmp_path):
    t = 1.5 + 0.005 * np.arange(6)
    a = np.array([0.0, 0.1, -0.2, 0.3, -0.1, 0.0])
    rows = "".join(f"{ti:.3f},{ai}\n" for ti, ai in zip(t, a, strict=True))
    tr = read_record(_write(tmp_path, "r.csv", "time (s),acceleration (g)\n" + rows))
    np.testing.assert_allclose(tr.data, a * G)
    assert tr.fs == pytest.approx(200.0) and tr.meta["t0"] == pytest.approx(1.5)


def test_text_with_comment_units_and_argument(tmp_path):
    body = "".join(f"{0.01 * i:.2f}  {v}\n" for i, v in enumerate(VALUES))
    with pytest.warns(RecordUnitsWarning):
        tr = read_record(_write(tmp_path, "r.txt", "# my record\n# units: gal\n" + body))
    np.testing.assert_allclose(tr.data, np.array(VALUES) * 0.01)
    tr2 = read_record(_write(tmp_path, "n.txt", body), units="m/s^2")
    np.testing.assert_allclose(tr2.data, VALUES)
    assert tr2.meta["original_units"] == "m/s^2"


# ---------------------------------------------------------------- malformed files

_GOOD_AT2 = NGA_HEADER.format(units="G", npts=8) + _at2_body(VALUES)
_COLS = "time,acc [g]\n0.00,0.1\n0.01,0.2\n0.02,0.3\n0.03,0.1\n"

MALFORMED = [
    # (file name, content, units argument, line named, message fragment)
    ("empty.AT2", "", None, 1, "empty file"),
    ("blank.csv", "\n  \n", None, 1, "empty file"),
    ("npts.AT2", NGA_HEADER.format(units="G", npts=9) + _at2_body(VALUES), None, 4,
     "NPTS=9 but the file holds 8"),
    ("nan.AT2", _GOOD_AT2.replace(f"{VALUES[6]:15.7E}", "            NaN"), None, 6,
     "NaN or inf"),
    ("token.AT2", _GOOD_AT2.replace(f"{VALUES[2]:15.7E}", "        0.0x1E0"), None, 5,
     "is not a number"),
    ("noheader.AT2", "PEER NGA\nx\ny\nz\n 0.1 0.2\n", None, 4, "no 'NPTS=..., DT=...'"),
    ("furlong.AT2", _GOOD_AT2.replace("UNITS OF G", "UNITS OF FURLONGS"), None, 3,
     "unknown acceleration units 'FURLONGS'"),
    ("conflict.AT2", _GOOD_AT2, "m/s^2", 3, "file states units 'G' but 'm/s^2' was given"),
    ("irregular.csv", _COLS.replace("0.02,0.3", "0.025,0.3"), None, 4, "irregular time step"),
    ("backwards.csv", _COLS.replace("0.02,0.3", "0.00,0.3"), None, 4, "time does not increase"),
    ("three.csv", _COLS.replace("0.01,0.2", "0.01,0.2,7"), None, 3, "3 columns, expected 2"),
    ("one.txt", "0.0\n0.1\n", "g", 1, "one column of samples and no time step"),
    ("header3.csv", "t,a,b\n0,1,2\n", None, 2, "3 columns, expected 2"),
    ("nan.csv", _COLS.replace("0.2", "nan"), None, 3, "NaN or inf"),
    ("word.csv", _COLS.replace("0.3", "abc"), None, 4, "'abc' is not a number"),
    ("units.csv", _COLS.replace("[g]", "[ft/s^2]"), None, 1, "unknown acceleration units"),
    ("nounits.csv", "time,acc\n0,1\n0.1,2\n", None, 2, "units not stated"),
    ("single.csv", "time,acc [g]\n0,1\n", None, 2, "a single sample"),
    ("onlyheader.csv", "# units: g\ntime,acc\n", None, 2, "no samples"),
]


@pytest.mark.parametrize("name, text, units, line, fragment", MALFORMED,
                         ids=[m[0] for m in MALFORMED])
def test_malformed_input_names_file_and_line(tmp_path, name, text, units, line, fragment):
    p = _write(tmp_path, name, text)
    with pytest.raises(InputError) as info:
        read_record(p, units=units)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}, line {line}:"), msg
    assert fragment in msg


def test_unknown_units_argument(tmp_path):
    p = _write(tmp_path, "n.txt", "0 1\n0.1 2\n")
    with pytest.raises(InputError, match=r"n\.txt: unknown acceleration units 'furlong'"):
        read_record(p, units="furlong")


# ---------------------------------------------------------------- CLI


@pytest.fixture(scope="module")
def cli():
    from shaketest.cli import records as records_cli

    app = typer.Typer()
    records_cli.register(app)

    @app.callback()
    def _root():
        pass

    runner = CliRunner()
    return lambda *args: runner.invoke(app, list(args))


def test_cli_list(cli):
    res = cli("records", "list", "--json")
    assert res.exit_code == 0, res.output
    names = [r["name"] for r in json.loads(res.output)["records"]]
    assert names[0] == "elcentro" and len(names) == 12


def test_cli_show_and_conditioning(cli):
    res = cli("records", "show", "elcentro", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["intensity"]["pga_g"] == pytest.approx(0.2808, abs=1e-4)
    assert 20 < out["intensity"]["significant_duration_5_95_s"] < 28
    assert out["conditioned"] is None
    res = cli("records", "show", "elcentro", "--pga", "0.26", "--json")
    cond = json.loads(res.output)["conditioned"]
    assert cond["corner_raised"] and cond["pgd_mm"] <= 45.0 + 1e-9
    assert cond["pga_g"] == pytest.approx(0.26)


def test_cli_no_fit_stroke_refuses(cli):
    from shaketest.errors import LimitError

    res = cli("records", "show", "elcentro", "--pga", "0.26", "--no-fit-stroke")
    assert res.exit_code != 0
    assert isinstance(res.exception, LimitError)
    assert "displacement" in str(res.exception) and "50 mm" in str(res.exception)


def test_cli_show_fits_the_drive_to_the_table_of_plant(cli, tmp_path):
    big = tmp_path / "big.toml"
    big.write_text('base = "paper"\n[limits]\nstroke = 0.1\n')  # a ±100 mm table
    on_paper = json.loads(cli("records", "show", "elcentro", "--pga", "0.26", "--json").output)
    on_big = json.loads(cli("records", "show", "elcentro", "--pga", "0.26", "--plant", str(big),
                            "--json").output)
    assert on_paper["conditioned"]["corner_raised"]  # ±50 mm: the corner goes up
    assert not on_big["conditioned"]["corner_raised"]  # ±100 mm holds the whole band
    assert on_big["conditioned"]["pgd_mm"] > 50.0
