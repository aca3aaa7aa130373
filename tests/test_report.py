"""The report: self-contained HTML, one PDF page per figure, metrics recomputed from the stored
series, the response-spectrum check, and clean refusal of bad input without partial output."""

import base64
import json
import re

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import Artifact, read_artifact, write_artifact
from shaketest.chain.sine import distortion
from shaketest.errors import ArtifactError, InputError
from shaketest.report import style
from shaketest.report.acceptance import SpectrumCheck, spectrum_check
from shaketest.report.build import build_report, parse_formats
from shaketest.report.pdf import caption_fits
from shaketest.signals.metrics import compute_metrics, response_spectrum
from shaketest.signals.spectrum_judge import check_tolerance, outside_ranges
from shaketest.signals.trace import Trace
from shaketest.signals.units import G

FS = 200.0



def pdf_page_count(path) -> int:
    """Page objects in a PDF (``/Type /Page``, not ``/Pages``)."""
    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", path.read_bytes()))


# -- artifacts ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def real(tmp_path_factory):
    """A 2-pass El Centro run and a sine test on the simulated paper table."""
    from shaketest.backends import make_backend
    from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
    from shaketest.chain.iterate import IterateConfig
    from shaketest.chain.sine import SineSpec, run_sine, sine_artifact

    d = tmp_path_factory.mktemp("real")
    it = d / "run.h5"
    run_earthquake_test(EarthquakeTest(config=IterateConfig(iterations=2)), it)
    sine = d / "sine.h5"
    table = make_backend("sim", plant="paper", controller="backstepping")
    with table:
        res = run_sine(table, SineSpec(2.0, 0.2 * G))
    write_artifact(sine, sine_artifact(res, table.info, {
        "freq_hz": 2.0, "amplitude_g": 0.2, "controller": "backstepping", "plant": "paper",
        "backend": "sim", "seed": 0}))
    return {"iterate": it, "sine": sine}


@pytest.fixture(scope="module")
def built(real, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "out"
    return build_report([real["iterate"], real["sine"]], out), out


def band_noise(n: int, seed: int, lo=0.5, hi=15.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / FS)
    spec[(f < lo) | (f > hi)] = 0
    return np.fft.irfft(spec, n)


def synthetic_iterate(path, achieved_gain=None, tamper: dict | None = None, extra=None):
    """A small iterate artifact: 20 s at 200 Hz, one pass, metrics stored by compute_metrics.

    ``achieved_gain(f)`` shapes the achieved acceleration's spectrum (default: +1 % noise);
    ``extra(r)`` is added to it; ``tamper`` overwrites stored final metrics.
    """
    n = int(20 * FS)
    r = band_noise(n, 1)
    r *= 0.2 * G / np.max(np.abs(r))
    spec = np.fft.rfft(r)
    f = np.fft.rfftfreq(n, 1 / FS)
    if achieved_gain is None:
        a = r + 0.01 * np.std(r) * np.random.default_rng(2).standard_normal(n)
    else:
        a = np.fft.irfft(spec * achieved_gain(f), n)
    if extra is not None:
        a = a + extra(r)

    def disp(x):
        w = 2 * np.pi * np.maximum(f, 0.25)
        return np.fft.irfft(-np.fft.rfft(x) / w**2, n)

    ref, ach = Trace(r, FS, "m/s^2"), Trace(a, FS, "m/s^2")
    ref_d, ach_d = Trace(disp(r), FS, "m"), Trace(disp(a), FS, "m")
    m = compute_metrics(ref, ach, (0.25, 20.0), ref_d, ach_d).as_dict()
    art = Artifact("iterate")
    art.add_trace("reference/acceleration", ref)
    art.add_trace("reference/displacement", ref_d)
    fi = np.linspace(0, FS / 2, 257)
    H = -(2 * np.pi * fi) ** 2 + 0j
    for g in ("initial", "current"):
        art.add(f"impedance/{g}/frequency", fi, "Hz", band=[0.25, 20.0], method="h1",
                coherence_min=0.9, fs=FS)
        art.add(f"impedance/{g}/H", H, "(m/s^2)/m")
        art.add(f"impedance/{g}/coherence", np.ones_like(fi), "1")
    art.add_trace("iterations/01/drive", ref_d)
    art.add("iterations/01/response/acceleration", a, "m/s^2")
    art.add("iterations/01/response/displacement", ach_d.data, "m")
    art.attrs.update(
        parameters={"record": "synthetic", "pga_g": 0.2, "controller": "pid",
                    "plant": "paper", "config": {"band": [0.25, 20.0], "iterations": 1}},
        iterations=[{"index": 1, "complete": True, "frames_done": 2, "n_frames": 2,
                     "metrics": m}],
        final_metrics=dict(m, **(tamper or {})), source={"backend_name": "test"},
        conditioning={})
    write_artifact(path, art)
    return m


# -- HTML, PDF, PNG --------------------------------------------------------------------------

def test_html_embeds_every_figure_and_nothing_external(built):
    result, out = built
    html = (out / "report.html").read_text()
    srcs = re.findall(r"""src\s*=\s*["']?([^"' >]*)""", html, flags=re.I)
    assert len(srcs) == len(result.figures) == 6 + 3  # iterate; sine with observers
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    for bad in ("http:", "https:", "href=", "<script", "<link", "url(", "@import"):
        assert bad not in html.lower(), bad
    embedded = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html)
    for name, b64 in zip(result.figures, embedded, strict=True):
        assert base64.b64decode(b64) == (out / "figures" / name).read_bytes()
    from shaketest import __version__
    from shaketest.artifacts import file_digest

    assert f"shaketest {__version__}" in html
    for path in (result.runs[0]["artifact"], result.runs[1]["artifact"]):
        assert file_digest(path) in html  # provenance of every artifact
    assert {f.name for f in (out / "figures").iterdir()} == set(result.figures)


