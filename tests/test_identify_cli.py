"""`shaketest pretest | identify | invert | drive` end to end on the simulator, and bad input."""

import json
import re

import h5py
import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact
from shaketest.cli.main import main

SHORT = ["--plant", "linear", "--band", "0.5", "20", "--duration", "20"]



def ok(args, capsys):
    code, out, err = run_cli([*args, "--json"], capsys)
    assert code == 0, err
    return json.loads(out)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """pretest → identify → invert → drive, once (module scope), paths returned."""
    d = tmp_path_factory.mktemp("chain")
    p = {k: d / f"{k}.h5" for k in ("pretest", "impedance", "inverse", "drive")}
    for args in (["pretest", *SHORT, "--output", p["pretest"]],
                 ["identify", p["pretest"], "--output", p["impedance"]],
                 ["invert", p["impedance"], "--output", p["inverse"], "--taps", "16384"],
                 ["drive", "--record", "elcentro", "--pga", "0.1", "--inverse", p["inverse"],
                  "--output", p["drive"]]):
        with pytest.raises(SystemExit) as exc:
            main([str(a) for a in args] + ["--json"])
            raise SystemExit(0)
        assert exc.value.code == 0
    return p


def same_artifacts(a, b):
    """Every dataset and attribute equal, bit for bit, except the timestamp."""
    with h5py.File(a) as fa, h5py.File(b) as fb:
        ka, kb = [], []
        fa.visit(ka.append)
        fb.visit(kb.append)
        assert ka == kb
        for k in ka:
            if isinstance(fa[k], h5py.Dataset):
                assert fa[k].dtype == fb[k].dtype
                np.testing.assert_array_equal(fa[k][()], fb[k][()], err_msg=k)
                assert dict(fa[k].attrs) == dict(fb[k].attrs)
        attrs_a = {k: v for k, v in fa.attrs.items() if k != "created"}
        attrs_b = {k: v for k, v in fb.attrs.items() if k != "created"}
        assert attrs_a.keys() == attrs_b.keys()
        for k in attrs_a:
            assert attrs_a[k] == attrs_b[k], k


def test_chain_artifacts(chain):
    pre = read_artifact(chain["pretest"], "pretest")
    assert {"drive", "response/acceleration", "response/displacement", "response/velocity",
            "response/pressure"} <= set(pre.datasets)
    assert pre.attrs["fs"] == 1000.0 and pre.attrs["parameters"]["plant"] == "linear"
    imp = read_artifact(chain["impedance"], "impedance")
    assert {"frequency", "H", "H_inv", "H_inv_raw", "coherence", "weight", "spectra/S_ii",
            "spectra/S_oo", "spectra/S_io"} <= set(imp.datasets)
    assert imp.datasets["H"].units == "(m/s^2)/m" and imp.datasets["frequency"].units == "Hz"
    assert "Tikhonov" in imp.attrs["regularization"]
    src = imp.attrs["source"]
    assert src["input"] == str(chain["pretest"]) and len(src["file_digest"]) == 64
    assert src["provenance"]["plant"] == "linear"
    inv = read_artifact(chain["inverse"], "inverse")
    assert inv.attrs["taps"] == 16384 and inv.attrs["delay_samples"] == 8192
    assert inv.array("h_inv").shape == (16384,)
    assert inv.attrs["quality"]["max_error"] < 0.02
    drv = read_artifact(chain["drive"], "drive")
    d, r = drv.trace("drive"), drv.trace("reference")
    assert d.units == "m" and r.units == "m/s^2" and d.npts == r.npts
    assert drv.attrs["lead_in_samples"] == 8192
    assert drv.attrs["peaks"]["displacement_mm"] < 50


def test_library_impedance_is_the_cli_impedance(chain, tmp_path):
    # the command line only calls the library: the same pretest gives the same artifact,
    # model_deviation included
    from shaketest.artifacts import write_artifact
    from shaketest.chain.impedance_artifact import identify_pretest

    _, art = identify_pretest(chain["pretest"])
    assert art.attrs["model_deviation"]["max_magnitude_error_below_8hz"] < 0.02
    write_artifact(tmp_path / "library.h5", art)
    same_artifacts(tmp_path / "library.h5", chain["impedance"])