def test_pdf_has_one_page_per_figure_with_caption(built):
    result, out = built
    pages = pdf_page_count(out / "report.pdf")
    assert pages == result.pdf_pages
    assert result.pdf_figure_pages == len(result.figures)
    assert pages > len(result.figures)  # plus cover and section text pages
    html = (out / "report.html").read_text()
    captions = re.findall(r"<figcaption><b>Fig\. (\d+)\.</b> (.*?)</figcaption>", html)
    assert [int(n) for n, _ in captions] == list(range(1, len(result.figures) + 1))
    assert all(caption_fits(int(n), c) for n, c in captions)


def test_pngs_are_images_of_the_figure_size(built):
    from PIL import Image

    result, out = built
    for name in result.figures:
        with Image.open(out / "figures" / name) as im:
            w, h = im.size
        assert w == style.FIGSIZE[0] * style.DPI and 400 < h < style.FIGSIZE[1] * style.DPI


# -- acceptance ------------------------------------------------------------------------------

def test_report_metrics_are_recomputed_from_the_stored_series(built, real):
    result, _ = built
    art = read_artifact(real["iterate"], "iterate")
    last = max(e["index"] for e in art.attrs["iterations"] if e["complete"])
    key = f"iterations/{last:02d}/response"
    band = tuple(art.attrs["parameters"]["config"]["band"])
    mine = compute_metrics(art.trace("reference/acceleration"), art.trace(f"{key}/acceleration"),
                           band, art.trace("reference/displacement"),
                           art.trace(f"{key}/displacement"),
                           signal_band=tuple(art.attrs["conditioning"]["band_hz"])).as_dict()
    shown = result.runs[0]["metrics"]
    for k, v in mine.items():
        if v is None:  # e.g. the noise ratio of a table that declares no noise
            assert shown[k] is None and art.attrs["final_metrics"][k] is None
            continue
        assert shown[k] == pytest.approx(v, rel=1e-12)
        assert art.attrs["final_metrics"][k] == pytest.approx(v, rel=1e-9)
    assert result.runs[0]["agrees"] and result.agrees
    assert len(result.runs[0]["passes"]) == 2

    sine = read_artifact(real["sine"], "sine")
    s0, s1 = sine.attrs["window"]
    acc = sine.array("response/acceleration")[s0:s1]
    d = distortion(acc, 1000.0, 2.0, 0.2 * G, s0 / 1000.0)
    assert result.runs[1]["metrics"]["acc_thd_fundamental_pct"] == pytest.approx(
        100 * d.thd_fundamental, rel=1e-12)
    assert result.runs[1]["agrees"]