def test_identify_summary_on_linear(tmp_path, capsys):
    pre = tmp_path / "p.h5"
    ok(["pretest", *SHORT, "--output", pre], capsys)
    s = ok(["identify", pre, "--output", tmp_path / "i.h5"], capsys)
    assert s["band_hz"] == [0.5, 20.0] and s["method"] == "h1"
    assert s["min_coherence"] > 0.999 and 0.5 <= s["worst_frequency_hz"] <= 20
    dev = s["model_deviation"]
    assert dev["max_magnitude_error_below_8hz"] < 0.02
    assert dev["max_phase_error_deg_above_8hz"] < 2.0
    h2 = ok(["identify", pre, "--output", tmp_path / "h2.h5", "--method", "h2"], capsys)
    assert h2["method"] == "h2"


def test_identify_without_pretest_runs_it_and_writes_both(tmp_path, capsys):
    out = tmp_path / "imp.h5"
    s = ok(["identify", *SHORT, "--output", out], capsys)
    assert out.exists() and (tmp_path / "imp-pretest.h5").exists()
    assert s["pretest"]["artifact"] == str(tmp_path / "imp-pretest.h5")
    code, text, _ = run_cli(["identify", *SHORT, "--output", tmp_path / "x.h5",
                             "--pretest-output", tmp_path / "pp.h5"], capsys)
    assert code == 0 and "mean coherence" in text and (tmp_path / "pp.h5").exists()


def test_reruns_are_bit_identical(tmp_path, capsys, chain):
    args = ["pretest", *SHORT, "--seed", "3"]
    for name in ("a", "b"):
        ok([*args, "--output", tmp_path / f"pre-{name}.h5"], capsys)
    same_artifacts(tmp_path / "pre-a.h5", tmp_path / "pre-b.h5")
    for name in ("a", "b"):
        ok(["identify", chain["pretest"], "--output", tmp_path / f"imp-{name}.h5"], capsys)
        ok(["invert", chain["impedance"], "--output", tmp_path / f"inv-{name}.h5", "--taps",
            "4096"], capsys)
        ok(["drive", "--record", "elcentro", "--pga", "0.1", "--inverse", chain["inverse"],
            "--output", tmp_path / f"drv-{name}.h5"], capsys)
    for stem in ("imp", "inv", "drv"):
        same_artifacts(tmp_path / f"{stem}-a.h5", tmp_path / f"{stem}-b.h5")


def test_drive_and_iterate_default_to_the_same_pga(tmp_path, capsys, chain):
    """`drive` without --pga scales the record as `iterate` does (it kept the record's own
    0.281 g for El Centro while iterate took 0.26 g, so the README's chain used two references)."""
    from shaketest import defaults
    from shaketest.chain.earthquake import EarthquakeTest

    s = ok(["drive", "--record", "elcentro", "--inverse", chain["inverse"], "--output",
            tmp_path / "d.h5"], capsys)
    assert s["reference"]["pga_g"] == pytest.approx(defaults.PGA_G)
    assert EarthquakeTest().pga_g == defaults.PGA_G


def test_drive_from_a_two_column_file(tmp_path, capsys, chain):
    t = np.arange(0, 20, 0.01)
    a = 0.1 * np.sin(2 * np.pi * 2 * t) * np.sin(np.pi * t / 20) ** 2
    rec = tmp_path / "mine.csv"
    rows = (f"{ti:.2f},{ai:.6f}" for ti, ai in zip(t, a, strict=True))
    rec.write_text("time_s,acc_g\n" + "\n".join(rows))
    s = ok(["drive", "--record", rec, "--inverse", chain["inverse"], "--output",
            tmp_path / "d.h5", "--units", "g", "--pga", "0.1"], capsys)
    assert s["reference"]["pga_g"] == pytest.approx(0.1)
    # read as g: the file's own peak (band-passed) is scaled to 0.1 g by about 1
    assert s["reference"]["scale_factor"] == pytest.approx(0.1 / np.max(np.abs(a - a.mean())),
                                                           rel=0.01)
    # the table tracks displacement: the drive's peak is about a/ω² at 2 Hz
    assert s["displacement_mm"] == pytest.approx(0.1 * 9.80665 / (4 * np.pi) ** 2 * 1e3,
                                                 rel=0.05)


def refused(args, capsys, tmp_path, pattern, code_ne=0):
    before = set(tmp_path.iterdir())
    code, _, err = run_cli(args, capsys)
    assert code != code_ne
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: ")
    assert re.search(pattern, err), err
    assert set(tmp_path.iterdir()) == before, "something was written"


def test_band_the_rate_cannot_support(tmp_path, capsys):
    refused(["pretest", "--band", "0.5", "400", "--output", tmp_path / "p.h5"], capsys,
            tmp_path, "needs a data rate above")
    refused(["identify", "--band", "0.5", "400", "--output", tmp_path / "i.h5"], capsys,
            tmp_path, "needs a data rate above")


def test_pretest_over_the_limits(tmp_path, capsys):
    refused(["pretest", *SHORT, "--level", "0.6", "--output", tmp_path / "p.h5"], capsys,
            tmp_path, "refused, it would exceed .*displacement")


def test_drive_over_the_limits(tmp_path, capsys, chain):
    refused(["drive", "--record", "elcentro", "--pga", "7", "--inverse", chain["inverse"],
             "--output", tmp_path / "d.h5"], capsys, tmp_path, "exceeds the table's 6 g")


def test_truncated_foreign_wrong_kind_and_nan(tmp_path, capsys, chain):
    work = tmp_path / "in"
    work.mkdir()
    trunc = work / "trunc.h5"
    trunc.write_bytes(chain["pretest"].read_bytes()[:3000])
    foreign = work / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    nan = work / "nan.h5"
    nan.write_bytes(chain["impedance"].read_bytes())
    with h5py.File(nan, "r+") as f:
        s = f["spectra/S_io"][()]
        s[5] = np.nan
        f["spectra/S_io"][...] = s
    out = tmp_path / "o.h5"
    refused(["identify", trunc, "--output", out], capsys, tmp_path, "truncated|corrupt")
    refused(["identify", foreign, "--output", out], capsys, tmp_path, "not a shaketest")
    refused(["identify", chain["impedance"], "--output", out], capsys, tmp_path,
            "is a 'impedance' artifact, expected 'pretest'")
    refused(["invert", chain["pretest"], "--output", out], capsys, tmp_path,
            "expected 'impedance'")
    refused(["invert", nan, "--output", out], capsys, tmp_path, "spectra/S_io.*NaN")
    refused(["invert", work / "missing.h5", "--output", out], capsys, tmp_path, "no such")
    refused(["drive", "--record", "elcentro", "--inverse", chain["impedance"], "--output",
             out], capsys, tmp_path, "expected 'inverse'")
    refused(["identify", chain["pretest"], "--band", "0.1", "20", "--output", out], capsys,
            tmp_path, "only excited")
    refused(["invert", chain["impedance"], "--taps", "4", "--output", out], capsys, tmp_path,
            "--taps")


def test_iterate_never_writes_over_its_inverse(tmp_path, capsys, chain):
    """`iterate --inverse X.h5 --output X.h5` would replace the identification it starts from;
    refused before the table moves, with --overwrite too (docs/artifacts.md, "Outputs")."""
    import shutil

    from shaketest.artifacts import file_digest

    inverse = tmp_path / "inverse.h5"
    shutil.copy(chain["inverse"], inverse)
    digest = file_digest(inverse)
    for extra in ([], ["--overwrite"]):
        code, _, err = run_cli(["iterate", "--plant", "linear", "--iterations", "1",
                                "--inverse", inverse, "--output", inverse, *extra], capsys)
        assert code == 2 and "is also this command's input (--inverse" in err, err
        assert file_digest(inverse) == digest
        read_artifact(inverse, "inverse")