def test_tampered_stored_metric_is_flagged(tmp_path):
    true = synthetic_iterate(tmp_path / "t.h5", tamper={"peak_error_fraction": 0.5})
    result = build_report([tmp_path / "t.h5"], tmp_path / "out", "html")
    run = result.runs[0]
    assert not run["agrees"] and not result.agrees
    assert len(run["disagreements"]) == 1 and "peak_error_fraction" in run["disagreements"][0]
    assert run["metrics"]["peak_error_fraction"] == pytest.approx(true["peak_error_fraction"])
    html = (tmp_path / "out" / "report.html").read_text()
    assert "DISAGREES" in html and "DISAGREEMENT" in html


def test_spectrum_check_fails_and_names_the_frequencies(tmp_path):
    # achieved 50 % too strong above 8 Hz: the oscillators well above 8 Hz exceed +30 %
    synthetic_iterate(tmp_path / "s.h5", achieved_gain=lambda f: np.where(f > 8, 1.5, 1.0))
    result = build_report([tmp_path / "s.h5"], tmp_path / "out", "png")
    rs = result.runs[0]["response_spectrum"]
    f, ratio = np.array(rs["frequencies_hz"]), np.array(rs["trs_rrs"])
    art = read_artifact(tmp_path / "s.h5", "iterate")
    ref = art.trace("reference/acceleration")
    ach = art.trace("iterations/01/response/acceleration")
    direct = response_spectrum(ach, f).psa / response_spectrum(ref, f).psa
    np.testing.assert_allclose(ratio, direct, rtol=1e-12)
    assert not rs["passed"] and rs["line"].startswith("FAIL")
    high = f[direct > 1.3]
    assert high.size and high.min() > 8
    assert f"{high.min():.3g}" in rs["line"] and "high" in rs["line"]
    table = next(t for t in result.summary if t.title.startswith("Earthquake"))
    assert table.rows[-2][1].startswith("FAIL")
    assert result.summary[0].title == "Verdict"  # the verdict comes first


def _ring(r):
    """A 60 Hz sine of 5 % of the reference's RMS: far above the 2 % out-of-band threshold."""
    t = np.arange(r.size) / FS
    return 0.05 * np.sqrt(2) * np.std(r) * np.sin(2 * np.pi * 60 * t)


def test_out_of_band_error_fails_even_when_the_spectrum_passes(tmp_path, capsys):
    m = synthetic_iterate(tmp_path / "o.h5", achieved_gain=lambda f: 1.0, extra=_ring)
    assert m["out_of_band_passed"] is False
    result = build_report([tmp_path / "o.h5"], tmp_path / "out", "html")
    run = result.runs[0]
    assert run["response_spectrum"]["passed"] and run["agrees"]
    assert not run["out_of_band"]["passed"] and run["out_of_band"]["line"].startswith("FAIL")
    failing = [c["name"] for c in run["verdict"]["criteria"] if not c["passed"]]
    assert "out_of_band_error" in failing and not run["passed"]
    assert result.failures == [f"{run['label']}: {run['verdict']['line']}"]
    args = ["report", str(tmp_path / "o.h5"), "--format", "html", "--strict"]
    code, stdout, err = run_cli(args + ["--output", str(tmp_path / "strict")], capsys)
    assert code == 1 and "out_of_band_error" in err
    code, stdout, _ = run_cli(args + ["--output", str(tmp_path / "j"), "--json"], capsys)
    out = json.loads(stdout)
    assert code == 1 and out["runs"][0]["out_of_band"]["passed"] is False
    assert any("out_of_band_error" in f for f in out["failures"])


def test_artifact_without_band_metrics_is_judged_not_flagged(tmp_path):
    """An artifact made before the band metrics existed: they are recomputed and judged, and
    their absence is not a disagreement."""
    from shaketest.report.acceptance import BAND_KEYS

    synthetic_iterate(tmp_path / "old.h5", achieved_gain=lambda f: 1.0, extra=_ring)
    art = read_artifact(tmp_path / "old.h5", "iterate")
    strip = {"out_of_band_passed", "high_band_noise_ratio", *BAND_KEYS}
    art.attrs["final_metrics"] = {k: v for k, v in art.attrs["final_metrics"].items()
                                  if k not in strip}
    for e in art.attrs["iterations"]:
        e["metrics"] = {k: v for k, v in e["metrics"].items() if k not in strip}
    write_artifact(tmp_path / "old.h5", art)
    result = build_report([tmp_path / "old.h5"], tmp_path / "out", "html")
    assert result.agrees
    assert result.runs[0]["out_of_band"]["passed"] is False


def test_strict_exits_1_on_a_failed_spectrum_and_still_writes_the_report(tmp_path, capsys):
    synthetic_iterate(tmp_path / "s.h5", achieved_gain=lambda f: np.where(f > 8, 1.5, 1.0))
    args = ["report", str(tmp_path / "s.h5"), "--format", "html"]
    code, _, _ = run_cli(args + ["--output", str(tmp_path / "lax")], capsys)
    assert code == 0  # a FAIL is a finding, not an error, unless asked
    code, stdout, err = run_cli(args + ["--output", str(tmp_path / "strict"), "--strict"],
                                capsys)
    assert code == 1 and "FAIL" in stdout
    assert "1 finding(s)" in err and "trs_rrs_max" in err  # TRS/RRS above +30 % above 8 Hz
    assert (tmp_path / "strict" / "report.html").is_file()


def test_strict_passes_a_good_run(tmp_path, capsys):
    synthetic_iterate(tmp_path / "g.h5")
    code, _, err = run_cli(["report", str(tmp_path / "g.h5"), "--format", "html", "--output",
                            str(tmp_path / "o"), "--strict", "--json"], capsys)
    assert code == 0 and "finding" not in err


def test_outside_ranges_groups_runs_by_side():
    f = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    side = np.array([-1, -1, 0, 1, 0, 1])
    assert outside_ranges(f, side) == "1–2 Hz low, 4 Hz high, 6 Hz high"
    c = SpectrumCheck(f, np.array([0.8, 0.85, 1.0, 1.31, 1.3, 1.4]), np.ones(6), 0.05,
                      (-0.1, 0.3))
    assert list(c.side) == [-1, -1, 0, 1, 0, 1] and not c.passed
    ok = spectrum_check(Trace(band_noise(4000, 3), FS, "m/s^2"),
                        Trace(band_noise(4000, 3), FS, "m/s^2"))
    assert ok.passed and ok.line().startswith("PASS") and np.allclose(ok.ratio, 1)


@pytest.mark.parametrize("tol", [(0.1, 0.3), (-0.1, -0.2), (-1.0, 0.3), ("a", 1)])
def test_bad_tolerance_is_refused(tol):
    with pytest.raises(InputError, match="--tolerance"):
        check_tolerance(tol)


def test_formats_are_checked():
    assert parse_formats("pdf, HTML") == ("pdf", "html")
    with pytest.raises(InputError, match="--format docx"):
        parse_formats("html,docx")


# -- bad input leaves nothing behind ---------------------------------------------------------

def test_wrong_kind_and_corrupt_artifacts_are_refused(tmp_path):
    art = Artifact("drive")
    art.add_trace("drive", Trace(np.zeros(10), FS, "m"))
    write_artifact(tmp_path / "drive.h5", art)
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 200)
    out = tmp_path / "out"
    with pytest.raises(ArtifactError, match="'drive' artifact.*shows iterate, iterate-mimo, sine"):
        build_report([tmp_path / "drive.h5"], out)
    with pytest.raises(ArtifactError, match="junk.h5"):
        build_report([junk], out)
    assert not out.exists()


def test_unwritable_output_directory_is_one_clear_error(tmp_path, real, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    code, stdout, err = run_cli(["report", str(real["sine"]), "--output",
                                 str(blocker / "report")], capsys)
    assert code != 0 and stdout == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("error: ") and "cannot create the folder" in err and "--output" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_failure_while_drawing_keeps_the_previous_report(tmp_path, real, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("previous report")
    from shaketest.report import figures_sine

    def broken(*_args, **_kw):
        raise OSError("disk full")

    monkeypatch.setattr(figures_sine, "harmonic_figure", broken)
    with pytest.raises(ArtifactError, match="nothing was left behind"):
        build_report([real["sine"]], out)
    assert [p.name for p in out.iterdir()] == ["report.html"]
    assert (out / "report.html").read_text() == "previous report"


# -- CLI and helpers -------------------------------------------------------------------------

def test_cli_json_gives_the_metrics(tmp_path, real, capsys):
    code, stdout, _ = run_cli(["report", str(real["sine"]), "--output", str(tmp_path / "o"),
                               "--format", "html", "--tolerance", "-0.2", "0.4", "--json"],
                              capsys)
    assert code == 0
    data = json.loads(stdout)
    stored = read_artifact(real["sine"], "sine").attrs["metrics"]
    assert data["runs"][0]["metrics"]["acc_thd_total_pct"] == pytest.approx(
        stored["acc_thd_total_pct"])
    assert [p.split("/")[-1] for p in data["files"]] == ["report.html"]


def test_envelope_keeps_every_extreme_and_strongest_window_finds_the_burst():
    rng = np.random.default_rng(0)
    y = rng.standard_normal(100_000)
    t = np.arange(y.size) / 1000.0
    te, ye = style.envelope(t, y, 500)
    assert ye.size == 1000 and ye.max() == y.max() and ye.min() == y.min()
    assert np.all(np.diff(te) >= 0)
    x = 0.01 * rng.standard_normal(20_000)
    x[12_000:13_000] += 5 * np.sin(np.arange(1000) / 10)
    s, e = style.strongest_window(Trace(x, 1000.0, "m/s^2"), 5.0)
    assert e - s == 5000 and s <= 12_000 and e >= 13_000


def test_paper_table_puts_ours_beside_the_published_numbers():
    from shaketest.report.reproduce import PAPER_ROWS, paper_table

    sine = {c: {"acc_thd_fundamental_pct": v, "acc_peak_error_pct": 1.0,
                "disp_thd_fundamental_pct": 0.1} for c, v in (("pid", 13.8),
                                                             ("backstepping", 0.11))}
    it = {c: {"peak_error_fraction": p, "correlation": 0.99, "psd_deviation_g2_per_hz": 1e-7}
          for c, p in (("pid", 0.23), ("backstepping", 0.001))}
    table, rows = paper_table({"sine": sine, "iterate": it})
    assert len(rows) == len(table.rows) == len(PAPER_ROWS)
    assert rows[0]["paper_pid"] == 19 and rows[0]["ours_backstepping"] == 0.11
    assert rows[3]["ours_pid"] == pytest.approx(23.0) and rows[3]["paper_backstepping"] == 4.2
    assert table.rows[0][1] == "19 % → 5 %" and table.rows[0][2] == "13.8 % → 0.11 %"


def test_comparison_legend_gives_each_runs_real_verdict(tmp_path):
    """A run that fails the out-of-band check is not "PASS" in the comparison's spectrum legend
    because its spectrum passes (issue 23: "pid: PASS" beside a FAIL)."""
    from shaketest.report.compare import compare_spectrum
    from shaketest.report.runs import load_runs
    from shaketest.report.sections import analyse

    synthetic_iterate(tmp_path / "ring.h5", achieved_gain=lambda f: 1.0, extra=_ring)
    synthetic_iterate(tmp_path / "clean.h5")
    analyses = [analyse(r, (-0.1, 0.3)) for r in load_runs([tmp_path / "ring.h5",
                                                            tmp_path / "clean.h5"])]
    assert all(a.check.passed for a in analyses)  # both spectra within tolerance
    plot = compare_spectrum([a.run for a in analyses], [a.check for a in analyses],
                            [a.recomputation for a in analyses])
    labels = [t.get_text() for t in plot.fig.axes[0].get_legend().get_texts()]
    ring, clean = (a.run.label for a in analyses)
    assert f"{ring}: FAIL (out of band)" in labels
    assert f"{clean}: PASS" in labels


def test_pdf_text_fits_the_page_and_leaves_the_provenance_json_to_the_html(tmp_path):
    """The per-pass table is transposed when its rows would wrap; the provenance is a few
    lines, not pages of JSON (issue 23: 2.5 pages of it)."""
    from shaketest.report.content import provenance_text
    from shaketest.report.pdf import WRAP, section_lines
    from shaketest.report.runs import load_runs
    from shaketest.report.sections import analyse, run_section

    synthetic_iterate(tmp_path / "r.h5")
    a = analyse(load_runs([tmp_path / "r.h5"])[0], (-0.1, 0.3))
    section = run_section(a, 1)
    section.provenance["source"] = {"backend": {f"k{i}": i for i in range(80)}}
    lines = section_lines(section)
    assert max(len(line) for line in lines) <= WRAP
    assert len(lines) < len(provenance_text(section.provenance).splitlines())
    assert any("report.html" in line and "source" in line for line in lines)
    assert not any('"k7"' in line for line in lines)
    start = next(i for i, line in enumerate(lines) if line.startswith("Metrics per pass"))
    assert lines[start + 1].split() in (["pass", "1"], ["pass", "1*"])  # a column per pass
